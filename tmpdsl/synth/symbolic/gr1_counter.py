"""The environment's winning strategy of an unrealizable GR(1) game (Gr1Result -> Gr1Counter).

The dual of `gr1.solve_gr1`'s fixpoints, over the same sets. `epre(X)` is the dual of the
concurrent Cpre: whatever enabled move the robot makes, some environment answer lands in X
(a robot with no move is in every epre). The environment's region at each flag set F is the
complement of the robot's W[F] (tests/synth/test_gr1_counter.py checks it against the
reference `semantics.solve_gr1`, state by state):

- F below every flag (L the level's states, H its escape set, Aⱼ the fairness assumptions,
  `true` when there are none): the environment keeps the play out of H (a new reach goal
  only in a state the robot loses at the higher level) while meeting each Aⱼ again and again:
  C_F = νY. ∧ⱼ μX. ¬L ∨ (epre(¬H ∧ Y) ∧ (Aⱼ ∨ epre(¬H ∧ X)));
- every flag, infinite plays (Gᵢ the recurrence goals, S the safe states):
  ¬Z = μZ'. ∨ᵢ νY. ∧ⱼ μX. ¬S ∨ ((¬Gᵢ ∨ epre Z') ∧ epre Y ∧ (Aⱼ ∨ epre X)).

The strategy (`answer`) has memory (goal i kept from recurring, fairness assumption j
pursued). At every flag: in rank k of Z' (the least iterate holding the state) and its νY for
goal i, a state of Gᵢ is answered into Z'ₖ₋₁ (the rank falls, so this happens finitely
often); otherwise the μX rank r toward Aⱼ falls, and in Aⱼ (r = 1) the answer stays in the
νY and j moves on. On every cycle the rank of Z' is constant, so Gᵢ never holds there and
every Aⱼ holds somewhere: a play against it is a lasso fair for the environment that misses
goal i (or it breaks a requirement, or leaves the robot without a move). Below every flag
the same with the unmet reach goals in place of Gᵢ.
"""

from __future__ import annotations

import time
from dataclasses import field

from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State
from tmpdsl.limits import LimitExceeded
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Function
from tmpdsl.synth.symbolic.gr1 import Gr1Result
from tmpdsl.synth.symbolic.transitions import SymbolicGame
from tmpdsl.tree import Record, Struct, record, struct

ANSWER_SCAN = 5000  # environment answers looked at per robot move (then the first inside)

# (goal i kept from recurring, fairness assumption j pursued)
CounterMemory = tuple[int, int]


@struct
class _Level(Struct):
    """A flag set below every flag: C_F and, per fairness assumption, its μX iterates."""

    region: Function  # C_F (¬L included)
    not_escape: Function  # ¬H_F
    iterates: list[list[Function]]


@struct
class _Full(Struct):
    """Every flag: the iterates Z'₀ = ∅ ⊆ Z'₁ ⊆ … and νY per (rank, goal)."""

    ranks: list[Function] = field(default_factory=list)
    y: list[list[Function]] = field(default_factory=list)  # y[k - 1][i]: νY of rank k
    x: dict[tuple[int, int, int], list[Function]] = field(default_factory=dict)
    complete: bool = False


@record
class Answer(Record):
    """The environment's answer to one robot move."""

    state: State
    memory: CounterMemory
    target: str  # "unsafe" | "stays" (inside its region, rank kept) | "falls" (rank fell)


class SafeMoves:
    """The robot's moves from a state after which it can stay safe forever whatever the
    environment does (every answer in νX. safe ∧ cpre X), on any symbolic game: a reach
    game's trap needs them, not the GR(1) counter-strategy."""

    def __init__(self, g: SymbolicGame):
        self.g = g
        self._answers: Function | None = None
        self._safe_answers: Function | None = None

    def __call__(self, state: State) -> frozenset[int]:
        g = self.g
        if self._answers is None:
            keep = fixpoint.greatest(lambda x: g.safe & fixpoint.cpre(g, x), g.safe)
            self._answers = fixpoint.env_answer(g, g.enc.prime(keep))
        return self._moves_into(self._answers, state)

    def answered_safely(self, state: State) -> frozenset[int]:
        """The robot's moves from `state` no answer of the environment to which breaks a
        requirement (a told play need not look for such an answer)."""
        if self._safe_answers is None:
            self._safe_answers = fixpoint.env_answer(self.g, self.g.enc.prime(self.g.safe))
        return self._moves_into(self._safe_answers, state)

    def _moves_into(self, phi: Function, state: State) -> frozenset[int]:
        return frozenset(fixpoint.moves_into(self.g, phi, state))

class Gr1Counter:
    """The environment's strategy of an unrealizable `Gr1Result` (see the module docstring).
    Sets are computed on first use, per flag set; `deadline` bounds every fixpoint."""

    def __init__(self, game: Game, result: Gr1Result, *, deadline: float | None = None):
        self.game = game
        self.result = result
        self.g = result.game
        self.enc = self.g.enc
        self.deadline = deadline
        self.full_flags = (1 << len(result.reach_sets)) - 1
        self.fairness = list(result.fairness) or [self.g.domain]
        self.goals = list(result.recurrence) or [self.g.domain]
        self._levels: dict[int, _Level] = {}
        self._full = _Full()
        self.false = self.enc.bdd.false
        self._safe = SafeMoves(self.g)

    # ------------------------------------------------------------ sets

    def _tick(self) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise LimitExceeded("time", "time limit reached: the environment's strategy ran past its deadline")

    def epre(self, x: Function) -> Function:
        """The states where every enabled robot move has an answer in x."""
        self._tick()
        d = self.g.domain
        return d & ~fixpoint.cpre(self.g, d & ~x)

    def flags_of(self, state: State) -> int:
        return sum(1 << i for i, r in enumerate(self.result.reach_sets) if self.enc.contains(r, state))

    def level(self, flags: int) -> _Level:
        """C_F below every flag (the finite objective at every flag has no such set)."""
        if flags not in self._levels:
            d = self.g.domain
            res = self.result
            outside = d & ~res.level_sets[flags]
            not_h = d & ~res.escapes[flags]
            y = d
            while True:
                stay = self.epre(not_h & y)
                y_next = d
                for a in self.fairness:
                    y_next &= self._attract(outside, stay, a, not_h)[-1]
                if y_next == y:
                    break
                y = y_next
            stay = self.epre(not_h & y)
            iterates = [self._attract(outside, stay, a, not_h) for a in self.fairness]
            self._levels[flags] = _Level(y, not_h, iterates)
        return self._levels[flags]

    def _attract(self, base: Function, stay: Function, assumption: Function,
                 within: Function) -> list[Function]:
        """The iterates ∅ ⊆ X₁ ⊆ … of μX. base ∨ (stay ∧ (A ∨ epre(within ∧ X))): the
        environment's attractor to A, keeping to `stay` (or `base`, where it has won)."""
        out = [self.false]
        while True:
            nxt = base | (stay & (assumption | self.epre(within & out[-1])))
            if nxt == out[-1]:
                return out
            out.append(nxt)

    def _full_y(self, z_prev: Function, i: int) -> Function:
        d = self.g.domain
        unsafe = d & ~self.g.safe
        avoid = (d & ~self.goals[i]) | self.epre(z_prev)
        y = d
        while True:
            stay = avoid & self.epre(y)
            y_next = d
            for a in self.fairness:
                y_next &= self._attract(unsafe, stay, a, d)[-1]
            if y_next == y:
                return y
            y = y_next

    def _extend(self) -> bool:
        """One more iterate of Z' (False once it is complete)."""
        f = self._full
        if not f.ranks:
            f.ranks.append(self.false)
        if f.complete:
            return False
        z_prev = f.ranks[-1]
        ys = [self._full_y(z_prev, i) for i in range(len(self.goals))]
        z = self.false
        for y in ys:
            z |= y
        if z == z_prev:
            f.complete = True
            return False
        f.ranks.append(z)
        f.y.append(ys)
        return True

    def full_rank_of(self, state: State) -> int | None:
        """The least k with the state in Z'ₖ (computing Z' as far as needed), None when the
        state is outside ¬Z (the robot wins it)."""
        f = self._full
        k = 1
        while True:
            if k >= len(f.ranks) and not self._extend():
                return None
            if self.enc.contains(f.ranks[k], state):
                return k
            k += 1

    def full_region(self) -> Function:
        """¬Z at every flag (unsafe states included)."""
        while self._extend():
            pass
        return self._full.ranks[-1]

    def region(self, flags: int) -> Function:
        """The environment's region at a flag set: the states it wins from (¬L included
        below every flag; unsafe states included)."""
        if flags == self.full_flags:
            if not self.result.infinite:
                return self.g.domain & ~self.g.safe
            return self.full_region()
        return self.level(flags).region

    def _full_x(self, k: int, i: int, j: int) -> list[Function]:
        f = self._full
        key = (k, i, j)
        if key not in f.x:
            d = self.g.domain
            unsafe = d & ~self.g.safe
            y = f.y[k - 1][i]
            stay = ((d & ~self.goals[i]) | self.epre(f.ranks[k - 1])) & self.epre(y)
            f.x[key] = self._attract(unsafe, stay, self.fairness[j], d)
        return f.x[key]

    def safe_moves(self, state: State) -> frozenset[int]:
        """The robot's moves from `state` after which it can stay safe forever whatever the
        environment does (every answer in νX. safe ∧ cpre X): the robot's best effort in a
        told play prefers them, so that a requirement breaks only where it must."""
        return self._safe(state)

    # ------------------------------------------------------------ the strategy

    def missed_goal(self, flags: int, memory: CounterMemory) -> tuple[str, int]:
        """What a play kept in this mode misses: ("reach", flags) below every flag (the
        reach goals outside `flags`), ("recurrence", i) at every flag."""
        if flags != self.full_flags:
            return ("reach", flags)
        return ("recurrence", memory[0])

    def target(self, state: State, flags: int, memory: CounterMemory
               ) -> tuple[Function, CounterMemory, str] | None:
        """The set the answer must land in from `state` (safe, flags so far `flags`), the
        memory after it, and whether the rank stays or falls; None when the robot wins the
        state (it is outside the environment's region)."""
        enc = self.enc
        i, j = memory
        if flags != self.full_flags:
            lv = self.level(flags)
            if not enc.contains(lv.region, state):
                return None
            its = lv.iterates[j]
            r = next(n for n, x in enumerate(its) if n and enc.contains(x, state))
            if r == 1:
                return (lv.not_escape & lv.region, (i, (j + 1) % len(self.fairness)), "stays")
            return (lv.not_escape & its[r - 1], (i, j), "stays")
        if not self.result.infinite:
            return None
        k = self.full_rank_of(state)
        if k is None:
            return None
        ys = self._full.y[k - 1]
        if not enc.contains(ys[i], state):
            i, j = next(n for n, y in enumerate(ys) if enc.contains(y, state)), 0
        if enc.contains(self.goals[i], state):
            return (self._full.ranks[k - 1], (i, j), "falls")
        its = self._full_x(k, i, j)
        r = next(n for n, x in enumerate(its) if n and enc.contains(x, state))
        if r == 1:
            return (ys[i], (i, (j + 1) % len(self.fairness)), "stays")
        return (its[r - 1], (i, j), "stays")

    def answer(self, state: State, flags: int, memory: CounterMemory, move: int,
               prefer: frozenset[State] = frozenset()) -> Answer | None:
        """The environment's answer to robot move `move` in `state`: a successor that breaks
        a requirement if there is one, else one in the target set (one in `prefer` first,
        then one where the agents stay, then the first in the order of
        `semantics.env_successors`; past ANSWER_SCAN answers, among those seen). None when the robot wins the state or no answer lands in
        the target (which a correct strategy never sees for an enabled move)."""
        game = self.game
        half = sem.robot_step(game, state, move)
        if half is None:
            return None
        aim = self.target(state, flags, memory)
        if aim is None:
            return None
        target, after, how = aim
        agents = [c for c, comp in enumerate(game.components) if comp.owner == "agent"]
        inside: list[State] = []
        for n, t in enumerate(sem.env_successors(game, state, half)):
            if not sem.is_safe(game, t):
                return Answer(t, after, "unsafe")
            if self.enc.contains(target, t):
                inside.append(t)
            if n >= ANSWER_SCAN and inside:
                break  # enough looked at: the preferences choose among these
        if not inside:
            return None
        for t in inside:
            if t in prefer:
                return Answer(t, after, how)
        for t in inside:
            if all(t[c] == state[c] for c in agents):
                return Answer(t, after, how)
        return Answer(inside[0], after, how)
