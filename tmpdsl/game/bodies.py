"""Agents' bodies as built-in requirements (Game, model.Spec, PlacementGraph -> Game).

LANGUAGE.md, *Agents*: an agent with `body disc r` never overlaps the robot's body. For
each such member this module precomputes, from geometry only, two kinds of tables over
(robot place, member column, member row), read by the `model.BodyClear` atom:

- `chef[0]` — the robot's body at the place against the member's disc at the cell's centre.
  Their conjunction over an agent's members is a requirement named after the agent, added
  to `Game.requires` and `Game.safety`, so every engine checks it in every state as it
  checks a `require always`.
- `chef[0] to sink` — the robot's motion along the roadmap edge from the place to `sink`
  against the member's disc at its cell at the start of the round *and* at every cell it
  may end the round in (within its step and region, and allowed by the `assume always`
  conjuncts that read only its cell). It is conjoined to the `pre` of every robot move
  that ends at `sink`. A move whose sweep the environment can hit is one the robot can
  never take and still win, so refusing it is the same game as checking the sweep against
  the successor's cell, and it keeps the requirement a property of states (the game has no
  other per-move checks). Conservative where assumptions couple several members' cells.

Disc robots use closed forms (point-to-polyline distances); URDF robots use FCL against a
vertical cylinder standing for the disc, with certified sweeps (see `UrdfBody`).
Touching (distance equal to the sum of the radii) is not an overlap.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import weakref
from typing import Any

import numpy as np

from tmpdsl import limits, model
from tmpdsl.game import raster
from tmpdsl.game.game import CellTable, Game
from tmpdsl.game.grid import window_filter
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.motion.graph import PlacementGraph

TOUCH = 1e-9  # metres of overlap still counted as touching, as in tmpdsl.motion.world


def box_dilate(mask: np.ndarray, step: int, axes: tuple[int, ...] | None = None) -> np.ndarray:
    """Cells within `step` columns and rows of a True cell (the box an agent moves in):
    along every axis, or only along `axes` (a stack of grids on a leading axis). One
    `grid.window_filter` per axis: windows of any step in a logarithmic number of passes."""
    out = mask
    for axis in range(mask.ndim) if axes is None else axes:
        out = window_filter(out, axis, step, np.logical_or, False)
    return out


def hypot32(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """`np.hypot` of float32 arrays that broadcast against each other (a column of x
    distances, a row of y distances), bit for bit: glibc's hypotf is the float32 rounding of
    the square root of the exact sum of the double squares, which this computes with the
    squares taken before broadcasting (np.hypot's scalar libm loop was most of the PR2's
    swept-motion tables)."""
    x, y = dx.astype(np.float64), dy.astype(np.float64)
    x *= x
    y *= y
    total = x + y  # the one full-size double array: rooted in place
    np.sqrt(total, out=total)
    root: np.ndarray = total.astype(np.float32)
    return root


def _conjuncts(expr: model.Expr) -> list[model.Expr]:
    if isinstance(expr, model.BoolOp) and expr.op == "and":
        return _conjuncts(expr.left) + _conjuncts(expr.right)
    return [expr]


# ---------------------------------------------------------------- clearance geometry


class DiscBody:
    """The robot as a disc of radius R: closed-form distances in the plane."""

    def __init__(self, radius: float, graph: PlacementGraph):
        self.radius = radius
        self.graph = graph

    def at_places(self, xs: np.ndarray, ys: np.ndarray, r: float) -> np.ndarray:
        """Clear (place, col, row): the disc at each place against a disc r at each cell."""
        px = np.array([n.pose[0] for n in self.graph.nodes])[:, None, None]
        py = np.array([n.pose[1] for n in self.graph.nodes])[:, None, None]
        d = np.hypot(xs[None, :, None] - px, ys[None, None, :] - py)
        clear: np.ndarray = d >= self.radius + r - TOUCH
        return clear

    def along_edge(self, a: int, b: int, xs: np.ndarray, ys: np.ndarray, r: float) -> Window:
        """The cells (in a window) whose disc r the disc swept along the edge's path overlaps."""
        path = np.array([p[:2] for p in self.graph.path(a, b)], dtype=float)
        reach = self.radius + r
        window = Window.around(xs, ys, path[:, 0].min() - reach, path[:, 1].min() - reach,
                               path[:, 0].max() + reach, path[:, 1].max() + reach)
        X, Y = xs[window.cols][:, None], ys[window.rows][None, :]
        best = np.full((len(X), Y.shape[1]), math.inf)
        for (ax, ay), (bx, by) in itertools.pairwise(path):
            dx, dy = bx - ax, by - ay
            length2 = dx * dx + dy * dy
            t = np.zeros_like(best) if length2 == 0 else np.clip(((X - ax) * dx + (Y - ay) * dy) / length2, 0, 1)
            best = np.minimum(best, np.hypot(X - (ax + t * dx), Y - (ay + t * dy)))
        return dataclasses.replace(window, hit=best < reach - TOUCH)

    def along_edges(self, edges: list[tuple[int, int]], xs: np.ndarray, ys: np.ndarray,
                    r: float) -> dict[tuple[int, int], Window]:
        """`along_edge` of every edge, computed for many edges at once: edges whose paths
        have as many points and whose windows the same shape are stacked on a leading axis
        (a Python step per edge and segment was most of the room's lowering at N = 40: 889
        edges). The same float operations elementwise, so the same cells."""
        reach = self.radius + r
        paths = [np.array([p[:2] for p in self.graph.path(a, b)], dtype=float) for a, b in edges]
        groups: dict[int, list[int]] = {}
        for k, path in enumerate(paths):
            groups.setdefault(len(path), []).append(k)
        out: dict[tuple[int, int], Window] = {}
        for members in groups.values():
            limits.checkpoint(BODIES)
            stacked = np.stack([paths[k] for k in members])  # (edges, points, 2)
            low, high = stacked.min(axis=1), stacked.max(axis=1)
            c0 = np.searchsorted(xs, low[:, 0] - reach, "left")
            c1 = np.searchsorted(xs, high[:, 0] + reach, "right")
            r0 = np.searchsorted(ys, low[:, 1] - reach, "left")
            r1 = np.searchsorted(ys, high[:, 1] + reach, "right")
            # Windows padded to a few shapes (the padding is computed and cut off: each
            # cell's value is its own): kitchen N = 100's 402 edges had 294 shapes.
            shapes: dict[tuple[int, int], list[int]] = {}
            for i in range(len(members)):
                shapes.setdefault((_padded(int(c1[i] - c0[i])), _padded(int(r1[i] - r0[i]))),
                                  []).append(i)
            for (wc, wr), rows in shapes.items():
                per_batch = max(1, _SWEEP_BATCH // max(wc * wr, 1))
                for start in range(0, len(rows), per_batch):
                    limits.checkpoint(BODIES)
                    batch = np.array(rows[start:start + per_batch])
                    hits = self._segment_hits(stacked[batch], xs, ys, c0[batch], r0[batch],
                                              wc, wr, reach)
                    for i, hit in zip(batch.tolist(), hits):
                        cols, rows_ = slice(int(c0[i]), int(c1[i])), slice(int(r0[i]), int(r1[i]))
                        out[edges[members[i]]] = Window(cols, rows_, np.ascontiguousarray(
                            hit[:cols.stop - cols.start, :rows_.stop - rows_.start]))
        return out

    @staticmethod
    def _segment_hits(paths: np.ndarray, xs: np.ndarray, ys: np.ndarray, c0: np.ndarray,
                      r0: np.ndarray, wc: int, wr: int, reach: float) -> np.ndarray:
        """(edges, wc, wr): the cells of each edge's window (from column c0, row r0) whose
        disc the path's swept disc overlaps, as `along_edge` computes them."""
        # Indices past the grid (padding) read its last cell: values cut off afterwards.
        X = xs[np.minimum(c0[:, None] + np.arange(wc), len(xs) - 1)][:, :, None]
        Y = ys[np.minimum(r0[:, None] + np.arange(wr), len(ys) - 1)][:, None, :]
        best = np.full((len(paths), wc, wr), math.inf)
        for j in range(paths.shape[1] - 1):
            ax, ay = paths[:, j, 0, None, None], paths[:, j, 1, None, None]
            bx, by = paths[:, j + 1, 0, None, None], paths[:, j + 1, 1, None, None]
            dx, dy = bx - ax, by - ay
            length2 = dx * dx + dy * dy
            still = length2 == 0  # a segment of no length: its start point (t = 0)
            with np.errstate(invalid="ignore", divide="ignore"):
                t = np.clip(((X - ax) * dx + (Y - ay) * dy) / np.where(still, 1.0, length2), 0, 1)
            t = np.where(still, 0.0, t)
            best = np.minimum(best, np.hypot(X - (ax + t * dx), Y - (ay + t * dy)))
        hit: np.ndarray = best < reach - TOUCH
        return hit


# Cells of sweep windows computed in one batch (bounds the temporaries, ~8 MB each).
_SWEEP_BATCH = 1 << 20


def _padded(n: int) -> int:
    """A window's side rounded up to a multiple of 8 (so many windows share a shape)."""
    return -(-n // 8) * 8


@dataclasses.dataclass(frozen=True)
class Window:
    """A rectangle of a member's grid (`cols`, `rows` slices) and the cells hit in it."""

    cols: slice
    rows: slice
    hit: np.ndarray

    @staticmethod
    def around(xs: np.ndarray, ys: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> Window:
        c0, c1 = np.searchsorted(xs, x0, "left"), np.searchsorted(xs, x1, "right")
        r0, r1 = np.searchsorted(ys, y0, "left"), np.searchsorted(ys, y1, "right")
        return Window(slice(int(c0), int(c1)), slice(int(r0), int(r1)), np.zeros((0, 0), dtype=bool))

    def grown(self, step: int, cols: int, rows: int) -> tuple[slice, slice]:
        """The window widened by `step` cells on every side, clipped to the grid."""
        return (slice(max(0, self.cols.start - step), min(cols, self.cols.stop + step)),
                slice(max(0, self.rows.start - step), min(rows, self.rows.stop + step)))


def sweep_clear(window: Window, allowed: np.ndarray, step: int) -> tuple[tuple[slice, slice], np.ndarray]:
    """Where a move is safe against a member whose disc the sweep hits in `window`: the
    member's cell now, and every cell it may move to (`allowed`, within `step`), are clear.
    Returns the grown window and its clear cells (everything outside it is clear)."""
    cols, rows = allowed.shape
    gc, gr = window.grown(step, cols, rows)
    hit = np.zeros((gc.stop - gc.start, gr.stop - gr.start), dtype=bool)
    hit[window.cols.start - gc.start:window.cols.stop - gc.start,
        window.rows.start - gr.start:window.rows.stop - gr.start] = window.hit
    return (gc, gr), ~hit & ~box_dilate(hit & allowed[gc, gr], step)


def sweep_clear_all(windows: list[Window], allowed: np.ndarray, step: int
                    ) -> list[tuple[tuple[slice, slice], np.ndarray]]:
    """`sweep_clear` of many windows, the grown windows of one shape dilated together (a
    dilation per edge was most of the sweeps' cost at N = 40: 889 edges in the room)."""
    cols, rows = allowed.shape
    grown = [w.grown(step, cols, rows) for w in windows]
    out: dict[int, tuple[tuple[slice, slice], np.ndarray]] = {}
    # Grown windows padded to a few shapes with cells neither hit nor allowed, which
    # dilate nothing (and are cut off).
    shapes: dict[tuple[int, int], list[int]] = {}
    for k, (gc, gr) in enumerate(grown):
        shapes.setdefault((_padded(gc.stop - gc.start), _padded(gr.stop - gr.start)), []).append(k)
    for (wc, wr), members in shapes.items():
        hit = np.zeros((len(members), wc, wr), dtype=bool)
        near = np.zeros((len(members), wc, wr), dtype=bool)
        for i, k in enumerate(members):
            window, (gc, gr) = windows[k], grown[k]
            hit[i, window.cols.start - gc.start:window.cols.stop - gc.start,
                window.rows.start - gr.start:window.rows.stop - gr.start] = window.hit
            near[i, :gc.stop - gc.start, :gr.stop - gr.start] = allowed[gc, gr]
        clear = ~hit & ~box_dilate(hit & near, step, axes=(1, 2))
        for i, k in enumerate(members):
            gc, gr = grown[k]
            out[k] = (grown[k], np.ascontiguousarray(clear[i, :gc.stop - gc.start, :gr.stop - gr.start]))
    return [out[k] for k in range(len(windows))]


@dataclasses.dataclass(frozen=True)
class _Poses:
    """Each geometry's bounding sphere and world-aligned bounding box in the plane at N
    configurations: centres (N, G, 2) and box half sizes (N, G, 2), in double and as the
    float32 values the bounds are computed from."""

    centres: np.ndarray
    halves: np.ndarray
    centres32: np.ndarray
    halves32: np.ndarray

    @staticmethod
    def slice(parts: list[_Poses], batch: int, start: int, stop: int) -> _Poses:
        """Configurations [start, stop) of poses computed in parts of `batch` each."""
        pieces = []
        for i in range(start // batch, (stop - 1) // batch + 1):
            lo, hi = max(start - i * batch, 0), min(stop - i * batch, batch)
            pieces.append(parts[i] if (lo, hi) == (0, len(parts[i].centres)) else _Poses(
                *(getattr(parts[i], f.name)[lo:hi] for f in dataclasses.fields(_Poses))))
        if len(pieces) == 1:
            return pieces[0]
        return _Poses(*(np.concatenate([getattr(p, f.name) for p in pieces])
                        for f in dataclasses.fields(_Poses)))


class UrdfBody:
    """A URDF robot: each link's collision geometry against a vertical cylinder standing for
    the agent's disc (taller than anything in the workspace).

    The bound: a geometry is at least `bound` (metres) from a cell's disc, the larger of the
    lower bounds through its bounding sphere and through its world-aligned bounding box
    (both contain it), computed in float32 (rounding ~1e-6 m, far below the pieces' margin)
    less 1e-5 m.

    At a place: a geometry whose bound is positive cannot touch the disc; one with a point
    (its `inside`) DEEP inside the disc touches it; the others are tested with FCL (exact). Along an edge: the motion (linear in every coordinate between
    the path's configurations, theta the short way round) is cut into pieces in which no
    point of a geometry moves more than PIECE metres (`RobotModel.reach`); a piece is clear
    of a disc when the geometry's bounds at its two ends (at least 0) add up to more than
    that sweep, and counts as a hit otherwise. That is conservative by the links' bounding
    volumes: exact FCL distances there cost a minute at 40 x 40 cells (one Python call per
    piece, link and cell).

    Only a few of the (piece, geometry, cell) bounds decide anything: a cell is far from
    most pieces, and deep inside the footprint of many. Both are found per column with
    `tmpdsl.game.raster` (docs/bodies.md): the bound can be small only inside the geometry's
    bounding disc grown by the disc and the sweep, and it is certainly negative at both ends
    of a piece inside both ends' spheres and boxes shrunk by `slack` (more than the float32
    rounding). The bound is computed only for the cells in between, element for element as
    the dense arrays were, so the tables are the same bit for bit.
    """

    PIECE = 0.1
    MARGIN = 1e-4
    HEIGHT = 1000.0
    DEEP = 2e-3  # metres inside the disc: a collision without FCL
    LARGE = 0.6  # geometries drawn whole: radius at least this share of the largest
    BATCH = 4096  # configurations per forward-kinematics call (~16 MB of transforms)

    def __init__(self, path: str, graph: PlacementGraph):
        import fcl

        from tmpdsl.motion.urdf import load_robot

        self.fcl = fcl
        self.robot = load_robot(path)
        self.graph = graph
        self.objects = [fcl.CollisionObject(g.shape) for g in self.robot.geometries]
        self.centres = np.stack([g.centre for g in self.robot.geometries])
        self.radii = np.array([g.radius for g in self.robot.geometries])
        self.radii32 = self.radii.astype(np.float32)
        self.halves = np.stack([g.half for g in self.robot.geometries])
        self.large = self.radii >= self.LARGE * self.radii.max()
        self.insides = np.stack([g.inside for g in self.robot.geometries])
        self._discs: dict[float, fcl.CollisionObject] = {}

    def _disc(self, r: float, x: float, y: float) -> Any:  # an fcl.CollisionObject (untyped)
        obj = self._discs.get(r)
        if obj is None:
            obj = self._discs[r] = self.fcl.CollisionObject(self.fcl.Cylinder(r, self.HEIGHT))
        obj.setTranslation(np.array([x, y, 0.0]))
        return obj

    def _placed(self, k: int, transform: np.ndarray) -> Any:  # an fcl.CollisionObject
        obj = self.objects[k]
        obj.setRotation(transform[:3, :3])
        obj.setTranslation(transform[:3, 3])
        return obj

    def _poses(self, transforms: np.ndarray) -> _Poses:
        rot = transforms[..., :2, :3]  # rows x and y (of `forward` or `planar`)
        spin = np.abs(rot)
        # The rotated centre and box, summed (0 + 2) + 1 as np.einsum does: the same bits.
        c, h = self.centres.T[:, :, None], self.halves.T[:, :, None]
        centres = (rot[..., 0] * c[0] + rot[..., 2] * c[2]) + rot[..., 1] * c[1]
        centres += transforms[..., :2, 3]
        halves = (spin[..., 0] * h[0] + spin[..., 2] * h[2]) + spin[..., 1] * h[1]
        return _Poses(centres, halves, centres.astype(np.float32), halves.astype(np.float32))

    def _bounds(self, poses: _Poses, n: np.ndarray, g: np.ndarray, xs: np.ndarray,
                ys: np.ndarray, r: float) -> np.ndarray:
        """The bound of geometry g[i] at configuration n[i] to the disc r at (xs[i], ys[i])."""
        dx = np.abs(xs.astype(np.float32) - poses.centres32[n, g, 0])
        dy = np.abs(ys.astype(np.float32) - poses.centres32[n, g, 1])
        sphere = hypot32(dx, dy)
        sphere -= self.radii32[g]
        boxed = hypot32(np.maximum(dx - poses.halves32[n, g, 0], 0),
                        np.maximum(dy - poses.halves32[n, g, 1], 0))
        np.maximum(sphere, boxed, out=sphere)
        bound: np.ndarray = sphere.astype(np.float64)
        bound -= r
        bound -= 1e-5
        return bound

    @staticmethod
    def _slack(xs: np.ndarray, ys: np.ndarray, poses: _Poses) -> float:
        """More than the float32 rounding of any bound (~1e-7 of the coordinates' size)."""
        size = max(float(np.abs(xs).max(initial=0)), float(np.abs(ys).max(initial=0)),
                   float(np.abs(poses.centres).max(initial=0)))
        return 1e-4 + 1e-6 * (1.0 + size)

    def at_places(self, xs: np.ndarray, ys: np.ndarray, r: float) -> np.ndarray:
        configs = np.array([n.pose for n in self.graph.nodes], dtype=float)
        transforms = self.robot.forward(configs)
        poses = self._poses(transforms)
        n_geoms = len(self.radii)
        slack = self._slack(xs, ys, poses)
        # Only where the sphere's and the box's bounds are both at most TOUCH can FCL be asked.
        cx, cy = poses.centres[..., 0].ravel(), poses.centres[..., 1].ravel()
        hx, hy = poses.halves[..., 0].ravel(), poses.halves[..., 1].ravel()
        rad = np.tile(self.radii, len(configs)) + r + slack
        reach = np.minimum(rad, hx + r + slack)
        cols = raster.columns(raster.Axis.of(xs), cx - reach, cx + reach)
        s0, s1 = raster.disc_span(cols.x, cx[:, None], cy[:, None], rad[:, None])
        b0, b1 = raster.rounded_box_span(cols.x, cx[:, None], cy[:, None], hx[:, None],
                                         hy[:, None], r + slack)
        near = raster.runs(cols, raster.Axis.of(ys), np.maximum(s0, b0), np.minimum(s1, b1))
        shape, c, w = raster.cells(near, np.zeros((len(xs), len(ys)), dtype=bool))
        q, k = shape // n_geoms, shape % n_geoms
        asked = self._bounds(poses, q, k, xs[c], ys[w], r) <= TOUCH
        q, k, c, w = q[asked], k[asked], c[asked], w[asked]
        clear = np.ones((len(configs), len(xs), len(ys)), dtype=bool)
        # A point of the geometry deep inside the disc (by more than FCL's error on
        # cylinders) is a collision FCL need not be asked about.
        inside = np.einsum("ngij,gj->ngi", transforms[..., :3, :3], self.insides) + transforms[..., :3, 3]
        point = inside[q, k]
        deep = ((np.hypot(xs[c] - point[:, 0], ys[w] - point[:, 1]) <= r - self.DEEP)
                & (np.abs(point[:, 2]) < self.HEIGHT / 2 - 1.0))
        clear[q[deep], c[deep], w[deep]] = False
        q, k, c, w = q[~deep], k[~deep], c[~deep], w[~deep]
        for i in np.lexsort((w, c, k, q)):
            qi, ci, wi = int(q[i]), int(c[i]), int(w[i])
            if clear[qi, ci, wi] and self._collides(int(k[i]), transforms[qi, k[i]], r,
                                                    float(xs[ci]), float(ys[wi])):
                clear[qi, ci, wi] = False
        return clear

    def _collides(self, k: int, transform: np.ndarray, r: float, x: float, y: float) -> bool:
        fcl = self.fcl
        return bool(fcl.collide(self._placed(k, transform), self._disc(r, x, y),
                                fcl.CollisionRequest(), fcl.CollisionResult()))

    def _motion(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """The edge's sampled configurations (pieces + 1, 3 + k) and each piece's sweep
        (pieces, G): how far any point of each geometry moves in it."""
        from tmpdsl.motion.world import angle_diff

        path = np.array(self.graph.path(a, b), dtype=float)
        samples, sweeps = [path[:1]], []
        for u, v in itertools.pairwise(path):
            step = v - u
            step[2] = angle_diff(u[2], v[2])
            sweep = np.abs(step) @ self.robot.reach.T  # (G,): how far each geometry moves
            pieces = max(1, math.ceil(float(sweep.max()) / self.PIECE))
            s = np.linspace(0.0, 1.0, pieces + 1)[1:, None]
            samples.append(u + s * step)
            sweeps += [sweep / pieces] * pieces
        return np.concatenate(samples), np.array(sweeps)

    def along_edges(self, edges: list[tuple[int, int]], xs: np.ndarray, ys: np.ndarray,
                    r: float) -> dict[tuple[int, int], Window]:
        """`along_edge` of every edge (a, b); the kinematics of all of them in a few batches."""
        motions = [self._motion(a, b) for a, b in edges]
        configs = np.concatenate([c for c, _ in motions]) if motions else np.zeros((0, 3 + self.robot.dof))
        parts = []
        for start in range(0, len(configs), self.BATCH):
            limits.checkpoint(BODIES)
            parts.append(self._poses(self.robot.planar(configs[start:start + self.BATCH])))
        out: dict[tuple[int, int], Window] = {}
        first = 0
        axes = (raster.Axis.of(xs), raster.Axis.of(ys))
        for edge, (samples, sweep) in zip(edges, motions):
            limits.checkpoint(BODIES)
            poses = _Poses.slice(parts, self.BATCH, first, first + len(samples))
            first += len(samples)
            out[edge] = self._swept(poses, sweep, xs, ys, axes, r)
        return out

    def along_edge(self, a: int, b: int, xs: np.ndarray, ys: np.ndarray, r: float) -> Window:
        return self.along_edges([(a, b)], xs, ys, r)[a, b]

    def _swept(self, poses: _Poses, sweep: np.ndarray, xs: np.ndarray, ys: np.ndarray,
               axes: tuple[raster.Axis, raster.Axis], r: float) -> Window:
        """The cells (in a window) some piece of the motion may hit: poses at the samples,
        `sweep` per piece and geometry; `axes` are the grid's `xs` and `ys`."""
        need = sweep + self.MARGIN
        xy = poses.centres
        reach = float(self.radii.max() + r + sweep.max())
        window = Window.around(xs, ys, xy[..., 0].min() - reach, xy[..., 1].min() - reach,
                               xy[..., 0].max() + reach, xy[..., 1].max() + reach)
        wx, wy = xs[window.cols], ys[window.rows]
        slack = self._slack(wx, wy, poses)
        n_geoms = len(self.radii)
        start, end = xy[:-1].reshape(-1, 2), xy[1:].reshape(-1, 2)  # piece p, geometry g: p * G + g
        half0, half1 = poses.halves[:-1].reshape(-1, 2), poses.halves[1:].reshape(-1, 2)
        radius = np.tile(self.radii, len(need))
        # A hit needs both ends' bounds at most the sweep: inside both ends' grown discs.
        grown = radius + r + need.ravel() + slack
        col_axis, row_axis = axes[0].part(window.cols), axes[1].part(window.rows)
        cols = raster.columns(col_axis, np.maximum(start[:, 0], end[:, 0]) - grown,
                              np.minimum(start[:, 0], end[:, 0]) + grown)
        lo, hi = np.full(cols.x.shape, -np.inf), np.full(cols.x.shape, np.inf)
        for centre in (start, end):
            y0, y1 = raster.disc_span(cols.x, centre[:, :1], centre[:, 1:], grown[:, None])
            np.maximum(lo, y0, out=lo)
            np.minimum(hi, y1, out=hi)
        near = raster.runs(cols, row_axis, lo, hi)
        # Both ends' bounds negative (0 + 0 <= the sweep): inside both ends' shrunk shapes.
        # Only the large geometries are drawn: they hold most of the footprint, and a cell
        # left out is merely evaluated.
        big = np.tile(self.large, len(need))
        x = cols.x[big]
        lo, hi = np.full(x.shape, -np.inf), np.full(x.shape, np.inf)
        for centre, half in ((start[big], half0[big]), (end[big], half1[big])):
            for y0, y1 in (raster.disc_span(x, centre[:, :1], centre[:, 1:],
                                            (radius[big] + r - slack)[:, None]),
                           raster.rounded_box_span(x, centre[:, :1], centre[:, 1:],
                                                   half[:, :1], half[:, 1:], r - slack)):
                np.maximum(lo, y0, out=lo)
                np.minimum(hi, y1, out=hi)
        drawn = raster.Columns(cols.col[big], x, cols.valid[big])
        hit = raster.paint(raster.runs(drawn, row_axis, lo, hi), len(wx), len(wy))
        shape, c, w = raster.cells(near, hit)
        p, k = shape // n_geoms, shape % n_geoms
        bound0 = np.maximum(self._bounds(poses, p, k, wx[c], wy[w], r), 0.0)
        bound1 = np.maximum(self._bounds(poses, p + 1, k, wx[c], wy[w], r), 0.0)
        opened = bound0 + bound1 <= need[p, k]
        hit[c[opened], w[opened]] = True
        return dataclasses.replace(window, hit=hit)


class PlaceCellTable:
    """A (place, col, row) bool table stored by the rows that differ: `cells[place_row[q]]`
    is place q's (col, row) table, so the motion tables of a move, whose rows differ only at
    the places adjacent to its target, cost (degree + 1) grids, not one per place. Indexed
    like the dense array (`t[q, col, row]` with ints or broadcasting index arrays, `t[q]`)."""

    __slots__ = ("cells", "place_row")

    def __init__(self, place_row: np.ndarray, cells: np.ndarray):
        self.place_row = place_row
        self.cells = cells

    @property
    def shape(self) -> tuple[int, int, int]:
        return (len(self.place_row), self.cells.shape[1], self.cells.shape[2])

    def __getitem__(self, index: Any) -> Any:  # numpy indexing: an array or a bool
        if isinstance(index, tuple):
            key = (self.place_row[index[0]], *index[1:])
            return self.cells[key]
        if isinstance(index, np.ndarray) and index.ndim == 1 and index.dtype.kind == "i":
            # Whole rows (the vectorizer's full table): np.take copies them ~3x faster.
            return np.take(self.cells, self.place_row[index], axis=0)
        return self.cells[self.place_row[index]]

    def dense(self) -> np.ndarray:
        table: np.ndarray = np.take(self.cells, self.place_row, axis=0)
        return table


# ---------------------------------------------------------------- the pass


BODIES = "lowering the agents' bodies (swept-motion tables)"  # in limit messages


def add_agent_bodies(game: Game, spec: model.Spec, graph: PlacementGraph) -> Game:
    """The game with every solid agent member's built-in requirement and move checks."""
    conjoin = model.conjoin

    geo = game.geometry
    solid = [(agent, member, index) for agent in spec.agents if agent.body_radius is not None
             for member, index in agent.members if member in geo.member_region]
    if not solid:
        return game
    body = _robot_body(spec, graph)
    tables: dict[str, CellTable] = dict(geo.cell_tables)
    state_atoms: dict[str, list[model.Expr]] = {}
    sweep_atoms: dict[int, list[model.Expr]] = {}
    targets = sorted({m.target_place for m in game.robot_moves if m.target_place is not None})
    neighbours = graph.neighbours
    invariant = _conjuncts(game.env_invariant)
    vec = Vectorizer(game, reads=invariant)  # asked about the invariant's conjuncts only
    # Each sweep once, in the direction it is first met (a sweep hits the same cells both
    # ways; keeping the direction keeps the tables as they were, bit for bit).
    edges: dict[tuple[int, int], tuple[int, int]] = {}
    for p in targets:
        for q in neighbours[p]:
            edges.setdefault((min(p, q), max(p, q)), (q, p))
    # Members with the same disc in the same region share the geometry; with the same step
    # and allowed cells too, their sweeps' tables.
    shared: dict[tuple[float, str], tuple[np.ndarray, dict[tuple[int, int], Window]]] = {}
    sweeps: dict[tuple[float, str, int, bytes], dict[tuple[int, int], tuple[tuple[slice, slice], np.ndarray]]] = {}
    for agent, member, index in solid:
        limits.checkpoint(BODIES)
        region = geo.member_region[member]
        cols, rows = geo.region_cells[region]
        xs = np.array([geo.cell_xy(region, c, 0)[0] for c in range(cols)])
        ys = np.array([geo.cell_xy(region, 0, r)[1] for r in range(rows)])
        r = float(agent.body_radius)  # type: ignore[arg-type]
        if (r, region) not in shared:
            shared[r, region] = _disc_geometry(body, graph, list(edges.items()), xs, ys, r)
        tables[member], windows_of = shared[r, region]
        state_atoms.setdefault(agent.name, []).append(
            model.BodyClear(agent.name, index, member, span=agent.span))
        m = next(x for x in game.members if x.name == member)
        allowed = _allowed_cells(game, vec, invariant, m.col, m.row)  # type: ignore[arg-type]
        # Members alike (same disc, region, step and allowed cells) share their sweeps.
        swept = sweeps.setdefault((r, region, m.step, allowed.tobytes()), {})
        if not swept:  # every edge's sweep at once
            keys = list(edges)
            swept.update(zip(keys, sweep_clear_all([windows_of[k] for k in keys], allowed, m.step)))
        for p in targets:
            limits.checkpoint(BODIES)
            sources = neighbours[p]
            cells = np.ones((len(sources) + 1, cols, rows), dtype=bool)  # row 0: no sweep
            for k, q in enumerate(sources, 1):
                (wc, wr), clear = swept[min(p, q), max(p, q)]
                cells[k, wc, wr] = clear
            place_row = np.zeros(len(graph.nodes), dtype=np.int64)
            place_row[list(sources)] = np.arange(1, len(sources) + 1)
            name = f"{member} to {geo.place_names[p]}"
            tables[name] = PlaceCellTable(place_row, cells)
            sweep_atoms.setdefault(p, []).append(model.BodyClear(agent.name, index, name, span=agent.span))
    moves = tuple(
        dataclasses.replace(mv, guard=conjoin([mv.guard, *sweep_atoms[mv.target_place]]))
        if mv.target_place is not None and mv.target_place in sweep_atoms else mv
        for mv in game.robot_moves)
    requires = tuple(model.Require(name, conjoin(atoms), atoms[0].span)
                     for name, atoms in state_atoms.items())
    safety = conjoin([e for e in (game.safety, *(r.body for r in requires))
                       if not (isinstance(e, model.Const) and e.value is True)])
    return dataclasses.replace(
        game, robot_moves=moves, safety=safety, requires=game.requires + requires,
        geometry=dataclasses.replace(geo, cell_tables=tables))


# The last placement graph's disc geometry (place tables and sweep windows), by (robot
# radius, agent radius, grid axes, edges): `tmpc explain` lowers a dozen variants of one spec
# onto the same graph object, and these depend on nothing else. One graph at a time (held
# weakly): memory stays that of one lowering.
_DiscKey = tuple[float, float, bytes, bytes, tuple[tuple[tuple[int, int], tuple[int, int]], ...]]
_DiscGeometry = tuple[np.ndarray, dict[tuple[int, int], "Window"]]
_last_graph: tuple[weakref.ref[PlacementGraph], dict[_DiscKey, _DiscGeometry]] | None = None


def _disc_geometry(body: DiscBody | UrdfBody, graph: PlacementGraph,
                   edges: list[tuple[tuple[int, int], tuple[int, int]]], xs: np.ndarray, ys: np.ndarray,
                   r: float) -> _DiscGeometry:
    """The body's clear table at the places and its sweep window of each edge (by its key)."""
    global _last_graph

    def compute() -> _DiscGeometry:
        windows = body.along_edges([edge for _, edge in edges], xs, ys, r)
        return body.at_places(xs, ys, r), {key: windows[edge] for key, edge in edges}

    if not isinstance(body, DiscBody):
        return compute()
    if _last_graph is None or _last_graph[0]() is not graph:
        _last_graph = (weakref.ref(graph), {})
    memo = _last_graph[1]
    key = (float(body.radius), r, xs.tobytes(), ys.tobytes(), tuple(edges))
    if key not in memo:
        memo[key] = compute()
    return memo[key]


def _robot_body(spec: model.Spec, graph: PlacementGraph) -> DiscBody | UrdfBody:
    body = spec.robot.body
    if isinstance(body, model.DiscBody):
        return DiscBody(body.radius, graph)
    return UrdfBody(body.path, graph)


def _allowed_cells(game: Game, vec: Vectorizer, invariant: list[model.Expr], col: int, row: int
                   ) -> np.ndarray:
    """The member's cells every `assume always` conjunct that reads only its cell allows."""
    cols, rows = game.components[col].size, game.components[row].size
    out = np.ones((cols, rows), dtype=bool)
    n = len(game.components)
    for c in invariant:
        arr = vec.boolean_table(c)
        shape: tuple[int, ...] = arr.shape
        reads = {i for i, k in enumerate(shape) if k > 1}
        if reads and reads <= {col, row}:
            index = tuple(slice(None) if i in (col, row) else 0 for i in range(n))
            local = np.broadcast_to(arr, tuple(game.components[i].size if i in (col, row) else 1
                                               for i in range(n)))[index]
            out &= local if col < row else local.T
    return out


__all__ = ["TOUCH", "PlaceCellTable", "add_agent_bodies", "box_dilate"]
