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
  fairness: μY. level_F ∧ cpre(H_F ∨ Y). It is computed by alternating an attractor and
  the "wait where Aⱼ fails" safety sets (`_level_region`), which gives the same region
  with one νX per waiting rank instead of one per μY round.

A state s is won from the start of a play when s ∈ W[goals(s)]. The reference is
`tmpdsl.game.semantics.solve_gr1` (the literal nested fixpoint over the explicit product):
tests/synth/test_symbolic_gr1.py cross-checks the two on random games.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import field

from tmpdsl.game.game import Game, State
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.limits import LimitExceeded
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Encoding, Function
from tmpdsl.synth.symbolic.transitions import SymbolicGame, build
from tmpdsl.tree import Struct, struct


@struct
class Gr1Result(Struct):
    realizable: bool
    game: SymbolicGame = field(repr=False)
    levels: dict[int, Function] = field(repr=False)  # flag set -> W[F]
    # Below the full flag set: the level's states, its escape set H_F and its μY iterates
    # (the ranks a strategy plays down).
    level_sets: dict[int, Function] = field(repr=False)
    escapes: dict[int, Function] = field(repr=False)
    level_ranks: dict[int, list[Function]] = field(repr=False)
    reach_sets: tuple[Function, ...] = field(repr=False)
    full_level: fixpoint.Recurrence | None = field(repr=False)  # ranks at every flag set
    losing_initial: State | None
    stats: dict[str, object]
    infinite: bool = False
    fairness: list[Function] = field(default_factory=list, repr=False)
    recurrence: list[Function] = field(default_factory=list, repr=False)
    # (flags, k, j) -> the νX of fairness assumption j at rank k of a level below the full
    # flag set, νX. level ∧ (cpre(H_F ∨ Y_{k-1}) ∨ (¬A_j ∧ cpre(H_F ∨ X))), for the ranks
    # whose states wait for the environment (`_level_region`: there it is Y_{k-1} ∪ S_j).
    level_waits: dict[tuple[int, int, int], Function] = field(default_factory=dict, repr=False)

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


def _level_region(level: Function, escape: Function, fairness: list[Function],
                  cpre: Callable[[Function], Function], waits: dict[tuple[int, int, int], Function],
                  flags: int, bound: Function) -> tuple[Function, list[Function]]:
    """W[F] = μY. ∨ⱼ νX. level ∧ (cpre(H ∨ Y) ∨ (¬Aⱼ ∧ cpre(H ∨ X))) and its ranks, computed
    as Zielonka's algorithm solves this co-Büchi game (reach H, or end up avoiding some Aⱼ
    forever), alternating two fixpoints until the second is empty:

    - attractor: R := R ∪ (level ∧ cpre(H ∨ R)), one rank per round, until it stops growing;
    - waiting: Sⱼ = νS. (level ∖ R) ∧ ¬Aⱼ ∧ cpre(H ∨ R ∨ S) (stay where Aⱼ fails, or enter
      R or H); R := R ∪ ⋃ⱼ Sⱼ as one rank.

    The same region as the nested fixpoint: R only ever holds winning states, and when every
    Sⱼ is empty R is a fixpoint of the μY step (its νX adds a subset of some Sⱼ), so it holds
    the least one. It is cheaper because the νX runs once per waiting rank, not once per
    μY round (kitchen_fair at N = 40: 2 waiting ranks, 43 cpres instead of 143). The ranks
    keep the strategy's contract (`Gr1Strategy`, `gr1_trees`): an attractor rank's states
    move down a rank; at a waiting rank k, cpre(H ∨ Y_{k-1}) ∩ level = Y_{k-1} (R is closed),
    so the νX of assumption j is exactly Y_{k-1} ∪ Sⱼ (kept in `waits`) and lies in Y_k.

    `bound` is a superset of W[F] (the levels above: a play won from flags F is won from
    more flags too). Each Sⱼ lies in W[F], so its νS starts from `outside ∧ bound` instead
    of `outside`: the same greatest fixpoint (every iterate still holds Sⱼ and they shrink),
    reached in fewer rounds, as the erosion down to the safe states was already paid for
    above (kitchen_fair at N = 40: 19 waiting cpres -> 4)."""
    false = level & ~level
    won = false
    ranks = [won]
    while True:
        while True:
            grown = won | (level & cpre(escape | won))
            if grown == won:
                break
            won = grown
            ranks.append(won)
        stay: list[Function] = []
        for a in fairness:
            outside = level & ~won & ~a & bound
            s = outside
            while s != false:
                s_next = outside & cpre(escape | won | s)
                if s_next == s:
                    break
                s = s_next
            stay.append(s)
        waiting = false
        for s in stay:
            waiting |= s
        if waiting == false:
            return won, ranks
        for j, s in enumerate(stay):
            waits[(flags, len(ranks), j)] = won | s
        won |= waiting
        ranks.append(won)


def solve_gr1(game: Game, *, deadline: float | None = None,
              vectorizer: Vectorizer | None = None) -> Gr1Result:
    """`vectorizer`: the game's evaluator when an earlier stage made one (its tables are
    not evaluated twice: about 0.1 s of the BDDs' construction at N = 40)."""
    t0 = time.monotonic()
    g = build(game, Encoding.of(game, vectorizer))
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
    level_sets: dict[int, Function] = {}
    escapes: dict[int, Function] = {}
    level_ranks: dict[int, list[Function]] = {}
    waits: dict[tuple[int, int, int], Function] = {}
    full_level: fixpoint.Recurrence | None = None
    if objective.infinite:
        full_level = fixpoint.gr1(g, recurrence or [g.domain], fairness or [g.domain], g.safe,
                                  tick=tick)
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
        # W[F] ⊆ W[F'] for every F' ⊇ F: the levels one flag up bound this one.
        bound = g.safe
        for i in range(len(reach)):
            if not flags >> i & 1:
                bound &= levels[flags | 1 << i]
        won, iterates = _level_region(level, escape, fairness, cpre, waits, flags, bound)
        levels[flags] = won
        level_sets[flags], escapes[flags], level_ranks[flags] = level, escape, iterates
    result = Gr1Result(False, g, levels, level_sets, escapes, level_ranks, reach, full_level,
                       None, {}, objective.infinite, fairness, recurrence, waits)
    losing_set = g.initial & ~result.region
    result.realizable = losing_set == false
    if not result.realizable:
        safe_losing = losing_set & g.safe
        result.losing_initial = enc.pick_state(safe_losing if safe_losing != false else losing_set)
    result.stats = {"states": game.state_count, "levels": len(levels),
                    "bdd_nodes": len(enc.bdd), "total_s": time.monotonic() - t0}
    return result


# ---------------------------------------------------------------- the strategy

Memory = tuple[int, int]  # (reach flags of the states before this one, goal pursued)


class Gr1Strategy:
    """The winning strategy with memory read off a `Gr1Result` (the contract of the emitted
    controller: `decide(state, memory) -> (move, next_memory)`, `INITIAL_MEMORY`).

    Below the full flag set it plays the level's μY ranks down toward the escape set H_F,
    and where it cannot, stays in the νX of the least fairness assumption j whose X holds
    the state (j never grows while the rank stays: a play stuck there misses Aⱼ forever).
    At the full flag set it is the classic GR(1) strategy over `fixpoint.gr1`'s ranks: in a
    state of the goal pursued it moves into Z and pursues the next goal."""

    INITIAL_MEMORY: Memory = (0, 0)

    def __init__(self, result: Gr1Result):
        self.result = result
        self.g = result.game
        self.full = (1 << len(result.reach_sets)) - 1
        self._answers: dict[Function, Function] = {}
        # The νX sets the solve already knows (waiting ranks below the full flag set).
        self._unfair: dict[tuple[int, int, int, int], Function] = {
            (flags, -1, k, j): x for (flags, k, j), x in result.level_waits.items()}
        # The goals `fixpoint.gr1` was solved for, in its order (`true`: safety alone).
        self.goal_sets = result.recurrence or [self.g.domain]

    def _flags(self, state: State) -> int:
        enc = self.g.enc
        return sum(1 << i for i, r in enumerate(self.result.reach_sets) if enc.contains(r, state))

    def _moves_into(self, state: State, target: Function) -> tuple[int, ...]:
        """The robot moves from `state` whose every environment answer is in target."""
        if target not in self._answers:
            self._answers[target] = fixpoint.answer(self.g, target)
        return fixpoint.moves_into(self.g, self._answers[target], state)

    @staticmethod
    def _rank(enc: Encoding, iterates: list[Function], state: State) -> int:
        return next(k for k, y in enumerate(iterates) if enc.contains(y, state))

    def _unfair_set(self, key: tuple[int, int, int, int], reach: Function, within: Function,
                    escape: Function, assumption: Function) -> Function:
        """νX. within ∧ (reach ∨ (¬A ∧ cpre(escape ∨ X)))."""
        if key not in self._unfair:
            x = within
            while True:
                x_next = within & (reach | (~assumption & fixpoint.cpre(self.g, escape | x)))
                if x_next == x:
                    break
                x = x_next
            self._unfair[key] = x
        return self._unfair[key]

    def _toward(self, state: State, key: tuple[int, int], iterates: list[Function],
                reach_of: Callable[[int], Function], within: Function,
                escape: Function) -> tuple[int, ...]:
        enc = self.g.enc
        k = self._rank(enc, iterates, state)
        moves = self._moves_into(state, escape | iterates[k - 1])
        if moves:
            return moves
        for j, a in enumerate(self.result.fairness):
            x = self._unfair_set((*key, k, j), reach_of(k), within, escape, a)
            if enc.contains(x, state):
                return self._moves_into(state, escape | x)
        return ()

    def decide(self, state: State, memory: Memory) -> tuple[int, Memory] | None:
        """The first allowed move (the game's move order) and the next memory."""
        allowed = self.allowed(state, memory)
        return None if allowed is None else (allowed[0][0], allowed[1])

    def allowed(self, state: State, memory: Memory) -> tuple[tuple[int, ...], Memory] | None:
        """Every move the strategy may play in `state` with `memory` (the game's move order;
        each one wins: it lowers the rank, enters the escape set, or stays in the νX of the
        least fairness assumption holding the state) and the next memory; None outside the
        region of the memory's mode or once a finite play is over."""
        res = self.result
        enc = self.g.enc
        flags = memory[0] | self._flags(state)
        mode = memory[1]
        if not enc.contains(res.levels[flags], state):
            return None
        if flags != self.full:
            level, escape = res.level_sets[flags], res.escapes[flags]
            iterates = res.level_ranks[flags]

            def level_reach(k: int) -> Function:
                return level & fixpoint.cpre(self.g, escape | iterates[k - 1])

            moves = self._toward(state, (flags, -1), iterates, level_reach, level, escape)
            return (moves, (flags, 0)) if moves else None
        if not res.infinite:
            return None  # the play is over: every reach goal has held
        assert res.full_level is not None
        z = res.full_level.region
        goals = self.goal_sets
        if enc.contains(goals[mode], state):
            moves = self._moves_into(state, z)
            return (moves, (flags, (mode + 1) % len(goals))) if moves else None
        iterates = res.full_level.ranks[mode]
        to_goal = goals[mode] & self.g.safe & fixpoint.cpre(self.g, z)

        def reach(k: int) -> Function:
            return to_goal | (self.g.safe & fixpoint.cpre(self.g, iterates[k - 1]))

        moves = self._toward(state, (flags, mode), iterates, reach, z, enc.bdd.false)
        return (moves, (flags, mode)) if moves else None
