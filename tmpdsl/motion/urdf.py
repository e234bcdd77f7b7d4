"""URDF robots: a `.urdf` file -> `RobotModel` (actuated joints, batched forward kinematics,
collision geometry as FCL objects, and bounds on how far a motion can move any link).

yourdfpy is used as a parser only; the kinematics are a small numpy FK over the joints that
move. The robot's configuration is `(x, y, theta, q_1, ..., q_k)`: the root link rides on an
SE(2) base and `q_i` are the URDF's actuated joints (revolute, continuous, prismatic; mimic
joints follow their masters) in declaration order. Fixed chains are folded into constants,
so a PR2 with 80 fixed joints costs as much as its moving ones.

Mesh files are found relative to the URDF, as `file://` URIs, or as
`package://PKG/rest`: PKG is looked up in the URDF's ancestor directories, in
`$ROS_PACKAGE_PATH`, and in the optional `example-robot-data` package. Every problem is a
`UrdfError` whose message names the file and the element.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import fcl
import numpy as np

Matrix = np.ndarray


class UrdfError(Exception):
    """A URDF that cannot be used: missing, malformed, or referring to unknown things."""


@dataclass(frozen=True)
class Geometry:
    """One collision element: `anchor` is the moving frame it rides on (0 = the base)."""

    link: str
    anchor: int
    offset: Matrix  # 4x4: anchor frame -> geometry frame
    shape: fcl.CollisionGeometry
    centre: Matrix  # bounding-sphere and bounding-box centre in the geometry frame (3,)
    radius: float  # bounding-sphere radius
    half: Matrix  # bounding-box half extents along the geometry frame's axes (3,)
    inside: Matrix  # a point of the (convex) shape in the geometry frame (3,)


@dataclass(frozen=True)
class MovingJoint:
    """A joint that moves: child frame = frame[parent] @ offset @ motion(q)."""

    name: str
    parent: int  # index into frames (0 = base); this joint's frame is its index + 1
    offset: Matrix
    axis: Matrix  # unit (3,)
    prismatic: bool
    dof: int  # index into the actuated joints it follows
    multiplier: float
    bias: float
    # offset @ motion(q), expanded so that FK needs no matrix product per joint:
    # revolute (Rodrigues, K the axis's cross-product matrix):
    #   offset @ [[I + sin(q) K + (1 - cos(q)) K^2, 0], [0, 1]] = A + sin(q) B + (1 - cos(q)) C
    # prismatic: offset @ [[I, q axis], [0, 1]] = A + q B.
    a: Matrix
    b: Matrix
    c: Matrix


@dataclass(frozen=True)
class RobotModel:  # not slotted: cached_property needs a __dict__
    path: str
    name: str
    joint_names: tuple[str, ...]  # the actuated joints, in URDF declaration order
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    home: tuple[float, ...]  # the joints' values at named places: 0 clipped to the limits
    moving: tuple[MovingJoint, ...]  # in topological order
    geometries: tuple[Geometry, ...]
    files: tuple[str, ...]  # the URDF and every mesh it uses, for the cache key
    # Lipschitz bounds: moving a configuration coordinate by d moves any point of geometry g
    # by at most d * reach[g, coordinate] (coordinates: x, y, theta, joints...).
    reach: Matrix

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def forward(self, configs: Matrix) -> Matrix:
        """World transforms (N, G, 4, 4) of every geometry at N configurations (N, 3 + k)."""
        world: Matrix = self._frames(configs)[:, self.anchors] @ self.offsets[None]
        return world

    def planar(self, configs: Matrix) -> Matrix:
        """The x and y rows (N, G, 2, 4) of `forward`, the same values at a third of the cost
        (what the agents' body tables read)."""
        rows: Matrix = self._frames(configs)[:, self.anchors, :2, :] @ self.offsets[None]
        return rows

    def _frames(self, configs: Matrix) -> Matrix:
        """The moving frames' world transforms (N, F, 4, 4), the base's first."""
        q = np.atleast_2d(np.asarray(configs, dtype=float))
        n = q.shape[0]
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        base = np.zeros((n, 4, 4))
        base[:, 0, 0], base[:, 0, 1], base[:, 1, 0], base[:, 1, 1] = c, -s, s, c
        base[:, 2, 2] = base[:, 3, 3] = 1.0
        base[:, 0, 3], base[:, 1, 3] = q[:, 0], q[:, 1]
        frames = [base]
        for j in self.moving:
            value = q[:, 3 + j.dof] * j.multiplier + j.bias
            frames.append(frames[j.parent] @ _local(j, value))
        stacked: Matrix = np.stack(frames, axis=1)
        return stacked

    @cached_property
    def anchors(self) -> Matrix:
        return np.array([g.anchor for g in self.geometries], dtype=int)

    @cached_property
    def offsets(self) -> Matrix:
        return np.stack([g.offset for g in self.geometries])  # (G, 4, 4)


def _local(j: MovingJoint, value: Matrix) -> Matrix:
    """offset @ motion(value) for N values: (N, 4, 4)."""
    v = value[:, None, None]
    local: Matrix
    if j.prismatic:
        local = j.a + v * j.b
    else:
        local = j.a + np.sin(v) * j.b + (1.0 - np.cos(v)) * j.c
    return local


def _expanded(offset: Matrix, axis: Matrix, prismatic: bool) -> tuple[Matrix, Matrix, Matrix]:
    rot = offset[:3, :3]
    b, c = np.zeros((4, 4)), np.zeros((4, 4))
    if prismatic:
        b[:3, 3] = rot @ axis
        return offset.copy(), b, c
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    b[:3, :3] = rot @ k
    c[:3, :3] = rot @ k @ k
    return offset.copy(), b, c


def _origin(o: Matrix | None) -> Matrix:
    return np.eye(4) if o is None else np.asarray(o, dtype=float)


# ---------------------------------------------------------------- mesh files


def _package_roots(urdf_dir: Path) -> list[Path]:
    roots = [urdf_dir, *urdf_dir.parents]
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            roots.append(Path(entry))
    roots.extend(_example_robot_data_roots())
    return roots


@functools.lru_cache(maxsize=1)
def _example_robot_data_roots() -> tuple[Path, ...]:
    """Where the optional `example-robot-data` wheel keeps its `package://` packages."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        files = distribution("example-robot-data").files or []
    except PackageNotFoundError:
        return ()
    for f in files:
        if str(f).replace("\\", "/").endswith("share/example-robot-data/package.xml"):
            return (Path(str(distribution("example-robot-data").locate_file(f))).parent.parent,)
    return ()


def _install_hint(uri: str) -> str:
    if uri.startswith("package://example-robot-data/"):
        return " (it ships in the optional extra: pip install 'tmpc[pr2]')"
    return ""


def resolve_resource(uri: str, urdf_dir: Path) -> Path | None:
    """Where a mesh URI points, or None when no such file exists."""
    if uri.startswith("file://"):
        p = Path(uri[len("file://"):])
        return p if p.is_file() else None
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://"):].partition("/")
        for root in _package_roots(urdf_dir):
            for candidate in (root / package / rest, root / rest if root.name == package else None):
                if candidate is not None and candidate.is_file():
                    return candidate
        return None
    p = Path(uri) if Path(uri).is_absolute() else urdf_dir / uri
    return p if p.is_file() else None


def resolve_urdf_path(path: str) -> Path:
    """A spec's `body urdf` path; `package://PKG/rest` is searched like a mesh."""
    marker = path.find("package://")
    if marker >= 0:
        found = resolve_resource(path[marker:], Path.cwd())
        if found is None:
            raise UrdfError(f"cannot find {path[marker:]!r} (for example-robot-data robots: "
                            "pip install 'tmpc[pr2]')")
        return found
    return Path(path)


def _mesh_shape(path: Path, scale: Matrix, where: str) -> tuple[Matrix, Matrix]:
    """The convex hull (vertices, triangles) of a mesh file, scaled."""
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh")
        hull = loaded.convex_hull  # type: ignore[attr-defined]  # force="mesh": a Trimesh
    except Exception as e:  # noqa: BLE001 - trimesh raises many kinds; all mean "unusable"
        raise UrdfError(f"{where}: cannot read mesh {path.name}: {e}") from None
    vertices = np.asarray(hull.vertices, dtype=float) * scale[None]
    faces = np.asarray(hull.faces, dtype=np.int32)
    if len(vertices) < 4 or len(faces) < 4:
        raise UrdfError(f"{where}: mesh {path.name} has no volume")
    return vertices, faces


CYLINDER_SIDES = 32


def _hull(points: Matrix) -> tuple[Matrix, Matrix]:
    """(vertices, triangles) of the convex hull of `points`."""
    import trimesh

    hull = trimesh.Trimesh(points, process=False).convex_hull
    return np.asarray(hull.vertices, dtype=float), np.asarray(hull.faces)


def _convex(vertices: Matrix, faces: Matrix) -> fcl.Convex:
    faces = np.asarray(faces, dtype=np.int32)
    flat = np.hstack([np.full((len(faces), 1), 3, dtype=np.int32), faces]).ravel()
    return fcl.Convex(np.asarray(vertices, dtype=float), len(faces), flat)


def _geometry(collision: Any, urdf_dir: Path, where: str, files: list[str]
              ) -> tuple[fcl.CollisionGeometry, Matrix, float, Matrix, Matrix]:
    g = collision.geometry
    if g is None:
        raise UrdfError(f"{where}: <collision> without <geometry>")
    if g.box is not None:
        size = np.asarray(g.box.size, dtype=float)
        if size.shape != (3,) or np.any(size <= 0):
            raise UrdfError(f"{where}: box size must be three positive numbers")
        return fcl.Box(*size), np.zeros(3), float(np.linalg.norm(size) / 2), size / 2, np.zeros(3)
    if g.cylinder is not None:
        r, length = float(g.cylinder.radius), float(g.cylinder.length)
        if r <= 0 or length <= 0:
            raise UrdfError(f"{where}: cylinder radius and length must be positive")
        # FCL's cylinder distances are off by up to ~0.7 mm (GJK on a curved support);
        # a circumscribed prism is exact in FCL and contains the cylinder, so it errs safe.
        outer = r / math.cos(math.pi / CYLINDER_SIDES)
        angles = 2 * math.pi * np.arange(CYLINDER_SIDES) / CYLINDER_SIDES
        ring = np.column_stack([outer * np.cos(angles), outer * np.sin(angles)])
        vertices = np.vstack([np.column_stack([ring, np.full(len(ring), -length / 2)]),
                              np.column_stack([ring, np.full(len(ring), length / 2)])])
        return (_convex(*_hull(vertices)), np.zeros(3), math.hypot(outer, length / 2),
                np.array([outer, outer, length / 2]), np.zeros(3))
    if g.sphere is not None:
        r = float(g.sphere.radius)
        if r <= 0:
            raise UrdfError(f"{where}: sphere radius must be positive")
        return fcl.Sphere(r), np.zeros(3), r, np.full(3, r), np.zeros(3)
    if g.mesh is not None:
        found = resolve_resource(g.mesh.filename, urdf_dir)
        if found is None:
            raise UrdfError(f"{where}: mesh file {g.mesh.filename!r} not found"
                            + _install_hint(g.mesh.filename))
        files.append(str(found))
        scale = np.ones(3) if g.mesh.scale is None else np.broadcast_to(
            np.asarray(g.mesh.scale, dtype=float), (3,))
        vertices, faces = _mesh_shape(found, scale, where)
        shape = _convex(vertices, faces)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        centre = (lo + hi) / 2
        return (shape, centre, float(np.linalg.norm(vertices - centre, axis=1).max()),
                (hi - lo) / 2, vertices.mean(axis=0))  # the hull holds its vertices' mean
    raise UrdfError(f"{where}: <geometry> must hold a box, cylinder, sphere or mesh")


# ---------------------------------------------------------------- loading


def _parse_xml(path: str) -> tuple[Path, Any]:
    """(file, XML root element) of a URDF path, or UrdfError."""
    import xml.etree.ElementTree as ET

    file = resolve_urdf_path(path)
    if not file.is_file():
        raise UrdfError(f"URDF file {str(file)!r} not found")
    try:  # strictly first: yourdfpy's lxml parser silently "recovers" from broken XML
        root = ET.parse(file).getroot()
    except ET.ParseError as e:
        line, col = e.position
        raise UrdfError(f"{file.name}:{line}:{col + 1}: malformed URDF: "
                        f"{str(e).split(':')[0]}") from None
    except OSError as e:
        raise UrdfError(f"cannot read URDF file {str(file)!r}: {e.strerror}") from None
    if root.tag != "robot":
        raise UrdfError(f"{file.name}: malformed URDF: the root element is <{root.tag}>, "
                        "not <robot>")
    return file, root


def _parse(path: str) -> tuple[Path, Any]:
    """(file, yourdfpy Robot) of a URDF path, or UrdfError (yourdfpy ships no types)."""
    import yourdfpy

    file, _ = _parse_xml(path)
    try:
        parsed = yourdfpy.URDF.load(
            str(file), build_scene_graph=False, load_meshes=False,
            build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as e:  # noqa: BLE001 - lxml/yourdfpy errors: a malformed file
        text = str(e).strip()
        msg = text.splitlines()[0] if text else type(e).__name__
        raise UrdfError(f"{file.name}: malformed URDF: {msg}") from None
    return file, parsed.robot


def urdf_dependencies(path: str) -> tuple[str, ...]:
    """The URDF file and every collision mesh it uses (for the cache key); no mesh is read.
    Read from the XML alone: yourdfpy imports trimesh and scipy (over a second of CPU), which
    a compile whose placement graph is cached never needs otherwise; `load_robot` checks the
    rest of the file when the robot is built."""
    file, root = _parse_xml(path)
    files = [str(file)]
    for link in root.findall("link"):
        for k, col in enumerate(link.findall("collision")):
            geometry = col.find("geometry")
            mesh = geometry.find("mesh") if geometry is not None else None
            filename = mesh.get("filename") if mesh is not None else None
            if filename is not None:
                found = resolve_resource(filename, file.resolve().parent)
                if found is None:
                    raise UrdfError(f"{file.name}: link {link.get('name')!r} collision {k}: "
                                    f"mesh file {filename!r} not found"
                                    + _install_hint(filename))
                files.append(str(found))
    return tuple(files)


_LOADED: dict[tuple[tuple[str, int, int], ...], RobotModel] = {}


def load_robot(path: str) -> RobotModel:
    """Parse a URDF into a `RobotModel`; every problem is a `UrdfError`. Remembered per
    process while the URDF and its meshes keep their sizes and modification times: the
    roadmap and the agents' body tables of one compile load it once."""
    try:
        stamp = tuple((os.path.abspath(f), st.st_size, st.st_mtime_ns)
                      for f in urdf_dependencies(path) for st in [os.stat(f)])
    except (UrdfError, OSError):
        return _load_robot(path)  # its own message, or a new robot to parse
    robot = _LOADED.get(stamp)
    if robot is None:
        robot = _load_robot(path)
        if len(_LOADED) >= 8:  # a language server may see many robots: keep the last few
            _LOADED.pop(next(iter(_LOADED)))
        _LOADED[stamp] = robot
    return robot


def _load_robot(path: str) -> RobotModel:
    file, robot = _parse(path)
    links = {ln.name: ln for ln in robot.links}
    if not links:
        raise UrdfError(f"{file.name}: the URDF has no links")
    if len(links) != len(robot.links):
        raise UrdfError(f"{file.name}: a link name is declared twice")
    children: dict[str, list[Any]] = {}  # yourdfpy joints
    child_of: dict[str, str] = {}
    for j in robot.joints:
        for role, name in (("parent", j.parent), ("child", j.child)):
            if name not in links:
                raise UrdfError(f"{file.name}: joint {j.name!r} names unknown {role} link "
                                f"{name!r}")
        if j.child in child_of:
            raise UrdfError(f"{file.name}: link {j.child!r} is the child of two joints")
        child_of[j.child] = j.name
        children.setdefault(j.parent, []).append(j)
    roots = [name for name in links if name not in child_of]
    if len(roots) != 1:
        raise UrdfError(f"{file.name}: expected one root link, found "
                        f"{len(roots)}" + (f" ({', '.join(roots)})" if roots else " (a cycle)"))

    actuated = [j for j in robot.joints if j.type in ("revolute", "continuous", "prismatic")
                and j.mimic is None]
    dof_of = {j.name: i for i, j in enumerate(actuated)}
    lower, upper = [], []
    for j in actuated:
        if j.type == "continuous":
            lower.append(-math.pi)
            upper.append(math.pi)
            continue
        if j.limit is None or j.limit.lower is None or j.limit.upper is None:
            raise UrdfError(f"{file.name}: {j.type} joint {j.name!r} needs <limit lower upper>")
        lo, hi = float(j.limit.lower), float(j.limit.upper)
        if not lo < hi:
            raise UrdfError(f"{file.name}: joint {j.name!r} has an empty range [{lo}, {hi}]")
        lower.append(lo)
        upper.append(hi)

    moving: list[MovingJoint] = []
    geometries: list[Geometry] = []
    files = [str(file)]
    urdf_dir = file.resolve().parent
    stack = [(roots[0], 0, np.eye(4))]
    while stack:
        link_name, frame, fixed = stack.pop()
        for k, col in enumerate(links[link_name].collisions):
            where = f"{file.name}: link {link_name!r} collision {k}"
            shape, centre, radius, half, inside = _geometry(col, urdf_dir, where, files)
            geometries.append(Geometry(link_name, frame, fixed @ _origin(col.origin), shape,
                                       centre, radius, half, inside))
        for j in reversed(children.get(link_name, [])):
            offset = fixed @ _origin(j.origin)
            if j.type == "fixed":
                stack.append((j.child, frame, offset))
                continue
            if j.type not in ("revolute", "continuous", "prismatic"):
                raise UrdfError(f"{file.name}: joint {j.name!r} of type {j.type!r} is not "
                                "supported (revolute, continuous, prismatic, fixed)")
            master, mult, bias = j.name, 1.0, 0.0
            if j.mimic is not None:
                master = j.mimic.joint
                if master not in dof_of:
                    raise UrdfError(f"{file.name}: joint {j.name!r} mimics unknown or "
                                    f"non-actuated joint {master!r}")
                mult = float(j.mimic.multiplier if j.mimic.multiplier is not None else 1.0)
                bias = float(j.mimic.offset if j.mimic.offset is not None else 0.0)
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            if np.linalg.norm(axis) == 0:
                raise UrdfError(f"{file.name}: joint {j.name!r} has a zero axis")
            unit = axis / np.linalg.norm(axis)
            prismatic = j.type == "prismatic"
            moving.append(MovingJoint(j.name, frame, offset, unit, prismatic, dof_of[master],
                                      mult, bias, *_expanded(offset, unit, prismatic)))
            stack.append((j.child, len(moving), np.eye(4)))

    if not geometries:
        raise UrdfError(f"{file.name}: no link has <collision> geometry, so nothing can "
                        "collide")
    home = tuple(min(max(0.0, lo), hi) for lo, hi in zip(lower, upper))
    reach = _reach(moving, geometries, len(actuated), lower, upper)
    return RobotModel(str(file), robot.name or file.stem, tuple(j.name for j in actuated),
                      tuple(lower), tuple(upper), home, tuple(moving), tuple(geometries),
                      tuple(files), reach)


def _reach(moving: list[MovingJoint], geometries: list[Geometry], dof: int,
           lower: list[float], upper: list[float]) -> Matrix:
    """Per geometry and coordinate, how far a unit change of that coordinate can move it.

    A point at distance rho from a revolute axis moves at most rho per radian; rho is bounded
    by the lengths of the constant offsets between the axis and the point (rotations keep
    lengths), plus the longest extension of any prismatic joint in between.
    """
    def extent(j: MovingJoint) -> float:
        if not j.prismatic:
            return 0.0
        return abs(j.multiplier) * max(abs(lower[j.dof]), abs(upper[j.dof])) + abs(j.bias)

    reach = np.zeros((len(geometries), 3 + dof))
    for gi, g in enumerate(geometries):
        tail = float(np.linalg.norm(g.offset[:3, :3] @ g.centre + g.offset[:3, 3])) + g.radius
        frame = g.anchor
        while frame > 0:
            j = moving[frame - 1]
            if j.prismatic:
                reach[gi, 3 + j.dof] += abs(j.multiplier)
            else:
                reach[gi, 3 + j.dof] += abs(j.multiplier) * tail
            tail += extent(j) + float(np.linalg.norm(j.offset[:3, 3]))
            frame = j.parent
        reach[gi, 0] = reach[gi, 1] = 1.0
        reach[gi, 2] = tail
    return reach
