"""Ranked backward induction over per-agent products: a Game -> a winning Policy, or "gave up".

The paper's synthesizer accepts only policies that bring the robot strictly closer to the goal
every round (its well-founded `round` from a DistanceToGoal ranking). Over the robot's own
part of the state (place, robot variables, outline state) those rank-decreasing moves form a
DAG, so the set of states from which such a policy wins can be built in one backward pass in
increasing rank, with no fixpoint iteration. This engine does that pass symbolically in the
agents: every set it keeps is a union of *products* A_1 x ... x A_k of per-member cell sets,
each labelled with the move that wins there. That works because, when requirements and
assumptions relate the robot to one agent at a time (the kitchen: `distance(pr2, chef) >= d`
is one conjunct per chef), everything the pass needs is per member:
- the safe cells S_i(r) of member i when the robot part is r;
- the environment's move: member i steps anywhere in a (2 step + 1)^2 box, independently of
  the others, so "every successor lies in A_1 x ... x A_k" is exactly E_1(A_1) x ... x E_k(A_k)
  with E_i the erosion of A_i by member i's box (clipped at the grid's edges).
Then, for a robot part r and a rank-decreasing move m to r',
    W(r) ⊇ S(r) ∩ (E(P) for each product P of W(r'))
and the policy at r plays the move of the first product its observation falls in. Products
are never merged across moves, so the result is an *under*-approximation of the ranked
winning region (erosion does not distribute over unions): the engine is sound, fast (its cost
grows with N², the cells of one agent, not with N^(2k)), and incomplete. Like CEGIS it never
calls a game unrealizable; `tmpdsl.synth.synthesize` falls back to the exact engine.

An `assume always` on one agent at a time restricts its successors to the cells it allows
(eroding A ∪ ¬allowed). A robot move whose guard reads agents one at a time (agents' bodies
make each move's guard a per-member cell set) intersects its products with those sets. Games
it does not handle (agents with variables or actions, a requirement, assumption or guard
relating two agents, robot effects that read an agent) make it give up at once.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import field
from typing import Literal

import numpy as np

from tmpdsl import limits, model
from tmpdsl.game.game import Game
from tmpdsl.game.grid import window_filter
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.synth import policy as pol
from tmpdsl.tree import Record, Struct, record, struct

# Products kept per robot part; beyond it the smallest are dropped (still sound).
MAX_PRODUCTS = 24
# Weight of a robot move that does not change the robot's place, in the distance to the goal.
STAY_WEIGHT = 1e-3


@record
class RankedResult(Record):
    status: Literal["realizable", "gave_up"]
    policy: pol.Policy | pol.MemoryPolicy | None  # MemoryPolicy: `synthesize_gr1`
    reason: str = ""
    stats: dict[str, object] = field(default_factory=dict)


class _GiveUp(Exception):
    pass


def _conjuncts(expr: model.Expr) -> list[model.Expr]:
    if isinstance(expr, model.BoolOp) and expr.op == "and":
        return _conjuncts(expr.left) + _conjuncts(expr.right)
    if isinstance(expr, model.Const) and expr.value is True:
        return []
    return [expr]


@struct
class _Layout(Struct):
    game: Game
    vec: Vectorizer
    robot: list[int]  # robot-part components, in game order
    robot_shape: tuple[int, ...]
    cells: list[tuple[int, int]]  # per member: (col component, row component)
    # Per robot component, its value at each robot part (np.unravel_index of the parts),
    # and the part rows of `_PartCells` per set of components read: the same few for
    # every move (a move's guard reads the place), computed once.
    coords: tuple[np.ndarray, ...] = ()
    part_rows: dict[tuple[int, ...], np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.coords = tuple(np.unravel_index(np.arange(math.prod(self.robot_shape)), self.robot_shape))
        n = len(self.game.components)
        self._robot_index = tuple(slice(None) if c in self.robot else 0 for c in range(n))

    def part_row(self, read: tuple[int, ...]) -> np.ndarray:
        """Per robot part, its index among the combinations of the robot components at
        positions `read` (of `robot`)."""
        rows = self.part_rows.get(read)
        if rows is None:
            rows = self.part_rows[read] = (
                np.ravel_multi_index(tuple(self.coords[i] for i in read),
                                     tuple(self.robot_shape[i] for i in read))
                if read else np.zeros(len(self.coords[0]) if self.coords else 1, dtype=np.int64))
        return rows

    def reads(self, arr: np.ndarray) -> set[int]:
        """The components an evaluated array depends on (its non-unit axes)."""
        return {c for c in range(len(self.game.components))
                if arr.shape[self.vec.axis_of[c]] > 1} if arr.ndim else set()

    def robot_table(self, arr: np.ndarray) -> np.ndarray:
        """An array that reads only robot components, as a flat table over robot parts."""
        full = np.broadcast_to(arr, self.game.shape)
        return np.ascontiguousarray(full[self._robot_index]).reshape(-1)

    def member_table(self, arr: np.ndarray, member: int) -> np.ndarray:
        """An array reading robot components and one member's cell: (robot parts, cols, rows)."""
        col, row = self.cells[member]
        full = np.broadcast_to(arr, self.game.shape)
        keep = set(self.robot) | {col, row}
        index = tuple(slice(None) if c in keep else 0 for c in range(len(self.game.components)))
        sub = full[index]
        # axes now follow component order restricted to `keep`
        order = [c for c in range(len(self.game.components)) if c in keep]
        perm = [order.index(c) for c in self.robot] + [order.index(col), order.index(row)]
        sub = np.transpose(sub, perm)
        n_robot = int(np.prod(self.robot_shape)) if self.robot_shape else 1
        return np.ascontiguousarray(sub).reshape(n_robot, sub.shape[-2], sub.shape[-1])


def _layout(game: Game, vectorizer: Vectorizer | None = None) -> _Layout:
    for m in game.members:
        if m.vars or m.actions:
            raise _GiveUp(f"agent {m.name} has variables or actions")
        if m.col is None or m.row is None:
            raise _GiveUp(f"agent {m.name} does not move on a grid")
    robot = [i for i, c in enumerate(game.components) if c.owner in ("robot", "outline")]
    # Every member has a cell (checked above); the filter only tells mypy so.
    cells = [(m.col, m.row) for m in game.members if m.col is not None and m.row is not None]
    return _Layout(game, vectorizer if vectorizer is not None else Vectorizer(game), robot,
                   tuple(game.components[c].size for c in robot), cells)


def _split_conjuncts(lay: _Layout, expr: model.Expr, what: str
                     ) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """A conjunction as a robot-only table over robot parts and, per member, the conjunction
    of the conjuncts that read its cell (an evaluator table; None where none does); a
    conjunct relating two members makes the engine give up."""
    robot_ok = np.ones(int(np.prod(lay.robot_shape)), dtype=bool)
    tables: list[np.ndarray | None] = [None] * len(lay.cells)
    member_of = {}
    for k, (c, r) in enumerate(lay.cells):
        member_of[c] = member_of[r] = k
    for conj in _conjuncts(expr):
        limits.checkpoint(RANKED)
        arr = lay.vec.boolean(conj)
        touched = {member_of[c] for c in lay.reads(arr) if c in member_of}
        if len(touched) > 1:
            raise _GiveUp(f"{what} relates two agents")
        if not touched:
            robot_ok &= lay.robot_table(arr)
        else:
            k = touched.pop()
            held = tables[k]
            tables[k] = arr if held is None else held & arr
    return robot_ok, tables


def _per_member(lay: _Layout, expr: model.Expr, what: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """`_split_conjuncts`, with one (robot parts, cols, rows) table per member."""
    robot_ok, tables = _split_conjuncts(lay, expr, what)
    n_robot = len(robot_ok)
    members = []
    for k, ((c, r), table) in enumerate(zip(lay.cells, tables)):
        sizes = (lay.game.components[c].size, lay.game.components[r].size)
        members.append(np.ones((n_robot, *sizes), dtype=bool) if table is None
                       else np.asarray(lay.member_table(table, k), dtype=bool))
    return robot_ok, members


def _guard_cells(lay: _Layout, expr: model.Expr, what: str) -> tuple[np.ndarray, list[_PartCells]]:
    """`_split_conjuncts` of a move's guard, each member's table kept over the robot
    components its conjuncts read (see `_PartCells`)."""
    robot_ok, tables = _split_conjuncts(lay, expr, what)
    return robot_ok, [_PartCells(lay, k, t) for k, t in enumerate(tables)]


class _PartCells:
    """A (robot parts, cols, rows) bool table stored once per combination of the robot
    components it reads: `t[r]` is part r's (cols, rows) table. A move's guard reads the
    place only (the agents' swept-motion checks), so storing it per robot part (times the
    energy, the flags, ...) held ~1.4 GB at kitchen_energy N = 40."""

    __slots__ = ("part_row", "rows")

    def __init__(self, lay: _Layout, member: int, table: np.ndarray | None):
        """From a Vectorizer table over the robot components and the member's cell (None:
        every cell everywhere), never expanded to every robot part: the axes it reads are
        the ones kept (the dense (parts, cols, rows) table was 2 s of kitchen_energy N = 40)."""
        col, row = lay.cells[member]
        sizes = (lay.game.components[col].size, lay.game.components[row].size)
        n_robot = int(np.prod(lay.robot_shape))
        if table is None:
            self.rows = np.ones((1, *sizes), dtype=bool)
            self.part_row = np.zeros(n_robot, dtype=np.int64)
            return
        n = len(lay.game.components)
        table = np.asarray(table, dtype=bool)
        table = table.reshape((1,) * (n - table.ndim) + table.shape)
        read = [i for i, c in enumerate(lay.robot) if table.shape[c] > 1]  # positions in lay.robot
        keep = {lay.robot[i] for i in read} | {col, row}
        sub = table[tuple(slice(None) if c in keep else 0 for c in range(n))]
        order = [c for c in range(n) if c in keep]  # sub's axes
        sub = np.transpose(sub, [order.index(lay.robot[i]) for i in read]
                           + [order.index(col), order.index(row)])
        shape = tuple(lay.robot_shape[i] for i in read) + sizes
        self.rows = np.ascontiguousarray(np.broadcast_to(sub, shape)).reshape(-1, *sizes)
        self.part_row = lay.part_row(tuple(read))

    def __getitem__(self, part: int) -> np.ndarray:
        row: np.ndarray = self.rows[self.part_row[part]]
        return row

    def all(self) -> bool:
        return bool(self.rows.all())


def _robot_transitions(lay: _Layout) -> tuple[np.ndarray, list[list[_PartCells] | None]]:
    """next[m, r]: the robot part after move m from robot part r, or -1 if not enabled; and
    per move, the member cells (robot parts, cols, rows) its guard allows, one table per
    member (None when the guard reads no agent: agents' bodies make such guards)."""
    game, vec = lay.game, lay.vec
    n_robot = int(np.prod(lay.robot_shape))
    agent_comps = {c for pair in lay.cells for c in pair}
    coords = lay.coords
    nxt = np.full((len(game.robot_moves), n_robot), -1, dtype=np.int64)
    guard_cells: list[list[_PartCells] | None] = []
    at_pos = lay.robot.index(game.at)
    n_places = game.components[game.at].size
    # edge[h, p]: a move to place p may leave place h (an edge, or staying); one matrix for
    # every move (a Python test per place and move was 250 x 250 in the open room)
    edge = vec.adjacency | np.eye(n_places, dtype=bool)
    for mi, move in enumerate(game.robot_moves):
        guard_robot, compact = _guard_cells(lay, move.guard, f"the guard of {move.label}")
        guard_cells.append(None if all(g.all() for g in compact) else compact)
        ok = guard_robot.copy()
        new = [c.copy() for c in coords]
        for comp, value in move.effects:
            target, valid = vec.effect(comp, value)
            if (lay.reads(target) | lay.reads(valid)) & agent_comps:
                raise _GiveUp(f"an effect of {move.label} reads an agent")
            ok &= lay.robot_table(valid)
            new[lay.robot.index(comp)] = lay.robot_table(target)
        here = coords[at_pos]
        if move.target_place is not None:
            ok &= edge[here, move.target_place]
        if game.outline is not None:
            q_pos = lay.robot.index(game.outline.component)
            q = coords[q_pos]
            allowed = np.array([(s, mi) in game.outline.delta
                                for s in range(game.components[game.outline.component].size)])
            ok &= allowed[q]
            target_q = np.array([game.outline.delta.get((s, mi), 0)
                                 for s in range(game.components[game.outline.component].size)])
            new[q_pos] = target_q[q]
        flat = np.ravel_multi_index(tuple(np.asarray(a, dtype=np.int64) for a in new), lay.robot_shape)
        nxt[mi] = np.where(ok, flat, -1)
    return nxt, guard_cells


def _distance_to_goal(lay: _Layout, nxt: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """DistanceToGoal over robot parts: shortest path to a goal part in the robot's own
    transition graph (agents ignored), moves weighted by their roadmap length."""
    game = lay.game
    n_robot = nxt.shape[1]
    at_pos = lay.robot.index(game.at)
    place = np.unravel_index(np.arange(n_robot), lay.robot_shape)[at_pos]
    # The predecessor lists as arrays (by target part, each in (move, part) order as the
    # per-move loop appended them): a Python loop per transition was 0.4 s at
    # kitchen_energy N = 40 (5,000 parts x 92 moves).
    limits.checkpoint(RANKED)
    n_places = game.components[game.at].size
    length = np.zeros((n_places, n_places))
    for (a, b), w in game.geometry.edge_length.items():
        if 0 <= a < n_places and 0 <= b < n_places:
            length[a, b] = w
    moves, sources = np.nonzero(nxt >= 0)
    targets = nxt[moves, sources]
    here, there = place[sources], place[targets]
    weights = np.maximum(np.where(here != there, length[here, there], 0.0), STAY_WEIGHT)
    by_target = np.argsort(targets, kind="stable")
    pred_of = sources[by_target].tolist()
    weight_of = weights[by_target].tolist()
    start = np.searchsorted(targets[by_target], np.arange(n_robot + 1)).tolist()
    dist = [math.inf] * n_robot
    heap = [(0.0, int(r)) for r in np.nonzero(goal)[0]]
    for _, r in heap:
        dist[r] = 0.0
    heapq.heapify(heap)
    while heap:
        d, r = heapq.heappop(heap)
        if d > dist[r]:
            continue
        for j in range(start[r], start[r + 1]):
            p, w = pred_of[j], weight_of[j]
            if d + w < dist[p] - 1e-12:
                dist[p] = d + w
                heapq.heappush(heap, (d + w, p))
    return np.array(dist, dtype=np.float64)


def _erode(sets: np.ndarray, step: int, allowed: np.ndarray) -> np.ndarray:
    """Cells all of whose possible successors (a step box clipped at the grid, within the
    cells the `assume always` invariant allows) lie in the set; over a stack of sets
    (products, cols, rows)."""
    out = window_filter(sets | ~allowed[None], 1, step, np.logical_and, True)
    return window_filter(out, 2, step, np.logical_and, True)


def _prune(products: list[tuple[int, tuple[np.ndarray, ...]]]) -> list[tuple[int, tuple[np.ndarray, ...]]]:
    """Drop empty, duplicate and dominated products; keep the MAX_PRODUCTS largest."""
    if not products:
        return []
    members = len(products[0][1])
    # Every product's members' cells laid end to end: one row per product. A product lies
    # inside another iff its row does.
    rows = (np.stack([np.concatenate([s.reshape(-1) for s in sets]) for _, sets in products])
            if members else np.zeros((len(products), 0), dtype=bool))
    ends = np.cumsum([s.size for s in products[0][1]])
    starts = [0, *ends[:-1].tolist()]
    counts = (np.stack([np.count_nonzero(rows[:, a:b], axis=1)  # cells per member and product
                        for a, b in zip(starts, ends.tolist())]) if members else None)
    per_product = counts.T.tolist() if counts is not None else None  # Python ints: no numpy scalar per cell count
    sized = []
    for j, (move, sets) in enumerate(products):
        if per_product is not None and min(per_product[j]) == 0:
            continue
        size = sum(math.log(c) for c in per_product[j]) if per_product is not None else 0
        sized.append((size, move, sets, j))
    sized.sort(key=lambda t: -t[0])
    kept: list[tuple[int, tuple[np.ndarray, ...]]] = []
    packed = np.packbits(rows, axis=1)  # the containment tests on 8 cells a byte (padding bits 0)
    outside = np.empty((MAX_PRODUCTS, packed.shape[1]), dtype=np.uint8)  # per kept product: ~row
    for _, move, sets, j in sized:
        row = packed[j]
        if kept and not np.any(row[None, :] & outside[:len(kept)], axis=1).all():
            continue  # inside a product already kept
        outside[len(kept)] = ~row
        kept.append((move, sets))
        if len(kept) >= MAX_PRODUCTS:
            break
    return kept


def _covered(initial: list[np.ndarray], products: list[tuple[int, tuple[np.ndarray, ...]]]) -> bool:
    """Is the product of the initial cell sets inside the union of the products?"""
    if not products:
        return not all(s.any() for s in initial)
    if not initial:
        return True
    if not all(s.any() for s in initial):
        return True  # the empty product
    for _, sets in products:  # the common case: inside one product
        if all(not np.any(a & ~k) for a, k in zip(initial, sets)):
            return True
    if len(initial) == 1:
        union = np.zeros_like(initial[0])
        for _, (a,) in products:
            union |= a
        return not np.any(initial[0] & ~union)
    # The first member's cells grouped by the products holding them: one check per group.
    cells = np.flatnonzero(initial[0].reshape(-1))
    inside = np.stack([sets[0].reshape(-1)[cells] for _, sets in products])  # (products, cells)
    for signature in _signatures(inside)[0]:
        sub = [(m, sets[1:]) for (m, sets), holds in zip(products, signature) if holds]
        if not _covered(initial[1:], sub):
            return False
    return True


def _signatures(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct columns of a (products, cells) bool table (which products hold a cell)
    and how many cells have each. Up to 62 products a column is one int64 key, so this is a
    1-D unique (a row-wise `np.unique(axis=0)` sorted void records: a fifth of the engine's
    time at kitchen N = 40); the order of the signatures is not used."""
    n = inside.shape[0]
    if n > 62:
        found, counts = np.unique(inside.T, axis=0, return_counts=True)
        return found, counts
    weights = np.left_shift(np.int64(1), np.arange(n, dtype=np.int64))
    keys, counts = np.unique(weights @ inside.astype(np.int64), return_counts=True)
    return (keys[:, None] >> np.arange(n, dtype=np.int64)[None, :]) & 1 == 1, counts


class _CellTests:
    """`if member in cells then yes else no` trees, each distinct cell set's test (the smaller
    of the set and its complement, as a frozenset of cells) built once: a robot part's decide
    and region chains test the same sets, and neighbouring parts repeat many of them
    (kitchen N = 40: 1,030 tests, ~300,000 cells, half of the engine's time before)."""

    def __init__(self) -> None:
        self._made: dict[tuple[int, int, tuple[int, ...], bytes],
                         tuple[pol.InCells | None, bool]] = {}

    def branch(self, col: int, row: int, cells: np.ndarray, yes: pol.Tree, no: pol.Tree
               ) -> pol.Tree:
        key = (col, row, cells.shape, np.packbits(cells).tobytes())
        made = self._made.get(key)
        if made is None:
            made = self._made[key] = _cells_test(col, row, cells)
        test, names_inside = made
        if test is None:  # every cell (names_inside) or none
            return yes if names_inside else no
        return pol.Branch(test, yes, no) if names_inside else pol.Branch(test, no, yes)


def _cells_test(col: int, row: int, cells: np.ndarray) -> tuple[pol.InCells | None, bool]:
    """(the test naming the smaller of `cells` and its complement, whether it names
    `cells`); (None, True) when every cell is in, (None, False) when none is."""
    inside = int(np.count_nonzero(cells))
    if inside == cells.size:
        return None, True
    if inside == 0:
        return None, False
    names_inside = cells.size - inside >= inside
    # A CellSet keeps the mask's dense keys too: the emitter encodes them without a tuple
    # per cell (0.27 s of the emit at kitchen N = 40 turned the frozensets back into arrays).
    return pol.InCells(col, row, pol.CellSet.from_mask(cells if names_inside else ~cells)), names_inside


def _chain(lay: _Layout, products: list[tuple[int, tuple[np.ndarray, ...]]],
           leaf: pol.Tree, fallback: pol.Tree, value_of: dict[int, pol.Tree] | None,
           tests: _CellTests) -> pol.Tree:
    tree = fallback
    for move, sets in reversed(products):
        win: pol.Tree = leaf if value_of is None else value_of[move]
        inner = win
        for k in reversed(range(len(sets))):
            col, row = lay.cells[k]
            inner = tests.branch(col, row, sets[k], inner, tree)
        tree = inner
    return tree


RANKED = "synthesizing with the ranked engine"  # the stage, in limit messages (tmpdsl.limits)


def _initial(lay: _Layout, allowed_cells: list[np.ndarray]) -> tuple[int, list[np.ndarray]]:
    """The initial robot part and, per member, its initial cells (agents' starts,
    `initially` and `assume always` assumptions)."""
    game = lay.game
    start = dict(game.init_robot)
    r0 = int(np.ravel_multi_index(tuple(start.get(c, 0) for c in lay.robot), lay.robot_shape))
    init_robot, init_members = _per_member(lay, game.initially, "an `initially` assumption")
    if not init_robot[r0]:
        raise _GiveUp("the `initially` assumptions exclude every initial state")
    allowed = dict(game.init_members)
    initial = []
    for k, (col, row) in enumerate(lay.cells):
        cells = init_members[k][r0].copy()
        mask_c = np.zeros(cells.shape[0], dtype=bool)
        mask_c[list(allowed.get(col, range(cells.shape[0])))] = True
        mask_r = np.zeros(cells.shape[1], dtype=bool)
        mask_r[list(allowed.get(row, range(cells.shape[1])))] = True
        initial.append(cells & mask_c[:, None] & mask_r[None, :] & allowed_cells[k])
    return r0, initial


Products = list[tuple[int, tuple[np.ndarray, ...]]]
# Rounds of a waiting set's greatest fixpoint (`Waiting.extend`) before it is left out.
MAX_WAIT_ROUNDS = 8


@struct
class Waiting(Struct):
    """Fairness assumptions A_j (conjunctions of robot-only and one-member conditions):
    where the robot may stay in its part, rank kept, while the environment misses A_j."""

    unfair: list[list[list[tuple[np.ndarray, ...]]]]  # [j][robot part]: ¬A_j as products
    loops: list[list[int]]  # [robot part]: the moves that keep the robot part
    guard_cells: list[list[_PartCells] | None]
    safe_members: list[np.ndarray]
    steps: list[int]
    allowed_cells: list[np.ndarray]

    def narrowed(self, mi: int, r: int, sets: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """A product cut to the safe cells where move mi's guard holds at part r."""
        cells = self.guard_cells[mi]
        return tuple(s[r] & q if cells is None else s[r] & q & cells[k][r]
                     for k, (s, q) in enumerate(zip(self.safe_members, sets)))

    def extend(self, r: int, reach: Products) -> Products:
        """reach, then per assumption j in order the waiting products of
        νX. reach ∪ (¬A_j ∩ safe ∩ guard(m) ∩ E(X)) over the moves m keeping part r.
        A fixpoint is used only once its every product lies in the next round's (then each
        waiting product's answers stay in the set). The order is the policy's priority: a
        play waiting for A_j never moves on to wait for a later assumption (j never grows),
        so a play that waits forever misses that A_j forever."""
        out = list(reach)
        if not self.loops[r]:
            return out
        for unfair in self.unfair:
            if not unfair[r]:
                continue
            exact = self.extend_dense(r, reach, unfair[r])
            if exact is not None:
                out += exact
                continue
            x = reach + _prune([(m, self.narrowed(m, r, q)) for m in self.loops[r] for q in unfair[r]])
            for _ in range(MAX_WAIT_ROUNDS):
                er = _erode_all(x, self.steps, self.allowed_cells)
                wait = _prune([(m, self.narrowed(m, r, tuple(a & b for a, b in zip(q, e))))
                               for m in self.loops[r] for q in unfair[r] for e in er])
                if all(_covered(list(sets), reach + wait) for _, sets in x):
                    out += wait
                    break
                x = reach + wait
        return out


    def extend_dense(self, r: int, reach: Products, unfair: list[tuple[np.ndarray, ...]]
                     ) -> Products | None:
        """The waiting products of one assumption computed exactly on the joint cells of
        the members (a dense array, when small): νX. reach ∪ (¬A ∩ safe ∩ guard(m) ∩ E(X))
        with E the erosion by every member's step box at once (the union of products is
        not eroded product by product), then split back into products, each exact; None
        when the cells are too many or the split too large (the caller's products then)."""
        if not self.safe_members:
            return None
        shape = tuple(n for m in self.safe_members for n in m.shape[1:])
        if math.prod(shape) > DENSE_MAX_CELLS:
            return None
        full = tuple(np.ones(m.shape[1:], dtype=bool) for m in self.safe_members)
        held = _dense([sets for _, sets in reach], shape)
        not_a = _dense(unfair, shape)
        stay = [(m, not_a & _dense([self.narrowed(m, r, full)], shape)) for m in self.loops[r]]
        x = held.copy()
        for _, cells in stay:
            x |= cells
        allowed = _dense([tuple(self.allowed_cells)], shape)
        while True:
            answered = ~allowed | x
            for k, step in enumerate(self.steps):
                for axis in (2 * k, 2 * k + 1):
                    answered = window_filter(answered, axis, step, np.logical_and, True)
            x_next = held.copy()
            for _, cells in stay:
                x_next |= cells & answered
            if np.array_equal(x_next, x):
                break
            x = x_next
        out: Products = []
        taken = held.copy()
        for m, cells in stay:
            wait = cells & answered & ~taken
            taken |= wait
            split = _split(wait, [ms.shape[1:] for ms in self.safe_members])
            if split is None:
                return None
            out += [(m, sets) for sets in split]
        return out


# Joint cells of the members up to which waiting is computed exactly (`Waiting.extend_dense`),
# and the products one waiting set may split into.
DENSE_MAX_CELLS = 1 << 18
MAX_SPLIT = 64


def _dense(products: list[tuple[np.ndarray, ...]], shape: tuple[int, ...]) -> np.ndarray:
    """A union of products as one bool array over the members' joint cells."""
    out = np.zeros(shape, dtype=bool)
    for sets in products:
        term = np.ones((), dtype=bool)
        for s in sets:
            term = np.multiply.outer(term, s)
        out |= term
    return out


def _split(dense: np.ndarray, shapes: list[tuple[int, ...]]) -> list[tuple[np.ndarray, ...]] | None:
    """A joint-cell set as disjoint products (member by member, the first member's cells
    grouped by the rest they allow); None past MAX_SPLIT products."""
    sizes = [math.prod(sh) for sh in shapes]
    out: list[tuple[np.ndarray, ...]] = []

    def walk(t: np.ndarray, depth: int, prefix: tuple[np.ndarray, ...]) -> bool:
        if depth == len(sizes) - 1:
            if t.any():
                out.append(prefix + (t.reshape(shapes[depth]),))
            return len(out) <= MAX_SPLIT
        flat = t.reshape(sizes[depth], -1)
        rows = np.flatnonzero(flat.any(axis=1))
        if len(rows) == 0:
            return True
        unique, inverse = np.unique(flat[rows], axis=0, return_inverse=True)
        for u, rest in enumerate(unique):
            group = np.zeros(sizes[depth], dtype=bool)
            group[rows[np.asarray(inverse).reshape(-1) == u]] = True
            if not walk(rest.reshape(sizes[depth + 1:]), depth + 1, prefix + (group.reshape(shapes[depth]),)):
                return False
        return True

    return out if walk(dense.reshape(sizes), 0, ()) else None


def _erode_all(products: Products, steps: list[int], allowed_cells: list[np.ndarray]
               ) -> list[tuple[np.ndarray, ...]]:
    """Per product, the cells from which every environment answer stays in it."""
    if not products or not steps:
        return [sets for _, sets in products]
    stacks = [np.stack([sets[k] for _, sets in products]) for k in range(len(steps))]
    er = [_erode(stack, steps[k], allowed_cells[k]) for k, stack in enumerate(stacks)]
    return [tuple(er[k][j] for k in range(len(steps))) for j in range(len(products))]


def _pass(lay: _Layout, order: list[int], goal: np.ndarray, decreasing: np.ndarray,
          nxt: np.ndarray, guard_cells: list[list[_PartCells] | None], safe_robot: np.ndarray,
          safe_members: list[np.ndarray], steps: list[int], allowed_cells: list[np.ndarray],
          targets: dict[int, Products], deadline: float | None,
          waiting: Waiting | None = None) -> dict[int, Products]:
    """The backward pass in increasing rank (`order`): at a goal part its `targets`, at
    another part the products won by a rank-decreasing move into a product of its
    successor part (erosion by the members' steps), and with `waiting` (fairness) the
    states that may keep their rank while the environment is unfair (`Waiting.extend`)."""
    products: dict[int, Products] = {}
    eroded: dict[int, list[tuple[np.ndarray, ...]]] = {}
    for r in order:
        limits.checkpoint(RANKED)
        if deadline is not None and time.monotonic() > deadline:
            raise _GiveUp("time limit")
        if not safe_robot[r]:
            products[r] = []
        elif goal[r]:
            products[r] = targets.get(r, [])
        else:
            found = []
            for mi in np.nonzero(decreasing[:, r])[0].tolist():
                r2 = int(nxt[mi, r])
                cells = guard_cells[mi]
                for sets in eroded.get(r2, ()):
                    found.append((mi, tuple(s[r] & e if cells is None else s[r] & e & cells[k][r]
                                            for k, (s, e) in enumerate(zip(safe_members, sets)))))
            products[r] = _prune(found)
            if waiting is not None:
                products[r] = waiting.extend(r, products[r])
        if products[r]:
            eroded[r] = _erode_all(products[r], steps, allowed_cells)
    return products


def _safety(lay: _Layout) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """The requirements split per member (robot-only table, per-member cells) and, per
    member, the cells the `assume always` invariant allows it."""
    game = lay.game
    safe_robot, safe_members = _per_member(lay, game.safety, "a requirement")
    inv_robot, inv_members = _per_member(lay, game.env_invariant, "an `assume always`")
    if not inv_robot.all() or any((t != t[:1]).any() for t in inv_members):
        raise _GiveUp("an `assume always` is not a constraint on one agent's cell at a time")
    return safe_robot, safe_members, [t[0] for t in inv_members]


def synthesize(game: Game, *, deadline: float | None = None,
               vectorizer: Vectorizer | None = None) -> RankedResult:
    """`vectorizer`: the game's evaluator, shared with an engine that runs after this one
    (its tables, cached per expression, are then computed once)."""
    t0 = time.monotonic()
    try:
        return _synthesize(game, deadline, t0, vectorizer)
    except _GiveUp as e:
        return RankedResult("gave_up", None, str(e), {"ranked_s": time.monotonic() - t0})


def _synthesize(game: Game, deadline: float | None, t0: float,
                vectorizer: Vectorizer | None) -> RankedResult:
    lay = _layout(game, vectorizer)
    n_robot = int(np.prod(lay.robot_shape))
    goal_robot, goal_members = _per_member(lay, game.goal, "the goal")
    if any(not g.all() for g in goal_members):
        raise _GiveUp("the goal reads an agent")
    safe_robot, safe_members, allowed_cells = _safety(lay)
    nxt, guard_cells = _robot_transitions(lay)
    goal = goal_robot & safe_robot
    rank = _distance_to_goal(lay, nxt, goal)

    r0, initial = _initial(lay, allowed_cells)
    if not math.isfinite(rank[r0]):
        raise _GiveUp("no goal is reachable from the start, even with the agents ignored")

    # Robot parts reachable from the start by rank-decreasing moves, in increasing rank.
    decreasing = (nxt >= 0) & (rank[np.maximum(nxt, 0)] < rank[None, :] - 1e-12)
    reachable = {r0}
    todo = [r0]
    while todo:
        r = todo.pop()
        if goal[r]:
            continue
        for mi in np.nonzero(decreasing[:, r])[0].tolist():
            r2 = int(nxt[mi, r])
            if r2 not in reachable:
                reachable.add(r2)
                todo.append(r2)
    order = sorted(reachable, key=lambda r: (rank[r], r))

    steps = [m.step for m in game.members]
    targets = {r: [(-1, tuple(s[r] for s in safe_members))] for r in order if goal[r]}
    products = _pass(lay, order, goal, decreasing, nxt, guard_cells, safe_robot, safe_members,
                     steps, allowed_cells, targets, deadline)

    if not _covered(initial, products[r0]):
        raise _GiveUp("some initial states lie outside the ranked winning region it found")

    # Keep only the robot parts the policy can actually visit.
    visited = {r0}
    todo = [r0]
    while todo:
        r = todo.pop()
        for move, _ in products[r]:
            if move >= 0:
                r2 = int(nxt[move, r])
                if r2 not in visited:
                    visited.add(r2)
                    todo.append(r2)

    keys = []
    decide_cases = []
    region_cases = []
    region_size = 0
    coords = np.unravel_index(np.arange(n_robot), lay.robot_shape)
    goal_move = next((i for i, m in enumerate(game.robot_moves)), 0)
    tests = _CellTests()
    for r in sorted(visited):
        limits.checkpoint(RANKED)
        key = tuple(int(coords[j][r]) for j in range(len(lay.robot)))
        prods = products[r]
        if goal[r] or not prods:
            # Won here (or never entered: no initial state); any move keeps it well-defined.
            decide: pol.Tree = pol.Leaf(goal_move)
        else:
            decide = _chain(lay, prods, pol.Leaf(0), pol.Leaf(prods[-1][0]),
                            {m: pol.Leaf(m) for m, _ in prods}, tests)
        region = _chain(lay, prods, pol.Leaf(1), pol.Leaf(0), None, tests)
        keys.append(key)
        decide_cases.append((key, decide))
        region_cases.append((key, region))
        region_size += _union_size(prods)
    decide_tree = pol.Switch(tuple(lay.robot), tuple(decide_cases), pol.Leaf(goal_move))
    region_tree = pol.Switch(tuple(lay.robot), tuple(region_cases), pol.Leaf(0))
    stats: dict[str, object] = {
        "ranked_s": time.monotonic() - t0,
        "robot_parts": len(order),
        "policy_parts": len(visited),
        "products": sum(len(products[r]) for r in visited),
    }
    policy = pol.Policy(decide_tree, region_tree, "ranked", region_size, stats)
    return RankedResult("realizable", policy, "", stats)


def _union_size(products: list[tuple[int, tuple[np.ndarray, ...]]]) -> int:
    """States in a union of products, exactly: the first member's cells are grouped by which
    products contain them (few distinct groups), each group counted once recursively."""
    if not products:
        return 0
    if not products[0][1]:
        return 1
    if len(products[0][1]) == 1:
        union = np.zeros_like(products[0][1][0])
        for _, (a,) in products:
            union |= a
        return int(union.sum())
    first = np.stack([sets[0].reshape(-1) for _, sets in products])  # (products, cells)
    signatures, counts = _signatures(first)
    total = 0
    for signature, count in zip(signatures, counts.tolist()):
        if not signature.any():
            continue
        sub = [(m, sets[1:]) for (m, sets), inside in zip(products, signature) if inside]
        total += count * _union_size(sub)
    return total




# ---------------------------------------------------------------- GR(1)

# Rounds of the shared invariant's greatest fixpoint before the engine gives up.
MAX_INVARIANT_ROUNDS = 12


def synthesize_gr1(game: Game, *, deadline: float | None = None) -> RankedResult:
    """A GR(1) game by the paper's proof rule, per goal (docs/synthesis.md):

    - recurrence goals: one shared invariant Z (a union of products per robot part) and,
      for each goal i, a well-founded `round` toward it (the DistanceToGoal rank of the
      robot's part) whose pass (`_pass`) wins A_i, the states from which rank-decreasing
      moves reach a state of goal i in Z with a move into Z. Z starts as the safe states
      and shrinks to Z ∩ A_0 ∩ ... until every product of Z lies in every A_i; the policy
      plays A_i's moves while pursuing goal i and, in goal i, its move into Z (Z ⊆ A_{i+1});
    - fairness: a state may keep its rank, waiting in its robot part, while the environment
      misses an assumption (`Waiting`);
    - reach goals: one level per set of goals met (largest first, as the exact engine): a
      pass toward the parts where a new goal holds, into the region of the level above.

    Sound (every set is a union of products of per-member cells, eroded exactly; each
    fixpoint is used only once checked), incomplete: it gives up, never "unrealizable",
    where the rule does not apply (goals or assumptions reading two agents at once, goals
    reading an agent, the invariant not settling, an initial state outside what it won)."""
    t0 = time.monotonic()
    try:
        return _synthesize_gr1(game, deadline, t0)
    except _GiveUp as e:
        return RankedResult("gave_up", None, str(e), {"ranked_s": time.monotonic() - t0})


def _intersect(a: Products, b: Products) -> Products:
    """The products of two unions of products, pairwise (labels of `a`), pruned."""
    return _prune([(m, tuple(x & y for x, y in zip(sa, sb))) for m, sa in a for _, sb in b])


def _robot_goal(lay: _Layout, goal: model.Goal, safe_robot: np.ndarray) -> np.ndarray:
    goal_robot, goal_members = _per_member(lay, goal.body, f"goal {goal.name}")
    if any(not m.all() for m in goal_members):
        raise _GiveUp(f"goal {goal.name} reads an agent")
    parts: np.ndarray = goal_robot & safe_robot
    return parts


def _unfair_products(lay: _Layout, assumption: model.Assume) -> list[list[tuple[np.ndarray, ...]]]:
    """Per robot part, ¬A as products: A is robot-only conditions and one-member cell sets
    (a conjunction), so its negation is one product per member (or every cell where the
    robot part alone breaks A)."""
    robot_ok, members = _per_member(lay, assumption.body, f"assumption {assumption.name}")
    out = []
    for r in range(len(robot_ok)):
        if not robot_ok[r]:
            out.append([tuple(np.ones_like(m[r]) for m in members)])
            continue
        prods = []
        for k, m in enumerate(members):
            if not m[r].all():
                prods.append(tuple(~m[r] if j == k else np.ones_like(o[r]) for j, o in enumerate(members)))
        out.append(prods)
    return out


def _synthesize_gr1(game: Game, deadline: float | None, t0: float) -> RankedResult:
    objective = game.objective()
    lay = _layout(game)
    n_robot = int(np.prod(lay.robot_shape))
    safe_robot, safe_members, allowed_cells = _safety(lay)
    nxt, guard_cells = _robot_transitions(lay)
    steps = [m.step for m in game.members]
    reach_parts = [_robot_goal(lay, g, np.ones(n_robot, dtype=bool)) for g in objective.reach]
    flags_of = np.zeros(n_robot, dtype=np.int64)
    for i, part in enumerate(reach_parts):
        flags_of |= part.astype(np.int64) << i
    full = (1 << len(reach_parts)) - 1
    waiting = None
    if objective.fairness:
        loops = [[mi for mi in range(nxt.shape[0]) if nxt[mi, r] == r] for r in range(n_robot)]
        waiting = Waiting([_unfair_products(lay, a) for a in objective.fairness], loops,
                          guard_cells, safe_members, steps, allowed_cells)
    r0, initial = _initial(lay, allowed_cells)

    def toward(goal: np.ndarray, targets: dict[int, Products],
               within: np.ndarray = safe_robot) -> dict[int, Products]:
        """A pass toward the goal parts (their targets), over the parts of finite rank
        (none won outside `within`, safe parts by default)."""
        rank = _distance_to_goal(lay, nxt, goal)
        order = sorted((r for r in range(n_robot) if math.isfinite(rank[r])), key=lambda r: (rank[r], r))
        decreasing = (nxt >= 0) & (rank[np.maximum(nxt, 0)] < rank[None, :] - 1e-12)
        return _pass(lay, order, goal, decreasing, nxt, guard_cells, within, safe_members,
                     steps, allowed_cells, targets, deadline, waiting)

    safe_products = {r: [(-1, tuple(s[r] for s in safe_members))] for r in range(n_robot) if safe_robot[r]}
    levels: dict[int, dict[int, Products]] = {}  # flag set -> its region, per robot part
    mode_regions: list[tuple[tuple[int, int], dict[int, Products]]] = []
    rounds = 0
    if objective.infinite:
        goals = [_robot_goal(lay, g, safe_robot) for g in objective.recurrence] or [safe_robot.copy()]
        wins, rounds = _recurrence(goals, dict(safe_products), toward, nxt, guard_cells, steps,
                                   allowed_cells)
        levels[full] = wins[0]
        mode_regions += [((full, i), w) for i, w in enumerate(wins)]
    else:
        levels[full] = safe_products  # the play is over: no decision left
    for flags in range(full - 1, -1, -1):
        escape = np.zeros(n_robot, dtype=bool)
        targets: dict[int, Products] = {}
        for r in range(n_robot):
            higher = flags | int(flags_of[r])
            if higher != flags and levels[higher].get(r):
                escape[r] = True
                targets[r] = levels[higher][r]
        # A part where a goal of no escape holds lifts the play to a level lost there.
        inside = (flags_of & ~flags) == 0
        won = toward(escape, targets, safe_robot & (inside | escape))
        levels[flags] = {r: p for r, p in won.items() if inside[r] and p}
        mode_regions.append(((flags, 0), levels[flags]))
    if not _covered(initial, levels[int(flags_of[r0])].get(r0, [])):
        raise _GiveUp("some initial states lie outside the ranked winning region it found")

    coords = np.unravel_index(np.arange(n_robot), lay.robot_shape)
    modes = []
    tests = _CellTests()
    for memory, region in sorted(mode_regions, key=lambda mr: mr[0]):
        decide_cases, region_cases = [], []
        for r in sorted(region):
            prods = region[r]
            if not prods:
                continue
            key = tuple(int(coords[j][r]) for j in range(len(lay.robot)))
            decide_cases.append((key, _chain(lay, prods, pol.Leaf(0), pol.Leaf(prods[-1][0]),
                                             {m: pol.Leaf(m) for m, _ in prods}, tests)))
            region_cases.append((key, _chain(lay, prods, pol.Leaf(1), pol.Leaf(0), None, tests)))
        if region_cases:
            modes.append(pol.MemoryMode(
                memory, pol.Switch(tuple(lay.robot), tuple(decide_cases), pol.Leaf(0)),
                pol.Switch(tuple(lay.robot), tuple(region_cases), pol.Leaf(0)),
                memory[0] == full and bool(objective.recurrence)))
    region_size = sum(_union_size(p) for f, level in levels.items() for r, p in level.items()
                      if int(flags_of[r]) == f)
    stats: dict[str, object] = {
        "ranked_s": time.monotonic() - t0, "robot_parts": n_robot, "invariant_rounds": rounds,
        "modes": len(modes), "products": sum(len(p) for _, w in mode_regions for p in w.values())}
    policy = pol.MemoryPolicy(tuple(modes), "ranked", tuple(g.name for g in objective.reach),
                              tuple(g.name for g in objective.recurrence), objective.infinite,
                              region_size, stats)
    return RankedResult("realizable", policy, "", stats)


def _recurrence(goals: list[np.ndarray], z: dict[int, Products],
                toward: Callable[[np.ndarray, dict[int, Products]], dict[int, Products]],
                nxt: np.ndarray, guard_cells: list[list[_PartCells] | None], steps: list[int],
                allowed_cells: list[np.ndarray]) -> tuple[list[dict[int, Products]], int]:
    """The shared invariant Z's greatest fixpoint (from the safe states `z`): per goal the
    region A_i won toward it, once every product of Z lies in every A_i; and the rounds."""
    for rounds in range(1, MAX_INVARIANT_ROUNDS + 1):
        eroded_z = {r: _erode_all(p, steps, allowed_cells) for r, p in z.items() if p}
        wins = []
        for goal in goals:
            # At a part of goal i: the states of Z with a move keeping every answer in Z.
            targets: dict[int, Products] = {}
            for r in np.flatnonzero(goal).tolist():
                if not z.get(r):
                    continue
                keep = []  # where a move keeps every answer in Z, then cut to Z itself
                for mi in np.nonzero(nxt[:, r] >= 0)[0].tolist():
                    cells = guard_cells[mi]
                    for er in eroded_z.get(int(nxt[mi, r]), ()):
                        keep.append((mi, er if cells is None else tuple(e & cells[k][r] for k, e in enumerate(er))))
                targets[r] = _intersect(_prune(keep), z[r])
            wins.append(toward(goal, targets))
        if all(_covered(list(sets), w.get(r, [])) for r, prods in z.items()
               for _, sets in prods for w in wins):
            return wins, rounds
        for r in list(z):
            for w in wins:
                z[r] = _intersect(z[r], w.get(r, []))
    raise _GiveUp(f"the shared invariant did not settle within {MAX_INVARIANT_ROUNDS} rounds")
