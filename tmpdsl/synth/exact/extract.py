"""Policy extraction for the exact engine: ranks -> a compact, verified `Policy`.

For every winning non-goal state s the *good* moves are the enabled moves all of whose
environment answers land in states of strictly smaller rank (the attractor's strategy; an
answer breaking `assume always` is impossible). They are computed with the same structure
as the solver, by a max-filter (dilation) of the rank array over the agents' cell moves.

The decide tree is a `Switch` on the robot's components (place, variables, outline state);
each case is a small tree over the agents' components, learned greedily ID3-style over the
per-state sets of good moves: a leaf is a move good for every state reaching it; candidate
tests are zones of a member's cells (`InCells`: the cells where a move is bad whatever the
other members do, or bad for some of them), thresholds on a cell axis (`Le`) and agent
variable values (`Eq`); the test chosen maximises the states covered by the best move on
each side. Where an explicit `Table` is smaller than the tree, the table is used. The
region tree is learned the same way and is exactly the winning region W.

Before returning, the policy is checked exhaustively and vectorized (`evaluate_many`, an
evaluator of policy trees written independently of the learner): in every winning non-goal
state the decision is a good move, and the region tree holds exactly on W. Since every
successor of a good move has a smaller rank and lies in W, W is closed under the policy and
every play from W reaches a safe goal state within rank(s) rounds.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import numpy as np

from tmpdsl.exhaustive import assert_never
from tmpdsl.game.game import Game
from tmpdsl.game.grid import window_filter
from tmpdsl.synth import policy as P
from tmpdsl.synth.exact.layout import (
    ANSWERS_ONCE_MAX,
    COMPACT_MAX_STATES,
    INF,
    ExactResult,
    LimitExceeded,
    Move,
    MovesAtOnce,
    Structure,
    distinct_values,
    initial_mask_rows,
)
from tmpdsl.tree import Struct, struct


class PolicyCheckError(AssertionError):
    """The extracted policy failed its exhaustive check (a bug: never returned silently)."""


# ---------------------------------------------------------------- vectorized evaluation


def _test_mask(test: P.Test, vals: list[np.ndarray], sel: np.ndarray) -> np.ndarray:
    match test:
        case P.Eq(component=c, value=v):
            array: np.ndarray = vals[c][sel] == v
            return array
        case P.Le(component=c, value=v):
            array = vals[c][sel] <= v
            return array
        case P.RelLe(component=c, base=b, offset=off, bound=k):
            array = vals[c][sel] - np.asarray(off)[vals[b][sel]] <= k
            return array
        case P.InCells(col=c, row=r, cells=cells):
            cols = vals[c][sel]
            rows = vals[r][sel]
            if not cells:
                return np.zeros(len(sel), dtype=bool)
            width = max(int(rows.max(initial=0)), max(rr for _, rr in cells)) + 1
            height = max(int(cols.max(initial=0)), max(cc for cc, _ in cells)) + 1
            table = np.zeros(width * height, dtype=bool)
            table[[cc * width + rr for cc, rr in cells]] = True
            array = table[cols.astype(np.int64) * width + rows]
            return array
        case _:
            assert_never(test)


def evaluate_many(tree: P.Tree, vals: list[np.ndarray]) -> np.ndarray:
    """`policy.evaluate` on many states at once: `vals[c]` holds component c of each state
    (equal-length 1-D int arrays). Returns the leaf values (int64)."""
    n = len(vals[0]) if vals else 1
    out = np.zeros(n, dtype=np.int64)
    stack: list[tuple[P.Tree, np.ndarray]] = [(tree, np.arange(n))]
    while stack:
        node, sel = stack.pop()
        if len(sel) == 0:
            continue
        match node:
            case P.Leaf(value=v):
                out[sel] = v
            case P.Branch(test=t, yes=y, no=no):
                m = _test_mask(t, vals, sel)
                stack.append((y, sel[m]))
                stack.append((no, sel[~m]))
            case P.Switch(components=comps, cases=cases, default=d):
                code = np.zeros(len(sel), dtype=np.int64)
                sizes = []
                for j, c in enumerate(comps):
                    size = int(max(int(vals[c][sel].max(initial=0)),
                                   max((k[j] for k, _ in cases), default=0)) + 1)
                    sizes.append(size)
                    code = code * size + vals[c][sel]
                lookup: dict[int, P.Tree] = {}
                for key, sub in cases:
                    kc = 0
                    for j, v in enumerate(key):
                        kc = kc * sizes[j] + int(v)
                    lookup.setdefault(kc, sub)
                order = np.argsort(code, kind="stable")
                sorted_codes = code[order]
                starts = np.flatnonzero(np.r_[True, sorted_codes[1:] != sorted_codes[:-1]])
                ends = np.r_[starts[1:], len(order)]
                for a, b in zip(starts, ends):
                    sub = lookup.get(int(sorted_codes[a]), d)
                    stack.append((sub, sel[order[a:b]]))
            case P.Table(components=comps, entries=entries, default=d):
                res = np.full(len(sel), d, dtype=np.int64)
                if entries:
                    sizes = [int(max(int(vals[c][sel].max(initial=0)),
                                     max(k[j] for k, _ in entries)) + 1) for j, c in enumerate(comps)]
                    code = np.zeros(len(sel), dtype=np.int64)
                    for j, c in enumerate(comps):
                        code = code * sizes[j] + vals[c][sel]
                    ekeys = np.zeros(len(entries), dtype=np.int64)
                    for j in range(len(comps)):
                        ekeys = ekeys * sizes[j] + np.array([k[j] for k, _ in entries], dtype=np.int64)
                    evals = np.array([v for _, v in entries], dtype=np.int64)
                    order = np.argsort(ekeys)
                    ekeys, evals = ekeys[order], evals[order]
                    pos = np.clip(np.searchsorted(ekeys, code), 0, len(ekeys) - 1)
                    hit = ekeys[pos] == code
                    res[hit] = evals[pos[hit]]
                out[sel] = res
            case _:
                raise TypeError(node)
    return out


# ---------------------------------------------------------------- the learner


@struct
class _Member(Struct):
    """An agent member's axes in a case tensor, flattened to one local index."""

    var_comps: tuple[int, ...]
    var_vals: tuple[np.ndarray, ...]  # per var: value index at each local index
    col: int | None
    row: int | None
    col_vals: np.ndarray | None
    row_vals: np.ndarray | None
    rows_size: int
    ordered: tuple[bool, ...] = ()  # per var: integer-valued (Le thresholds make sense)

    @property
    def comps(self) -> tuple[int, ...]:
        cells = (self.col, self.row) if self.col is not None else ()
        return self.var_comps + cells  # type: ignore[operator]

    def cell_ids(self) -> np.ndarray | None:
        if self.col_vals is None or self.row_vals is None:
            return None
        array: np.ndarray | None = self.col_vals * self.rows_size + self.row_vals
        return array


def _dedupe(goods: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Merge identical slices along each member axis: (pattern tensor, per axis the pattern
    of each local index). Chefs far from everything relevant collapse to few patterns."""
    G = goods
    invs = []
    for ax in range(1, goods.ndim):
        moved = np.moveaxis(G, ax, 0)
        flat = np.packbits(np.ascontiguousarray(moved).reshape(moved.shape[0], -1), axis=1)
        if flat.shape[1] == 0:
            first = np.zeros(1, dtype=np.intp)
            inv = np.zeros(moved.shape[0], dtype=np.intp)
        else:
            rows = np.ascontiguousarray(flat).view(np.dtype((np.void, flat.shape[1]))).reshape(-1)
            _, first, inv = np.unique(rows, return_index=True, return_inverse=True)
        G = np.take(G, first, axis=ax)
        invs.append(np.asarray(inv).reshape(-1))
    return G, invs


def _wsum(arr: np.ndarray, ws: list[np.ndarray], keep: int | None) -> np.ndarray:
    """Sum of arr (K, a_0, ..., a_{m-1}) over the member axes weighted by ws, except `keep`."""
    t = arr.astype(np.float64)
    for i in reversed(range(len(ws))):
        if i != keep:
            # = np.tensordot(t, ws[i], axes=([i + 1], [0])) (a tenth of its overhead on small
            # tensors); exact either way: counts of states, far below 2**53
            t = (t @ ws[i]) if i + 1 == t.ndim - 1 else np.moveaxis(t, i + 1, -1) @ ws[i]
    return np.rint(t).astype(np.int64)


class _Learner:
    def __init__(self, goods: np.ndarray, members: list[_Member], labels: list[int],
                 node_budget: int = 4000):
        self.shape = goods.shape  # (K, L_0, ..., L_{k-1})
        self.patterns, self.invs = _dedupe(goods)
        self.members = members
        self.labels = labels
        self.nodes = 0
        self.node_budget = node_budget

    def build(self) -> P.Tree | None:
        idx = [np.arange(n) for n in self.shape[1:]]
        old = sys.getrecursionlimit()
        sys.setrecursionlimit(max(old, 20000))
        try:
            return self._build(np.arange(self.shape[0]), idx)
        except _TooBig:
            return None
        finally:
            sys.setrecursionlimit(old)

    def _build(self, lab: np.ndarray, idx: list[np.ndarray]) -> P.Tree:
        self.nodes += 1
        if self.nodes > self.node_budget:
            raise _TooBig()
        # The node's states as weighted patterns: member i's local indices idx[i] fall on
        # patterns pat[i] (lpos[i]: position of each local index among the active ones).
        acts, ws, lpos = [], [], []
        for i, ix in enumerate(idx):
            p = self.invs[i][ix]
            count = np.bincount(p, minlength=self.patterns.shape[i + 1])
            act = np.flatnonzero(count)
            posmap = np.full(len(count), -1, dtype=np.intp)
            posmap[act] = np.arange(len(act))
            acts.append(act)
            ws.append(count[act].astype(np.float64))
            lpos.append(posmap[p])
        sub = self.patterns[np.ix_(lab, *acts)]
        K = len(lab)
        cov = _wsum(sub, ws, None)
        best = int(np.argmax(cov))
        if int(cov[best]) == 0:
            return P.Leaf(self.labels[int(lab[best])])
        live = np.flatnonzero(cov > 0)
        if len(live) < K:  # labels good nowhere in this node play no part below it
            sub = sub[live]
            cov = cov[live]
            best = int(np.argmax(cov))
            lab = lab[live]
        labels = [self.labels[int(j)] for j in lab]
        K = len(labels)
        rel = sub.any(axis=0)[None]
        total = int(_wsum(rel, ws, None)[0])
        if int(cov[best]) == total:
            return P.Leaf(labels[best])
        choice = None  # (score, member, mask over local positions, test)
        for i, mem in enumerate(self.members):
            local = idx[i]
            if len(local) <= 1:
                continue
            cnt = _wsum(sub, ws, i)[:, lpos[i]]  # (K, l_i): per local index of member i
            reli = _wsum(rel, ws, i)[0][lpos[i]]
            masks: list[np.ndarray] = []
            tests: list[object] = []  # P.Test, or ("cells", col, row, rows_size, cell ids)
            cells = mem.cell_ids()
            if cells is not None:
                assert mem.col is not None and mem.row is not None
                assert mem.col_vals is not None and mem.row_vals is not None
                cid = cells[local]
                ucell, inv = np.unique(cid, return_inverse=True)
                inv = inv.reshape(-1)
                if len(ucell) > 1:
                    cnt_cell = np.zeros((K, len(ucell)), dtype=np.int64)
                    for j in range(K):
                        cnt_cell[j] = np.bincount(inv, weights=cnt[j], minlength=len(ucell))
                    rel_cell = np.bincount(inv, weights=reli, minlength=len(ucell)).astype(np.int64)
                    seen: set[bytes] = set()
                    for j in range(K):
                        for zone in ((rel_cell > 0) & (cnt_cell[j] == 0), cnt_cell[j] < rel_cell):
                            key = zone.tobytes()
                            if key in seen or not zone.any() or zone.all():
                                continue
                            seen.add(key)
                            m = zone[inv]
                            zc = ucell[zone]
                            masks.append(m)
                            tests.append(("cells", mem.col, mem.row, mem.rows_size, zc))
                    for comp, vals in ((mem.col, mem.col_vals), (mem.row, mem.row_vals)):
                        lv = vals[local]
                        for v in distinct_values(lv)[:-1]:
                            masks.append(lv <= v)
                            tests.append(P.Le(comp, int(v)))
            for k, (comp, vals) in enumerate(zip(mem.var_comps, mem.var_vals)):
                lv = vals[local]
                uv = distinct_values(lv)
                if len(uv) > 1:
                    ordered = k < len(mem.ordered) and mem.ordered[k]
                    for v in (uv[:-1] if ordered else uv):
                        masks.append(lv <= v if ordered else lv == v)
                        tests.append(P.Le(comp, int(v)) if ordered else P.Eq(comp, int(v)))
            if not masks:
                continue
            mk = np.array(masks, dtype=np.int64)  # (ncand, l_i)
            yes = cnt @ mk.T  # (K, ncand)
            tot = cnt.sum(axis=1)
            no = tot[:, None] - yes
            relyes = mk @ reli
            valid = (relyes > 0) & (relyes < total)
            if not valid.any():
                continue
            score = yes.max(axis=0) + no.max(axis=0)
            score = np.where(valid, score, -1)
            c = int(np.argmax(score))
            if choice is None or score[c] > choice[0]:
                choice = (int(score[c]), i, masks[c].astype(bool), tests[c])
        if choice is None:  # cannot happen: distinct states differ in some coordinate
            raise _TooBig()
        _, i, mask, cand = choice
        if isinstance(cand, tuple):  # built only for the chosen candidate
            _, col, row, rows_size, zc = cand
            test: P.Test = P.InCells(col, row, frozenset(
                (int(c // rows_size), int(c % rows_size)) for c in zc))
        else:
            assert isinstance(cand, (P.Eq, P.Le, P.RelLe, P.InCells))
            test = cand
        yes_idx = list(idx)
        no_idx = list(idx)
        yes_idx[i] = idx[i][mask]
        no_idx[i] = idx[i][~mask]
        return P.Branch(test, self._build(lab, yes_idx), self._build(lab, no_idx))


class _TooBig(Exception):
    pass


# ---------------------------------------------------------------- per-case data


def switch_and_free(st: Structure) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(components the Switch keys on, robot components left to the per-case trees).
    Integer robot variables with more than two values (energy, counters) are tree features
    with `Le` thresholds; the place, bools, enums and the outline state are Switch keys."""
    game = st.game
    keys, free = [], []
    for c in st.layout.robot_comps:
        comp = game.components[c]
        labels = comp.labels
        is_int = all(isinstance(v, int) and not isinstance(v, bool) for v in labels)
        if comp.owner == "robot" and c != game.at and is_int and comp.size > 2:
            free.append(c)
        else:
            keys.append(c)
    return tuple(keys), tuple(free)


class _Case:
    """One Switch case (a value of every key component): its rows, and the member-grouped
    view of its tensor over the free robot variables, agent variables and cells."""

    rows: np.ndarray
    free_robot: tuple[int, ...]
    tensor_comps: tuple[int, ...]
    tensor_shape: tuple[int, ...]
    members: list[_Member]
    order: list[int]
    grouped_shape: tuple[int, ...]

    def __init__(self, st: Structure, key_comps: tuple[int, ...], free_robot: tuple[int, ...],
                 key: tuple[int, ...], like: _Case | None = None):
        layout = st.layout
        self.st = st
        game = st.game
        self.key_comps = key_comps
        self.key = key
        if like is not None and like.st is st and like.key_comps == key_comps \
                and like.free_robot == free_robot:
            # Another case of the same Switch: the same tensor and members (they depend on
            # which components are keys, not on their values), its rows shifted by the
            # difference of the keys' row offsets.
            stride = st.r_stride
            shift = sum((v - w) * stride[c] for c, v, w in zip(key_comps, key, like.key))
            self.rows = like.rows + shift
            self.free_robot = free_robot
            self.tensor_comps, self.tensor_shape = like.tensor_comps, like.tensor_shape
            self.members, self.order = like.members, like.order
            self.grouped_shape = like.grouped_shape
            return
        self.free_robot = free_robot
        fixed = dict(zip(key_comps, key))
        grids = [np.array([fixed[c]]) if c in fixed else np.arange(game.components[c].size)
                 for c in layout.r_comps]
        mesh = np.meshgrid(*grids, indexing="ij")
        self.rows = (np.ravel_multi_index(tuple(mesh), layout.shape_r).reshape(-1)
                     if layout.r_comps else np.zeros(1, dtype=np.intp))
        free_r = tuple(c for c in layout.r_comps if c not in fixed)
        self.tensor_comps = free_r + layout.c_comps
        self.tensor_shape = tuple(game.components[c].size for c in self.tensor_comps)
        # Member grouping of the tensor axes: the robot's free variables, then each member.
        axis = {c: j for j, c in enumerate(self.tensor_comps)}
        groups: list[tuple[list[int], int | None, int | None]] = []
        if free_robot:
            groups.append((list(free_robot), None, None))
        for mem in game.members:
            groups.append((list(mem.vars), mem.col, mem.row))
        order: list[int] = []
        self.members = []
        for var_comps, col, row in groups:
            comps = var_comps + ([col, row] if col is not None and row is not None else [])
            if not comps:
                continue
            order.extend(axis[c] for c in comps)
            sizes = [game.components[c].size for c in comps]
            if math.prod(sizes) <= 1:
                continue
            local = np.unravel_index(np.arange(math.prod(sizes)), sizes)
            nv = len(var_comps)
            var_vals = tuple(np.asarray(local[j]) for j in range(nv))
            has_cells = col is not None and row is not None
            col_vals = np.asarray(local[nv]) if has_cells else None
            row_vals = np.asarray(local[nv + 1]) if has_cells else None
            rows_size = game.components[row].size if row is not None and has_cells else 1
            ordered = tuple(all(isinstance(v, int) and not isinstance(v, bool)
                                for v in game.components[c].labels) for c in var_comps)
            self.members.append(_Member(tuple(var_comps), var_vals, col if has_cells else None,
                                        row if has_cells else None, col_vals, row_vals, rows_size,
                                        ordered))
        self.order = order
        self.grouped_shape = tuple(
            math.prod(game.components[c].size for c in m.comps) for m in self.members)

    def ungrouped(self, arr: np.ndarray) -> np.ndarray:
        """Inverse of `grouped`: (L_0, ..., L_k) -> (len(rows), n_cells)."""
        shape_t = tuple(self.tensor_shape[a] for a in self.order)
        inv = np.argsort(self.order)
        array: np.ndarray = arr.reshape(shape_t).transpose(inv).reshape(len(self.rows), -1)
        return array

    def grouped(self, block: np.ndarray) -> np.ndarray:
        """(len(rows), n_cells) -> (L_0, ..., L_k) member-grouped."""
        t = block.reshape(self.tensor_shape).transpose(self.order)
        array: np.ndarray = t.reshape(self.grouped_shape) if self.grouped_shape else t.reshape(())
        return array

    def agent_values(self) -> list[np.ndarray]:
        """The free components' values at each state of a case (the same for every case)."""
        n = len(self.rows) * self.st.layout.n_cells
        vals: list[np.ndarray] = [np.broadcast_to(np.int64(0), (n,))] * len(self.st.game.components)
        if self.tensor_comps:
            local = np.unravel_index(np.arange(n), self.tensor_shape)
            for c, arr in zip(self.tensor_comps, local):
                vals[c] = np.asarray(arr, dtype=np.int32)
        return vals

    def with_robot(self, agent_vals: list[np.ndarray]) -> list[np.ndarray]:
        """`agent_vals` with this case's (constant) robot components filled in."""
        vals = list(agent_vals)
        n = len(vals[0])
        for c, v in zip(self.key_comps, self.key):
            vals[c] = np.broadcast_to(np.int64(v), (n,))
        return vals

    def state(self, pos: int) -> tuple[int, ...]:
        """The game state at flat position `pos` of the case block."""
        out = [0] * len(self.st.game.components)
        for c, v in zip(self.key_comps, self.key):
            out[c] = v
        if self.tensor_comps:
            for c, tv in zip(self.tensor_comps, np.unravel_index(pos, self.tensor_shape)):
                out[c] = int(tv)
        return tuple(out)

    def table_size(self, goods: np.ndarray) -> int:
        """tree_size of `table(goods, ...)` without building it."""
        flat = goods.reshape(goods.shape[0], -1)
        default = int(np.argmax(flat.sum(axis=1)))
        return 1 + int(np.count_nonzero(flat.any(axis=0) & ~flat[default]))

    def table(self, goods: np.ndarray, labels: list[int]) -> P.Table:
        """An explicit Table: the default label is the one good most often; entries for the
        states it does not cover (their first good label)."""
        K = goods.shape[0]
        flat = goods.reshape(K, -1)
        default = int(np.argmax(flat.sum(axis=1)))
        need = np.flatnonzero(flat.any(axis=0) & ~flat[default])
        first = np.argmax(flat[:, need], axis=0)
        comps = tuple(c for m in self.members for c in m.comps)
        sizes = [self.st.game.components[c].size for c in comps]
        keys = np.stack(np.unravel_index(need, sizes), axis=1) if len(need) else np.zeros((0, len(comps)), int)
        entries = tuple((tuple(int(v) for v in key), labels[int(j)]) for key, j in zip(keys, first))
        return P.Table(comps, tuple(sorted(entries)), labels[default])




def _worst_answers(st: Structure, mv: Move, D2: np.ndarray, rows: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """For the states of `rows` (where `mv` is enabled somewhere): where `mv` is enabled, and
    the worst (largest) rank D2 the environment can answer it with (an answer it cannot
    give counts 0). Row by row: the same values whichever rows are asked together."""
    mu = st.multi(rows)
    worst = np.zeros((len(rows), st.layout.n_cells), dtype=np.uint16)
    for a in mv.alts:
        g = st.gather(D2, a, rows, mu)
        if a.chen is not None:
            g = np.where(st.full_rows(a.chen, rows, mu), g, 0).astype(np.uint16)
        np.maximum(worst, g, out=worst)
    return st.full_rows(mv.en, rows, mu), worst


class GoodMoves:
    """Where each move is good (enabled, the state's rank in [1, INF), every answer of the
    environment of a lower rank), for every state of a small game at once (see
    ANSWERS_ONCE_MAX): (moves, rows, cells); a case reads its rows out. The same masks as
    the loop over moves of `_goods_for_case`, which costs a dozen numpy calls per move and
    per case."""

    def __init__(self, st: Structure, rank2: np.ndarray, D2: np.ndarray):
        n_rows, n_cells = rank2.shape
        relevant = (rank2 >= 1) & (rank2 != INF)
        self.labels = np.array([mv.index for mv in st.moves], dtype=np.int64)
        at_once = st.moves_at_once() if MOVES_AT_ONCE else None
        if at_once is not None:  # every move's worst answer in one pass per answer
            worst_all = np.zeros((len(st.moves), n_rows, n_cells), dtype=np.uint16)
            for j, not_chosen in enumerate(at_once.not_chosen()):
                g = D2[at_once.targets[:, j, :]]
                if not_chosen is not None:
                    g[:, not_chosen] = 0
                np.maximum(worst_all, g, out=worst_all)
            self.good = at_once.enabled() & (worst_all < rank2[None]) & relevant[None]
            return
        self.good = np.zeros((len(st.moves), n_rows, n_cells), dtype=bool)
        for k, mv in enumerate(st.moves):
            rows = np.flatnonzero(mv.en_rows)
            enabled, worst = _worst_answers(st, mv, D2, rows)
            self.good[k, rows] = enabled & (worst < rank2[rows]) & relevant[rows]

    def of_case(self, rows: np.ndarray) -> tuple[np.ndarray, list[int]]:
        """(K, len(rows), n_cells) good-move masks of the moves good somewhere in `rows`,
        and their move indices (move order)."""
        good = self.good[:, rows]
        keep = good.reshape(len(good), -1).any(axis=1)
        return good[keep], [int(v) for v in self.labels[keep]]


# Whether small games read their good moves from one `GoodMoves` and the policy's
# successors from `MovesAtOnce` (tests turn them off to compare with the loops over moves).
GOODS_ONCE = True
MOVES_AT_ONCE = True


def _goods_for_case(st: Structure, case: _Case, rank2: np.ndarray, D2: np.ndarray,
                    once: GoodMoves | None = None) -> tuple[np.ndarray, list[int]]:
    """(K, n_agent_rows, n_cells) good-move masks of the case and their move indices."""
    if once is not None:
        return once.of_case(case.rows)
    rows_block = case.rows
    rk = rank2[rows_block]
    relevant = (rk >= 1) & (rk != INF)
    goods = []
    labels = []
    if not relevant.any():
        return np.zeros((0,) + rk.shape, dtype=bool), []
    for k, mv in enumerate(st.moves):
        sel = np.flatnonzero(mv.en_rows[rows_block])
        if len(sel) == 0:
            continue
        rows = rows_block[sel]
        enabled, worst = _worst_answers(st, mv, D2, rows)
        ok = enabled & (worst < rk[sel]) & relevant[sel]
        if not ok.any():
            continue
        full = np.zeros(rk.shape, dtype=bool)
        full[sel] = ok
        goods.append(full)
        labels.append(mv.index)
    if not goods:
        return np.zeros((0,) + rk.shape, dtype=bool), []
    return np.array(goods), labels


def _learn(case: _Case, grouped: np.ndarray, labels: list[int]) -> P.Tree:
    """A tree (or Table) over the case's free components choosing a good label for every
    state where some label is good (`grouped`: (K, L_0, ...) member-grouped masks)."""
    K = grouped.shape[0]
    if not case.members:
        cov = grouped.reshape(K, -1).sum(axis=1)
        return P.Leaf(labels[int(np.argmax(cov))])
    learner = _Learner(grouped, case.members, labels)
    tree = learner.build()
    if tree is None or case.table_size(grouped) < P.tree_size(tree):
        return case.table(grouped, labels)
    return tree


def _member_values(case: _Case) -> list[dict[int, np.ndarray]]:
    """Per member of the case: each of its components' value at every local index."""
    out = []
    for mem in case.members:
        vals = dict(zip(mem.var_comps, mem.var_vals))
        if mem.col is not None and mem.row is not None:
            assert mem.col_vals is not None and mem.row_vals is not None
            vals[mem.col] = mem.col_vals
            vals[mem.row] = mem.row_vals
        out.append(vals)
    return out


def _leaf_boxes(tree: P.Tree, case: _Case) -> list[tuple[int, list[np.ndarray]]] | None:
    """The leaves of a per-case tree with the product set of states reaching each (one
    index set per member), by evaluating each test on the members' local values; None if
    the tree holds a Table or Switch (checked state by state instead)."""
    mvals = _member_values(case)
    owner = {c: i for i, vals in enumerate(mvals) for c in vals}
    key = dict(zip(case.key_comps, case.key))
    out: list[tuple[int, list[np.ndarray]]] = []
    stack: list[tuple[P.Tree, list[np.ndarray]]] = [
        (tree, [np.arange(len(next(iter(v.values())))) for v in mvals])]
    while stack:
        node, box = stack.pop()
        if isinstance(node, P.Leaf):
            out.append((node.value, box))
            continue
        if not isinstance(node, P.Branch):
            return None
        t = node.test
        comp = t.col if isinstance(t, P.InCells) else t.component
        if comp not in owner:  # a test on a Switch component: constant in this case
            state = [0] * len(case.st.game.components)
            for c, v in key.items():
                state[c] = v
            stack.append((node.yes if P.evaluate_test(t, tuple(state)) else node.no, box))
            continue
        i = owner[comp]
        ix = box[i]
        vals = mvals[i]
        if isinstance(t, P.Eq):
            mask = vals[t.component][ix] == t.value
        elif isinstance(t, P.Le):
            mask = vals[t.component][ix] <= t.value
        elif isinstance(t, P.InCells):
            cells = np.array(sorted(t.cells), dtype=np.int64).reshape(-1, 2)
            pairs = vals[t.col][ix].astype(np.int64) * 1_000_003 + vals[t.row][ix]
            mask = np.isin(pairs, cells[:, 0] * 1_000_003 + cells[:, 1])
        else:  # RelLe with a Switch-constant base
            base = key.get(t.base)
            if base is None:
                return None
            mask = vals[t.component][ix] - t.offset[base] <= t.bound
        yes, no = list(box), list(box)
        yes[i], no[i] = ix[mask], ix[~mask]
        stack.append((node.yes, yes))
        stack.append((node.no, no))
    return out


def _w_region(case: _Case, win: np.ndarray, win_g: np.ndarray) -> P.Tree:
    """A region subtree holding exactly on the case's winning states."""
    return P.Leaf(1) if win.all() else _learn(case, np.array([~win_g, win_g]), [0, 1])


def _check_by_states(case: _Case, region_sub: P.Tree | None, decide_sub: P.Tree | None,
                     labels: list[int], goods2: np.ndarray, flat_win: np.ndarray,
                     relevant: np.ndarray, vals: list[np.ndarray]) -> None:
    if region_sub is not None:
        inside = evaluate_many(region_sub, vals).astype(bool)
        if not np.array_equal(inside, flat_win):
            raise PolicyCheckError(f"region tree differs from W in robot case {case.key}")
    if relevant.any():
        assert decide_sub is not None
        chosen = evaluate_many(decide_sub, vals)
        ok = np.zeros(len(flat_win), dtype=bool)
        for j, mi in enumerate(labels):
            ok |= (chosen == mi) & goods2[j].reshape(-1)
        if not ok[relevant].all():
            raise PolicyCheckError(f"decide tree picks a move that does not decrease the "
                                   f"rank in robot case {case.key}")




class _NoCompact(Exception):
    pass


def _decisions(case: _Case, decide_sub: P.Tree, agent_vals: list[np.ndarray] | None) -> np.ndarray:
    """The decide subtree's move at every state of the case, (len(rows), n_cells)."""
    boxes = _leaf_boxes(decide_sub, case)
    if boxes is None:
        vals = case.with_robot(agent_vals if agent_vals is not None else case.agent_values())
        return evaluate_many(decide_sub, vals).reshape(len(case.rows), -1)
    out = np.full(case.grouped_shape, -1, dtype=np.int64)
    for value, box in boxes:
        if box:
            out[np.ix_(*box)] = value
        else:
            out[...] = value
    return case.ungrouped(out)


def _membership(case: _Case, tree: P.Tree) -> np.ndarray:
    """Where a region subtree holds on the case's states, (len(rows), n_cells) bool."""
    boxes = _leaf_boxes(tree, case)
    if boxes is None:
        holds: np.ndarray = evaluate_many(tree, case.with_robot(case.agent_values())).reshape(
            len(case.rows), -1) != 0
        return holds
    out = np.zeros(case.grouped_shape, dtype=bool)
    for value, box in boxes:
        if box:
            out[np.ix_(*box)] = bool(value)
        else:
            out[...] = bool(value)
    return case.ungrouped(out)


def _post_all_moves(st: Structure, steps: MovesAtOnce, src_rows: np.ndarray, src: np.ndarray,
                    active: np.ndarray, chosen2: np.ndarray, inv_b: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """`_post` with every move in one pass: the (row, chosen move) pairs of the active
    states, each with its cells; per answer, their cells dilated by the agents' steps land
    on the pair's successor row. The same rows and blocks as the loop over moves."""
    n_rows, n_cells = st.layout.n_rows, src.shape[1]
    n_moves = len(st.moves)
    shape_c = st.layout.shape_c
    sel = src & active[src_rows]
    r_idx, c_idx = np.nonzero(sel)
    k = steps.position[chosen2[src_rows[r_idx], c_idx]]  # -1 (index -1 of `position`): none
    keep = k >= 0
    r_idx, c_idx, k = r_idx[keep], c_idx[keep], k[keep]
    keep = steps.en_rows[k, src_rows[r_idx]]
    r_idx, c_idx, k = r_idx[keep], c_idx[keep], k[keep]
    image = np.zeros((n_rows, n_cells), dtype=bool)
    touched = np.zeros(n_rows, dtype=bool)
    if len(k):
        pairs, inv = np.unique(r_idx * n_moves + k, return_inverse=True)
        rows = src_rows[pairs // n_moves]
        moves = pairs % n_moves
        cells = np.zeros((len(pairs), n_cells), dtype=bool)
        cells[inv.reshape(-1), c_idx] = True
        mu = st.multi(rows)
        for j, chen in enumerate(steps.chens):
            sa = cells & st.full_rows(chen, rows, mu) if chen is not None else cells
            d = sa.reshape((len(rows),) + shape_c)
            for ax, step in st.cell_axes:
                d = window_filter(d, 1 + ax, step, np.logical_or, False)
            t = steps.targets[moves, j, rows]
            ok = d.reshape(len(rows), -1) & st.full_rows(inv_b, t, st.multi(t))
            order = np.argsort(t, kind="stable")
            ts = t[order]
            starts = np.flatnonzero(np.r_[True, ts[1:] != ts[:-1]])
            image[ts[starts]] |= np.logical_or.reduceat(ok[order], starts, axis=0)
            touched[ts[starts]] = True
    hit = np.flatnonzero(touched).astype(np.intp)
    return hit, image[hit]


def _post(st: Structure, src_rows: np.ndarray, src: np.ndarray, active: np.ndarray,
          chosen2: np.ndarray, inv_b: np.ndarray, steps: MovesAtOnce | None = None
          ) -> tuple[np.ndarray, np.ndarray]:
    """Every successor of the states `src` (a block of the sorted rows `src_rows`) that are
    `active`, under the policy's chosen moves (only answers keeping `assume always`): the
    sorted rows touched and their (rows, cells) block."""
    if steps is not None and src.ndim == 2:
        return _post_all_moves(st, steps, src_rows, src, active, chosen2, inv_b)
    n_cells = src.shape[1] if src.ndim == 2 else st.layout.n_cells
    shape_c = st.layout.shape_c
    chunk = max(1, (1 << 23) // max(n_cells, 1))
    acc: dict[int, np.ndarray] = {}
    # A small game gathers the successors in one dense block (a row at a time through
    # `acc` costs a Python step per row); a large one only in the rows touched.
    dense = st.layout.n_rows * n_cells <= ANSWERS_ONCE_MAX
    touched = np.zeros(st.layout.n_rows if dense else 0, dtype=bool)
    image = np.zeros((st.layout.n_rows, n_cells) if dense else (0, n_cells), dtype=bool)
    for mv in st.moves:
        if any(a.tgt_r is None for a in mv.alts):
            raise _NoCompact()
        rows_all = src_rows[mv.en_rows[src_rows]]
        for lo in range(0, len(rows_all), chunk):
            rows = rows_all[lo:lo + chunk]
            pos = np.searchsorted(src_rows, rows)
            sel = src[pos] & active[rows] & (chosen2[rows] == mv.index)
            keep = sel.any(axis=1)
            if not keep.any():
                continue
            rows, sel = rows[keep], sel[keep]
            mu = st.multi(rows)
            for a in mv.alts:
                sa = sel & st.full_rows(a.chen, rows, mu) if a.chen is not None else sel
                d = sa.reshape((len(rows),) + shape_c)
                for ax, step in st.cell_axes:
                    d = window_filter(d, 1 + ax, step, np.logical_or, False)
                assert a.tgt_r is not None
                t = a.tgt_r[rows]
                ok = d.reshape(len(rows), -1) & st.full_rows(inv_b, t, st.multi(t))
                order = np.argsort(t, kind="stable")
                ts = t[order]
                starts = np.flatnonzero(np.r_[True, ts[1:] != ts[:-1]])
                merged = np.logical_or.reduceat(ok[order], starts, axis=0)
                if dense:  # ts[starts]: distinct rows
                    image[ts[starts]] |= merged
                    touched[ts[starts]] = True
                    continue
                for row, m in zip(ts[starts], merged):
                    r = int(row)
                    if r in acc:
                        acc[r] |= m
                    else:
                        acc[r] = m.copy()
    if dense:
        hit = np.flatnonzero(touched).astype(np.intp)
        return hit, image[hit]
    if not acc:
        return np.zeros(0, dtype=np.intp), np.zeros((0, n_cells), dtype=bool)
    keys = sorted(acc)
    return np.array(keys, dtype=np.intp), np.array([acc[k] for k in keys])


def _compact_region(st: Structure, rank2: np.ndarray, chosen2: np.ndarray,
                    case_data: list[_Case], key_comps: tuple[int, ...]
                    ) -> tuple[P.Tree, int] | None:
    """A region tree for a subset R of W that contains every initial state and is closed
    under the policy (every successor of a non-goal state of R under its decision is in R),
    learned with the states of W that plays from the initial states never visit as
    don't-cares; None when it does not apply (successor rows read agent cells)."""
    game = st.game
    n_rows, n_cells = rank2.shape
    active = (rank2 >= 1) & (rank2 != INF)
    inv_b = st.vec.boolean(game.env_invariant)
    steps = st.moves_at_once() if MOVES_AT_ONCE else None
    reach = np.zeros((n_rows, n_cells), dtype=bool)
    init_rows, init_b = initial_mask_rows(st)
    rows = np.asarray(init_rows, dtype=np.intp)
    block = np.zeros((0, n_cells), dtype=bool)
    if len(rows):
        mu = st.multi(rows)
        block = st.full_rows(init_b.mask, rows, mu) & st.full_rows(init_b.cells, rows, mu)
        if (block & (rank2[rows] == INF)).any():
            return None
        reach[rows] = block

    def closure(rows: np.ndarray, block: np.ndarray) -> None:
        """Add to `reach` every state plays from (rows, block) can visit."""
        while len(rows):
            t_rows, img = _post(st, rows, block, active, chosen2, inv_b, steps)
            new = img & ~reach[t_rows]
            if (new & (rank2[t_rows] == INF)).any():
                raise PolicyCheckError("a play of the policy leaves the winning region")
            keep = new.any(axis=1)
            rows, block = t_rows[keep], new[keep]
            reach[rows] |= block

    try:
        closure(rows, block)
        for _attempt in range(4):
            cases: list[tuple[tuple[int, ...], P.Tree]] = []
            member = np.zeros((n_rows, n_cells), dtype=bool)
            for case in case_data:
                rc = reach[case.rows]
                if not rc.any():
                    continue
                win = rank2[case.rows] != INF
                if np.array_equal(rc, win):
                    tree = _w_region(case, win, case.grouped(win))
                else:
                    tree = _learn(case, np.array([case.grouped(~win), case.grouped(rc)]), [0, 1])
                block = _membership(case, tree)
                if (block & ~win).any() or (rc & ~block).any():
                    raise PolicyCheckError(f"compact region tree is wrong in case {case.key}")
                member[case.rows] = block
                cases.append((case.key, tree))
                state = case.state(int(np.flatnonzero(block.reshape(-1))[0]))
                if not bool(P.evaluate(tree, state)):
                    raise PolicyCheckError(f"compact region tree misroutes in case {case.key}")
            # Closed under the policy? Otherwise grow `reach` by what escapes and relearn.
            m_rows = np.flatnonzero(member.any(axis=1))
            t_rows, img = _post(st, m_rows, member[m_rows], active, chosen2, inv_b, steps)
            escape = img & ~member[t_rows]
            if not escape.any():
                region = _switch(key_comps, cases, P.Leaf(0))
                for case_key, _tree in cases:  # the Switch dispatches to the checked subtrees
                    case = next(c for c in case_data if c.key == case_key)
                    flat = member[case.rows].reshape(-1)
                    state = case.state(int(np.flatnonzero(flat)[0]))
                    if P.evaluate(region, state) != 1:
                        raise PolicyCheckError(f"compact region switch misroutes {state}")
                return region, int(np.count_nonzero(member))
            if (escape & (rank2[t_rows] == INF)).any():
                raise PolicyCheckError("a play of the policy leaves the winning region")
            keep = escape.any(axis=1)
            e_rows, e_block = t_rows[keep], escape[keep] & ~reach[t_rows[keep]]
            reach[e_rows] |= e_block
            closure(e_rows, e_block)
    except _NoCompact:
        return None
    return None


def worst_ranks(st: Structure, rank2: np.ndarray) -> np.ndarray:
    """D2: at each state, the worst (largest) rank over the agents' cell moves, answers that
    break `assume always` counting 0."""
    n_rows, n_cells = rank2.shape
    inv_b = st.vec.boolean(st.game.env_invariant)
    D2 = np.empty((n_rows, n_cells), dtype=np.uint16)
    chunk = max(1, (1 << 22) // max(n_cells, 1))
    for lo in range(0, n_rows, chunk):
        rows = np.arange(lo, min(n_rows, lo + chunk))
        mu = st.multi(rows)
        block = np.where(st.full_rows(inv_b, rows, mu), rank2[rows], 0).astype(np.uint16)
        D2[rows] = st.dilate_rows(block)
    return D2


def extract_policy(game: Game, result: ExactResult, *, deadline: float | None = None,
                   progress: Callable[[str, int, int | None], None] | None = None,
                   compact_region: bool = True) -> P.Policy:
    """A compact policy winning from every state of W (see the module docstring); raises
    PolicyCheckError if its exhaustive check fails."""
    st = result.structure
    assert st is not None
    layout = st.layout
    rank2 = result.rank2
    n_rows, n_cells = layout.n_rows, layout.n_cells
    t0 = time.monotonic()
    D2 = worst_ranks(st, rank2)
    once = (GoodMoves(st, rank2, D2)
            if GOODS_ONCE and len(st.moves) * n_rows * n_cells <= ANSWERS_ONCE_MAX else None)
    key_comps, free_robot = switch_and_free(st)
    key_sizes = tuple(game.components[c].size for c in key_comps)
    n_cases = math.prod(key_sizes)
    decide_cases: list[tuple[tuple[int, ...], P.Tree]] = []
    region_cases: list[tuple[tuple[int, ...], P.Tree]] = []
    samples: list[tuple[tuple[int, ...], int | None, bool]] = []  # (state, decision, in W)
    checked = 0
    t_check = 0.0
    agent_vals: list[np.ndarray] | None = None
    compact_region = (compact_region and len(game.robot_moves) < 32000
                      and game.state_count <= COMPACT_MAX_STATES)
    chosen2 = np.full((n_rows, n_cells), -1, dtype=np.int16) if compact_region else None
    case_data: list[_Case] = []
    case: _Case | None = None
    for rho in range(n_cases):
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", "the exact engine ran past its deadline (policy extraction)")
        key = tuple(int(v) for v in np.unravel_index(rho, key_sizes)) if key_comps else ()
        case = _Case(st, key_comps, free_robot, key, like=case)
        rk = rank2[case.rows]
        win = rk != INF
        if not win.any():
            continue
        goods2, labels = _goods_for_case(st, case, rank2, D2, once)
        goods_g = np.array([case.grouped(goods2[j]) for j in range(len(labels))]) if labels else None
        win_g = case.grouped(win)
        decide_sub = _learn(case, goods_g, labels) if goods_g is not None else None
        # The region: W itself here, or (compact_region) a closed subset learned below.
        region_sub = None if compact_region else _w_region(case, win, win_g)
        if decide_sub is not None:
            decide_cases.append((case.key, decide_sub))
        if region_sub is not None:
            region_cases.append((case.key, region_sub))

        # The exhaustive check of this case, with an evaluator independent of the learner.
        tc = time.monotonic()
        flat_rank = rk.reshape(-1)
        flat_win = win.reshape(-1)
        relevant = flat_win & (flat_rank >= 1)
        rel_g = case.grouped(relevant.reshape(rk.shape))
        region_boxes = _leaf_boxes(region_sub, case) if region_sub is not None else []
        decide_boxes = _leaf_boxes(decide_sub, case) if decide_sub is not None else []
        if region_boxes is None or decide_boxes is None:  # a Table: evaluate state by state
            if agent_vals is None:
                agent_vals = case.agent_values()
            _check_by_states(case, region_sub, decide_sub, labels, goods2, flat_win, relevant,
                             case.with_robot(agent_vals))
        else:
            for value, box in region_boxes:
                part = win_g[np.ix_(*box)] if box else win_g
                if not (part.all() if value else not part.any()):
                    raise PolicyCheckError(f"region tree differs from W in robot case {case.key}")
            for value, box in decide_boxes:
                part = rel_g[np.ix_(*box)] if box else rel_g
                if not part.any():
                    continue
                if value not in labels:
                    raise PolicyCheckError(f"decide tree picks {value}, never a good move, in "
                                           f"robot case {case.key}")
                assert goods_g is not None
                good = goods_g[labels.index(value)]
                if (part & ~(good[np.ix_(*box)] if box else good)).any():
                    raise PolicyCheckError(f"decide tree picks a move that does not decrease the "
                                           f"rank in robot case {case.key}")
        if relevant.any():
            assert decide_sub is not None
            checked += int(np.count_nonzero(relevant))
            state = case.state(int(np.flatnonzero(relevant)[0]))
            samples.append((state, P.evaluate(decide_sub, state), True))
            if chosen2 is not None:
                chosen2[case.rows] = _decisions(case, decide_sub, agent_vals)
        if chosen2 is not None:
            case_data.append(case)
        outside = np.flatnonzero(~flat_win)
        if len(outside):
            samples.append((case.state(int(outside[0])), None, False))
        t_check += time.monotonic() - tc
        if progress is not None:
            progress("extract", rho + 1, n_cases)
    decide = _switch(key_comps, decide_cases, P.Leaf(0))
    region_states = result.winning_count
    region_kind = "W"
    compact = (_compact_region(st, rank2, chosen2, case_data, key_comps)
               if chosen2 is not None else None)
    if compact is not None:
        region, region_states = compact
        region_kind = "closed subset of W"
    else:
        if chosen2 is not None:  # the closed subset does not apply: W, learned and checked now
            for case in case_data:
                win = rank2[case.rows] != INF
                sub = _w_region(case, win, case.grouped(win))
                if not np.array_equal(_membership(case, sub), win):
                    raise PolicyCheckError(f"region tree differs from W in robot case {case.key}")
                region_cases.append((case.key, sub))
        region = _switch(key_comps, region_cases, P.Leaf(0))
    # The Switch dispatches each robot case to the subtree checked above (reference evaluator).
    for state, move, in_w in samples:
        if region_kind == "W" and P.evaluate(region, state) != int(in_w):
            raise PolicyCheckError(f"region switch misroutes state {state}")
        if move is not None and P.evaluate(decide, state) != move:
            raise PolicyCheckError(f"decide switch misroutes state {state}")
    stats: dict[str, object] = {
        "learn_s": time.monotonic() - t0 - t_check,
        "check_s": t_check,
        "decide_size": P.tree_size(decide),
        "region_size_nodes": P.tree_size(region),
        "checked_states": checked,
        "region": region_kind,
    }
    return P.Policy(decide, region, "exact", region_states, stats)


def learn_trees(st: Structure, choices: list[tuple[int, np.ndarray]], region2: np.ndarray
                ) -> tuple[P.Tree, P.Tree]:
    """(decide, region) trees from sets: `choices` are (move index, (rows, cells) mask of
    the states where that move may be played), `region2` the states the region tree holds
    on. The decide tree picks an allowed move in every region state that has one; the
    region tree is exactly `region2`. Both are checked state by state with `evaluate_many`
    (PolicyCheckError otherwise). The same Switch and learner as `extract_policy`; used
    for the memory modes of GR(1) policies (`tmpdsl.synth.exact.gr1_policy`)."""
    game = st.game
    key_comps, free_robot = switch_and_free(st)
    key_sizes = tuple(game.components[c].size for c in key_comps)
    decide_cases: list[tuple[tuple[int, ...], P.Tree]] = []
    region_cases: list[tuple[tuple[int, ...], P.Tree]] = []
    for rho in range(math.prod(key_sizes)):
        key = tuple(int(v) for v in np.unravel_index(rho, key_sizes)) if key_comps else ()
        case = _Case(st, key_comps, free_robot, key)
        win = region2[case.rows]
        if not win.any():
            continue
        labels = [m for m, allowed in choices if (allowed[case.rows] & win).any()]
        goods2 = np.array([allowed[case.rows] & win for m, allowed in choices if m in labels])
        vals = case.with_robot(case.agent_values())
        region_sub = _w_region(case, win, case.grouped(win))
        if not np.array_equal(evaluate_many(region_sub, vals).reshape(win.shape) != 0, win):
            raise PolicyCheckError(f"region tree differs from the region in robot case {key}")
        region_cases.append((key, region_sub))
        if not labels:
            continue
        decide_sub = _learn(case, np.array([case.grouped(g) for g in goods2]), labels)
        chosen = evaluate_many(decide_sub, vals).reshape(win.shape)
        ok = np.zeros(win.shape, dtype=bool)
        for j, m in enumerate(labels):
            ok |= (chosen == m) & goods2[j]
        if not np.array_equal(ok, goods2.any(axis=0)):
            raise PolicyCheckError(f"decide tree picks a move not allowed in robot case {key}")
        decide_cases.append((key, decide_sub))
    decide = _switch(key_comps, decide_cases, P.Leaf(0))
    region = _switch(key_comps, region_cases, P.Leaf(0))
    for key, _ in region_cases:  # the Switch routes each case to its checked subtree
        state = [0] * len(game.components)
        for c, v in zip(key_comps, key):
            state[c] = v
        if P.evaluate(region, tuple(state)) != P.evaluate(dict(region_cases)[key], tuple(state)):
            raise PolicyCheckError(f"region switch misroutes robot case {key}")
    return decide, region


def _switch(comps: tuple[int, ...], cases: list[tuple[tuple[int, ...], P.Tree]],
            default: P.Tree) -> P.Tree:
    if not comps:
        return cases[0][1] if cases else default
    return P.Switch(comps, tuple(sorted(cases, key=lambda kv: kv[0])), default)


__all__ = ["PolicyCheckError", "evaluate_many", "extract_policy", "learn_trees"]
