"""Solve a game's reach objective symbolically (Game -> SymbolicResult).

W = attractor(safe ∧ goal, within safe); stops as soon as every initial state is inside
(realizable: the layers so far are a complete proof for them) and otherwise runs to the
fixpoint (unrealizable: an initial state lies outside the full winning region).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import field

from tmpdsl.game.game import Game, State
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.limits import LimitExceeded  # the one limit exception of every stage
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Encoding, Function
from tmpdsl.synth.symbolic.transitions import SymbolicGame, build
from tmpdsl.tree import Struct, struct

Progress = Callable[[str, int, int | None], None]


@struct
class SymbolicResult(Struct):
    realizable: bool
    game: SymbolicGame = field(repr=False)
    attractor: fixpoint.Attractor = field(repr=False)
    losing_initial: State | None  # a safe losing initial state (else any losing one), picked deterministically
    stats: dict[str, object]

    @property
    def enc(self) -> Encoding:
        return self.game.enc

    @property
    def region(self) -> Function:
        return self.attractor.region

    @property
    def iterations(self) -> int:
        return len(self.attractor.layers) - 1

    def rank(self, state: State) -> int | None:
        """The round in which `state` entered the winning region (0 = a safe goal), None
        outside it (as far as the solver went: an early stop leaves the rest undecided)."""
        layers = self.attractor.layers
        enc = self.enc
        if not enc.contains(layers[-1], state):
            return None
        lo, hi = 0, len(layers) - 1  # invariant: state in layers[hi]
        while lo < hi:
            mid = (lo + hi) // 2
            if enc.contains(layers[mid], state):
                hi = mid
            else:
                lo = mid + 1
        return lo

    @property
    def winning_count(self) -> int:
        return self.enc.count(self.region)


def solve(game: Game, *, deadline: float | None = None, progress: Progress | None = None,
          early_exit: bool = True, vectorizer: Vectorizer | None = None) -> SymbolicResult:
    """`vectorizer`: the game's evaluator when an engine before this one made it (`auto`
    after the ranked engine gave up: the guards' tables are not evaluated twice)."""
    t0 = time.monotonic()
    cpu0 = time.process_time()
    g = build(game, Encoding.of(game, vectorizer))
    stats: dict[str, object] = {"states": game.state_count, "setup_s": time.monotonic() - t0,
                                "variables": len(g.enc.order)}

    def tick(k: int) -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", "time limit reached: the symbolic engine ran past its deadline")
        if progress is not None:
            progress("solve", k, None)

    def all_initial_inside(w: Function) -> bool:
        return bool((g.initial & ~w) == g.enc.bdd.false)  # dd is untyped

    t1 = time.monotonic()
    attr = fixpoint.attractor(g, g.safe & g.goal, g.safe,
                              stop=all_initial_inside if early_exit else None, tick=tick)
    stats["solve_s"] = time.monotonic() - t1
    stats["iterations"] = len(attr.layers) - 1
    losing_set = g.initial & ~attr.region
    realizable = losing_set == g.enc.bdd.false
    losing: State | None = None
    if not realizable:
        safe_losing = losing_set & g.safe
        losing = g.enc.pick_state(safe_losing if safe_losing != g.enc.bdd.false else losing_set)
    stats["bdd_nodes"] = len(g.enc.bdd)
    stats["total_s"] = time.monotonic() - t0
    stats["cpu_s"] = time.process_time() - cpu0
    return SymbolicResult(realizable, g, attr, losing, stats)
