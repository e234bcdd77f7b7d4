"""The placement graph: the robot's discrete abstraction of its free configuration space.

Made by `tmpdsl.motion.roadmap.build_placement_graph(spec)`; read by the game lowering,
the code generator and `tmpc graph`. Plain data only (no OMPL objects survive here).
Configurations are tuples `(x, y, theta_radians, joint_1, ..., joint_k)`.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from functools import cached_property

Config = tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Node:
    name: str
    pose: Config
    named: bool  # a `place` of the spec (as opposed to a sampled p0, p1, ...)


@dataclass(frozen=True, slots=True)
class Edge:
    """An undirected edge stored once, with `a < b` by node index; `path` runs a -> b."""

    a: int
    b: int
    length: float
    path: tuple[Config, ...]


@dataclass(frozen=True)
class PlacementGraph:
    nodes: tuple[Node, ...]
    edges: tuple[Edge, ...]
    joint_names: tuple[str, ...] = ()

    @cached_property
    def index(self) -> dict[str, int]:
        return {n.name: i for i, n in enumerate(self.nodes)}

    @cached_property
    def _edge_map(self) -> dict[tuple[int, int], Edge]:
        return {(e.a, e.b): e for e in self.edges}

    @cached_property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """Sorted neighbour indices of every node."""
        adj: list[set[int]] = [set() for _ in self.nodes]
        for e in self.edges:
            adj[e.a].add(e.b)
            adj[e.b].add(e.a)
        return tuple(tuple(sorted(s)) for s in adj)

    def edge(self, a: int, b: int) -> Edge | None:
        return self._edge_map.get((min(a, b), max(a, b)))

    def path(self, a: int, b: int) -> tuple[Config, ...]:
        """The motion from node a to node b (reversed when stored the other way)."""
        e = self.edge(a, b)
        if e is None:
            raise KeyError((a, b))
        return e.path if e.a == a else tuple(reversed(e.path))

    def to_json_dict(self) -> dict[str, object]:
        return {
            "nodes": [{"name": n.name, "pose": list(n.pose)} for n in self.nodes],
            "edges": [
                {
                    "a": self.nodes[e.a].name,
                    "b": self.nodes[e.b].name,
                    "length": e.length,
                    "path": [list(c) for c in e.path],
                }
                for e in self.edges
            ],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_json_dict(), indent=1) + "\n"


def planar_length(path: tuple[Config, ...]) -> float:
    """Length of a path's base motion in the plane (metres)."""
    return sum(math.dist(p[:2], q[:2]) for p, q in itertools.pairwise(path))
