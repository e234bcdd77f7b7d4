"""Placement-graph generation: a checked `model.Spec` -> `PlacementGraph` (paper, Fig. 2).

`build_placement_graph(spec, cache_dir=..., use_cache=...)` is the stage's entry point. It
builds the robot's body (a disc, or a URDF's links), checks every named place, builds the
roadmap the spec asks for, adds the explicit `link`s, and raises `CompileError` with
diagnostics at the spec's lines when something cannot be done.

Roadmaps (LANGUAGE.md):
- `roadmap prm K seed S [connect M]`: OMPL's PRM over SE(2) (x the URDF's actuated joints,
  with their limits). OMPL samples K collision-free configurations p0 ... p(K-1), then adds
  the named places (in declaration order) as milestones; each new milestone is joined to up
  to M nearest earlier ones by a collision-free motion. Nodes are listed named places first
  (declaration order), then p0 ... p(K-1) in sampling order. OMPL's RNG is seeded with S + 1
  (OMPL rejects 0), so the same spec, seed and tmpc version give the same graph.
- `roadmap grid H [connect 4|8]`: a node at the centre of every H x H cell (whole cells from
  the bounds' bottom-left corner) whose pose is collision-free, in row-major order from the
  bottom-left; an edge to each 4- or 8-neighbour when the straight motion is collision-free
  (a diagonal that clips an obstacle's corner is not an edge). A named place must sit on a
  cell centre and names that node; the others are p0, p1, ... in the same order.
- `roadmap none`: the named places and the links only.

Every edge's path is a straight line in configuration space from a to b (linearly
interpolate its waypoints; theta is unwrapped so that it turns the short way), and its
`length` is the base's planar path length in metres (`planar_length`). Named places put a
URDF robot's joints at `RobotModel.home` (0 clipped to the limits); `facing` is the base's
heading (0 when omitted).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, Protocol

from tmpdsl import errors, limits, model
from tmpdsl.motion.graph import Config, Edge, Node, PlacementGraph, planar_length
from tmpdsl.source import CompileError, Diagnostic, Span

if TYPE_CHECKING:
    from tmpdsl.motion.urdf import RobotModel

# OMPL (nanobind) ships no type information: its states and samplers are `Any` here.
OmplState = Any

MAX_SAMPLE_FAILURES = 20000  # consecutive invalid samples before the free space counts as empty
ON_GRID_TOLERANCE = 1e-6


# ---------------------------------------------------------------- bodies


class Body(Protocol):
    """What the roadmap builders need from a robot body. A blocker is what a pose or motion
    hits: an obstacle's name or `bounds`, then " (link 'NAME')" for URDF bodies."""

    joint_names: tuple[str, ...]
    home: tuple[float, ...]

    def base_bounds(self) -> model.Rect: ...  # where the base's (x, y) is sampled
    def joint_bounds(self) -> tuple[tuple[float, float], ...]: ...
    def valid(self, config: Config) -> bool: ...
    def blocker(self, config: Config) -> str | None: ...
    def motion_valid(self, a: Config, b: Config) -> bool: ...
    def motion_blocker(self, a: Config, b: Config) -> str | None: ...


class DiscMotion:
    """A disc: exact planar checks (`world.DiscChecker`); theta does not matter."""

    joint_names: tuple[str, ...] = ()
    home: tuple[float, ...] = ()

    def __init__(self, workspace: model.Workspace, radius: float):
        from tmpdsl.motion.world import DiscChecker

        self.radius = radius
        self.checker = DiscChecker(workspace, radius)

    def base_bounds(self) -> model.Rect:
        return self.checker.inner

    def joint_bounds(self) -> tuple[tuple[float, float], ...]:
        return ()

    def blocker(self, config: Config) -> str | None:
        return self.checker.blocker(config[0], config[1])

    def valid(self, config: Config) -> bool:
        return self.checker.valid(config[0], config[1])

    def motion_blocker(self, a: Config, b: Config) -> str | None:
        return self.checker.motion_blocker(a[0], a[1], b[0], b[1])

    def motion_valid(self, a: Config, b: Config) -> bool:
        return self.checker.motion_valid(a[0], a[1], b[0], b[1])


class UrdfMotion:
    """A URDF robot: FCL checks of every link, certified motions (`world.UrdfChecker`)."""

    def __init__(self, workspace: model.Workspace, robot: RobotModel):
        from tmpdsl.motion.world import CollisionWorld, UrdfChecker

        self.robot = robot
        self.joint_names = robot.joint_names
        self.home = robot.home
        self.bounds = workspace.bounds
        self.checker = UrdfChecker(CollisionWorld(workspace), robot)

    def base_bounds(self) -> model.Rect:
        return self.bounds

    def joint_bounds(self) -> tuple[tuple[float, float], ...]:
        return tuple(zip(self.robot.lower, self.robot.upper))

    def blocker(self, config: Config) -> str | None:
        hit = self.checker.blocker(config)
        if hit is None:
            return None
        link, what = hit
        return f"{what} (link {link!r})"

    def valid(self, config: Config) -> bool:
        return self.checker.blocker(config) is None

    def motion_valid(self, a: Config, b: Config) -> bool:
        return self.checker.motion_valid(a, b)

    def motions_valid(self, motions: list[tuple[Config, Config]]) -> list[bool]:
        return [bool(v) for v in self.checker.motions_valid(motions)]

    def motion_blocker(self, a: Config, b: Config) -> str | None:
        if self.checker.motion_valid(a, b):
            return None
        for config in straight_path(a, b, 400):
            hit = self.blocker(config)
            if hit is not None:
                return hit
        return "an obstacle (it passes within 1 mm of it)"


def make_body(spec: model.Spec) -> Body:
    """The robot's body, or CompileError(URDF_ERROR / ROADMAP_ERROR) at the `body` line."""
    body = spec.robot.body
    if isinstance(body, model.DiscBody):
        disc = DiscMotion(spec.workspace, body.radius)
        inner = disc.base_bounds()
        if inner.x0 > inner.x1 or inner.y0 > inner.y1:
            _fail(errors.ROADMAP_ERROR, f"a disc of radius {_num(body.radius)} does not fit "
                  "inside the workspace bounds", body.span)
        return disc
    from tmpdsl.motion.urdf import UrdfError, load_robot

    try:
        robot = load_robot(body.path)
    except UrdfError as e:
        _fail(errors.URDF_ERROR, str(e), body.span)
    return UrdfMotion(spec.workspace, robot)


# ---------------------------------------------------------------- helpers


def _fail(code: str, message: str, span: Span, *notes: str) -> NoReturn:
    raise CompileError([Diagnostic("error", code, message, span, tuple(notes))])


def _num(v: float) -> str:
    return f"{v:g}"


def _what_it_hits(hit: str) -> str:
    """A body's blocker as a phrase: an obstacle's name, or `bounds` for the walls (a
    keyword, so no obstacle has that name), then for URDF bodies " (link 'NAME')"."""
    name, sep, link = hit.partition(" (")
    suffix = sep + link
    if name == "bounds":
        return "leaves the workspace bounds" + suffix
    if hit.startswith("an obstacle "):
        return "collides with " + hit
    return f"collides with obstacle {name!r}{suffix}"


def straight_path(a: Config, b: Config, samples: int) -> list[Config]:
    """`samples + 1` evenly spaced configurations from a to b (theta the short way)."""
    end = unwrap(a, b)
    return [tuple(x + (y - x) * i / samples for x, y in zip(a, end)) for i in range(samples + 1)]


def unwrap(a: Config, b: Config) -> Config:
    """b with its heading moved by a multiple of 2 pi to within pi of a's."""
    from tmpdsl.motion.world import angle_diff

    return (b[0], b[1], a[2] + angle_diff(a[2], b[2]), *b[3:])


def make_edge(a: int, b: int, poses: list[Config]) -> Edge:
    lo, hi = min(a, b), max(a, b)
    path = (poses[lo], unwrap(poses[lo], poses[hi]))
    return Edge(lo, hi, planar_length(path), path)


def place_pose(place: model.Place, body: Body) -> Config:
    theta = math.radians(place.facing) if place.facing is not None else 0.0
    theta = math.atan2(math.sin(theta), math.cos(theta))
    return (place.x, place.y, theta, *body.home)


def _check_places(spec: model.Spec, body: Body) -> list[Config]:
    poses, diags = [], []
    seen: dict[Config, str] = {}
    for place in spec.robot.places:
        pose = place_pose(place, body)
        hit = body.blocker(pose)
        if hit is not None:
            diags.append(Diagnostic("error", errors.IN_COLLISION,
                                    f"place {place.name!r} is in collision: the robot there "
                                    f"{_what_it_hits(hit)}", place.span))
        elif pose in seen:
            diags.append(Diagnostic("error", errors.ROADMAP_ERROR,
                                    f"place {place.name!r} has the same pose as place "
                                    f"{seen[pose]!r}; a node has one name", place.span))
        seen.setdefault(pose, place.name)
        poses.append(pose)
    if diags:
        raise CompileError(diags)
    return poses


def _add_links(spec: model.Spec, body: Body, index: dict[str, int], poses: list[Config],
               edges: dict[tuple[int, int], Edge]) -> None:
    diags = []
    for link in spec.robot.links:
        if link.a not in index or link.b not in index:
            missing = link.a if link.a not in index else link.b
            diags.append(Diagnostic("error", errors.ROADMAP_ERROR,
                                    f"link names {missing!r}, which is not a place", link.span))
            continue
        a, b = index[link.a], index[link.b]
        if a == b:
            diags.append(Diagnostic("error", errors.ROADMAP_ERROR,
                                    f"link joins place {link.a!r} to itself", link.span))
            continue
        key = (min(a, b), max(a, b))
        if key in edges:
            continue
        hit = body.motion_blocker(poses[a], poses[b])
        if hit is not None:
            diags.append(Diagnostic("error", errors.IN_COLLISION,
                                    f"link {link.a} -- {link.b} is in collision: the straight "
                                    f"motion {_what_it_hits(hit)}", link.span))
            continue
        edges[key] = make_edge(a, b, poses)
    if diags:
        raise CompileError(diags)


# ---------------------------------------------------------------- roadmaps


def _grid(spec: model.Spec, body: Body, rm: model.GridRoadmap, place_poses: list[Config]
          ) -> tuple[list[Node], dict[tuple[int, int], Edge]]:
    b = spec.workspace.bounds
    h = rm.size
    if h <= 0:
        _fail(errors.ROADMAP_ERROR, "the grid cell size must be positive", rm.span)
    cols = math.floor(b.width / h + 1e-9)
    rows = math.floor(b.height / h + 1e-9)
    if cols == 0 or rows == 0:
        _fail(errors.ROADMAP_ERROR, f"no {_num(h)} x {_num(h)} cell fits in the workspace "
              "bounds", rm.span)
    named_at: dict[tuple[int, int], int] = {}
    diags = []
    for i, place in enumerate(spec.robot.places):
        c, r = (place.x - b.x0) / h - 0.5, (place.y - b.y0) / h - 0.5
        ci, ri = round(c), round(r)
        tol = ON_GRID_TOLERANCE * max(1.0, 1.0 / h)
        if not (abs(c - ci) <= tol and abs(r - ri) <= tol and 0 <= ci < cols and 0 <= ri < rows):
            near_x = b.x0 + (min(max(ci, 0), cols - 1) + 0.5) * h
            near_y = b.y0 + (min(max(ri, 0), rows - 1) + 0.5) * h
            diags.append(Diagnostic(
                "error", errors.NOT_ON_GRID,
                f"place {place.name!r} is not on a cell centre of the {_num(h)} m grid",
                place.span, (f"the nearest centre is ({_num(near_x)}, {_num(near_y)})",)))
        elif (ci, ri) in named_at:
            first = spec.robot.places[named_at[(ci, ri)]].name
            diags.append(Diagnostic("error", errors.ROADMAP_ERROR,
                                    f"place {place.name!r} names the same grid node as place "
                                    f"{first!r}", place.span))
        else:
            named_at[(ci, ri)] = i
    if diags:
        raise CompileError(diags)

    nodes: list[Node] = []
    cell_node: dict[tuple[int, int], int] = {}
    unnamed = 0
    # About 400 bytes of Python objects per cell (node, pose, index entries, edges).
    limits.need(rows * cols * 400, f"a grid roadmap of {cols:,} x {rows:,} cells")
    for r in range(rows):
        limits.checkpoint("building the grid roadmap")
        for c in range(cols):
            if (c, r) in named_at:
                i = named_at[(c, r)]
                nodes.append(Node(spec.robot.places[i].name, place_poses[i], True))
            else:
                pose = (b.x0 + (c + 0.5) * h, b.y0 + (r + 0.5) * h, 0.0, *body.home)
                if body.blocker(pose) is not None:
                    continue
                nodes.append(Node(f"p{unnamed}", pose, False))
                unnamed += 1
            cell_node[(c, r)] = len(nodes) - 1
    steps = ((1, 0), (0, 1)) if rm.connect == 4 else ((1, 0), (0, 1), (1, 1), (-1, 1))
    poses = [n.pose for n in nodes]
    edges: dict[tuple[int, int], Edge] = {}
    for (c, r), a in cell_node.items():
        for dc, dr in steps:
            n = cell_node.get((c + dc, r + dr))
            if n is not None and body.motion_blocker(poses[a], poses[n]) is None:
                edges[(min(a, n), max(a, n))] = make_edge(a, n, poses)
    return nodes, edges


GROWING_PRM = "growing the probabilistic roadmap (PRM)"  # the stage, in limit messages


def _ompl_seed(seed: int) -> int:
    return seed % (2**32 - 1) + 1


def _prm(spec: model.Spec, body: Body, rm: model.PrmRoadmap,
         place_poses: list[Config]) -> tuple[list[Node], dict[tuple[int, int], Edge]]:
    """Grow OMPL's PRM to exactly K + len(places) milestones; return plain data only.

    Every OMPL object lives in this function's frame (and dies with it): an OMPL object kept
    alive past the work, in a cycle through a Python callback, is what makes nanobind print a
    leak report at interpreter exit.
    """
    if rm.count < 0:
        _fail(errors.ROADMAP_ERROR, "the number of PRM samples must not be negative", rm.span)
    if rm.connect < 1:
        _fail(errors.ROADMAP_ERROR, "a PRM must connect each node to at least 1 neighbour",
              rm.span)
    samples, edge_pairs, exhausted = _grow_prm(body, rm, place_poses)
    if exhausted:
        _fail(errors.ROADMAP_ERROR, f"found only {min(len(samples), rm.count)} of {rm.count} "
              "collision-free configurations: the free space is (nearly) empty", rm.span)
    # OMPL's milestones are p0 ... p(K-1), then the places; the graph lists the places first.
    k, named = rm.count, len(place_poses)
    order = list(range(k, k + named)) + list(range(k))
    position = {milestone: i for i, milestone in enumerate(order)}
    nodes = [Node(p.name, samples[k + i], True) for i, p in enumerate(spec.robot.places)]
    nodes += [Node(f"p{i}", samples[i], False) for i in range(k)]
    poses = [n.pose for n in nodes]
    pairs = {(min(position[a], position[b]), max(position[a], position[b]))
             for a, b in edge_pairs}
    edges = {(a, b): make_edge(a, b, poses) for a, b in sorted(pairs)}
    if rm.max_length is not None:
        # `range R`: the robot covers at most R metres a round, so longer motions are no move.
        edges = {k: e for k, e in edges.items() if e.length <= rm.max_length + 1e-9}
    return nodes, edges


def _grow_prm(body: Body, rm: model.PrmRoadmap, place_poses: list[Config]
              ) -> tuple[list[Config], set[tuple[int, int]], bool]:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    quiet_ompl()
    ou.setLogLevel(ou.LOG_NONE)  # re-seeding after an earlier build logs a (harmless) error
    ou.RNG.setSeed(_ompl_seed(rm.seed))
    ou.setLogLevel(ou.LOG_WARN)

    dof = len(body.joint_names)
    inner = body.base_bounds()
    se2 = ob.SE2StateSpace()
    xy = ob.RealVectorBounds(2)
    xy.setLow(0, inner.x0)
    xy.setHigh(0, inner.x1)
    xy.setLow(1, inner.y0)
    xy.setHigh(1, inner.y1)
    se2.setBounds(xy)
    if dof == 0:
        space = se2
        # A disc's heading does not matter: neighbours are the nearest in the plane.
        space.setSubspaceWeight(1, 0.0)
    else:
        joints = ob.RealVectorStateSpace(dof)
        jb = ob.RealVectorBounds(dof)
        for i, (lo, hi) in enumerate(body.joint_bounds()):
            jb.setLow(i, lo)
            jb.setHigh(i, hi)
        joints.setBounds(jb)
        space = ob.CompoundStateSpace()
        space.addSubspace(se2, 1.0)
        space.addSubspace(joints, 1.0)
    width = 3 + dof

    def read(state: OmplState) -> Config:
        return tuple(space.getValueAddressAtIndex(state, i) for i in range(width))

    def write(state: OmplState, config: Config) -> None:
        base = state if dof == 0 else state[0]
        base.setXY(config[0], config[1])
        base.setYaw(config[2])
        if dof:
            arm = state[1]
            for i in range(dof):
                arm[i] = config[3 + i]

    valid = body.valid
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda state: valid(read(state)))
    motions_class, sampler_class = _ompl_classes()
    plan = _SamplingPlan(rm.count, list(place_poses), valid, read, write)
    if isinstance(body, UrdfMotion):
        oracle = _MotionOracle(body, plan, rm.connect)
        si.setMotionValidator(motions_class(si, lambda a, b: oracle.check(read(a), read(b))))
    else:
        si.setMotionValidator(motions_class(si, lambda a, b: body.motion_valid(read(a), read(b))))
    si.setValidStateSamplerAllocator(
        lambda info: sampler_class(info, plan, space.allocDefaultStateSampler()))
    si.setup()
    prm = og.PRM(si)
    prm.setMaxNearestNeighbors(rm.connect)
    prm.setProblemDefinition(ob.ProblemDefinition(si))  # PRM's setup needs one
    prm.setup()
    target = len(place_poses) + rm.count
    budget = limits.budget()
    # The deadline ends the growth from inside OMPL's loop (a clock read per milestone);
    # the checkpoint below then reports it: raising from a C++ callback is no way out.
    done = ob.PlannerTerminationCondition(
        lambda: prm.milestoneCount() >= target or plan.exhausted or budget.expired())
    prm.growRoadmapPtc(done)
    limits.checkpoint(GROWING_PRM)

    data = ob.PlannerData(si)
    prm.getPlannerData(data)
    samples = plan.samples
    index = {config: i for i, config in enumerate(samples)}
    vertex = [index[read(data.getVertex(v).getState())] for v in range(data.numVertices())]
    pairs = set()
    for v in range(data.numVertices()):
        if v % 1024 == 0:
            limits.checkpoint(GROWING_PRM)
        for w in data.getEdges(v):
            a, b = vertex[v], vertex[w]
            if a != b:
                pairs.add((min(a, b), max(a, b)))
    # Only plain Python data leaves this frame; OMPL's objects die with it.
    return list(samples), pairs, plan.exhausted


class _SamplingPlan:
    """Which milestones PRM gets, in order: `count` uniform valid samples, then the places
    (last, so that each joins its nearest sampled neighbours, not just earlier places).
    Plain Python: it holds no OMPL object, so nothing here can close a cycle through C++."""

    def __init__(self, count: int, places: list[Config], valid: Callable[[Config], bool],
                 read: Callable[[OmplState], Config],
                 write: Callable[[OmplState, Config], None]):
        self.count = count
        self.pending = places
        self.valid = valid
        self.read = read
        self.write = write
        self.samples: list[Config] = []
        self.exhausted = False

    def draw(self, uniform: OmplState, state: OmplState) -> bool:
        if len(self.samples) >= self.count and self.pending:
            self.write(state, self.pending.pop(0))
            self.samples.append(self.read(state))
            return True
        for _ in range(MAX_SAMPLE_FAILURES):
            uniform.sampleUniform(state)
            config = self.read(state)
            if self.valid(config):
                self.samples.append(config)
                return True
        self.exhausted = True
        return False


class _MotionOracle:
    """Batches the PRM's motion checks for URDF bodies, whose checker is much faster per
    motion in batches (`UrdfChecker.motions_valid`) while OMPL's PRM asks one at a time.

    When the first motion of a new milestone is asked, the oracle predicts the others PRM
    is about to ask (the `connect` nearest earlier milestones in OMPL's metric: planar
    distance + 0.5 x heading difference + joint-space distance) and certifies them all in one
    batch. A wrong prediction costs only time: any motion not in the batch is checked on its
    own, so the answers, and the graph, are exactly those of one-at-a-time checks.
    """

    def __init__(self, body: UrdfMotion, plan: _SamplingPlan, connect: int):
        self.body = body
        self.plan = plan
        self.connect = connect
        self.answers: dict[tuple[Config, Config], bool] = {}
        self.batched_for: Config | None = None

    def check(self, a: Config, b: Config) -> bool:
        key = (a, b)
        if key in self.answers:
            return self.answers.pop(key)
        samples = self.plan.samples
        new = samples[-1] if samples else None
        if new is None or new not in key or self.batched_for == new:
            return self.body.motion_valid(a, b)
        self.batched_for = new
        earlier = samples[:-1]
        nearest = sorted(earlier, key=lambda c: _ompl_distance(new, c))[: self.connect]
        batch = [(c, new) if b == new else (new, c) for c in nearest]
        if key not in batch:
            batch.append(key)
        self.answers = dict(zip(batch, self.body.motions_valid(batch)))
        return self.answers.pop(key)


def _ompl_distance(p: Config, q: Config) -> float:
    """OMPL's distance in SE(2) x R^k with unit subspace weights (SO(2) weighs 0.5)."""
    from tmpdsl.motion.world import angle_diff

    return (math.dist(p[:2], q[:2]) + 0.5 * abs(angle_diff(p[2], q[2]))
            + math.dist(p[3:], q[3:]))


@functools.lru_cache(maxsize=1)
def _ompl_classes() -> tuple[type[Any], type[Any]]:
    """OMPL subclasses, made once (classes made per call sit in reference cycles that only
    a full garbage collection frees). Instances keep no SpaceInformation: a Python object
    that C++ owns and that points back at its owner is what nanobind reports as a leak."""
    from ompl import base as ob

    class Motions(ob.MotionValidator):  # type: ignore[misc]  # ompl is untyped (nanobind)
        def __init__(self, si: OmplState, check: Callable[[OmplState, OmplState], bool]):
            super().__init__(si)
            self.check = check

        def checkMotion(self, a: OmplState, b: OmplState) -> bool:
            return self.check(a, b)

    class Sampler(ob.ValidStateSampler):  # type: ignore[misc]  # ompl is untyped (nanobind)
        def __init__(self, si: OmplState, plan: _SamplingPlan, uniform: OmplState):
            super().__init__(si)
            self.plan = plan
            self.uniform = uniform

        def sample(self, state: OmplState) -> bool:
            return self.plan.draw(self.uniform, state)

        def sampleNear(self, state: OmplState, near: OmplState, distance: float) -> bool:
            return False  # PRM's growth never asks for it

    return Motions, Sampler


_quieted = False


def quiet_ompl() -> None:
    """OMPL logs Info (to stdout) and Debug by default: keep only warnings and errors."""
    global _quieted
    if not _quieted:
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_WARN)
        _quieted = True


# ---------------------------------------------------------------- the stage


def build_graph_uncached(spec: model.Spec) -> PlacementGraph:
    """Build the placement graph from scratch (no cache)."""
    body = make_body(spec)
    place_poses = _check_places(spec, body)
    rm = spec.robot.roadmap
    if isinstance(rm, model.PrmRoadmap):
        nodes, edges = _prm(spec, body, rm, place_poses)
    elif isinstance(rm, model.GridRoadmap):
        nodes, edges = _grid(spec, body, rm, place_poses)
    else:
        nodes = [Node(p.name, pose, True) for p, pose in zip(spec.robot.places, place_poses)]
        edges = {}
    poses = [n.pose for n in nodes]
    index = {n.name: i for i, n in enumerate(nodes)}
    _add_links(spec, body, index, poses, edges)
    return PlacementGraph(tuple(nodes), tuple(edges[k] for k in sorted(edges)),
                          tuple(body.joint_names))


def build_placement_graph(spec: model.Spec, *, cache_dir: Path | None = None,
                          use_cache: bool = True) -> PlacementGraph:
    """The spec's placement graph, from the cache when an entry for exactly this input exists.

    `cache_dir` None means the user's cache directory (`cache.default_cache_dir()`). Raises
    `CompileError` with diagnostics positioned in the spec.
    """
    from tmpdsl.motion import cache

    if not use_cache:
        return build_graph_uncached(spec)
    try:
        key = cache.graph_key(spec)
    except cache.CacheKeyError as e:
        _fail(errors.URDF_ERROR, str(e), spec.robot.body.span)
    directory = cache.default_cache_dir() if cache_dir is None else Path(cache_dir)
    hit = cache.load(directory, key)
    if hit is not None:
        return hit
    graph = build_graph_uncached(spec)
    cache.store(directory, key, graph)
    return graph

