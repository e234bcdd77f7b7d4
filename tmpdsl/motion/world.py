"""The collision world: a checked model's workspace -> FCL objects, plus an exact disc fast path.

Static obstacles become python-fcl boxes in a `DynamicAABBTreeCollisionManager`; the
workspace bounds become four walls around it, so "inside the bounds" is an ordinary collision
test. A 2-D obstacle (no `height`) is a box much taller than any robot; `height H` makes it a
box from the floor to H. A disc body is a vertical cylinder and ignores heights: the disc is a
planar shape, so every obstacle blocks it.

`DiscChecker` answers the disc's questions analytically (point-rectangle and
segment-rectangle distances in the plane). It is exact, so a straight motion it accepts never
brings the disc closer than its radius to any obstacle; the tests cross-check it against FCL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np

from tmpdsl import model
from tmpdsl.motion.urdf import RobotModel

# A 2-D obstacle's extent in z (metres): taller than any robot, centred well above the floor.
TALL_Z0 = -10.0
TALL_Z1 = 100.0
FIRST_PIECE = 0.5  # metres of sweep per piece in a motion's first round of checks
MAX_FIRST_PIECES = 32
FAN = 4  # an uncertified piece is cut into FAN parts per round
TOUCH = 1e-9  # metres of overlap still counted as touching (floating-point slack)
WALL = 1.0  # thickness of the walls that stand for the workspace bounds
_EYE = np.eye(3)


@dataclass(frozen=True, slots=True)
class Box3:
    """An axis-aligned box: the obstacle's name (or `bounds` for a wall) and its extent."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    @property
    def rect(self) -> model.Rect:
        return model.Rect(self.lo[0], self.lo[1], self.hi[0], self.hi[1])


def world_boxes(workspace: model.Workspace) -> tuple[Box3, ...]:
    """Every solid box of the workspace: its obstacles in declaration order, then the walls."""
    boxes = []
    for ob in workspace.obstacles:
        z0, z1 = (0.0, ob.height) if ob.height is not None else (TALL_Z0, TALL_Z1)
        r = ob.rect
        boxes.append(Box3(ob.name, (r.x0, r.y0, z0), (r.x1, r.y1, z1)))
    b = workspace.bounds
    x0, y0, x1, y1 = b.x0 - WALL, b.y0 - WALL, b.x1 + WALL, b.y1 + WALL
    for lo, hi in (
        ((x0, y0), (b.x0, y1)),  # west
        ((b.x1, y0), (x1, y1)),  # east
        ((x0, y0), (x1, b.y0)),  # south
        ((x0, b.y1), (x1, y1)),  # north
    ):
        boxes.append(Box3("bounds", (lo[0], lo[1], TALL_Z0), (hi[0], hi[1], TALL_Z1)))
    return tuple(boxes)


def fcl_box(box: Box3) -> fcl.CollisionObject:
    size = [h - l for l, h in zip(box.lo, box.hi)]
    centre = np.array([(l + h) / 2 for l, h in zip(box.lo, box.hi)])
    return fcl.CollisionObject(fcl.Box(*size), fcl.Transform(centre))


class CollisionWorld:
    """The static obstacles and walls as FCL objects in a broadphase manager."""

    def __init__(self, workspace: model.Workspace):
        self.boxes = world_boxes(workspace)
        self.objects = [fcl_box(b) for b in self.boxes]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()
        self._signed = fcl.DistanceRequest(enable_signed_distance=True)

    def collides(self, obj: fcl.CollisionObject) -> bool:
        data = fcl.CollisionData()
        self.manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def distance(self, obj: fcl.CollisionObject) -> float:
        """Distance from `obj` to the nearest box (<= 0 when touching or penetrating)."""
        data = fcl.DistanceData(request=self._signed)
        self.manager.distance(obj, data, fcl.defaultDistanceCallback)
        return float(data.result.min_distance)

    def disc(self, x: float, y: float, radius: float) -> fcl.CollisionObject:
        """A disc body at (x, y) as a cylinder spanning every obstacle's height."""
        cyl = fcl.Cylinder(radius, 4 * (TALL_Z1 - TALL_Z0))
        return fcl.CollisionObject(cyl, fcl.Transform(_EYE, np.array([x, y, 0.0])))

    def disc_collides(self, x: float, y: float, radius: float) -> bool:
        return self.collides(self.disc(x, y, radius))

    def disc_distance(self, x: float, y: float, radius: float) -> float:
        return self.distance(self.disc(x, y, radius))


# ---------------------------------------------------------------- the exact planar fast path


def point_rect_distance(x: float, y: float, r: model.Rect) -> float:
    dx = max(r.x0 - x, 0.0, x - r.x1)
    dy = max(r.y0 - y, 0.0, y - r.y1)
    return math.hypot(dx, dy)


def _point_segment_distance(px: float, py: float, ax: float, ay: float, bx: float,
                            by: float) -> float:
    vx, vy = bx - ax, by - ay
    denom = vx * vx + vy * vy
    t = 0.0 if denom == 0.0 else max(0.0, min(1.0, ((px - ax) * vx + (py - ay) * vy) / denom))
    return math.hypot(ax + t * vx - px, ay + t * vy - py)


def _segment_crosses_rect(ax: float, ay: float, bx: float, by: float, r: model.Rect) -> bool:
    """Liang-Barsky clipping: does the closed segment meet the closed rectangle?"""
    t0, t1 = 0.0, 1.0
    dx, dy = bx - ax, by - ay
    for p, q in ((-dx, ax - r.x0), (dx, r.x1 - ax), (-dy, ay - r.y0), (dy, r.y1 - ay)):
        if p == 0.0:
            if q < 0.0:
                return False
        else:
            t = q / p
            if p < 0.0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
            if t0 > t1:
                return False
    return True


def segment_rect_distance(ax: float, ay: float, bx: float, by: float, r: model.Rect) -> float:
    """Exact distance between the segment a-b and the rectangle r (0 when they meet)."""
    if _segment_crosses_rect(ax, ay, bx, by, r):
        return 0.0
    best = min(point_rect_distance(ax, ay, r), point_rect_distance(bx, by, r))
    for cx, cy in ((r.x0, r.y0), (r.x1, r.y0), (r.x0, r.y1), (r.x1, r.y1)):
        best = min(best, _point_segment_distance(cx, cy, ax, ay, bx, by))
    return best


class DiscChecker:
    """Exact validity of a disc of radius `radius` and of its straight motions.

    A pose is valid when the disc lies inside the bounds and at distance >= radius from
    every obstacle (touching is allowed, overlapping is not, with `TOUCH` = 1 nm of slack
    for rounding: 5.7 - 5.4 < 0.3 in floating point); a straight motion is valid when the
    disc swept along it is.
    """

    def __init__(self, workspace: model.Workspace, radius: float):
        self.radius = radius
        b = workspace.bounds
        self.inner = model.Rect(b.x0 + radius, b.y0 + radius, b.x1 - radius, b.y1 - radius)
        self.rects = tuple(ob.rect for ob in workspace.obstacles)
        self.names = tuple(ob.name for ob in workspace.obstacles)

    def _inside(self, x: float, y: float) -> bool:
        i = self.inner
        return (i.x0 - TOUCH <= x <= i.x1 + TOUCH) and (i.y0 - TOUCH <= y <= i.y1 + TOUCH)

    def blocker(self, x: float, y: float) -> str | None:
        """The name of what the disc at (x, y) hits (`bounds` for the walls), or None."""
        if not self._inside(x, y):
            return "bounds"
        r = self.radius - TOUCH
        for name, rect in zip(self.names, self.rects):
            if point_rect_distance(x, y, rect) < r:
                return name
        return None

    def valid(self, x: float, y: float) -> bool:
        return self.blocker(x, y) is None

    def motion_blocker(self, ax: float, ay: float, bx: float, by: float) -> str | None:
        """What the disc hits moving straight from a to b, or None."""
        if not (self._inside(ax, ay) and self._inside(bx, by)):
            return "bounds"  # the inner rectangle is convex: both ends inside is enough
        r = self.radius - TOUCH
        for name, rect in zip(self.names, self.rects):
            # Cheap rejection: the segment's bounding box is farther than r from the rect.
            if (min(ax, bx) - r >= rect.x1 or max(ax, bx) + r <= rect.x0
                    or min(ay, by) - r >= rect.y1 or max(ay, by) + r <= rect.y0):
                continue
            if segment_rect_distance(ax, ay, bx, by, rect) < r:
                return name
        return None

    def motion_valid(self, ax: float, ay: float, bx: float, by: float) -> bool:
        return self.motion_blocker(ax, ay, bx, by) is None


# ---------------------------------------------------------------- URDF bodies


def angle_diff(a: float, b: float) -> float:
    """The signed shortest rotation from angle a to angle b, in (-pi, pi]."""
    d = math.fmod(b - a, 2 * math.pi)
    if d > math.pi:
        d -= 2 * math.pi
    elif d <= -math.pi:
        d += 2 * math.pi
    return d


class UrdfChecker:
    """Validity of a URDF robot's configurations and of its straight motions in C-space.

    A configuration is valid when no link's collision geometry meets an obstacle or a wall
    (FCL). A motion `a -> b` (linear in every coordinate, theta the short way round) is
    certified rather than sampled: if a geometry's clearances at two configurations add up to
    more than the farthest any of its points can move between them (`RobotModel.reach`),
    it cannot touch anything in between; otherwise the piece is cut into FAN parts, down to
    pieces of `tolerance` metres of motion, below which it is rejected. Clearances start from cheap bounding-sphere
    bounds (vectorised over configurations) and fall back to exact FCL distances.
    """

    def __init__(self, world: CollisionWorld, robot: RobotModel, tolerance: float = 1e-3):
        self.world = world
        self.robot = robot
        self.tolerance = tolerance
        self.objects = [fcl.CollisionObject(g.shape) for g in robot.geometries]
        self.centres = np.stack([g.centre for g in robot.geometries])  # (G, 3)
        self.radii = np.array([g.radius for g in robot.geometries])
        self.halves = np.stack([g.half for g in robot.geometries])  # (G, 3)
        boxes = world.boxes
        self.lo = np.array([b.lo for b in boxes])
        self.hi = np.array([b.hi for b in boxes])
        # FCL's unsigned distances between boxes and spheres are exact; between convex hulls
        # and boxes GJK was seen to overestimate by up to 4e-5 m (PR2 meshes); signed mode
        # errs by up to 0.3 mm for spheres, so it is not used (a penetration reads -1).
        # Every certificate keeps this margin on top of the sweep.
        self.margin = 1e-4
        self._unsigned = fcl.DistanceRequest()
        self._collide = fcl.CollisionRequest()

    # -- primitives

    def _place(self, k: int, transform: np.ndarray) -> fcl.CollisionObject:
        obj = self.objects[k]
        obj.setRotation(transform[:3, :3])
        obj.setTranslation(transform[:3, 3])
        return obj

    def sphere_bounds(self, transforms: np.ndarray) -> np.ndarray:
        """Lower bounds (N, G, B) on the distance from each geometry to each box: the larger
        of the distances from its bounding sphere and from its world-aligned bounding box
        (both contain the geometry). This is the broadphase, vectorised over
        configurations; FCL's narrowphase runs only where these bounds are not enough."""
        rot = transforms[..., :3, :3]
        centres = np.einsum("ngij,gj->ngi", rot, self.centres) + transforms[..., :3, 3]
        extent = np.einsum("ngij,gj->ngi", np.abs(rot), self.halves)  # world AABB half sizes
        c = centres[:, :, None]
        gap = np.maximum(self.lo[None, None] - c, c - self.hi[None, None])  # (N, G, B, 3)
        sphere = np.linalg.norm(np.maximum(gap, 0.0), axis=-1) - self.radii[None, :, None]
        boxed = np.linalg.norm(np.maximum(gap - extent[:, :, None], 0.0), axis=-1)
        bound: np.ndarray = np.maximum(sphere, boxed)
        return bound

    def blocker(self, config: tuple[float, ...]) -> tuple[str, str] | None:
        """(link, obstacle) of a collision at `config`, or None when it is valid."""
        transforms = self.robot.forward(np.asarray(config))[0]
        bounds = self.sphere_bounds(transforms[None])[0]
        for k, b in zip(*np.nonzero(bounds <= 0.0)):
            obj = self._place(int(k), transforms[k])
            if fcl.collide(obj, self.world.objects[b], self._collide, fcl.CollisionResult()):
                return self.robot.geometries[k].link, self.world.boxes[b].name
        return None

    def valid(self, config: tuple[float, ...]) -> bool:
        return self.blocker(config) is None

    def clearances(self, configs: np.ndarray, need: np.ndarray) -> np.ndarray:
        """Clearance lower bounds (N, G), exact (FCL) where the sphere bound is below `need`
        ((G,) or (N, G)); a value <= 0 means the geometry collides."""
        transforms = self.robot.forward(configs)
        per_box = self.sphere_bounds(transforms)
        result: np.ndarray = per_box.min(axis=-1)
        need = np.broadcast_to(need, result.shape)
        objects = self.world.objects
        for n, k in zip(*np.nonzero(result < need)):
            threshold = float(need[n, k])
            obj = self._place(int(k), transforms[n, k])
            best = math.inf
            for b, bound in enumerate(per_box[n, k].tolist()):
                if bound >= threshold:
                    best = min(best, bound)
                else:
                    best = min(best, fcl.distance(obj, objects[b], self._unsigned,
                                                  fcl.DistanceResult()))
            result[n, k] = best
        return result

    # -- motions

    def motion_valid(self, a: tuple[float, ...], b: tuple[float, ...]) -> bool:
        return bool(self.motions_valid([(a, b)])[0])

    def motions_valid(self, motions: list[tuple[tuple[float, ...], tuple[float, ...]]]
                      ) -> np.ndarray:
        """`motion_valid` of several motions at once (the same answers, fewer rounds).

        Python-level rounds cost far more than configurations within a round, so each motion
        is cut into pieces of about FIRST_PIECE metres of sweep at once, every piece that is
        not certified into FAN parts per round, and all motions share each round.
        """
        qa = np.array([m[0] for m in motions], dtype=float)
        step = np.array([m[1] for m in motions], dtype=float) - qa
        step[:, 2] = np.vectorize(angle_diff)(qa[:, 2], qa[:, 2] + step[:, 2])
        sweep = np.abs(step) @ self.robot.reach.T  # (M, G): how far each geometry moves
        longest = np.maximum(sweep.max(axis=1), 1e-12)
        limit = self.tolerance / longest  # pieces narrower than this are not certified
        ok = np.ones(len(motions), dtype=bool)
        pieces = np.clip(np.ceil(longest / FIRST_PIECE), 1, MAX_FIRST_PIECES).astype(int)

        # The first round: every motion's piece ends.
        owner = np.repeat(np.arange(len(motions)), pieces + 1)
        s = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in pieces])
        width = 1.0 / pieces
        clear = self.clearances(qa[owner] + s[:, None] * step[owner],
                                sweep[owner] * width[owner, None] * 0.25 + self.margin)
        ok[owner[np.any(clear <= 0.0, axis=1)]] = False
        last = np.cumsum(pieces + 1) - 1
        first = np.ones(len(s), dtype=bool)
        first[last] = False  # a piece starts at every end but each motion's last
        p_owner, p_start = owner[first], s[first]
        p_width = width[p_owner]
        p_lo, p_hi = clear[first], clear[np.flatnonzero(first) + 1]
        fan = np.arange(1, FAN)
        while True:
            certified = np.all(p_lo + p_hi > sweep[p_owner] * p_width[:, None] + self.margin,
                               axis=1)
            open_ = ok[p_owner] & ~certified
            if not open_.any():
                return ok
            narrow = open_ & (p_width < limit[p_owner])
            ok[p_owner[narrow]] = False  # within a millimetre of something
            open_ &= ok[p_owner]
            if not open_.any():
                return ok
            p_owner, p_start, p_width = p_owner[open_], p_start[open_], p_width[open_] / FAN
            p_lo, p_hi = p_lo[open_], p_hi[open_]
            inner = (p_start[:, None] + p_width[:, None] * fan[None]).ravel()
            inner_owner = np.repeat(p_owner, FAN - 1)
            clear = self.clearances(
                qa[inner_owner] + inner[:, None] * step[inner_owner],
                sweep[inner_owner] * np.repeat(p_width, FAN - 1)[:, None] * 0.25 + self.margin)
            ok[inner_owner[np.any(clear <= 0.0, axis=1)]] = False
            geoms = clear.shape[1]
            every = np.concatenate([p_lo[:, None], clear.reshape(len(p_start), FAN - 1, geoms),
                                    p_hi[:, None]], axis=1)  # (P, FAN + 1, G)
            p_start = (p_start[:, None] + p_width[:, None] * np.arange(FAN)[None]).ravel()
            p_owner = np.repeat(p_owner, FAN)
            p_width = np.repeat(p_width, FAN)
            p_lo = every[:, :-1].reshape(-1, geoms)
            p_hi = every[:, 1:].reshape(-1, geoms)
