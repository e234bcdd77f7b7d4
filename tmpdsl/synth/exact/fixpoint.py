"""The exact engine's fixpoint (Game -> ExactResult): the robot's attractor to safe goal states.

Attractor: W₀ = safe ∧ goal; W_{k+1} = W_k ∪ (safe ∧ ∃ enabled m ∀ env answers: succ ∈ W_k),
where an answer that breaks `assume always` is impossible (E = erode(W ∨ ¬invariant)).
Only rows whose successor rows changed in the last round are recomputed. The round in which
a state entered W is its rank (uint16). Results agree exactly with
`tmpdsl.game.semantics.solve_explicit` (tests cross-check winning sets and ranks).
`check.check_policy` runs the same attractor restricted to a policy's own moves.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from tmpdsl.game.game import Game, State
from tmpdsl.synth.exact.extract import extract_policy
from tmpdsl.synth.exact.layout import (
    INF,
    ExactResult,
    Layout,
    LimitExceeded,
    MovesAtOnce,
    Progress,
    Structure,
    available_memory,
    chunk_rows,
    estimate_bytes,
    initial_mask_rows,
    or_not,
    runs,
)
from tmpdsl.tree import Record, record


@record
class SetUp(Record):
    """What solving and checking a policy both start from: the layout, the transition
    structure, the chunking of rows, the masks of safety, goal and invariant, and a clock."""

    layout: Layout
    structure: Structure
    chunk: int
    all_rows: np.ndarray
    safe_b: np.ndarray
    goal_b: np.ndarray
    inv_b: np.ndarray
    check_time: Callable[[], None]


def set_up(game: Game, need: int, memory_budget: int | None, deadline: float | None,
           too_big: Callable[[float, float], str], too_late: str) -> SetUp:
    """Refuse (LimitExceeded) when `need` bytes exceed the budget (default 80% of the
    available memory; `too_big(need GiB, budget GiB)` says so), then build the structure.
    `check_time()` raises LimitExceeded(`too_late`) once `deadline` has passed."""
    budget = memory_budget if memory_budget is not None else int(0.8 * available_memory())
    if need > budget:
        raise LimitExceeded("memory", too_big(need / 2**30, budget / 2**30))

    def check_time() -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", too_late)

    layout = Layout.of(game)
    st = Structure(game, layout)
    vec = st.vec
    return SetUp(layout, st, chunk_rows(layout.n_cells), np.arange(layout.n_rows),
                 vec.boolean(game.safety), vec.boolean(game.goal), vec.boolean(game.env_invariant),
                 check_time)


def attractor(st: Structure, safe2: np.ndarray, W2: np.ndarray, rank2: np.ndarray,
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
    at_once = (st.moves_at_once() if MOVES_AT_ONCE and chosen2 is None and move_rows is None
               else None)
    k = 0
    while True:
        check_time()
        k += 1
        if k >= int(INF):
            raise LimitExceeded("memory", "more than 65534 rounds: ranks do not fit 16 bits")
        touched = np.zeros(n_rows, dtype=bool)
        if at_once is not None:
            _candidates_all_moves(at_once, E2, open_rows, dirty, cand2, touched)
        for mv in st.moves if at_once is None else ():
            base = mv.en_rows & open_rows
            if move_rows is not None:
                base &= move_rows.get(mv.index, np.zeros(n_rows, dtype=bool))
            if all(a.tgt_r is not None for a in mv.alts):
                hit = np.zeros(n_rows, dtype=bool)
                for a in mv.alts:
                    hit |= dirty[a.tgt_r]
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
        for run_lo, run_hi in runs(np.flatnonzero(touched)):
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
            E2[rows] = st.erode_rows(or_not(st, W2[rows], inv_b, rows, mu))
            open_rows[rows] = (safe2[rows] > W2[rows]).any(axis=1)
        if progress is not None:
            progress("solve", k, None)
    return k


def _candidates_all_moves(at_once: MovesAtOnce, E2: np.ndarray, open_rows: np.ndarray,
                          dirty: np.ndarray, cand2: np.ndarray, touched: np.ndarray) -> None:
    """One round's candidates of a small game, every move at once: the (move, row) pairs
    where the move is enabled, the row open and some successor row changed last round; in
    each, the cells where every answer the agents can choose lands in E. The same `cand2`
    and `touched` as the loop over moves (an OR over the moves, in any order)."""
    base = at_once.en_rows & open_rows[None, :]
    hit = np.zeros_like(base)
    for j in range(at_once.targets.shape[1]):
        hit |= dirty[at_once.targets[:, j, :]]
    base &= hit
    mk, rk = np.nonzero(base)
    if not len(mk):
        return
    q = at_once.enabled()[mk, rk]
    for j, not_chosen in enumerate(at_once.not_chosen()):
        g = E2[at_once.targets[mk, j, rk]]
        if not_chosen is not None:
            g |= not_chosen[rk]
        q &= g
    np.logical_or.at(cand2, rk, q)
    touched[rk] = True


# Whether small games take the attractor's candidates from `MovesAtOnce` (tests turn it off
# to compare with the loop over moves).
MOVES_AT_ONCE = True


def solve(game: Game, *, deadline: float | None = None, progress: Progress | None = None,
          memory_budget: int | None = None, extract: bool = True) -> ExactResult:
    """Solve the game exactly. `deadline` is a `time.monotonic()` value; past it (or when
    the arrays would not fit `memory_budget` bytes, default 80% of the available memory)
    LimitExceeded is raised. With `extract`, a compact verified policy is built when the
    spec is realizable."""
    t_start = time.monotonic()
    cpu_start = time.process_time()
    stats: dict[str, object] = {"states": game.state_count}
    need = estimate_bytes(game)
    stats["estimated_bytes"] = need
    setup = set_up(game, need, memory_budget, deadline,
               lambda need_gib, budget_gib: (
                   f"the exact engine needs about {need_gib:.1f} GiB for {game.state_count:,} "
                   f"states; the budget is {budget_gib:.1f} GiB"),
               "the exact engine ran past its deadline")
    layout, st, chunk = setup.layout, setup.structure, setup.chunk
    all_rows, check_time = setup.all_rows, setup.check_time
    n_rows, n_cells = layout.n_rows, layout.n_cells
    safe_b, goal_b, inv_b = setup.safe_b, setup.goal_b, setup.inv_b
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
        g = or_not(st, W2[lo:hi], inv_b, rows, mu)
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
    k = attractor(st, safe2, W2, rank2, E2, open_rows, inv_b, chunk, check_time, progress)
    iterations = k - 1
    del E2
    stats["solve_s"] = time.monotonic() - t_solve
    stats["iterations"] = iterations
    winning_count = int(np.count_nonzero(W2))

    # Initial states.
    init_rows, init_b = initial_mask_rows(st)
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
        t_ex = time.monotonic()
        result.policy = extract_policy(game, result, deadline=deadline, progress=progress)
        stats["extract_s"] = time.monotonic() - t_ex
    stats["total_s"] = time.monotonic() - t_start
    stats["cpu_s"] = time.process_time() - cpu_start
    return result


__all__ = ["SetUp", "attractor", "set_up", "solve"]
