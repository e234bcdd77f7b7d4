"""The exact engine's view of a game (Game -> Layout, Structure; results and limits).

The state array is laid out as (R, C): R = the robot's components, the outline and the
agents' variables ("rows"); C = the agents' grid cells. A round's environment answer moves
each member's cell within a (2·step+1)² box clipped to its grid, so the universal
quantifier over cell moves is a separable min-filter (erosion) along each cell axis of a
row (`window_filter`, computed in place with shifted views, a doubling scheme for wide
windows). `Structure` holds the transitions in that layout: agents' actions as a finite
product of per-member choices, each robot move as a gather of rows (or of a row per cell
when its effects read agent cells), guards as masks (`tmpdsl.game.vectorize`).
The fixpoint (`fixpoint`), extraction (`extract`), explanations (`explanation`) and the policy
check (`check`) all read this module; it reads none of them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from functools import cached_property
from dataclasses import field

import numpy as np

from tmpdsl.game.game import Game, State
from tmpdsl.game.grid import window_filter
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.limits import LimitExceeded  # the one limit exception of every stage
from tmpdsl.synth.policy import Policy
from tmpdsl.tree import Struct, struct

INF = np.uint16(0xFFFF)  # rank of a state outside the winning region
Progress = Callable[[str, int, int | None], None]


# ---------------------------------------------------------------- layout


@struct
class Layout(Struct):
    """The engine's axis order: rows R (robot components, outline, agent variables), then
    cells C (each moving member's col, row). Its fields are never reassigned: the shapes
    are computed once."""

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

    @cached_property
    def shape_r(self) -> tuple[int, ...]:
        return tuple(self.game.components[c].size for c in self.r_comps)

    @cached_property
    def shape_c(self) -> tuple[int, ...]:
        return tuple(self.game.components[c].size for c in self.c_comps)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.shape_r + self.shape_c

    @cached_property
    def n_rows(self) -> int:
        return math.prod(self.shape_r)

    @cached_property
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
        array: np.ndarray = arr2.reshape(self.shape).transpose(self.axis_of)
        return array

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


# ---------------------------------------------------------------- the transition structure


@struct
class Alt(Struct):
    """One environment action choice for one robot move: where it is possible (`chen`,
    None = everywhere) and the successor row (`tgt_r`, per row) or per state (`tgt`)."""

    chen: np.ndarray | None
    tgt_r: np.ndarray | None
    tgt: np.ndarray | None


@struct
class Move(Struct):
    index: int
    en: np.ndarray  # broadcastable bool: enabled (guard, effects in range, edge, outline)
    en_rows: np.ndarray  # (n_rows,) bool: rows where the move may be enabled
    alts: list[Alt]
    en_cells: bool = True  # whether enabledness depends on the cells (else per row)


# Games whose (moves x states) is at most this are "small": the attractor, the extraction's
# good moves and the policy's successors treat every move at once (`MovesAtOnce`, one numpy
# call over all moves instead of a dozen per move: per move and round, a small game's numpy
# calls cost far more than their arithmetic). 4M entries: a few MB of masks.
ANSWERS_ONCE_MAX = 1 << 22


class MovesAtOnce:
    """Every move's successor rows side by side, for the all-moves paths of small games:
    `targets[k, j]` (n_rows,) the successor row of move `st.moves[k]` under answer j,
    `en_rows[k]` its rows, `chens[j]` answer j's choice mask (shared by every move),
    `position[m]` the k of game move m (-1: never enabled; `position[-1]` is -1 too)."""

    def __init__(self, st: Structure):
        moves = st.moves
        self.st = st
        self.chens = [a.chen for a in moves[0].alts]
        self.targets = np.array([[a.tgt_r for a in mv.alts] for mv in moves], dtype=np.intp)
        self.en_rows = np.array([mv.en_rows for mv in moves], dtype=bool)
        self.position = np.full(len(st.game.robot_moves) + 1, -1, dtype=np.intp)
        self.position[[mv.index for mv in moves]] = np.arange(len(moves))
        self._enabled: np.ndarray | None = None
        self._not_chosen: list[np.ndarray | None] | None = None

    @staticmethod
    def of(st: Structure) -> MovesAtOnce | None:
        """The table of a small game whose moves all have the same answers (the agents'
        choices: the same `chen` masks) and no answer moves the robot by the cells; None
        otherwise (the per-move loops apply)."""
        moves = st.moves
        if not moves or len(moves) * st.layout.n_rows * st.layout.n_cells > ANSWERS_ONCE_MAX \
                or st.layout.n_rows * len(moves) * len(moves[0].alts) > ANSWERS_ONCE_MAX:
            return None
        first = moves[0].alts
        for mv in moves:
            if (len(mv.alts) != len(first) or any(a.tgt_r is None for a in mv.alts)
                    or any(a.chen is not b.chen for a, b in zip(mv.alts, first))):
                return None
        return MovesAtOnce(st)

    def enabled(self) -> np.ndarray:
        """(moves, rows, cells) bool: where each move is enabled (made on first use)."""
        if self._enabled is None:
            st = self.st
            rows = np.arange(st.layout.n_rows)
            mu = st.multi(rows)
            self._enabled = np.array([st.full_rows(mv.en, rows, mu) for mv in st.moves],
                                     dtype=bool).reshape(len(st.moves), len(rows), -1)
        return self._enabled

    def not_chosen(self) -> list[np.ndarray | None]:
        """Per answer, (rows, cells) bool: where the agents cannot choose it (None: always)."""
        if self._not_chosen is None:
            st = self.st
            rows = np.arange(st.layout.n_rows)
            mu = st.multi(rows)
            self._not_chosen = [None if chen is None else ~st.full_rows(chen, rows, mu)
                                for chen in self.chens]
        return self._not_chosen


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
        self._kept_terms: dict[int, np.ndarray] = {}  # `_alt`'s row term of a kept component
        self.moves: list[Move] = []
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
            self.moves.append(Move(mi, en, en_rows.copy(), alts, en_cells))
        self._moves_at_once: list[MovesAtOnce | None] = []

    def moves_at_once(self) -> MovesAtOnce | None:
        """`MovesAtOnce.of(self)`, made once."""
        if not self._moves_at_once:
            self._moves_at_once.append(MovesAtOnce.of(self))
        return self._moves_at_once[0]

    def _alt(self, chen: np.ndarray | None, writes: dict[int, np.ndarray]) -> Alt:
        layout = self.layout
        tgt: np.ndarray = np.zeros((1,) * (self.nr_axes + self.nc_axes), dtype=np.int64)
        for comp in layout.r_comps:
            val = writes.get(comp)
            if val is None:  # the component keeps its value: the same term in every move
                term = self._kept_terms.get(comp)
                if term is None:
                    term = self._kept_terms[comp] = self.vec.index(comp) * self.r_stride[comp]
                tgt = tgt + term
            else:
                tgt = tgt + val * self.r_stride[comp]
        for comp in writes:
            if comp in layout.c_comps:
                raise ValueError("an effect writes an agent's cell")
        if all(tgt.shape[ax] == 1 for ax in range(self.nr_axes, self.nr_axes + self.nc_axes)):
            sub = tgt[(slice(None),) * self.nr_axes + (0,) * self.nc_axes]
            tgt_r = np.broadcast_to(sub, layout.shape_r).reshape(-1).copy()
            return Alt(chen, tgt_r, None)
        return Alt(chen, None, tgt)

    # ------------------------------------------------------------ row access

    def rows_of(self, arr: np.ndarray, rows: np.ndarray, multi: tuple[np.ndarray, ...]) -> np.ndarray:
        """A broadcastable array restricted to `rows`: shape (len(rows), *C part of arr)."""
        zeros = np.zeros(len(rows), dtype=np.intp)
        idx = tuple(multi[j] if arr.shape[j] > 1 else zeros for j in range(self.nr_axes))
        array: np.ndarray = arr[idx]
        return array

    def full_rows(self, arr: np.ndarray, rows: np.ndarray, multi: tuple[np.ndarray, ...]) -> np.ndarray:
        """Like rows_of, broadcast and reshaped to (len(rows), n_cells) (a new array)."""
        sub = self.rows_of(arr, rows, multi)
        full = np.broadcast_to(sub, (len(rows),) + self.layout.shape_c)
        array: np.ndarray = full.reshape(len(rows), -1).copy()
        return array

    def multi(self, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        if self.nr_axes == 0:
            return ()
        return tuple(np.asarray(x, dtype=np.intp) for x in np.unravel_index(rows, self.layout.shape_r))

    def gather(self, table2: np.ndarray, alt: Alt, rows: np.ndarray,
               multi: tuple[np.ndarray, ...]) -> np.ndarray:
        """table2 (n_rows, n_cells) read at the successor row of `alt` for each state of
        `rows`: shape (len(rows), n_cells), a new array."""
        if alt.tgt_r is not None:
            array: np.ndarray = table2[alt.tgt_r[rows]]
            return array
        shape_c = self.layout.shape_c
        assert alt.tgt is not None
        t = self.rows_of(alt.tgt, rows, multi)  # (len, *C part)
        cidx = []
        for j, size in enumerate(shape_c):
            shp = [1] * (1 + len(shape_c))
            shp[1 + j] = size
            cidx.append(np.arange(size).reshape(shp))
        nd = table2.reshape((table2.shape[0],) + shape_c)
        array = nd[(t,) + tuple(cidx)].reshape(len(rows), -1)
        return array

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


@struct
class ExactResult(Struct):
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
        array: np.ndarray = self.rank_array() != INF
        return array


def available_memory() -> int:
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
    states = game.state_count
    per_state = 9 + (8 if states <= COMPACT_MAX_STATES else 0)
    return per_state * states + (64 << 20)


def chunk_rows(n_cells: int, target: int = 1 << 23) -> int:
    return max(1, target // max(n_cells, 1))


@struct
class RowMask(Struct):
    """A broadcastable mask and a cells-only mask, conjoined when rows are read."""

    mask: np.ndarray
    cells: np.ndarray


def initial_mask_rows(st: Structure) -> tuple[np.ndarray, RowMask]:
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
    mask = RowMask(mask, c_mask)
    return rows, mask


def or_not(st: Structure, block: np.ndarray, inv_b: np.ndarray, rows: np.ndarray,
            mu: tuple[np.ndarray, ...]) -> np.ndarray:
    """block | ~invariant on `rows` (block itself, uncopied, when the invariant is TRUE)."""
    if inv_b.size == 1 and bool(inv_b.reshape(-1)[0]):
        return block
    array: np.ndarray = block | ~st.full_rows(inv_b, rows, mu)
    return array


def distinct_values(values: np.ndarray) -> np.ndarray:
    """`np.unique(values)` for integer arrays (sorted distinct values, flattened), without
    the `np.ma` check that makes `np.unique` import numpy's masked arrays (tens of ms of a
    small game's compile)."""
    ordered = np.sort(values, axis=None)
    if ordered.size == 0:
        return ordered
    keep = np.empty(ordered.size, dtype=bool)
    keep[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=keep[1:])
    return ordered[keep]


def runs(idx: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of consecutive values in a sorted index array."""
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks] + 1, idx[-1] + 1]
    return [(int(a), int(b)) for a, b in zip(starts, ends)]

COMPACT_MAX_STATES = 600_000_000  # above this extraction does not attempt the closed-subset region


__all__ = [
    "ANSWERS_ONCE_MAX",
    "COMPACT_MAX_STATES",
    "INF",
    "Alt",
    "ExactResult",
    "Layout",
    "LimitExceeded",
    "Move",
    "MovesAtOnce",
    "Progress",
    "RowMask",
    "Structure",
    "available_memory",
    "chunk_rows",
    "distinct_values",
    "estimate_bytes",
    "initial_mask_rows",
    "or_not",
    "runs",
]
