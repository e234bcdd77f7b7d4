"""Fixpoint primitives over a SymbolicGame: controllable predecessor and attractor.

Short free functions in the style of omega's `fixpoint.py`, so that objectives compose from
them: the reach objective is `attractor(g, g.safe & g.goal, g.safe)`, and the GR(1) nested
fixpoint νZ. ∧ᵢ μY. ∨ⱼ νX. (Gᵢ ∧ cpre Z) ∨ cpre Y ∨ (¬Aⱼ ∧ cpre X) is a few lines of
`cpre`, `greatest` and `attractor`-like loops over the same sets.

`cpre(g, X)` is the concurrent Cpre of `tmpdsl.game.semantics`: the states from which some
enabled robot move m makes every environment answer land in X (an answer that breaks
`assume always` is impossible). Computed from the successor side inwards:

  Φ(t)      = invariant(t) → X(t)                       over the next variables
  member i  (last first): its actions substitute what they write (the last writer wins), then
            ∀ next cell within its step: one ∀ per cell axis, ¬∃t.(window ∧ ¬Φ)
  robot     ∃t. Rob(s, t) ∧ Φ(s, t)                     one and-exists

so the universal choice over the agents is an erosion that factorises one member at a time.
"""

from __future__ import annotations

from collections.abc import Callable

from dd import cudd

from tmpdsl.game.game import State
from tmpdsl.synth.symbolic.encoding import Function
from tmpdsl.synth.symbolic.transitions import MemberStep, SymbolicGame
from tmpdsl.tree import Record, Struct, record, struct


def _forall_implies(rel: Function, phi: Function, qvars: tuple[str, ...]) -> Function:
    """∀ qvars. rel → phi."""
    if not qvars:
        return ~rel | phi
    return ~cudd.and_exists(rel, ~phi, qvars)


def member_answer(member: MemberStep, phi: Function) -> Function:
    """∀ answers of one member (its action, then its cell) of a successor predicate."""
    if member.actions:
        out = ~member.idle | phi
        for act in member.actions:
            out &= ~act.enabled | _forall_implies(act.writes, phi, act.written_vars)
        phi = out
    for window, qvars in member.axes:
        phi = _forall_implies(window, phi, qvars)
    return phi


def env_answer(g: SymbolicGame, target_next: Function) -> Function:
    """Φ(s, t_robot): every environment answer to a robot half-step t lands in the target
    (given over the next variables). Reads s (agents' cells and what actions read)."""
    phi = ~g.invariant_next | target_next
    for member in reversed(g.members):
        phi = member_answer(member, phi)
    return phi


def robot_step(g: SymbolicGame, phi: Function) -> Function:
    """∃t. Rob(s, t) ∧ Φ(s, t): one relational product (CUDD's and-exists) with the whole
    robot relation. Taking it one part at a time and uniting the parts was measured no
    faster (kitchen_fair) or 10-20 % slower (patrol) at N = 40: the unions redo, one pair
    at a time, the disjunctions that the product does in one pass."""
    return cudd.and_exists(g.robot, phi, g.robot_vars)


@record
class Step(Record):
    """One controllable predecessor: the target X, Φ = env_answer(X) and robot_step(Φ)."""

    target: Function
    answer: Function
    pre: Function


class Predecessors:
    """Controllable predecessors computed from the last one where the target changed.

    A fixpoint's consecutive targets differ at few robot parts (the values of the non-cell
    components: place, robot and agent variables), e.g. 1-35 of kitchen_fair's 182 at
    N = 40 after the first rounds. When no agent member has actions, Φ(t, s_cells) at a
    robot part t reads X only at t (the members' answers move cells, the invariant is
    read at the successor), so with C the parts where X changed:

      Φ_new = ite(C(t), env_answer(X ∧ C), Φ_old)                    (only C re-eroded)
      X grew:   pre_new = pre_old ∨ ∃t. Rob ∧ (Φ_new ∧ ¬Φ_old)        (∃ distributes over ∨)
      else:     pre_new = (pre_old ∧ ¬D) ∨ ∃t. (Rob ∧ D) ∧ Φ_new       D: the parts with
                                                                     a move into C

    so the cost follows the change, not the set. Exactly the sets `cpre` computes from
    scratch (tests/synth/test_symbolic_incremental.py compares them on random games). With
    member actions (which write agent variables, so Φ at t reads X elsewhere) every
    predecessor is computed whole. Where X changed at too many parts (the first rounds of
    an erosion), it is computed whole too: the update would redo it all and more.

    Every step is kept (up to `KEPT`, the oldest dropped first): a target asked for again
    is answered from it (the GR(1) loops ask for cpre(∅) once per goal, cpre(Z) again in
    the confirming round, and the strategy's extraction Φ of the solve's ranks: `answer`).
    A caller may name a step (`key`): the next step of that name is updated from it or
    from the last step, whichever target it changed less (`gr1`'s μY iterate k of goal i
    in one Z round is close to the one of the round before: patrol)."""

    KEPT = 256  # steps kept (the solve of kitchen_fair at N = 40 makes 50, patrol 62)

    def __init__(self, g: SymbolicGame):
        self.g = g
        enc = g.enc
        parts = set(g.robot_vars)  # next copies of the non-cell components' bits
        self.cell_vars = [v for v in enc.current_vars if "t" + v[1:] not in parts]
        self.part_bits = len(enc.current_vars) - len(self.cell_vars)
        self.local = not any(member.actions for member in g.members)
        self.known: dict[Function, Step] = {}  # by target, oldest first
        self.last: Step | None = None  # the base of the next update
        self.named: dict[object, Step] = {}
        self._moves: Function | None = None
        self._parts: float | None = None

    @property
    def moves(self) -> Function:
        """(s, t) of the robot parts: some move leads from part s to part t (any cells)."""
        if self._moves is None:
            self._moves = self.g.enc.bdd.exist(self.cell_vars, self.g.robot)
        return self._moves

    @property
    def parts(self) -> float:
        """How many robot parts the domain has (bit patterns of the non-cell components)."""
        if self._parts is None:
            b = self.g.enc.bdd
            self._parts = b.count(b.exist(self.cell_vars, self.g.domain), nvars=self.part_bits)
        return self._parts

    def step(self, target: Function, key: object = None) -> Step:
        out = self.known.get(target)
        last = self.last
        if out is None and last is not None and self.local and self.part_bits:
            bases = [last]
            if key in self.named and self.named[key] is not last:
                bases.append(self.named[key])
            out = self._update(bases, target)
        if out is None:
            phi = env_answer(self.g, self.g.enc.prime(target))
            out = Step(target, phi, robot_step(self.g, phi))
        if target not in self.known:
            self.known[target] = out
            if len(self.known) > self.KEPT:
                del self.known[next(iter(self.known))]
        self.last = out
        if key is not None:
            self.named[key] = out
        return out

    def answer(self, target: Function) -> Function:
        """Φ of a target: the kept step's, else computed (and not kept)."""
        kept = self.known.get(target)
        if kept is not None:
            return kept.answer
        return env_answer(self.g, self.g.enc.prime(target))

    def _changed(self, base: Step, target: Function) -> tuple[Function, float]:
        """The robot parts where `target` differs from the base's, and how many."""
        b = self.g.enc.bdd
        changed = b.exist(self.cell_vars, b.apply("xor", target, base.target))
        return changed, b.count(changed, nvars=self.part_bits)

    # Above these shares of changed robot parts a step is computed whole: a grown target's
    # update costs what changed; otherwise the robot step is redone from every part with a
    # move into a changed one, as costly as the whole from about a third (kitchen_fair's
    # safety erosion at N = 40: 34 % changed, 57 % of the parts redone, no faster).
    WHOLE_IF_GROWN = 0.9
    WHOLE_IF_NOT = 1 / 3

    def _update(self, bases: list[Step], target: Function) -> Step | None:
        """The step for `target` from the base it differs least from, or None where it
        changed at too many parts."""
        g = self.g
        enc = g.enc
        b = enc.bdd
        (changed, count), last = min(((self._changed(base, target), base) for base in bases),
                                     key=lambda pair: pair[0][1])
        grew = last.target & ~target == b.false
        if count >= (self.WHOLE_IF_GROWN if grew else self.WHOLE_IF_NOT) * self.parts:
            return None
        changed_next = enc.prime(changed)
        phi = b.ite(changed_next, env_answer(g, enc.prime(target & changed)), last.answer)
        if grew:
            pre = last.pre | robot_step(g, phi & ~last.answer)
        else:
            sources = cudd.and_exists(self.moves, changed_next, g.robot_vars)
            pre = (last.pre & ~sources) | robot_step_from(g, sources, phi)
        return Step(target, phi, pre)


def predecessors(g: SymbolicGame) -> Predecessors:
    """The game's incremental predecessor computer (one per game, built on first use)."""
    got = g.memo.get("predecessors")
    if not isinstance(got, Predecessors):
        got = g.memo["predecessors"] = Predecessors(g)
    return got


def answer(g: SymbolicGame, target: Function) -> Function:
    """env_answer(g, prime(target)), from the step of the same target when cpre made one
    (the strategy's extraction asks for the solve's ranks again)."""
    return predecessors(g).answer(target)


def robot_step_from(g: SymbolicGame, sources: Function, phi: Function) -> Function:
    """robot_step(Φ) inside a set of robot parts (over the current non-cell variables)."""
    return cudd.and_exists(g.robot & sources, phi, g.robot_vars)


def cpre(g: SymbolicGame, target: Function) -> Function:
    """Controllable predecessor of a set over the current variables."""
    return predecessors(g).step(target).pre


def move_pre(g: SymbolicGame, move_relation: Function, phi: Function) -> Function:
    """The states from which one robot move (its relation) is answered inside Φ."""
    return cudd.and_exists(move_relation, phi, g.robot_vars)


def moves_into(g: SymbolicGame, phi: Function, state: State) -> tuple[int, ...]:
    """The moves (`RobotMoveBdd.index`, in move order) enabled in `state` whose every
    environment answer lies in Φ: each decided on its relation and Φ cut to `state` first (a
    small and-exists to a constant per move instead of one over the whole relation per move
    and state); a move whose cut is not a constant is decided on the whole set."""
    enc = g.enc
    here = enc.assignment(state)  # once: `enc.contains` builds it for every set it tests

    def cut(u: Function) -> Function:
        return enc.bdd.let(here, u) if here else u

    true, false = enc.bdd.true, enc.bdd.false
    enabled = [(m, relation) for m, relation in zip(g.moves, g.move_relations)
               if cut(m.enabled) == true]
    if not enabled:
        return ()
    phi_here = cut(phi)
    out = []
    for m, relation in enabled:
        pre = move_pre(g, cut(relation), phi_here)
        if pre == true or (pre != false and enc.contains(move_pre(g, relation, phi), state)):
            out.append(m.index)
    return tuple(out)


@struct
class Attractor(Struct):
    """The layers W_0 ⊆ W_1 ⊆ … of an attractor (W_k: wins within k rounds), and the
    successor predicates Φ_k = env_answer(W_k) behind them (for strategies)."""

    layers: list[Function]
    answers: list[Function]
    complete: bool  # the fixpoint was reached (else stopped early)

    @property
    def region(self) -> Function:
        return self.layers[-1]


def attractor(g: SymbolicGame, target: Function, within: Function, *,
              stop: Callable[[Function], bool] | None = None,
              tick: Callable[[int], None] | None = None) -> Attractor:
    """μY. target ∨ (within ∧ cpre Y), layer by layer. `stop(W_k)` ends it early (e.g. once
    every initial state is inside); `tick(k)` is called every round (deadlines, progress)."""
    layers = [target]
    answers: list[Function] = []
    w = target
    while True:
        if stop is not None and stop(w):
            return Attractor(layers, answers, False)
        if tick is not None:
            tick(len(layers))
        step = predecessors(g).step(w)
        phi = step.answer
        answers.append(phi)
        new = w | (within & step.pre)
        if new == w:
            answers.pop()
            return Attractor(layers, answers, True)
        layers.append(new)
        w = new


def greatest(step: Callable[[Function], Function], start: Function) -> Function:
    """νX. step(X) from `start` (a monotone step that shrinks)."""
    x = start
    while True:
        nxt = step(x)
        if nxt == x:
            return x
        x = nxt


@struct
class Recurrence(Struct):
    """The GR(1) winning region and, per goal, the μY iterates (the ranks toward that goal
    that a strategy with one memory mode per goal plays down)."""

    region: Function
    ranks: list[list[Function]]


def _unfair_step(pre: Callable[[Function], Function], reach: Function,
                 assumption: Function) -> Callable[[Function], Function]:
    """X -> reach ∨ (¬A ∧ pre X): wait where the environment does not meet A."""
    return lambda x: reach | (~assumption & pre(x))


def gr1(g: SymbolicGame, goals: list[Function], assumptions: list[Function],
        within: Function, *, tick: Callable[[], None] | None = None) -> Recurrence:
    """νZ. ∧ᵢ μY. ∨ⱼ νX. within ∧ ((Gᵢ ∧ cpre Z) ∨ cpre Y ∨ (¬Aⱼ ∧ cpre X)): the states from
    which the robot, staying `within`, meets every goal Gᵢ again and again unless the
    environment stops meeting some assumption Aⱼ (`always eventually` on both sides).
    `tick()` is called before every cpre (deadlines).

    The same sets as the literal three loops (`ranks` are the μY iterates of the last Z
    round, the one that confirms the fixpoint), with fewer cpres:
    - goals that hold everywhere `within` leave safety alone: νZ. within ∧ cpre Z, and
      each goal's iterates are [∅, Z] ([∅] when Z is empty);
    - an assumption that holds everywhere `within` makes νX = (Gᵢ ∧ cpre Z) ∨ cpre Y (the
      waiting term is empty);
    - μY stops as soon as (Gᵢ ∧ cpre Z) ∨ cpre Y repeats (every νX, so Y, would repeat);
    - Z shrinks goal by goal (goal i+1 is solved within Z ∧ Y₁ ∧ … ∧ Yᵢ, still a superset
      of the fixpoint, so the sets are unchanged and the last round is the literal one);
    - νX starts from the X of the previous Z round at the same μY round and assumption
      (fixed-point recycling, as slugs' and Browne et al.'s): every operand has only shrunk
      since, so that X is a superset of the new one that the step maps into itself; in
      the first Z round from `within` (the top: a true greatest fixpoint, which the
      recycled start preserves)."""
    false = g.enc.bdd.false

    def pre(x: Function, key: object = None) -> Function:
        if tick is not None:
            tick()
        return within & predecessors(g).step(x, key).pre

    if goals and assumptions and all(within & ~goal == false for goal in goals):
        z = greatest(pre, within)
        return Recurrence(z, [[false, z] if z != false else [false] for _ in goals])
    everywhere = [within & ~a == false for a in assumptions]
    previous: dict[tuple[int, int], list[Function]] = {}  # (goal, assumption) -> X per μY round
    z = within
    while True:
        ranks: list[list[Function]] = []
        z_next = within
        current: dict[tuple[int, int], list[Function]] = {}
        for i, goal in enumerate(goals):
            z_goal = z & z_next  # Z ∧ the Y of the goals before this one
            to_goal = goal & pre(z_goal, ("gr1 goal", i))
            y = false
            iterates = [y]
            last_reach: Function | None = None
            while True:
                reach = to_goal | pre(y, ("gr1 reach", i, len(iterates)))
                if last_reach is not None and reach == last_reach:
                    break
                last_reach = reach
                y_next = false
                for j, assumption in enumerate(assumptions):
                    if everywhere[j]:
                        y_next |= reach
                        continue
                    earlier = previous.get((i, j), [])
                    k = len(iterates) - 1
                    start = earlier[min(k, len(earlier) - 1)] if earlier else within
                    x = greatest(_unfair_step(pre, reach, assumption), start)
                    current.setdefault((i, j), []).append(x)
                    y_next |= x
                if y_next == y:
                    break
                y = y_next
                iterates.append(y)
            ranks.append(iterates)
            z_next &= y
        if z_next == z:
            return Recurrence(z, ranks)
        z = z_next
        previous = current
