"""The exact engine on GR(1) objectives (Game -> Gr1ExactResult), vectorized over the states.

The objective (`Game.objective()`, LANGUAGE.md "Several goals, recurrence and fairness"):
requirements in every state, and either every reach goal met once and every recurrence goal
met infinitely often, or some fairness assumption met only finitely often. Reach goals are
memory flags; the product with the flags is solved one flag set F at a time, largest first
(flags only grow, so a level reads only the levels above it), each level a (rows, cells)
bool array of the engine's layout (`layout`):

- F = every flag: on infinite plays the GR(1) nested fixpoint
  Z = νZ. ∧ᵢ μY. ∨ⱼ νX. safe ∧ ((Gᵢ ∧ Cpre Z) ∨ Cpre Y ∨ (¬Aⱼ ∧ Cpre X)), Gᵢ the
  recurrence goals (`true` when there are none: safety alone), Aⱼ the fairness assumptions
  (`true` when there are none); finite plays end here: every safe state wins.
- F below: the robot escapes to a level above that it wins, H_F (t with goals(t) ⊄ F and
  t won at F ∪ goals(t)), or keeps the environment unfair forever inside the level:
  W[F] = μY. ∨ⱼ νX. level_F ∧ (Cpre(H_F ∨ Y) ∨ (¬Aⱼ ∧ Cpre(H_F ∨ X))).

Cpre is the concurrent one of the attractor (`fixpoint`): some enabled robot move whose
every environment answer that keeps `assume always` lands in the set. The same formulation
as the symbolic engine (`tmpdsl.synth.symbolic.gr1`), over explicit arrays; the reference is
`tmpdsl.game.semantics.solve_gr1` (tests/synth/test_exact_gr1.py cross-checks them state by
state on random games).

While solving, the engine records the strategy as data: per flag set and goal pursued, the
move each state plays (the first move into the next lower μY iterate, else into the νX of
the least fairness assumption holding the state) and, at the full level, the move into Z
of the goal states. `Gr1ExactStrategy` reads it with the emitted controller's contract
`decide(state, memory) -> (move, next_memory)`, memory = (reach flags so far, index of the
recurrence goal pursued), `INITIAL_MEMORY = (0, 0)`, as `symbolic.gr1.Gr1Strategy`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import field

import numpy as np

from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.synth.exact.layout import (
    Layout,
    LimitExceeded,
    Structure,
    available_memory,
    initial_mask_rows,
    or_not,
)
from tmpdsl.tree import Struct, struct

NO_MOVE = -1
Memory = tuple[int, int]  # (reach flags of the states so far, index of the goal pursued)


# Earlier `Arrays.moves_into` calls kept to answer the next one incrementally.
MEMO_SIZE = 4


@struct
class Memo(Struct):
    """One `Arrays.moves_into` call: its target, rows computed, eroded target and answer."""

    target: np.ndarray
    row_mask: np.ndarray
    answered: np.ndarray
    out: np.ndarray


@struct
class Arrays(Struct):
    """The (rows, cells) view of one game: its structure and every state at once."""

    st: Structure
    rows: np.ndarray
    multi: tuple[np.ndarray, ...]
    inv_b: np.ndarray
    tick: Callable[[], None]
    memo: list[Memo] = field(default_factory=list, repr=False)

    def full(self, arr: np.ndarray) -> np.ndarray:
        """A broadcastable array of the layout as (rows, cells)."""
        return self.st.full_rows(arr, self.rows, self.multi)

    def moves_into(self, target: np.ndarray, within: np.ndarray | None = None) -> np.ndarray:
        """For each state the least robot move (index into `game.robot_moves`) whose every
        environment answer keeping `assume always` is in `target`, NO_MOVE where none is
        (and, with `within`, in the rows that hold no state of it: not computed).

        The fixpoints call this on sets that change in few rows from one call to a similar
        earlier one, so the last calls are kept (`memo`) and only the rows whose successor
        rows changed are recomputed (the answer is the same as from scratch)."""
        self.tick()
        st = self.st
        n_rows, n_cells = target.shape
        row_mask = np.ones(n_rows, dtype=bool)
        if within is not None:
            row_mask = np.asarray(within.any(axis=1))
        best: tuple[int, Memo, np.ndarray] | None = None
        for entry in self.memo:
            if np.array_equal(entry.row_mask, row_mask):
                changed = (entry.target != target).any(axis=1)
                count = int(np.count_nonzero(changed))
                if best is None or count < best[0]:
                    best = (count, entry, changed)
        if best is None or best[0] > n_rows // 2:
            answered = st.erode_rows(or_not(st, target, self.inv_b, self.rows, self.multi))
            out = np.full((n_rows, n_cells), NO_MOVE, dtype=np.int32)
            todo = row_mask
        else:
            _, entry, changed = best
            answered = entry.answered.copy()
            rows_c = np.flatnonzero(changed)
            if len(rows_c):
                answered[rows_c] = st.erode_rows(or_not(st, target[rows_c], self.inv_b, rows_c,
                                                        st.multi(rows_c)))
            affected = np.zeros(n_rows, dtype=bool)
            for mv in st.moves:
                for a in mv.alts:
                    affected |= changed[a.tgt_r] if a.tgt_r is not None else mv.en_rows
            out = entry.out.copy()
            out[affected] = NO_MOVE
            todo = row_mask & affected
        for mv in reversed(st.moves):  # the least index written last wins
            rows = np.flatnonzero(mv.en_rows & todo)
            if len(rows) == 0:
                continue
            mu = st.multi(rows)
            q = st.full_rows(mv.en, rows, mu) if mv.en_cells else np.ones((len(rows), n_cells), bool)
            for a in mv.alts:
                g = st.gather(answered, a, rows, mu)
                if a.chen is not None:
                    g |= ~st.full_rows(a.chen, rows, mu)
                q &= g
            block = out[rows]
            block[q] = mv.index
            out[rows] = block
        self.memo.append(Memo(target.copy(), row_mask, answered, out))
        del self.memo[:-MEMO_SIZE]
        answer: np.ndarray = out.copy()
        return answer

    def worst_successor(self, rank: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Per robot move: (move index, where it is enabled, 1 + the largest `rank` (>= 0)
        over its environment answers keeping `assume always`; 0 where it has none)."""
        st = self.st
        shape = rank.shape
        kept = np.where(self.full(self.inv_b), rank + 1, 0).astype(np.int64)
        worst_cells = st.dilate_rows(kept)
        out = []
        for mv in st.moves:
            rows = np.flatnonzero(mv.en_rows)
            if len(rows) == 0:
                continue
            mu = st.multi(rows)
            worst = np.zeros((len(rows), shape[1]), dtype=np.int64)
            for a in mv.alts:
                g = st.gather(worst_cells, a, rows, mu)
                if a.chen is not None:
                    g = np.where(st.full_rows(a.chen, rows, mu), g, 0)
                np.maximum(worst, g, out=worst)
            enabled = np.zeros(shape, dtype=bool)
            enabled[rows] = st.full_rows(mv.en, rows, mu) if mv.en_cells else True
            full = np.zeros(shape, dtype=np.int64)
            full[rows] = worst
            out.append((mv.index, enabled, full))
        return out


def cpre(arrays: Arrays, target: np.ndarray) -> np.ndarray:
    """Cpre(target): the states with a robot move forcing the next state into target."""
    array: np.ndarray = arrays.moves_into(target) != NO_MOVE
    return array


@struct
class Ranked(Struct):
    """A μY fixpoint played down: the region, each state's iterate (0 = none: outside) and
    the move it plays (NO_MOVE where it plays none)."""

    region: np.ndarray
    rank: np.ndarray
    move: np.ndarray
    iterations: int


def rank_down(arrays: Arrays, within: np.ndarray, reach_of: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
              escape: np.ndarray, fairness: list[np.ndarray]) -> Ranked:
    """μY. ∨ⱼ νX. within ∧ (reach(Y) ∨ (¬Aⱼ ∧ Cpre(escape ∨ X))) (μY. within ∧ reach(Y)
    without fairness), where `reach_of(Y)` is (the reach set, the move each of its states
    plays). The strategy: a state new at iterate k plays its reach move if it has one, else
    the move into escape ∨ X of the least j whose νX holds it (j never grows while the
    rank stays: a play stuck there misses Aⱼ forever)."""
    shape = within.shape
    y = np.zeros(shape, dtype=bool)
    rank = np.zeros(shape, dtype=np.int32)
    move = np.full(shape, NO_MOVE, dtype=np.int32)
    k = 0
    while True:
        k += 1
        reach, reach_move = reach_of(y)
        reach &= within
        y_next = reach.copy()
        new_moves = np.where(reach, reach_move, NO_MOVE)
        for assumption in fairness:
            x = within.copy()
            while True:
                x_move = arrays.moves_into(escape | x, within)
                x_next = reach | (within & ~assumption & (x_move != NO_MOVE))
                if np.array_equal(x_next, x):
                    break
                x = x_next
            unset = x & (new_moves == NO_MOVE)
            new_moves[unset] = x_move[unset]
            y_next |= x
        fresh = y_next & ~y
        if not fresh.any():
            return Ranked(y, rank, move, k - 1)
        rank[fresh] = k
        move[fresh] = new_moves[fresh]
        y = y_next


@struct
class FullLevel(Struct):
    """The GR(1) fixpoint at the full flag set: Z, and per goal the ranks toward it."""

    region: np.ndarray
    goals: list[np.ndarray]
    toward: list[Ranked]
    into_region: np.ndarray  # the move into Z of each state of Z
    rounds: int


def gr1_fixpoint(arrays: Arrays, safe: np.ndarray, goals: list[np.ndarray],
                 fairness: list[np.ndarray]) -> FullLevel:
    """νZ. ∧ᵢ μY. ∨ⱼ νX. safe ∧ ((Gᵢ ∧ Cpre Z) ∨ Cpre Y ∨ (¬Aⱼ ∧ Cpre X))."""
    nothing = np.zeros(safe.shape, dtype=bool)
    z = safe.copy()
    rounds = 0
    while True:
        rounds += 1
        into_z = arrays.moves_into(z, safe)
        z_next = safe.copy()
        toward: list[Ranked] = []
        for goal in goals:
            to_goal = goal & safe & (into_z != NO_MOVE)

            def reach_of(y: np.ndarray, to_goal: np.ndarray = to_goal) -> tuple[np.ndarray, np.ndarray]:
                into_y = arrays.moves_into(y, safe)
                return to_goal | (into_y != NO_MOVE), into_y

            ranked = rank_down(arrays, safe, reach_of, nothing, fairness)
            toward.append(ranked)
            z_next &= ranked.region
        if np.array_equal(z_next, z):
            return FullLevel(z, goals, toward, np.where(z, into_z, NO_MOVE), rounds)
        z = z_next


@struct
class Gr1ExactResult(Struct):
    realizable: bool
    layout: Layout = field(repr=False)
    reach_flags: np.ndarray = field(repr=False)  # (rows, cells): the reach goals holding
    levels: dict[int, np.ndarray] = field(repr=False)  # flag set -> W[F]
    level_ranks: dict[int, Ranked] = field(repr=False)  # below the full flag set
    full_level: FullLevel | None = field(repr=False)  # infinite plays
    infinite: bool
    flag_count: int
    losing_initial: State | None
    stats: dict[str, object]
    arrays: Arrays | None = field(default=None, repr=False)  # the structure, for explanations
    recurrence: list[np.ndarray] = field(default_factory=list, repr=False)
    fairness: list[np.ndarray] = field(default_factory=list, repr=False)
    safe: np.ndarray | None = field(default=None, repr=False)

    @property
    def full(self) -> int:
        return (1 << self.flag_count) - 1

    def flags_of(self, state: State) -> int:
        return int(self.reach_flags[self.layout.flat_of(state)])

    def wins_with(self, state: State, flags: int) -> bool:
        """(state, flags) of the product is winning (flags: the reach goals held so far,
        this state's included)."""
        return bool(self.levels[flags][self.layout.flat_of(state)])

    def wins(self, state: State) -> bool:
        """A state won from the start of a play (its flags: the goals holding in it)."""
        return self.wins_with(state, self.flags_of(state))

    @property
    def winning_count(self) -> int:
        """The states won from the start of a play."""
        return int(sum(np.count_nonzero(w & (self.reach_flags == f)) for f, w in self.levels.items()))


def estimate_bytes(game: Game) -> int:
    """Peak memory of `solve_gr1`: per flag set a level and its ranks and moves (9 bytes a
    state), the working sets of a round (about 40 bytes a state), the structure."""
    levels = 1 << game.objective().flag_count
    return game.state_count * (9 * levels + 40) + (64 << 20)


def solve_gr1(game: Game, *, deadline: float | None = None,
              memory_budget: int | None = None) -> Gr1ExactResult:
    """Decide the game's whole objective (`Game.objective()`) exactly. `deadline` is a
    `time.monotonic()` value; past it (or when the arrays would not fit `memory_budget`
    bytes, default 80% of the available memory) LimitExceeded is raised."""
    t0 = time.monotonic()
    need = estimate_bytes(game)
    budget = memory_budget if memory_budget is not None else int(0.8 * available_memory())
    if need > budget:
        raise LimitExceeded("memory", f"the exact engine needs about {need / 2**30:.1f} GiB for "
                            f"{game.state_count:,} states of a GR(1) game; the budget is "
                            f"{budget / 2**30:.1f} GiB")

    def tick() -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", "the exact engine ran past its deadline")

    layout = Layout.of(game)
    st = Structure(game, layout)
    all_rows = np.arange(layout.n_rows)
    arrays = Arrays(st, all_rows, st.multi(all_rows), st.vec.boolean(game.env_invariant), tick)
    objective = game.objective()
    safe = arrays.full(st.vec.boolean(game.safety))
    reach = [arrays.full(st.vec.boolean(g.body)) for g in objective.reach]
    recurrence = [arrays.full(st.vec.boolean(g.body)) for g in objective.recurrence]
    fairness = [arrays.full(st.vec.boolean(a.body)) for a in objective.fairness]
    flags2 = np.zeros(safe.shape, dtype=np.int32)
    for i, r in enumerate(reach):
        flags2 |= r.astype(np.int32) << i
    full = (1 << len(reach)) - 1

    levels: dict[int, np.ndarray] = {}
    level_ranks: dict[int, Ranked] = {}
    full_level: FullLevel | None = None
    if objective.infinite:
        full_level = gr1_fixpoint(arrays, safe, recurrence or [safe], fairness)
        levels[full] = full_level.region
    else:
        levels[full] = safe
    for flags in range(full - 1, -1, -1):
        level = safe & ((flags2 & ~flags) == 0)
        # H_F: a state whose goals leave F, won at the level it lifts the play to.
        escape = np.zeros(safe.shape, dtype=bool)
        for higher in range(flags + 1, full + 1):
            if higher & flags == flags:
                escape |= levels[higher] & ((flags2 | flags) == higher)

        def reach_of(y: np.ndarray, escape: np.ndarray = escape,
                     level: np.ndarray = level) -> tuple[np.ndarray, np.ndarray]:
            into = arrays.moves_into(escape | y, level)
            return into != NO_MOVE, into

        ranked = rank_down(arrays, level, reach_of, escape, fairness)
        levels[flags] = ranked.region
        level_ranks[flags] = ranked

    init_rows, init_b = initial_mask_rows(st)
    mu = st.multi(init_rows)
    init2 = st.full_rows(init_b.mask, init_rows, mu) & st.full_rows(init_b.cells, init_rows, mu)
    losing: State | None = None
    won_initial = np.zeros(init2.shape, dtype=bool)
    for f, w in levels.items():
        won_initial |= w[init_rows] & (flags2[init_rows] == f)
    bad = init2 & ~won_initial
    if bad.any():
        safe_bad = bad & safe[init_rows]
        pick = safe_bad if safe_bad.any() else bad
        rr, cc = np.nonzero(pick)
        losing = min(layout.state_of(int(init_rows[r]), int(c)) for r, c in zip(rr, cc))
    stats: dict[str, object] = {
        "states": game.state_count, "levels": len(levels),
        "rounds": full_level.rounds if full_level is not None else 0,
        "initial": int(np.count_nonzero(init2)), "total_s": time.monotonic() - t0}
    result = Gr1ExactResult(losing is None, layout, flags2, levels, level_ranks, full_level,
                            objective.infinite, len(reach), losing, stats, arrays,
                            recurrence, fairness, safe)
    stats["winning"] = result.winning_count
    return result


def explain_gr1(game: Game, result: Gr1ExactResult) -> list[str]:
    """Why a GR(1) spec is unrealizable, in the spec's names: the least losing initial
    state and the goal the environment keeps from the robot there — a recurrence goal
    that loses even alone, else the reach goals not met yet (the fuller explanation, with
    the environment's counter-play, is `tmpc explain`). [] if realizable."""
    state = result.losing_initial
    if state is None:
        return []
    objective = game.objective()
    at = result.layout.flat_of(state)
    lines = [f"the environment wins from the initial state {describe_state(game, state, 'inline')}"]
    fair = " and ".join(f"`{a.name}`" for a in objective.fairness)
    while_fair = f", while meeting {fair} again and again" if fair else ""
    if result.safe is not None and not result.safe[at]:
        lines.append("a requirement is already broken there")
    else:
        flags = result.flags_of(state)
        alone = []
        if result.arrays is not None and result.safe is not None:
            for goal, g in zip(objective.recurrence, result.recurrence):
                if not gr1_fixpoint(result.arrays, result.safe, [g], result.fairness).region[at]:
                    alone.append(f"`{goal.name}`")
        missing = [f"`{goal.name}`" for i, goal in enumerate(objective.reach) if not flags >> i & 1]
        if alone:
            lines.append("whatever the robot does, the environment can keep " + " and ".join(alone)
                         + " from holding again and again"
                         + (" (even with no other goal)" if len(objective.reach) + len(objective.recurrence) > 1
                            else "") + while_fair)
        elif missing and flags != result.full:
            lines.append("whatever the robot does, the environment can keep it from meeting "
                         + ", ".join(missing) + " or make it break a requirement" + while_fair)
        else:
            lines.append("whatever the robot does, the environment can keep it from meeting its "
                         "goals together or make it break a requirement" + while_fair)
    lines.append("run `tmpc explain` for the environment's counter-play")
    return lines


class Gr1ExactStrategy:
    """The winning strategy with memory recorded by `solve_gr1`, with the emitted
    controller's contract: `decide(state, memory) -> (move, next_memory)` or None outside
    the region of that memory, memory = (reach flags so far, goal pursued).

    Below the full flag set the play goes down the level's ranks toward the escape set (the
    goal pursued stays 0); at the full flag set, in a state of the goal pursued the robot
    moves into Z and pursues the next goal, elsewhere it goes down that goal's ranks."""

    INITIAL_MEMORY: Memory = (0, 0)

    def __init__(self, result: Gr1ExactResult):
        self.result = result

    @property
    def goal_count(self) -> int:
        full = self.result.full_level
        return len(full.goals) if full is not None else 1

    def moves(self, flags: int, mode: int) -> np.ndarray:
        """The (rows, cells) move array of one memory mode (NO_MOVE: outside its region,
        or a play that is over)."""
        res = self.result
        if flags != res.full:
            return res.level_ranks[flags].move
        if res.full_level is None:
            return np.full(res.reach_flags.shape, NO_MOVE, dtype=np.int32)
        level = res.full_level
        return np.where(level.goals[mode] & level.region, level.into_region, level.toward[mode].move)

    def next_mode(self, flags: int, mode: int) -> np.ndarray:
        """The (rows, cells) goal pursued after each state of one memory mode."""
        res = self.result
        shape = res.reach_flags.shape
        if flags != res.full or res.full_level is None:
            return np.zeros(shape, dtype=np.int32)
        level = res.full_level
        return np.where(level.goals[mode], (mode + 1) % len(level.goals), mode).astype(np.int32)

    def decide(self, state: State, memory: Memory) -> tuple[int, Memory] | None:
        res = self.result
        at = res.layout.flat_of(state)
        flags = memory[0] | int(res.reach_flags[at])
        mode = memory[1] if flags == res.full else 0
        if not res.levels[flags][at]:
            return None
        if flags != res.full:
            move = int(res.level_ranks[flags].move[at])
            return None if move == NO_MOVE else (move, (flags, 0))
        level = res.full_level
        if level is None:
            return None  # the play is over: every reach goal has held
        if level.goals[mode][at]:
            return int(level.into_region[at]), (flags, (mode + 1) % len(level.goals))
        move = int(level.toward[mode].move[at])
        return None if move == NO_MOVE else (move, (flags, mode))


__all__ = ["NO_MOVE", "Gr1ExactResult", "Gr1ExactStrategy", "cpre", "estimate_bytes", "explain_gr1",
           "solve_gr1"]
