"""Closed-loop verification of a controller against a GR(1) objective, state by state.

Used for every game with several goals, recurrence or fairness (`Game.objective().is_gr1`)
and for every controller with memory (`Controller.INITIAL_MEMORY` not None). The closed
loop's nodes are (game state, the controller's memory, the reach goals met so far): the
memory is the controller's own, asked of `decide(state, memory) -> (action,
next_memory)` and carried along each play; the reach flags are tracked here, from the
states, independently of what the controller remembers. The judge is
`tmpdsl.game.closed_loop.check_closed_loop` over the reference semantics: every reached
state satisfies the requirements, the controller has an enabled robot action wherever the
play goes on, and no reachable cycle that is fair for the environment (it meets every
`always eventually` assumption) misses a goal (a recurrence goal, or "every reach goal
held"); on finite plays (reach goals only) no cycle comes before every reach goal has
held. A failure is the losing lasso: a stem from an initial state and a cycle.

Exhaustive over the reachable product (state x memory x flags), up to `max_states` nodes
(default `DEFAULT_MAX_STATES`): past it, or past the deadline, the verdict is "limit",
never a pass.
"""

from __future__ import annotations

import time
import types
from collections.abc import Callable, Hashable

from tmpdsl.game import closed_loop
from tmpdsl.game.game import Game, State
from tmpdsl.verify.common import Checker, Failure, Step, Verdict, describe_memory

DEFAULT_MAX_STATES = 1_000_000


def needs_gr1_check(game: Game, module: types.ModuleType) -> bool:
    """Whether `module`'s controller is checked here: the game's objective is GR(1) (it
    is not one reach goal), or the controller carries memory."""
    controller = getattr(module, "Controller", None)
    return game.objective().is_gr1 or getattr(controller, "INITIAL_MEMORY", None) is not None


def verify_gr1(game: Game, module: types.ModuleType, *, max_states: int | None = None,
               deadline: float | None = None, check_step: bool = True,
               progress: Callable[[int], None] | None = None) -> Verdict:
    """Check the closed loop of `module`'s controller (with memory or without) against the
    game's whole objective from every initial state; see the module doc."""
    t0 = time.monotonic()
    checker = Checker(game, module, check_step)

    def decide(state: State, memory: Hashable) -> tuple[int, Hashable]:
        move, next_memory, failure, message = checker.choose_with_memory(state, memory)
        if failure is not None:
            raise closed_loop.PolicyFault(failure, message, move)
        assert move is not None
        return move, next_memory

    def result(status: str, states: int, failure: Failure | None = None, message: str = "",
               play: tuple[Step, ...] = (), extra: dict[str, object] | None = None) -> Verdict:
        details: dict[str, object] = {"step_checked": checker.check_step, "method": "states",
                                      "memory": checker.has_memory}
        details.update(extra or {})
        return Verdict(status, states, len(initial), failure, message, play,  # type: ignore[arg-type]
                       time.monotonic() - t0, details)

    from tmpdsl.game import semantics

    initial = semantics.initial_states(game)
    try:
        verdict = closed_loop.check_closed_loop(
            game, decide, checker.initial_memory,
            max_nodes=max_states or DEFAULT_MAX_STATES, deadline=deadline, progress=progress)
    except closed_loop.ClosedLoopLimit as limit:
        return result("limit", limit.explored, message=limit.message)
    if verdict.wins:
        return result("verified", verdict.explored)
    states = verdict.prefix + verdict.cycle[1:]
    play = tuple(Step(s, move, describe_memory(game, memory) if checker.has_memory else None)
                 for s, move, memory in zip(states, verdict.moves, verdict.memories))
    extra: dict[str, object] = {}
    if verdict.cycle:
        extra["cycle_start"] = len(verdict.prefix) - 1
    if verdict.goal is not None:
        extra["goal"] = verdict.goal
    return result("failed", verdict.explored, _failure(verdict.failure),
                  _message(game, verdict), play, extra)


def _failure(kind: str | None) -> Failure:
    """closed_loop's failure kinds in verify's words (a controller's faults keep theirs)."""
    match kind:
        case "no_move":
            return "no_action"
        case "unsafe" | "disabled" | "loop" | "outside" | "error" | "no_action" | \
                "unknown_action" | "tracking":
            return kind
        case _:
            return "error"


def _message(game: Game, verdict: closed_loop.Verdict) -> str:
    match verdict.failure:
        case "unsafe":
            from tmpdsl.game import semantics

            broken = [r.name for r in game.requires
                      if not semantics.holds(game, r.body, verdict.prefix[-1])]
            if not broken:
                return "a requirement is violated"
            return (f"requirement {broken[0]} is violated" if len(broken) == 1 else
                    f"requirements {', '.join(broken)} are violated")
        case "no_move":
            return "the controller plays nothing, but the play goes on"
        case _:
            return verdict.reason


__all__ = ["DEFAULT_MAX_STATES", "needs_gr1_check", "verify_gr1"]
