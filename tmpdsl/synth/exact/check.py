"""Checking any policy exhaustively (Game, Policy -> PolicyCheck), vectorized over the states.

The policy's own attractor (only its chosen move in each state) must contain its whole
region, and the region must contain every initial state. Used to cross-check CEGIS at scale.
"""

from __future__ import annotations

import time

import numpy as np

from tmpdsl.game import semantics as sem
from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.synth.exact.extract import evaluate_many
from tmpdsl.synth.exact.fixpoint import attractor, set_up
from tmpdsl.synth.exact.layout import INF, Structure, estimate_bytes, initial_mask_rows, or_not
from tmpdsl.synth.policy import Policy
from tmpdsl.tree import Struct, struct


@struct
class PolicyCheck(Struct):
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


def state_values(st: Structure, rows: np.ndarray) -> list[np.ndarray]:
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
    t0 = time.monotonic()
    setup = set_up(game, estimate_bytes(game) + 3 * game.state_count, memory_budget, deadline,
               lambda need_gib, budget_gib: (
                   f"checking the policy needs about {need_gib:.1f} GiB; "
                   f"the budget is {budget_gib:.1f} GiB"),
               "the policy check ran past its deadline")
    layout, st, chunk = setup.layout, setup.structure, setup.chunk
    all_rows, check_time = setup.all_rows, setup.check_time
    n_rows, n_cells = layout.n_rows, layout.n_cells
    safe_b, goal_b, inv_b = setup.safe_b, setup.goal_b, setup.inv_b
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
        vals = state_values(st, rows)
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
        g = or_not(st, W2[lo:hi], inv_b, rows, mu)
        E2[lo:hi] = st.erode_rows(g) if g.any() else False
        rank2[lo:hi] = INF
        np.copyto(rank2[lo:hi], 0, where=W2[lo:hi])
        open_rows[lo:hi] = (allowed2[lo:hi] > W2[lo:hi]).any(axis=1)
    move_rows = {m: counts[:, m] > 0 for m in range(n_moves) if counts[:, m].any()}
    del counts
    k = attractor(st, allowed2, W2, rank2, E2, open_rows, inv_b, chunk, check_time, None,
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
        name = describe_state(game, s, "inline")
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
                          f"environment can answer with {describe_state(game, bad[0], 'inline')}, from which "
                          f"the policy does not win (outside its region, or it never reaches "
                          f"'{game.goal_name}')")
            else:
                reason = f"from {name} the policy does not reach '{game.goal_name}'"
    init_rows, init_b = initial_mask_rows(st)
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
                reason = f"the initial state {describe_state(game, counterexample, 'inline')} is outside the region"
            break
    ok = counterexample is None
    return PolicyCheck(ok, region_count, won_count, covers, counterexample, reason, k - 1,
                       {"seconds": time.monotonic() - t0, "states": game.state_count})


__all__ = ["PolicyCheck", "check_policy", "state_values"]
