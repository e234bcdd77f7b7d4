"""Why a spec is unrealizable, read off the symbolic engine's sets (SymbolicResult -> lines).

The text is the exact engine's (`tmpdsl.synth.exact.explain`); only the environment's answers
come from BDDs instead of an enumeration: for one state s and robot move m, the successor set
is built member by member from the same relations the solver quantifies (robot half, then
each member's options — its enabled actions' writes, or none — within its step window), so a
losing answer, an unsafe one, and "every answer loses" are each one BDD operation even where
the agents have thousands of joint answers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, cast

from tmpdsl.game.game import Game, State
from tmpdsl.synth.symbolic.encoding import Function
from tmpdsl.synth.symbolic.solve import SymbolicResult

if TYPE_CHECKING:
    from tmpdsl.synth.exact import ExactResult


class _Membership:
    """What `exact.explain` reads of a result besides the answers: the losing initial state,
    and whether a state is won (a walk down the region's BDD)."""

    def __init__(self, result: SymbolicResult):
        self.losing_initial = result.losing_initial
        self._result = result

    def rank(self, state: State) -> int | None:
        return 0 if self._result.enc.contains(self._result.region, state) else None


def successors(result: SymbolicResult, state: State, move: int) -> Function:
    """Every successor of `state` under robot move `move` (a set over the next variables),
    with `assume always` applied: the semantics' `successors`, as one BDD."""
    g = result.game
    enc = g.enc
    here = enc.assignment(state)

    def at_state(u: Function) -> Function:
        return enc.bdd.let(here, u) if here else u

    mv = next(m for m in g.moves if m.index == move)
    succ = at_state(mv.relation)  # the robot's half: over the non-cell next vars
    for member in g.members:
        options: list[tuple[Function, tuple[str, ...]]] = []
        for act in member.actions:
            if enc.contains(act.enabled, state):
                options.append((at_state(act.writes), act.written_vars))
        if not options:
            options.append((enc.bdd.true, ()))
        out = enc.bdd.false
        for writes, qvars in options:
            kept = enc.bdd.exist(qvars, succ) if qvars else succ
            out |= kept & writes
        succ = out
        for window, _ in member.axes:
            succ &= at_state(window)
    return succ & g.invariant_next


Answer = tuple[State | None, State | None, bool]


def answers(result: SymbolicResult) -> Callable[[State, int], Answer]:
    """(state, robot move) -> (a losing answer, a losing answer that breaks
    a requirement, whether every answer loses)."""
    enc = result.enc
    region_next = enc.prime(result.region)
    unsafe_next = ~enc.prime(result.game.safe)

    def answer(state: State, move: int) -> Answer:
        succ = successors(result, state, move)
        losing = succ & ~region_next
        every = (succ & region_next) == enc.bdd.false
        return (_pick_next(result, losing), _pick_next(result, losing & unsafe_next), every)

    return answer


def _pick_next(result: SymbolicResult, u: Function) -> State | None:
    enc = result.enc
    if u == enc.bdd.false:
        return None
    to_current = {"t" + v[1:]: v for v in enc.current_vars}
    return enc.pick_state(enc.bdd.let(to_current, u) if to_current else u)


def explain(game: Game, result: SymbolicResult) -> list[str]:
    """Why the spec is unrealizable, in the spec's names ([] if realizable)."""
    from tmpdsl.synth import exact

    if result.realizable:
        return []
    return exact.explain(game, cast("ExactResult", _Membership(result)), answers_of=answers(result))


__all__ = ["answers", "explain", "successors"]
