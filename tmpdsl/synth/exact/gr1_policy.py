"""The exact engine's GR(1) strategy as a policy with memory (Gr1ExactResult -> MemoryPolicy).

One memory mode per flag set F and goal pursued whose region is not empty: below the full
flag set the mode (F, 0) plays the level's ranks toward the escape set; at the full flag set
of an infinite play the modes (full, i) play toward recurrence goal i and advance to the
next goal where goal i holds. Each mode's moves (the recorded `Gr1ExactStrategy.moves`, and
wherever the rank allows it every move into a lower iterate or into Z, `_allowed_moves`)
become a decide tree and the mode's region W[F] a region tree, learned per robot case as
the memoryless policies are (`extract.learn_trees`, checked state by state against the
sets).
"""

from __future__ import annotations

import time

import numpy as np

from tmpdsl.game.game import Game
from tmpdsl.synth import policy as P
from tmpdsl.synth.exact.extract import learn_trees
from tmpdsl.synth.exact.gr1 import NO_MOVE, Gr1ExactResult, Gr1ExactStrategy
from tmpdsl.synth.exact.layout import Structure, distinct_values

# A rank above every iterate: outside the set a move must lead into.
FAR = np.int64(1) << 40


def _allowed_moves(result: Gr1ExactResult, flags: int, pursued: int) -> dict[int, np.ndarray]:
    """Besides the recorded move, the moves a state of this memory mode may play as well:
    into a lower μY iterate (or the escape set) for a state that has such a move, into Z
    for a state of the goal pursued. Waiting states (no such move) keep their recorded move
    alone: the least fairness assumption must stay the one waited for. More choices, smaller
    trees learned faster."""
    full = result.full
    if flags != full:
        ranked = result.level_ranks[flags]
        rank = np.where(ranked.region, ranked.rank, FAR)
        escape = np.zeros(rank.shape, dtype=bool)
        for higher, w in result.levels.items():
            if higher != flags and higher & flags == flags:
                escape |= w & ((result.reach_flags | flags) == higher)
        rank = np.where(escape, 0, rank)
        goal_states = np.zeros(rank.shape, dtype=bool)
    elif result.full_level is not None:
        level = result.full_level
        ranked = level.toward[pursued]
        rank = np.where(ranked.region, ranked.rank, FAR)
        goal_states = level.goals[pursued] & level.region
    else:
        return {}
    arrays = result.arrays
    if arrays is None:
        return {}
    into_z: dict[int, np.ndarray] = {}
    if flags == full and result.full_level is not None:
        z_rank = np.where(result.full_level.region, 0, FAR)
        into_z = {m: enabled & (worst <= 1) for m, enabled, worst in arrays.worst_successor(z_rank)}
    out: dict[int, np.ndarray] = {}
    for m, enabled, worst in arrays.worst_successor(rank):
        good = enabled & (worst <= rank) & (rank >= 1) & (rank < FAR) & ~goal_states
        if m in into_z:
            good |= goal_states & into_z[m]
        out[m] = good
    return out


def memory_policy(game: Game, result: Gr1ExactResult, *, engine: P.Engine = "exact") -> P.MemoryPolicy:
    """The MemoryPolicy of a realizable `solve_gr1` result."""
    t0 = time.monotonic()
    objective = game.objective()
    strategy = Gr1ExactStrategy(result)
    st = Structure(game, result.layout)
    full = result.full
    memories = [(flags, 0) for flags in range(full)]
    if result.infinite:
        memories += [(full, i) for i in range(strategy.goal_count)]
    modes = []
    for flags, pursued in memories:
        region2 = result.levels[flags]
        if not region2.any():
            continue
        moves = strategy.moves(flags, pursued)
        allowed = _allowed_moves(result, flags, pursued)
        choices = [(m, (moves == m) | allowed.get(m, False))
                   for m in sorted(set(distinct_values(moves[region2]).tolist()) | set(allowed))
                   if m != NO_MOVE]
        decide, region = learn_trees(st, choices, region2)
        advance = flags == full and bool(objective.recurrence)
        modes.append(P.MemoryMode((flags, pursued), decide, region, advance))
    stats: dict[str, object] = {
        "modes": len(modes), "extract_s": time.monotonic() - t0,
        "decide_size": sum(P.tree_size(m.decide) for m in modes),
        "region_size_nodes": sum(P.tree_size(m.region) for m in modes)}
    return P.MemoryPolicy(tuple(sorted(modes, key=lambda m: m.memory)), engine,
                          tuple(g.name for g in objective.reach),
                          tuple(g.name for g in objective.recurrence), result.infinite,
                          result.winning_count, stats)


__all__ = ["memory_policy"]
