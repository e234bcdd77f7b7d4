"""The exact engine: a complete, vectorized solver of the game (`--engine exact`).

`solve(game)` computes the robot's attractor to safe goal states over the whole state space
with numpy boolean arrays, exploiting the game's structure:

- the state array is laid out as (R, C): R = the robot's components, the outline and the
  agents' variables ("rows"); C = the agents' grid cells. A round's environment answer moves
  each member's cell within a (2·step+1)² box clipped to its grid, so the universal
  quantifier over cell moves is a separable min-filter (erosion) along each cell axis of a
  row, computed in place with shifted views (a doubling scheme for wide windows);
- agents' actions are a finite product of per-member choices (an enabled action, or none
  when no action is enabled), each mapping a row to a row;
- a robot move maps each row to one row (a gather of whole rows, the common case), or, when
  its effects read agent cells, to a row per cell (a 2-D gather); guards are masks that may
  read any component (`tmpdsl.game.vectorize`).

Attractor: W₀ = safe ∧ goal; W_{k+1} = W_k ∪ (safe ∧ ∃ enabled m ∀ env answers: succ ∈ W_k),
where an answer that breaks `assume always` is impossible (E = erode(W ∨ ¬invariant)).
Only rows whose successor rows changed in the last round are recomputed. The round in which
a state entered W is its rank (uint16). Results agree exactly with
`tmpdsl.game.semantics.solve_explicit` (tests cross-check winning sets and ranks).

Policy extraction (`tmpdsl.synth.exact.extract`) and explanations of unrealizable specs
(`explain`) build on the ranks.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tmpdsl.game.game import Game, State
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.synth.policy import Policy

INF = np.uint16(0xFFFF)  # rank of a state outside the winning region
Progress = Callable[[str, int, int | None], None]


class LimitExceeded(Exception):
    """The deadline passed or the memory needed exceeds the budget (CLI exit status 4)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind  # "time" or "memory"


# ---------------------------------------------------------------- layout


@dataclass
class Layout:
    """The engine's axis order: rows R (robot components, outline, agent variables), then
    cells C (each moving member's col, row)."""

    game: Game
    r_comps: tuple[int, ...]
    c_comps: tuple[int, ...]

    @classmethod
    def of(cls, game: Game) -> Layout:
        cells: set[int] = set()
        for mem in game.members:
            if mem.col is not None and mem.row is not None:
                cells.update((mem.col, mem.row))
        robot = [i for i, c in enumerate(game.components) if c.owner != "agent"]
        agent_vars = [i for i, c in enumerate(game.components) if c.owner == "agent" and i not in cells]
        c_comps = [i for i in range(len(game.components)) if i in cells]
        return cls(game, tuple(robot + agent_vars), tuple(c_comps))

    @property
    def perm(self) -> tuple[int, ...]:
        return self.r_comps + self.c_comps

    @property
    def axis_of(self) -> list[int]:
        out = [0] * len(self.perm)
        for axis, comp in enumerate(self.perm):
            out[comp] = axis
        return out

    @property
    def shape_r(self) -> tuple[int, ...]:
        return tuple(self.game.components[c].size for c in self.r_comps)

    @property
    def shape_c(self) -> tuple[int, ...]:
        return tuple(self.game.components[c].size for c in self.c_comps)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.shape_r + self.shape_c

    @property
    def n_rows(self) -> int:
        return math.prod(self.shape_r)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape_c)

    @property
    def robot_comps(self) -> tuple[int, ...]:
        """Robot and outline components (the prefix of R)."""
        return tuple(c for c in self.r_comps if self.game.components[c].owner != "agent")

    @property
    def n_agent_rows(self) -> int:
        """Rows per robot part (the agent-variable combinations)."""
        return self.n_rows // math.prod(self.game.components[c].size for c in self.robot_comps)

    def to_game_order(self, arr2: np.ndarray) -> np.ndarray:
        """A (rows, cells) array as a view with one axis per component in game order."""
        return arr2.reshape(self.shape).transpose(self.axis_of)

    def flat_of(self, state: State) -> tuple[int, int]:
        """(row, cell) of a game state."""
        r = int(np.ravel_multi_index([state[c] for c in self.r_comps], self.shape_r)) if self.r_comps else 0
        c = int(np.ravel_multi_index([state[c] for c in self.c_comps], self.shape_c)) if self.c_comps else 0
        return r, c

    def state_of(self, row: int, cell: int) -> State:
        out = [0] * len(self.perm)
        for comp, v in zip(self.r_comps, np.unravel_index(row, self.shape_r) if self.r_comps else ()):
            out[comp] = int(v)
        for comp, v in zip(self.c_comps, np.unravel_index(cell, self.shape_c) if self.c_comps else ()):
            out[comp] = int(v)
        return tuple(out)


# ---------------------------------------------------------------- min/max filters


def _sl(ndim: int, axis: int, start: int | None, stop: int | None) -> tuple[slice, ...]:
    idx = [slice(None)] * ndim
    idx[axis] = slice(start, stop)
    return tuple(idx)


def window_filter(a: np.ndarray, axis: int, s: int, op: np.ufunc, identity: object) -> np.ndarray:
    """out[i] = op over a[j] for |j - i| <= s along `axis`, clipped at the edges (a new
    array). `op` is np.logical_and (erosion of bools) or np.maximum (dilation of ranks)."""
    n = a.shape[axis]
    nd = a.ndim
    if s <= 0 or n == 1:
        return a.copy()
    if s >= n - 1:  # the window always covers the whole axis
        red = op.reduce(a, axis=axis, keepdims=True)
        return np.broadcast_to(red, a.shape).copy()
    if s <= 2:
        out = a.copy()
        for d in range(1, s + 1):
            lo, hi = out[_sl(nd, axis, None, -d)], out[_sl(nd, axis, d, None)]
            op(lo, a[_sl(nd, axis, d, None)], out=lo)
            op(hi, a[_sl(nd, axis, None, -d)], out=hi)
        return out
    # Doubling without padding: F[j] = op a[j .. min(j + s, n - 1)] (windows of s + 1,
    # clipped at the end), built from power-of-two windows; then
    # out[i] = F[max(0, i - s)] op F[min(i, n - 1 - s)], which covers exactly
    # [max(0, i - s), min(n - 1, i + s)] (both halves lie inside it and overlap or touch).
    F = a.copy()
    T = np.empty_like(a)  # ping-pong buffer: in-place shifted ops would copy their input

    def shift_op(F: np.ndarray, T: np.ndarray, k: int) -> None:
        op(F[_sl(nd, axis, 0, n - k)], F[_sl(nd, axis, k, n)], out=T[_sl(nd, axis, 0, n - k)])
        T[_sl(nd, axis, n - k, n)] = F[_sl(nd, axis, n - k, n)]

    length = 1
    while 2 * length <= s + 1:
        shift_op(F, T, length)
        F, T = T, F
        length *= 2
    d = s + 1 - length
    if d:
        shift_op(F, T, d)
        F, T = T, F
    del T
    out = np.empty_like(a)
    out[_sl(nd, axis, 0, n - s)] = F[_sl(nd, axis, 0, n - s)]
    out[_sl(nd, axis, n - s, n)] = F[_sl(nd, axis, n - 1 - s, n - s)]
    head = out[_sl(nd, axis, s, n)]
    op(head, F[_sl(nd, axis, 0, n - s)], out=head)
    tail = out[_sl(nd, axis, 0, s)]
    op(tail, F[_sl(nd, axis, 0, 1)], out=tail)
    return out


# ---------------------------------------------------------------- the transition structure


@dataclass
class _Alt:
    """One environment action choice for one robot move: where it is possible (`chen`,
    None = everywhere) and the successor row (`tgt_r`, per row) or per state (`tgt`)."""

    chen: np.ndarray | None
    tgt_r: np.ndarray | None
    tgt: np.ndarray | None


@dataclass
class _Move:
    index: int
    en: np.ndarray  # broadcastable bool: enabled (guard, effects in range, edge, outline)
    en_rows: np.ndarray  # (n_rows,) bool: rows where the move may be enabled
    alts: list[_Alt]
    en_cells: bool = True  # whether enabledness depends on the cells (else per row)


class Structure:
    """The game's transition structure in the engine's layout (shared by solve, extraction
    and verification)."""

    def __init__(self, game: Game, layout: Layout):
        self.game = game
        self.layout = layout
        self.vec = Vectorizer(game, layout.axis_of)
        vec = self.vec
        self.nr_axes = len(layout.r_comps)
        self.nc_axes = len(layout.c_comps)
        shape_r = layout.shape_r
        strides = [math.prod(shape_r[j + 1:]) for j in range(len(shape_r))]
        self.r_stride = {comp: strides[j] for j, comp in enumerate(layout.r_comps)}
        self.cell_axes: list[tuple[int, int]] = []  # (axis within C, step)
        for mem in game.members:
            if mem.col is not None and mem.row is not None:
                for comp in (mem.col, mem.row):
                    self.cell_axes.append((layout.c_comps.index(comp), mem.step))

        # Agent choices: per member the options (mask or None, writes).
        member_options: list[list[tuple[np.ndarray | None, dict[int, np.ndarray]]]] = []
        for mem in game.members:
            if not mem.actions:
                member_options.append([(None, {})])
                continue
            opts: list[tuple[np.ndarray | None, dict[int, np.ndarray]]] = []
            any_enabled: np.ndarray | None = None
            for act in mem.actions:
                mask = vec.boolean(act.guard)
                writes: dict[int, np.ndarray] = {}
                for comp, expr in act.effects:
                    idx, ok = vec.effect(comp, expr)
                    mask = mask & ok
                    writes[comp] = idx
                any_enabled = mask if any_enabled is None else (any_enabled | mask)
                if mask.any():
                    opts.append((mask, writes))
            assert any_enabled is not None
            none_mask = ~any_enabled
            if none_mask.any():
                opts.append((none_mask, {}))
            member_options.append(opts)
        combos: list[tuple[np.ndarray | None, dict[int, np.ndarray]]] = []
        for choice in itertools.product(*member_options):
            chen: np.ndarray | None = None
            writes = {}
            for opt_mask, w in choice:
                if opt_mask is not None:
                    chen = opt_mask if chen is None else (chen & opt_mask)
                writes.update(w)
            if chen is not None and not chen.any():
                continue
            combos.append((chen, writes))
        self.combos = combos

        outline = game.outline
        self.moves: list[_Move] = []
        at = game.at
        for mi, mv in enumerate(game.robot_moves):
            en = vec.boolean(mv.guard)
            writes = {}
            if mv.target_place is not None:
                here = np.arange(game.components[at].size)
                edge_ok = (here == mv.target_place) | vec._adj[here, mv.target_place]
                en = en & vec.along(at, edge_ok)
            for comp, expr in mv.effects:
                idx, ok = vec.effect(comp, expr)
                en = en & ok
                writes[comp] = idx
            if outline is not None:
                q = outline.component
                size = game.components[q].size
                allowed = np.array([(qq, mi) in outline.delta for qq in range(size)])
                nxt = np.array([outline.delta.get((qq, mi), 0) for qq in range(size)], dtype=np.int64)
                en = en & vec.along(q, allowed)
                writes[q] = vec.along(q, nxt)
            if not en.any():
                continue
            red = en
            for ax in range(self.nr_axes, self.nr_axes + self.nc_axes):
                if red.shape[ax] > 1:
                    red = np.asarray(red.any(axis=ax, keepdims=True))
            en_rows = np.broadcast_to(red.reshape(red.shape[: self.nr_axes]), shape_r).reshape(-1)
            alts = []
            for chen, cw in combos:
                allw = dict(writes)
                allw.update(cw)
                alts.append(self._alt(chen, allw))
            en_cells = any(en.shape[ax] > 1 for ax in range(self.nr_axes, self.nr_axes + self.nc_axes))
            self.moves.append(_Move(mi, en, en_rows.copy(), alts, en_cells))

    def _alt(self, chen: np.ndarray | None, writes: dict[int, np.ndarray]) -> _Alt:
        layout = self.layout
        tgt: np.ndarray = np.zeros((1,) * (self.nr_axes + self.nc_axes), dtype=np.int64)
        for comp in layout.r_comps:
            val = writes.get(comp)
            if val is None:
                val = self.vec.index(comp)
            tgt = tgt + val * self.r_stride[comp]
        for comp in writes:
            if comp in layout.c_comps:
                raise ValueError("an effect writes an agent's cell")
        if all(tgt.shape[ax] == 1 for ax in range(self.nr_axes, self.nr_axes + self.nc_axes)):
            sub = tgt[(slice(None),) * self.nr_axes + (0,) * self.nc_axes]
            tgt_r = np.broadcast_to(sub, layout.shape_r).reshape(-1).copy()
            return _Alt(chen, tgt_r, None)
        return _Alt(chen, None, tgt)

    # ------------------------------------------------------------ row access

    def rows_of(self, arr: np.ndarray, rows: np.ndarray, multi: tuple[np.ndarray, ...]) -> np.ndarray:
        """A broadcastable array restricted to `rows`: shape (len(rows), *C part of arr)."""
        zeros = np.zeros(len(rows), dtype=np.intp)
        idx = tuple(multi[j] if arr.shape[j] > 1 else zeros for j in range(self.nr_axes))
        return arr[idx]

    def full_rows(self, arr: np.ndarray, rows: np.ndarray, multi: tuple[np.ndarray, ...]) -> np.ndarray:
        """Like rows_of, broadcast and reshaped to (len(rows), n_cells) (a new array)."""
        sub = self.rows_of(arr, rows, multi)
        return np.broadcast_to(sub, (len(rows),) + self.layout.shape_c).reshape(len(rows), -1).copy()

    def multi(self, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        if self.nr_axes == 0:
            return ()
        return tuple(np.asarray(x, dtype=np.intp) for x in np.unravel_index(rows, self.layout.shape_r))

    def gather(self, table2: np.ndarray, alt: _Alt, rows: np.ndarray,
               multi: tuple[np.ndarray, ...]) -> np.ndarray:
        """table2 (n_rows, n_cells) read at the successor row of `alt` for each state of
        `rows`: shape (len(rows), n_cells), a new array."""
        if alt.tgt_r is not None:
            return table2[alt.tgt_r[rows]]
        shape_c = self.layout.shape_c
        assert alt.tgt is not None
        t = self.rows_of(alt.tgt, rows, multi)  # (len, *C part)
        cidx = []
        for j, size in enumerate(shape_c):
            shp = [1] * (1 + len(shape_c))
            shp[1 + j] = size
            cidx.append(np.arange(size).reshape(shp))
        nd = table2.reshape((table2.shape[0],) + shape_c)
        return nd[(t,) + tuple(cidx)].reshape(len(rows), -1)

    def erode_rows(self, block: np.ndarray) -> np.ndarray:
        """block (k, n_cells) bool -> ∀ cell moves (k, n_cells)."""
        out = block.reshape((block.shape[0],) + self.layout.shape_c)
        for ax, step in self.cell_axes:
            out = window_filter(out, 1 + ax, step, np.logical_and, True)
        return out.reshape(block.shape[0], -1)

    def dilate_rows(self, block: np.ndarray) -> np.ndarray:
        """block (k, n_cells) of ranks -> max over cell moves."""
        out = block.reshape((block.shape[0],) + self.layout.shape_c)
        for ax, step in self.cell_axes:
            out = window_filter(out, 1 + ax, step, np.maximum, 0)
        return out.reshape(block.shape[0], -1)


# ---------------------------------------------------------------- results


@dataclass
class ExactResult:
    realizable: bool
    policy: Policy | None
    winning_count: int
    initial_count: int
    losing_initial: State | None  # the least safe losing initial state (else the least one)
    iterations: int
    stats: dict[str, object]
    layout: Layout = field(repr=False)
    rank2: np.ndarray = field(repr=False)  # (rows, cells) uint16, INF outside W
    structure: Structure | None = field(default=None, repr=False)

    def rank(self, state: State) -> int | None:
        """The rank of a state (0 = safe goal), None outside the winning region."""
        r, c = self.layout.flat_of(state)
        v = int(self.rank2[r, c])
        return None if v == int(INF) else v

    def rank_array(self) -> np.ndarray:
        """Ranks with one axis per component in game order (a view; INF = 65535 outside W)."""
        return self.layout.to_game_order(self.rank2)

    def winning(self) -> np.ndarray:
        """The winning region as a bool array in game order (a new array)."""
        return self.rank_array() != INF


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 << 30


def estimate_bytes(game: Game) -> int:
    """Peak memory of `solve` (arrays of the state space plus working chunks): 9 bytes per
    state, plus 8 for the closed-subset region of games up to COMPACT_MAX_STATES."""
    from tmpdsl.synth.exact.extract import COMPACT_MAX_STATES

    states = game.state_count
    per_state = 9 + (8 if states <= COMPACT_MAX_STATES else 0)
    return per_state * states + (64 << 20)


def _chunk_rows(n_cells: int, target: int = 1 << 23) -> int:
    return max(1, target // max(n_cells, 1))


@dataclass
class _RowMask:
    """A broadcastable mask and a cells-only mask, conjoined when rows are read."""

    mask: np.ndarray
    cells: np.ndarray


def _initial_mask_rows(st: Structure) -> tuple[np.ndarray, _RowMask]:
    """(rows that hold initial states, a broadcastable mask of the initial states)."""
    game, vec = st.game, st.vec
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    r_mask = np.ones((1,) * (st.nr_axes + st.nc_axes), dtype=bool)
    c_mask = np.ones((1,) * (st.nr_axes + st.nc_axes), dtype=bool)
    for i, comp in enumerate(game.components):
        ok = np.zeros(comp.size, dtype=bool)
        if i in fixed:
            ok[fixed[i]] = True
        elif i in allowed:
            ok[list(allowed[i])] = True
        else:
            ok[0] = True
        if i in st.layout.c_comps:
            c_mask = c_mask & vec.along(i, ok)
        else:
            r_mask = r_mask & vec.along(i, ok)
    rows = np.flatnonzero(np.broadcast_to(r_mask.reshape(r_mask.shape[: st.nr_axes]),
                                          st.layout.shape_r).reshape(-1))
    mask = vec.boolean(game.initially) & vec.boolean(game.env_invariant)
    # Restricted to the initial rows (the R part is checked by the row choice) and cells.
    mask = _RowMask(mask, c_mask)
    return rows, mask


def _attractor(st: Structure, safe2: np.ndarray, W2: np.ndarray, rank2: np.ndarray,
               E2: np.ndarray, open_rows: np.ndarray, inv_b: np.ndarray, chunk: int,
               check_time: Callable[[], None], progress: Progress | None,
               chosen2: np.ndarray | None = None, move_rows: dict[int, np.ndarray] | None = None
               ) -> int:
    """The attractor fixpoint, in place on W2/rank2/E2/open_rows; returns the last round + 1.
    With `chosen2` (the move a policy plays in each state, -1 for none) only that move is
    considered in each state: the states from which the policy itself wins."""
    n_rows, n_cells = W2.shape
    cand2 = np.zeros((n_rows, n_cells), dtype=bool)
    dirty = np.ones(n_rows, dtype=bool)
    k = 0
    while True:
        check_time()
        k += 1
        if k >= int(INF):
            raise LimitExceeded("memory", "more than 65534 rounds: ranks do not fit 16 bits")
        touched = np.zeros(n_rows, dtype=bool)
        for mv in st.moves:
            base = mv.en_rows & open_rows
            if move_rows is not None:
                base &= move_rows.get(mv.index, np.zeros(n_rows, dtype=bool))
            if all(a.tgt_r is not None for a in mv.alts):
                hit = np.zeros(n_rows, dtype=bool)
                for a in mv.alts:
                    hit |= dirty[a.tgt_r]  # type: ignore[index]
                base &= hit
            rows_all = np.flatnonzero(base)
            for lo in range(0, len(rows_all), chunk):
                rows = rows_all[lo:lo + chunk]
                mu = st.multi(rows)
                q: np.ndarray | None = None
                if mv.en_cells:  # else: within its rows the move is enabled everywhere
                    q = st.full_rows(mv.en, rows, mu)
                if chosen2 is not None:
                    pick = chosen2[rows] == mv.index
                    q = pick if q is None else (q & pick)
                for a in mv.alts:
                    g = st.gather(E2, a, rows, mu)
                    if a.chen is not None:
                        g |= ~st.full_rows(a.chen, rows, mu)
                    if q is None:
                        q = g
                    else:
                        q &= g
                if q is None:  # no environment choice at all (cannot happen: one alt always)
                    continue
                cand2[rows] |= q
                touched[rows] = True
        changed_list = []
        for run_lo, run_hi in _runs(np.flatnonzero(touched)):
            for lo in range(run_lo, run_hi, chunk):
                hi = min(run_hi, lo + chunk)
                c = cand2[lo:hi]
                np.logical_and(c, safe2[lo:hi], out=c)
                np.greater(c, W2[lo:hi], out=c)  # c & ~W
                rows_new = np.flatnonzero(c.any(axis=1))
                if len(rows_new):
                    np.logical_or(W2[lo:hi], c, out=W2[lo:hi])
                    rank2[lo:hi][c] = k
                    changed_list.append(rows_new + lo)
                c[...] = False
        if not changed_list:
            break
        changed = np.concatenate(changed_list)
        dirty[:] = False
        dirty[changed] = True
        for lo in range(0, len(changed), chunk):
            rows = changed[lo:lo + chunk]
            mu = st.multi(rows)
            E2[rows] = st.erode_rows(_or_not(st, W2[rows], inv_b, rows, mu))
            open_rows[rows] = (safe2[rows] > W2[rows]).any(axis=1)
        if progress is not None:
            progress("solve", k, None)
    return k


def _or_not(st: Structure, block: np.ndarray, inv_b: np.ndarray, rows: np.ndarray,
            mu: tuple[np.ndarray, ...]) -> np.ndarray:
    """block | ~invariant on `rows` (block itself, uncopied, when the invariant is TRUE)."""
    if inv_b.size == 1 and bool(inv_b.reshape(-1)[0]):
        return block
    return block | ~st.full_rows(inv_b, rows, mu)


def _runs(idx: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of consecutive values in a sorted index array."""
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks] + 1, idx[-1] + 1]
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def solve(game: Game, *, deadline: float | None = None, progress: Progress | None = None,
          memory_budget: int | None = None, extract: bool = True) -> ExactResult:
    """Solve the game exactly. `deadline` is a `time.monotonic()` value; past it (or when
    the arrays would not fit `memory_budget` bytes, default 80% of the available memory)
    LimitExceeded is raised. With `extract`, a compact verified policy is built when the
    spec is realizable."""
    t_start = time.monotonic()
    cpu_start = time.process_time()
    stats: dict[str, object] = {"states": game.state_count}
    budget = memory_budget if memory_budget is not None else int(0.8 * _available_memory())
    need = estimate_bytes(game)
    stats["estimated_bytes"] = need
    if need > budget:
        raise LimitExceeded("memory", f"the exact engine needs about {need / 2**30:.1f} GiB for "
                            f"{game.state_count:,} states; the budget is {budget / 2**30:.1f} GiB")

    def check_time() -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", "the exact engine ran past its deadline")

    layout = Layout.of(game)
    st = Structure(game, layout)
    vec = st.vec
    n_rows, n_cells = layout.n_rows, layout.n_cells
    chunk = _chunk_rows(n_cells)
    all_rows = np.arange(n_rows)

    safe_b = vec.boolean(game.safety)
    goal_b = vec.boolean(game.goal)
    inv_b = vec.boolean(game.env_invariant)
    safe2 = np.empty((n_rows, n_cells), dtype=bool)
    W2 = np.empty((n_rows, n_cells), dtype=bool)
    E2 = np.empty((n_rows, n_cells), dtype=bool)
    rank2 = np.empty((n_rows, n_cells), dtype=np.uint16)
    open_rows = np.zeros(n_rows, dtype=bool)
    for lo in range(0, n_rows, chunk):
        hi = min(n_rows, lo + chunk)
        rows = all_rows[lo:hi]
        mu = st.multi(rows)
        safe2[lo:hi] = st.full_rows(safe_b, rows, mu)
        np.logical_and(safe2[lo:hi], st.full_rows(goal_b, rows, mu), out=W2[lo:hi])
        g = _or_not(st, W2[lo:hi], inv_b, rows, mu)
        if g.any():
            E2[lo:hi] = st.erode_rows(g)
        else:  # nothing to erode: no state of these rows is won yet
            E2[lo:hi] = False
        rank2[lo:hi] = INF
        np.copyto(rank2[lo:hi], 0, where=W2[lo:hi])
        open_rows[lo:hi] = (safe2[lo:hi] > W2[lo:hi]).any(axis=1)
    stats["setup_s"] = time.monotonic() - t_start
    check_time()

    t_solve = time.monotonic()
    k = _attractor(st, safe2, W2, rank2, E2, open_rows, inv_b, chunk, check_time, progress)
    iterations = k - 1
    del E2
    stats["solve_s"] = time.monotonic() - t_solve
    stats["iterations"] = iterations
    winning_count = int(np.count_nonzero(W2))

    # Initial states.
    init_rows, init_b = _initial_mask_rows(st)
    initial_count = 0
    losing: State | None = None
    losing_key: tuple[bool, State] = (True, ())
    for lo in range(0, len(init_rows), chunk):
        rows = init_rows[lo:lo + chunk]
        mu = st.multi(rows)
        init2 = st.full_rows(init_b.mask, rows, mu) & st.full_rows(init_b.cells, rows, mu)
        initial_count += int(np.count_nonzero(init2))
        bad = init2 & ~W2[rows]
        if bad.any():
            # Prefer a safe losing state: its explanation shows how the environment wins.
            safe_bad = bad & safe2[rows]
            pick = safe_bad if safe_bad.any() else bad
            rr, cc = np.nonzero(pick)
            for r, c in zip(rr, cc):
                s = layout.state_of(int(rows[r]), int(c))
                key = (not bool(safe_bad.any()), s)
                if losing is None or key < losing_key:
                    losing, losing_key = s, key
    del W2, safe2
    realizable = losing is None
    stats["winning"] = winning_count
    stats["initial"] = initial_count
    result = ExactResult(realizable, None, winning_count, initial_count, losing, iterations,
                         stats, layout, rank2, st)
    if realizable and extract:
        from tmpdsl.synth.exact.extract import extract_policy

        t_ex = time.monotonic()
        result.policy = extract_policy(game, result, deadline=deadline, progress=progress)
        stats["extract_s"] = time.monotonic() - t_ex
    stats["total_s"] = time.monotonic() - t_start
    stats["cpu_s"] = time.process_time() - cpu_start
    return result


__all__ = [
    "INF",
    "ExactResult",
    "Layout",
    "LimitExceeded",
    "Structure",
    "estimate_bytes",
    "solve",
    "window_filter",
]


# ---------------------------------------------------------------- explanations


def _fmt_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return "(" + ", ".join(str(x) for x in v) + ")"
    return str(v)


def describe_state(game: Game, state: State) -> str:
    """A state in the spec's names: `at=dock, holding=false, chef[0]=(3, 4)`."""
    return ", ".join(f"{k}={_fmt_value(v)}" for k, v in game.state_mapping(state).items()
                     if k != "outline")


def _env_answer(game: Game, before: State, after: State) -> str:
    a, b = game.state_mapping(before), game.state_mapping(after)
    parts = []
    for mem in game.members:
        for key in [mem.name] + [game.components[c].name for c in mem.vars]:
            if key in b and a.get(key) != b[key]:
                parts.append(f"{key} -> {_fmt_value(b[key])}")
            elif key == mem.name and key in b:
                parts.append(f"{key} stays at {_fmt_value(b[key])}")
    return ", ".join(parts) if parts else "the environment does nothing"


def _broken(game: Game, state: State) -> list[str]:
    from tmpdsl.game import semantics as sem

    names = []
    for req in game.requires:
        try:
            if not sem.holds(game, req.body, state):
                names.append(req.name)
        except sem.EvalError:
            continue
    if not names and not sem.is_safe(game, state):
        names.append("a requirement")
    return names


def explain(game: Game, result: ExactResult, rounds: int = 4, max_moves: int = 6,
            scan_limit: int = 20000) -> list[str]:
    """Why the spec is unrealizable: from `result.losing_initial`, a few rounds of the
    environment's winning strategy (whatever the robot does, an answer that keeps it outside
    the winning region or breaks a requirement), in the spec's names. [] if realizable."""
    from tmpdsl.game import semantics as sem

    state = result.losing_initial
    if state is None:
        return []
    lines = [(f"from the initial state {describe_state(game, state)} the environment can prevent "
             f"'{game.goal_name}' whatever the robot does:")]
    visited: set[State] = set()
    for rnd in range(1, rounds + 1):
        broken = _broken(game, state)
        if broken:
            lines.append(f"  round {rnd}: {describe_state(game, state)} breaks "
                         + ", ".join(f"'{n}'" for n in broken))
            return lines
        moves = sem.enabled_moves(game, state)
        if not moves:
            lines.append(f"  round {rnd}: in {describe_state(game, state)} no robot action is "
                         f"enabled and '{game.goal_name}' does not hold")
            return lines
        lines.append(f"  round {rnd}: in {describe_state(game, state)}")
        answers: list[tuple[int, State, bool, bool]] = []
        for mi in moves:
            half = sem.robot_step(game, state, mi)
            if half is None:
                continue
            first_losing: State | None = None
            first_unsafe: State | None = None
            every = True  # every answer seen loses
            for n_seen, t in enumerate(sem.env_successors(game, state, half)):
                if result.rank(t) is None:
                    if first_losing is None:
                        first_losing = t
                    if not sem.is_safe(game, t):
                        first_unsafe = t
                        break
                else:
                    every = False
                if n_seen >= scan_limit:  # huge answer sets: stop at a losing answer
                    every = False
                    if first_losing is not None:
                        break
            if first_losing is None:  # cannot happen outside W; kept as a guard for the reader
                continue
            pick = first_unsafe if first_unsafe is not None else first_losing
            answers.append((mi, pick, first_unsafe is not None, every and first_unsafe is None))
        for mi, t, is_unsafe, always in answers[:max_moves]:
            label = game.robot_moves[mi].label
            env = "whatever the environment does" if always and not is_unsafe else _env_answer(game, state, t)
            tail = (" and " + ", ".join(f"'{n}'" for n in _broken(game, t)) + " is broken"
                    if is_unsafe else f"; from {describe_state(game, t)} the robot still cannot win")
            lines.append(f"    if the robot does {label}: {env}{tail}")
        if len(answers) > max_moves:
            lines.append(f"    (and likewise for the other {len(answers) - max_moves} robot actions)")
        survive = [(mi, t) for mi, t, lost_now, _ in answers if not lost_now]
        if not survive:
            lines.append("  every robot action is answered by a violation")
            return lines
        visited.add(state)
        fresh = [(mi, t) for mi, t in survive if t not in visited]
        if not fresh:
            lines.append("  the environment can repeat these answers forever")
            return lines
        mi, state = fresh[0]
        lines.append(f"  the play goes on after {game.robot_moves[mi].label}")
    lines.append(f"  ... and so on: the environment keeps the robot from '{game.goal_name}' forever")
    return lines


__all__ += ["describe_state", "explain"]


# ---------------------------------------------------------------- checking any policy


@dataclass
class PolicyCheck:
    """The verdict of `check_policy`: `ok` when every state of the policy's region wins by
    playing the policy (so the region is closed under it), and every initial state is in the
    region. Otherwise a least counterexample state and the reason, in spec names."""

    ok: bool
    region_count: int
    won_count: int  # region states (and safe goal states) from which the policy wins
    covers_initial: bool
    counterexample: State | None
    reason: str
    max_rounds: int
    stats: dict[str, object]


def _state_values(st: Structure, rows: np.ndarray) -> list[np.ndarray]:
    """Each component's value at every state of `rows` (row-major: rows × cells)."""
    layout = st.layout
    n_cells = layout.n_cells
    vals: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * len(layout.perm)
    n = len(rows) * n_cells
    if layout.r_comps:
        r_multi = np.unravel_index(rows, layout.shape_r)
        for comp, v in zip(layout.r_comps, r_multi):
            vals[comp] = np.repeat(np.asarray(v, dtype=np.int32), n_cells)
    if layout.c_comps:
        c_multi = np.unravel_index(np.arange(n_cells), layout.shape_c)
        for comp, v in zip(layout.c_comps, c_multi):
            vals[comp] = np.tile(np.asarray(v, dtype=np.int32), len(rows))
    for comp in range(len(vals)):
        if len(vals[comp]) != n:
            vals[comp] = np.zeros(n, dtype=np.int32)
    return vals


def check_policy(game: Game, policy: Policy, *, deadline: float | None = None,
                 memory_budget: int | None = None) -> PolicyCheck:
    """Verify any policy (from either engine) exhaustively and vectorized: the policy's own
    attractor (only its chosen move in each state) must contain its whole region, and the
    region must contain every initial state. Used to cross-check CEGIS at scale."""
    from tmpdsl.game import semantics as sem
    from tmpdsl.synth.exact.extract import evaluate_many

    t0 = time.monotonic()
    budget = memory_budget if memory_budget is not None else int(0.8 * _available_memory())
    need = estimate_bytes(game) + 3 * game.state_count
    if need > budget:
        raise LimitExceeded("memory", f"checking the policy needs about {need / 2**30:.1f} GiB; "
                            f"the budget is {budget / 2**30:.1f} GiB")

    def check_time() -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", "the policy check ran past its deadline")

    layout = Layout.of(game)
    st = Structure(game, layout)
    vec = st.vec
    n_rows, n_cells = layout.n_rows, layout.n_cells
    chunk = _chunk_rows(n_cells)
    all_rows = np.arange(n_rows)
    safe_b = vec.boolean(game.safety)
    goal_b = vec.boolean(game.goal)
    inv_b = vec.boolean(game.env_invariant)
    region2 = np.empty((n_rows, n_cells), dtype=bool)
    chosen2 = np.full((n_rows, n_cells), -1, dtype=np.int16 if len(game.robot_moves) < 32000 else np.int32)
    allowed2 = np.empty((n_rows, n_cells), dtype=bool)  # safe and in the region
    W2 = np.empty((n_rows, n_cells), dtype=bool)
    E2 = np.empty((n_rows, n_cells), dtype=bool)
    rank2 = np.empty((n_rows, n_cells), dtype=np.uint16)
    open_rows = np.zeros(n_rows, dtype=bool)
    n_moves = len(game.robot_moves)
    counts = np.zeros((n_rows, n_moves), dtype=np.int64)
    small = max(1, min(chunk, (1 << 21) // max(n_cells, 1)))
    for lo in range(0, n_rows, small):
        check_time()
        hi = min(n_rows, lo + small)
        rows = all_rows[lo:hi]
        mu = st.multi(rows)
        vals = _state_values(st, rows)
        region2[lo:hi] = evaluate_many(policy.region, vals).reshape(hi - lo, n_cells) != 0
        dec = evaluate_many(policy.decide, vals).reshape(hi - lo, n_cells)
        dec = np.where(region2[lo:hi] & (dec >= 0) & (dec < n_moves), dec, -1)
        chosen2[lo:hi] = dec
        local = np.repeat(np.arange(hi - lo), n_cells)[dec.reshape(-1) >= 0]
        picks = dec.reshape(-1)[dec.reshape(-1) >= 0]
        counts[lo:hi] = np.bincount(local * n_moves + picks, minlength=(hi - lo) * n_moves
                                    ).reshape(hi - lo, n_moves)
        safe = st.full_rows(safe_b, rows, mu)
        np.logical_and(safe, region2[lo:hi], out=allowed2[lo:hi])
        np.logical_and(safe, st.full_rows(goal_b, rows, mu), out=W2[lo:hi])
        g = _or_not(st, W2[lo:hi], inv_b, rows, mu)
        E2[lo:hi] = st.erode_rows(g) if g.any() else False
        rank2[lo:hi] = INF
        np.copyto(rank2[lo:hi], 0, where=W2[lo:hi])
        open_rows[lo:hi] = (allowed2[lo:hi] > W2[lo:hi]).any(axis=1)
    move_rows = {m: counts[:, m] > 0 for m in range(n_moves) if counts[:, m].any()}
    del counts
    k = _attractor(st, allowed2, W2, rank2, E2, open_rows, inv_b, chunk, check_time, None,
                   chosen2, move_rows)
    region_count = int(np.count_nonzero(region2))
    unproven = region2 & ~W2
    won_count = int(np.count_nonzero(region2 & W2))
    counterexample: State | None = None
    reason = ""
    if unproven.any():
        rr, cc = np.nonzero(unproven)
        cands = sorted(layout.state_of(int(r), int(c)) for r, c in zip(rr[:4096], cc[:4096]))
        counterexample = cands[0]
        s = counterexample
        mv = chosen2[layout.flat_of(s)]
        name = describe_state(game, s)
        if not sem.is_safe(game, s):
            reason = f"{name} is in the region but breaks a requirement"
        elif mv < 0:
            reason = f"{name} is in the region but the policy picks no valid move"
        elif int(mv) not in sem.enabled_moves(game, s):
            reason = f"in {name} the policy picks {game.robot_moves[int(mv)].label}, which is not enabled"
        else:
            bad = [t for t in sem.successors(game, s, int(mv))
                   if rank2[layout.flat_of(t)] == INF]
            if bad:
                reason = (f"in {name} the policy plays {game.robot_moves[int(mv)].label} and the "
                          f"environment can answer with {describe_state(game, bad[0])}, from which "
                          f"the policy does not win (outside its region, or it never reaches "
                          f"'{game.goal_name}')")
            else:
                reason = f"from {name} the policy does not reach '{game.goal_name}'"
    init_rows, init_b = _initial_mask_rows(st)
    covers = True
    for lo in range(0, len(init_rows), chunk):
        rows = init_rows[lo:lo + chunk]
        mu = st.multi(rows)
        init2 = st.full_rows(init_b.mask, rows, mu) & st.full_rows(init_b.cells, rows, mu)
        missing = init2 & ~region2[rows]
        if missing.any():
            covers = False
            if counterexample is None:
                r, c = np.argwhere(missing)[0]
                counterexample = layout.state_of(int(rows[r]), int(c))
                reason = f"the initial state {describe_state(game, counterexample)} is outside the region"
            break
    ok = counterexample is None
    return PolicyCheck(ok, region_count, won_count, covers, counterexample, reason, k - 1,
                       {"seconds": time.monotonic() - t0, "states": game.state_count})


__all__ += ["PolicyCheck", "check_policy"]
