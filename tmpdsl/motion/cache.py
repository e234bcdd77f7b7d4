"""The placement-graph cache: (spec's geometry, body, roadmap settings, versions) -> graph file.

An entry is `<dir>/graphs/<key>.json`, where the key is the SHA-256 of everything that
determines the graph: the workspace bounds and obstacles, the body (the disc's radius, or the
bytes of the URDF and of every mesh it uses), the roadmap settings, the named places and
links, and the versions of tmpc, of this file format and of OMPL. Regions, variables, actions
and the task do not change the graph and are not in the key.

An entry is trusted only if it parses, carries the same key and format, and describes a
well-formed graph; anything else is a miss, and the rebuilt graph replaces it. Writes go
through a temporary file and a rename, so a crash leaves no half-written entry.

Concurrent processes (the workers of `tmpc sweep`, several `tmpc` runs) may share one cache:
each writer fills its own temporary file (unique name, synced) and renames it over the entry
atomically, so a reader opens either the old entry or the whole new one, never a torn one;
two writers of one key write the same graph, and whichever rename lands last wins.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from pathlib import Path

from tmpdsl import __version__, model
from tmpdsl.motion.graph import Edge, Node, PlacementGraph

FORMAT = 1


class CacheKeyError(Exception):
    """The key cannot be computed (an unreadable URDF or mesh)."""


def default_cache_dir() -> Path:
    """The user's cache directory for tmpc (XDG on Linux, Library/Caches on macOS)."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
        return base / "tmpc" / "Cache"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "tmpc"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "tmpc"


def _ompl_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ompl")
    except PackageNotFoundError:
        return "unknown"


def _file_digest(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as e:
        raise CacheKeyError(f"cannot read {path}: {e.strerror}") from None


def key_inputs(spec: model.Spec) -> dict[str, object]:
    """Everything the graph depends on, as plain JSON-able data."""
    ws = spec.workspace
    robot = spec.robot
    body = robot.body
    if isinstance(body, model.DiscBody):
        body_key: object = {"disc": body.radius}
    else:
        from tmpdsl.motion.urdf import UrdfError, urdf_dependencies

        try:
            files = urdf_dependencies(body.path)
        except UrdfError as e:
            raise CacheKeyError(str(e)) from None
        body_key = {"urdf": [[Path(f).name, _file_digest(f)] for f in files]}
    rm = robot.roadmap
    if isinstance(rm, model.PrmRoadmap):
        roadmap: object = ["prm", rm.count, rm.seed, rm.connect, rm.max_length]
    elif isinstance(rm, model.GridRoadmap):
        roadmap = ["grid", rm.size, rm.connect]
    else:
        roadmap = ["none"]
    return {
        "tmpc": __version__,
        "format": FORMAT,
        "ompl": _ompl_version() if isinstance(rm, model.PrmRoadmap) else None,
        "bounds": [ws.bounds.x0, ws.bounds.y0, ws.bounds.x1, ws.bounds.y1],
        "obstacles": [[o.name, o.rect.x0, o.rect.y0, o.rect.x1, o.rect.y1, o.height]
                      for o in ws.obstacles],
        "body": body_key,
        "roadmap": roadmap,
        "places": [[p.name, p.x, p.y, p.facing] for p in robot.places],
        "links": [[ln.a, ln.b] for ln in robot.links],
    }


def graph_key(spec: model.Spec) -> str:
    text = json.dumps(key_inputs(spec), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def entry_path(directory: Path, key: str) -> Path:
    return directory / "graphs" / f"{key}.json"


def dumps(key: str, graph: PlacementGraph) -> str:
    return json.dumps({"format": FORMAT, "key": key, "joint_names": list(graph.joint_names),
                       "named": [n.named for n in graph.nodes], **graph.to_json_dict()},
                      separators=(",", ":"))


def loads(text: str, key: str) -> PlacementGraph | None:
    """The graph in an entry's text, or None unless it is intact and for this key."""
    try:
        data = json.loads(text)
        if data.get("format") != FORMAT or data.get("key") != key:
            return None
        joint_names = tuple(str(j) for j in data["joint_names"])
        width = 3 + len(joint_names)
        named = data["named"]
        if len(named) != len(data["nodes"]) or not all(isinstance(f, bool) for f in named):
            return None
        nodes = []
        for n, flag in zip(data["nodes"], named):
            pose = tuple(float(v) for v in n["pose"])
            if len(pose) != width or not all(math.isfinite(v) for v in pose):
                return None
            nodes.append(Node(str(n["name"]), pose, flag))
        index = {n.name: i for i, n in enumerate(nodes)}
        if len(index) != len(nodes):
            return None
        edges = []
        for e in data["edges"]:
            a, b = index[e["a"]], index[e["b"]]
            path = tuple(tuple(float(v) for v in c) for c in e["path"])
            if (a >= b or len(path) < 2 or any(len(c) != width for c in path)
                    or path[0] != nodes[a].pose or not _same_pose(path[-1], nodes[b].pose)):
                return None
            edges.append(Edge(a, b, float(e["length"]), path))
        if [(e.a, e.b) for e in edges] != sorted({(e.a, e.b) for e in edges}):
            return None
        return PlacementGraph(tuple(nodes), tuple(edges), joint_names)
    except (ValueError, KeyError, TypeError, AttributeError):
        return None


def _same_pose(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    if len(a) != len(b) or a[:2] != b[:2] or a[3:] != b[3:]:
        return False
    turns = (a[2] - b[2]) / (2 * math.pi)
    return abs(turns - round(turns)) < 1e-9


def load(directory: Path, key: str) -> PlacementGraph | None:
    try:
        text = entry_path(directory, key).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    return loads(text, key)


def store(directory: Path, key: str, graph: PlacementGraph) -> bool:
    """Write an entry atomically; an unwritable cache is skipped (False), never fatal."""
    from tmpdsl.outputs import write_output

    target = entry_path(directory, key)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        # fsync + rename, regular files only: an entry replaced by a device or FIFO is skipped
        write_output(target, dumps(key, graph), allow_stdout=False)
    except OSError:  # OutputError is one
        return False
    return True
