"""Solve a game's GR(1) objective symbolically (Game -> Gr1Result).

The objective (`Game.objective()`, LANGUAGE.md "Several goals, recurrence and fairness"):
requirements in every state, and either every reach goal met once and every recurrence goal
met infinitely often, or some fairness assumption met only finitely often.

Reach goals are memory flags. Instead of adding flag bits to the encoding, the product is
solved one flag set F at a time, largest first (flags only grow, so a level depends only on
the levels above it). W[F] is over the game's own variables, for the states whose goals
holding now are within F:

- F = every flag: infinite plays: `fixpoint.gr1` over the recurrence goals (`true` when
  there are none: only safety is left) and the fairness assumptions (`true` when there are
  none); finite plays end here: every safe state wins.
- F below: the robot must escape to a higher level it wins, H_F (t with goals(t) ⊄ F and t
  in W[F ∪ goals(t)]), or keep the environment unfair forever inside the level:
  W[F] = μY. ∨ⱼ νX. level_F ∧ (cpre(H_F ∨ Y) ∨ (¬Aⱼ ∧ cpre(H_F ∨ X))), with no
  fairness: μY. level_F ∧ cpre(H_F ∨ Y).

A state s is won from the start of a play when s ∈ W[goals(s)]. The reference is
`tmpdsl.game.semantics.solve_gr1` (the literal nested fixpoint over the explicit product):
tests/synth/test_symbolic_gr1.py cross-checks the two on random games.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from tmpdsl.game.game import Game, State
from tmpdsl.limits import LimitExceeded
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Encoding, Function
from tmpdsl.synth.symbolic.transitions import SymbolicGame, build


@dataclass
class Gr1Result:
    realizable: bool
    game: SymbolicGame = field(repr=False)
    levels: dict[int, Function] = field(repr=False)  # flag set -> W[F]
    reach_sets: tuple[Function, ...] = field(repr=False)
    full_level: fixpoint.Recurrence | None = field(repr=False)  # ranks at every flag set
    losing_initial: State | None
    stats: dict[str, object]

    @property
    def enc(self) -> Encoding:
        return self.game.enc

    def exact_flags(self, flags: int) -> Function:
        """The states in which exactly the reach goals of `flags` hold."""
        out = self.game.domain
        for i, r in enumerate(self.reach_sets):
            out &= r if flags >> i & 1 else ~r
        return out

    @property
    def region(self) -> Function:
        """The states won from the start of a play (flags: the goals holding in them)."""
        out = self.enc.bdd.false
        for flags, w in self.levels.items():
            out |= w & self.exact_flags(flags)
        return out

    def wins(self, state: State) -> bool:
        return self.enc.contains(self.region, state)


def solve_gr1(game: Game, *, deadline: float | None = None) -> Gr1Result:
    t0 = time.monotonic()
    g = build(game)
    enc = g.enc
    objective = game.objective()
    false = enc.bdd.false

    def tick() -> None:
        if deadline is not None and time.monotonic() > deadline:
            raise LimitExceeded("time", "time limit reached: the symbolic engine ran past its deadline")

    def bdd(expr: object) -> Function:
        return enc.expr_bdd(expr) & g.domain  # type: ignore[arg-type]

    reach = tuple(bdd(goal.body) for goal in objective.reach)
    recurrence = [bdd(goal.body) for goal in objective.recurrence]
    fairness = [bdd(a.body) for a in objective.fairness]
    full = (1 << len(reach)) - 1

    def cpre(x: Function) -> Function:
        tick()
        return fixpoint.cpre(g, x)

    levels: dict[int, Function] = {}
    full_level: fixpoint.Recurrence | None = None
    if objective.infinite:
        full_level = fixpoint.gr1(g, recurrence or [g.domain], fairness or [g.domain], g.safe)
        levels[full] = full_level.region
    else:
        levels[full] = g.safe
    for flags in range(full - 1, -1, -1):
        level = g.safe
        escape = false
        for i, r in enumerate(reach):
            if not flags >> i & 1:
                level &= ~r
        for higher in range(flags + 1, full + 1):
            if higher & flags != flags:
                continue
            exact = levels[higher]
            for i, r in enumerate(reach):
                if higher >> i & 1 and not flags >> i & 1:
                    exact &= r
                elif not higher >> i & 1:
                    exact &= ~r
            escape |= exact
        y = false
        while True:
            to_y = level & cpre(escape | y)
            y_next = to_y
            for a in fairness:
                x = level
                while True:
                    x_next = to_y | (level & ~a & cpre(escape | x))
                    if x_next == x:
                        break
                    x = x_next
                y_next |= x
            if y_next == y:
                break
            y = y_next
        levels[flags] = y
    result = Gr1Result(False, g, levels, reach, full_level, None, {})
    losing_set = g.initial & ~result.region
    result.realizable = losing_set == false
    if not result.realizable:
        safe_losing = losing_set & g.safe
        result.losing_initial = enc.pick_state(safe_losing if safe_losing != false else losing_set)
    result.stats = {"states": game.state_count, "levels": len(levels),
                    "bdd_nodes": len(enc.bdd), "total_s": time.monotonic() - t0}
    return result
