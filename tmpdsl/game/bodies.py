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
vertical cylinder standing for the disc, with certified sweeps (see `_UrdfBody`).
Touching (distance equal to the sum of the radii) is not an overlap.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from tmpdsl import limits, model
from tmpdsl.game.game import CellTable, Game
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.motion.graph import PlacementGraph

TOUCH = 1e-9  # metres of overlap still counted as touching, as in tmpdsl.motion.world


def box_dilate(mask: np.ndarray, step: int) -> np.ndarray:
    """Cells within `step` columns and rows of a True cell (the box an agent moves in)."""
    out = mask
    for axis in range(mask.ndim):
        grown = out.copy()
        n = out.shape[axis]
        for d in range(1, min(step, n - 1) + 1):
            lo = [slice(None)] * mask.ndim
            hi = [slice(None)] * mask.ndim
            lo[axis], hi[axis] = slice(0, n - d), slice(d, n)
            grown[tuple(lo)] |= out[tuple(hi)]
            grown[tuple(hi)] |= out[tuple(lo)]
        out = grown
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


class _DiscBody:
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
        for (ax, ay), (bx, by) in zip(path[:-1], path[1:]):
            dx, dy = bx - ax, by - ay
            length2 = dx * dx + dy * dy
            t = np.zeros_like(best) if length2 == 0 else np.clip(((X - ax) * dx + (Y - ay) * dy) / length2, 0, 1)
            best = np.minimum(best, np.hypot(X - (ax + t * dx), Y - (ay + t * dy)))
        return dataclasses.replace(window, hit=best < reach - TOUCH)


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


class _UrdfBody:
    """A URDF robot: each link's collision geometry against a vertical cylinder standing for
    the agent's disc (taller than anything in the workspace).

    At a place: a link whose bounding sphere or box is farther (in the plane) than r from
    the cell's centre cannot touch the disc; the others are tested with FCL (exact). Along an
    edge: the motion (linear in every coordinate between the path's configurations, theta the
    short way round) is cut into pieces in which no point of a geometry moves more than PIECE
    metres (`RobotModel.reach`); a piece is clear of a disc when lower bounds on the
    geometry's clearance at its two ends (through its bounding sphere and its world-aligned
    bounding box, vectorised) add up to more than that sweep, and counts as a hit otherwise.
    That is conservative by the links' bounding volumes: exact FCL distances there cost a
    minute at 40 x 40 cells (one Python call per piece, link and cell), bounds a second.
    """

    PIECE = 0.1
    MARGIN = 1e-4
    HEIGHT = 1000.0

    def __init__(self, path: str, graph: PlacementGraph):
        import fcl

        from tmpdsl.motion.urdf import load_robot

        self.fcl = fcl
        self.robot = load_robot(path)
        self.graph = graph
        self.objects = [fcl.CollisionObject(g.shape) for g in self.robot.geometries]
        self.centres = np.stack([g.centre for g in self.robot.geometries])
        self.radii = np.array([g.radius for g in self.robot.geometries])
        self.halves = np.stack([g.half for g in self.robot.geometries])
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

    def _bounds_of(self, transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each geometry's bounding sphere and world-aligned bounding box in the plane:
        centres (N, G, 2) and box half sizes (N, G, 2)."""
        rot = transforms[..., :3, :3]
        centres = np.einsum("ngij,gj->ngi", rot, self.centres) + transforms[..., :3, 3]
        halves = np.einsum("ngij,gj->ngi", np.abs(rot), self.halves)
        return centres[..., :2], halves[..., :2]

    def _lower_bounds(self, bounds: tuple[np.ndarray, np.ndarray], xs: np.ndarray, ys: np.ndarray,
                      r: float) -> np.ndarray:
        """Distance lower bounds (N, G, cols, rows) from each geometry to each cell's disc:
        the larger of the bounds through its sphere and through its box (both contain it)."""
        xy, half = bounds
        xy, half = xy.astype(np.float32), half.astype(np.float32)
        dx = np.abs(xs.astype(np.float32)[None, None, :, None] - xy[:, :, 0, None, None])
        dy = np.abs(ys.astype(np.float32)[None, None, None, :] - xy[:, :, 1, None, None])
        sphere = hypot32(dx, dy)
        sphere -= self.radii.astype(np.float32)[None, :, None, None]
        boxed = hypot32(np.maximum(dx - half[:, :, 0, None, None], 0),
                        np.maximum(dy - half[:, :, 1, None, None], 0))
        # float32 rounding (1e-6 m here) is far below the pieces' margin. In place: these
        # arrays are ~10^6 entries per edge at 40 x 40 cells.
        np.maximum(sphere, boxed, out=sphere)
        bound: np.ndarray = sphere.astype(np.float64)
        bound -= r
        bound -= 1e-5
        return bound

    def _collides(self, k: int, transform: np.ndarray, r: float, x: float, y: float) -> bool:
        fcl = self.fcl
        return bool(fcl.collide(self._placed(k, transform), self._disc(r, x, y),
                                fcl.CollisionRequest(), fcl.CollisionResult()))

    def at_places(self, xs: np.ndarray, ys: np.ndarray, r: float) -> np.ndarray:
        configs = np.array([n.pose for n in self.graph.nodes], dtype=float)
        transforms = self.robot.forward(configs)
        bounds = self._lower_bounds(self._bounds_of(transforms), xs, ys, r)
        clear = np.ones((len(configs), len(xs), len(ys)), dtype=bool)
        for q, k, c, w in zip(*np.nonzero(bounds <= TOUCH)):
            if clear[q, c, w] and self._collides(int(k), transforms[q, k], r, float(xs[c]), float(ys[w])):
                clear[q, c, w] = False
        return clear

    def along_edge(self, a: int, b: int, xs: np.ndarray, ys: np.ndarray, r: float) -> Window:
        from tmpdsl.motion.world import angle_diff

        path = np.array(self.graph.path(a, b), dtype=float)
        samples, sweeps = [path[:1]], []
        for u, v in zip(path[:-1], path[1:]):
            step = v - u
            step[2] = angle_diff(u[2], v[2])
            sweep = np.abs(step) @ self.robot.reach.T  # (G,): how far each geometry moves
            pieces = max(1, math.ceil(float(sweep.max()) / self.PIECE))
            s = np.linspace(0.0, 1.0, pieces + 1)[1:, None]
            samples.append(u + s * step)
            sweeps += [sweep / pieces] * pieces
        configs = np.concatenate(samples)
        sweep = np.array(sweeps)  # (pieces, G)
        transforms = self.robot.forward(configs)
        boxes = self._bounds_of(transforms)
        xy = boxes[0]
        reach = float(self.radii.max() + r + sweep.max())
        window = Window.around(xs, ys, xy[..., 0].min() - reach, xy[..., 1].min() - reach,
                               xy[..., 0].max() + reach, xy[..., 1].max() + reach)
        wx, wy = xs[window.cols], ys[window.rows]
        lb = self._lower_bounds(boxes, wx, wy, r)  # (samples, G, cols, rows)
        np.maximum(lb, 0.0, out=lb)
        need = sweep + self.MARGIN  # (pieces, G)
        open_ = lb[:-1] + lb[1:] <= need[:, :, None, None]
        hit = open_.any(axis=(0, 1))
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
        return self.cells[self.place_row[index]]

    def dense(self) -> np.ndarray:
        table: np.ndarray = self.cells[self.place_row]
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
    vec = Vectorizer(game)
    invariant = _conjuncts(game.env_invariant)
    sweeps: dict[tuple[float, str, int, bytes], dict[tuple[int, int], tuple[tuple[slice, slice], np.ndarray]]] = {}
    for agent, member, index in solid:
        limits.checkpoint(BODIES)
        region = geo.member_region[member]
        cols, rows = geo.region_cells[region]
        xs = np.array([geo.cell_xy(region, c, 0)[0] for c in range(cols)])
        ys = np.array([geo.cell_xy(region, 0, r)[1] for r in range(rows)])
        r = float(agent.body_radius)  # type: ignore[arg-type]
        tables[member] = body.at_places(xs, ys, r)
        state_atoms.setdefault(agent.name, []).append(
            model.BodyClear(agent.name, index, member, span=agent.span))
        m = next(x for x in game.members if x.name == member)
        allowed = _allowed_cells(game, vec, invariant, m.col, m.row)  # type: ignore[arg-type]
        # Members alike (same disc, region, step and allowed cells) share their sweeps.
        swept = sweeps.setdefault((r, region, m.step, allowed.tobytes()), {})
        for p in targets:
            limits.checkpoint(BODIES)
            sources = neighbours[p]
            cells = np.ones((len(sources) + 1, cols, rows), dtype=bool)  # row 0: no sweep
            for k, q in enumerate(sources, 1):
                key = (min(p, q), max(p, q))  # a sweep hits the same cells both ways
                if key not in swept:
                    swept[key] = sweep_clear(body.along_edge(q, p, xs, ys, r), allowed, m.step)
                (wc, wr), clear = swept[key]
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


def _robot_body(spec: model.Spec, graph: PlacementGraph) -> _DiscBody | _UrdfBody:
    body = spec.robot.body
    if isinstance(body, model.DiscBody):
        return _DiscBody(body.radius, graph)
    return _UrdfBody(body.path, graph)


def _allowed_cells(game: Game, vec: Vectorizer, invariant: list[model.Expr], col: int, row: int
                   ) -> np.ndarray:
    """The member's cells every `assume always` conjunct that reads only its cell allows."""
    cols, rows = game.components[col].size, game.components[row].size
    out = np.ones((cols, rows), dtype=bool)
    n = len(game.components)
    for c in invariant:
        arr: np.ndarray = np.asarray(vec.boolean(c))
        arr = arr.reshape((1,) * (n - arr.ndim) + arr.shape)
        shape: tuple[int, ...] = arr.shape
        reads = {i for i, k in enumerate(shape) if k > 1}
        if reads and reads <= {col, row}:
            index = tuple(slice(None) if i in (col, row) else 0 for i in range(n))
            local = np.broadcast_to(arr, tuple(game.components[i].size if i in (col, row) else 1
                                               for i in range(n)))[index]
            out &= local if col < row else local.T
    return out


__all__ = ["TOUCH", "PlaceCellTable", "add_agent_bodies", "box_dilate"]
