"""The placement graph and regions -> what the controller stores of them: places, motion
paths (as literals when few, an encoded string when many) and region rectangles."""

from __future__ import annotations

from tmpdsl.emit.filters import py_float
from tmpdsl.motion.graph import PlacementGraph

LITERAL_EDGES = 40  # roadmaps with more edges are stored as an encoded string


def encode_edges(graph: PlacementGraph) -> str:
    """Roadmap edges as `;`-separated records `a b length k dof v1 v2 ...` (node indices,
    the k configurations of the motion, `dof` numbers each; floats as `repr` writes them,
    so they read back exactly)."""
    records = []
    for e in sorted(graph.edges, key=lambda e: (e.a, e.b)):
        dof = len(e.path[0]) if e.path else 0
        values = " ".join(py_float(float(v)) for c in e.path for v in c)
        records.append(
            f"{e.a} {e.b} {py_float(float(e.length))} {len(e.path)} {dof} {values}".rstrip()
        )
    return ";".join(records)
