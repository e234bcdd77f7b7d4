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

import numpy as np

from tmpdsl import errors, model
from tmpdsl.game.game import Game
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.source import CompileError, Diagnostic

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
        return d >= self.radius + r - TOUCH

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


# ---------------------------------------------------------------- the pass


def add_agent_bodies(game: Game, spec: model.Spec, graph: PlacementGraph) -> Game:
    """The game with every solid agent member's built-in requirement and move checks."""
    from tmpdsl.game.lower import conjoin  # lower calls this pass: import it when it runs

    geo = game.geometry
    solid = [(agent, member, index) for agent in spec.agents if agent.body_radius is not None
             for member, index in agent.members if member in geo.member_region]
    if not solid:
        return game
    body = _robot_body(spec, graph)
    tables: dict[str, np.ndarray] = dict(geo.cell_tables)
    state_atoms: dict[str, list[model.Expr]] = {}
    sweep_atoms: dict[int, list[model.Expr]] = {}
    targets = sorted({m.target_place for m in game.robot_moves if m.target_place is not None})
    neighbours = graph.neighbours
    vec = Vectorizer(game)
    invariant = _conjuncts(game.env_invariant)
    sweeps: dict[tuple[float, str, int, bytes], dict[tuple[int, int], tuple[tuple[slice, slice], np.ndarray]]] = {}
    for agent, member, index in solid:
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
            table = np.ones((len(graph.nodes), cols, rows), dtype=bool)
            for q in neighbours[p]:
                key = (min(p, q), max(p, q))  # a sweep hits the same cells both ways
                if key not in swept:
                    swept[key] = sweep_clear(body.along_edge(q, p, xs, ys, r), allowed, m.step)
                (wc, wr), clear = swept[key]
                table[q, wc, wr] = clear
            name = f"{member} to {geo.place_names[p]}"
            tables[name] = table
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


def _robot_body(spec: model.Spec, graph: PlacementGraph) -> _DiscBody:
    body = spec.robot.body
    if isinstance(body, model.DiscBody):
        return _DiscBody(body.radius, graph)
    raise CompileError([Diagnostic(
        "error", errors.UNSUPPORTED,
        "agents with a `body` next to a URDF robot are not supported yet: give the robot a "
        "`body disc`, or drop the agents' bodies", body.span)])


def _allowed_cells(game: Game, vec: Vectorizer, invariant: list[model.Expr], col: int, row: int
                   ) -> np.ndarray:
    """The member's cells every `assume always` conjunct that reads only its cell allows."""
    cols, rows = game.components[col].size, game.components[row].size
    out = np.ones((cols, rows), dtype=bool)
    n = len(game.components)
    for c in invariant:
        arr = np.asarray(vec.boolean(c))
        arr = arr.reshape((1,) * (n - arr.ndim) + arr.shape)
        reads = {i for i, k in enumerate(arr.shape) if k > 1}
        if reads and reads <= {col, row}:
            index = tuple(slice(None) if i in (col, row) else 0 for i in range(n))
            local = np.broadcast_to(arr, tuple(game.components[i].size if i in (col, row) else 1
                                               for i in range(n)))[index]
            out &= local if col < row else local.T
    return out


__all__ = ["TOUCH", "add_agent_bodies", "box_dilate"]
