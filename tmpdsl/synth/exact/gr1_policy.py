"""The exact engine's GR(1) strategy as a policy with memory (Gr1ExactResult -> MemoryPolicy).

One memory mode per flag set F and goal pursued whose region is not empty: below the full
flag set the mode (F, 0) plays the level's ranks toward the escape set; at the full flag set
of an infinite play the modes (full, i) play toward recurrence goal i and advance to the
next goal where goal i holds. Each mode's move array (`Gr1ExactStrategy.moves`) becomes a
decide tree and the mode's region W[F] a region tree, learned per robot case as the
memoryless policies are (`extract.learn_trees`, checked state by state against the arrays).
"""

from __future__ import annotations

import time

import numpy as np

from tmpdsl.game.game import Game
from tmpdsl.synth import policy as P
from tmpdsl.synth.exact.extract import learn_trees
from tmpdsl.synth.exact.gr1 import NO_MOVE, Gr1ExactResult, Gr1ExactStrategy
from tmpdsl.synth.exact.layout import Structure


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
        choices = [(int(m), moves == m) for m in np.unique(moves[region2]) if m != NO_MOVE]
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
