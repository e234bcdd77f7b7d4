"""Closed-loop verification: a controller module + a spec's Game -> a Verdict.

Independent of how the controller was made: the module is only asked, state by state, what
`Controller.decide(state)` plays (the flat mapping of LANGUAGE.md), and every answer is
checked against the reference semantics (`tmpdsl.game.semantics`): the action is one of the
game's robot moves and enabled, every state of every play from every initial state
satisfies the requirements, and every play reaches the goal (the closed loop has no cycle
and no dead end short of the goal). Where the module also supports
`Controller(robot_state).step(observation)`, its tracked state after the step is checked
against the move's effects.

The check is exhaustive over the states the closed loop reaches, by one of two methods:
state by state here (past `max_states` it stops with a "limit" verdict rather than guess),
or set-based (`tmpdsl.verify.sets`, vectorized over the agents' cells) wherever every agent
moves on a grid without variables or actions.
"""

from __future__ import annotations

import time
import types
from collections.abc import Callable
from typing import Literal

from tmpdsl.game import semantics
from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.verify.common import (
    Checker,
    ControllerLoadError,
    Failure,
    Step,
    Verdict,
    load_controller,
)

DEFAULT_MAX_STATES = 1_000_000


Method = Literal["auto", "states", "sets"]


def verify_controller(game: Game, module: types.ModuleType, *, max_states: int | None = None,
                      deadline: float | None = None, check_step: bool = True,
                      progress: Callable[[int], None] | None = None,
                      method: Method = "auto", step_every_state: bool = True) -> Verdict:
    """Check the closed loop of `module`'s controller and the game's environment from every
    initial state and return the first failure, or "verified".

    `method`: "states" enumerates closed-loop states one by one (depth first, at most
    `max_states`, default `DEFAULT_MAX_STATES`); "sets" is the set-based check of
    `tmpdsl.verify.sets` (exhaustive too, for games whose agents move on grids without
    variables or actions; bounded only by an explicit `max_states`);
    "auto" uses the set-based check wherever it applies (it is faster on every grid game
    measured) and the state-by-state one elsewhere. `step_every_state=False` lets the
    set-based check test `step()` tracking once per (robot part, move, successor robot
    part) rather than at every state."""
    from tmpdsl.verify import gr1 as verify_gr1
    from tmpdsl.verify import sets as verify_sets

    if verify_gr1.needs_gr1_check(game, module):
        if method == "sets" or (method == "auto" and verify_sets.applicable(game)):
            if not verify_sets.applicable(game):
                raise ValueError("the set-based check needs agents that move on grids without "
                                 "variables or actions")
            from tmpdsl.verify.gr1_sets import verify_gr1_sets

            return verify_gr1_sets(game, module, deadline=deadline, check_step=check_step,
                                   max_states=max_states, progress=progress,
                                   step_every_state=step_every_state)
        return verify_gr1.verify_gr1(game, module, max_states=max_states, deadline=deadline,
                                     check_step=check_step, progress=progress)
    if method == "sets" or (method == "auto" and verify_sets.applicable(game)):
        if not verify_sets.applicable(game):
            raise ValueError("the set-based check needs agents that move on grids without "
                             "variables or actions")
        return verify_sets.verify_sets(game, module, deadline=deadline, check_step=check_step,
                                       progress=progress, max_states=max_states,
                                       step_every_state=step_every_state)
    return _verify_states(game, module, max_states=max_states or DEFAULT_MAX_STATES, deadline=deadline,
                          check_step=check_step, progress=progress)


def _verify_states(game: Game, module: types.ModuleType, *, max_states: int,
                   deadline: float | None, check_step: bool,
                   progress: Callable[[int], None] | None) -> Verdict:
    """Explore the closed loop state by state (depth first)."""
    t0 = time.monotonic()
    checker = Checker(game, module, check_step)
    initial = semantics.initial_states(game)
    WHITE, GREY, BLACK = 0, 1, 2
    colour: dict[State, int] = {}
    chosen: dict[State, int | None] = {}

    def result(status: str, failure: Failure | None = None, message: str = "",
               play: tuple[Step, ...] = ()) -> Verdict:
        return Verdict(status, len(colour), len(initial), failure, message, play,  # type: ignore[arg-type]
                       time.monotonic() - t0, {"step_checked": checker.check_step, "method": "states"})

    # The DFS stack holds (state, successors still to visit); the stack is the play so far.
    stack: list[tuple[State, list[State]]] = []

    def play_so_far() -> tuple[Step, ...]:
        return tuple(Step(s, chosen.get(s)) for s, _ in stack)

    def enter(state: State) -> Verdict | None:
        colour[state] = GREY
        if not semantics.is_safe(game, state):
            return result("failed", "unsafe", "a requirement is violated",
                          play_so_far() + (Step(state, None),))
        if semantics.is_goal(game, state):
            chosen[state] = None
            stack.append((state, []))
            return None
        move, failure, message = checker.choose(state)
        chosen[state] = move
        if failure is not None:
            return result("failed", failure, message, play_so_far() + (Step(state, move),))
        assert move is not None
        stack.append((state, semantics.successors(game, state, move)))
        return None

    for root in initial:
        if colour.get(root, WHITE) == BLACK:
            continue
        bad = enter(root)
        if bad is not None:
            return bad
        while stack:
            state, pending = stack[-1]
            if not pending:
                colour[state] = BLACK
                stack.pop()
                continue
            nxt = pending.pop()
            c = colour.get(nxt, WHITE)
            if c == BLACK:
                continue
            if c == GREY:
                return result("failed", "loop", "the play can go round a cycle and never reach the goal",
                              play_so_far() + (Step(nxt, chosen.get(nxt)),))
            if len(colour) >= max_states:
                return result("limit", None, f"the closed loop has more than {max_states:,} states, the "
                              "exhaustive check's budget")
            if deadline is not None and time.monotonic() > deadline:
                return result("limit", None, "the time limit was reached")
            if progress is not None and len(colour) % 1000 == 0:
                progress(len(colour))
            bad = enter(nxt)
            if bad is not None:
                return bad
    return result("verified")


def describe_play(game: Game, play: tuple[Step, ...], cycle_start: int | None = None
                  ) -> list[str]:
    """A play in the spec's names: one line per round (with the controller's memory on
    arrival where it has memory). For a lasso (`cycle_start`: the index of the state the
    cycle starts from), a line marks where the cycle starts and the last line says it goes
    back there."""
    lines = []
    for k, step in enumerate(play):
        if k == cycle_start:
            lines.append(f"  cycle, repeated forever from round {k}:")
        text = f"  {k}: {describe_state(game, step.state)}"
        if step.memory is not None:
            text += f"  [memory {step.memory}]"
        if step.move is not None:
            text += f"  -> {game.robot_moves[step.move].label}"
        lines.append(text)
    if cycle_start is not None and play:
        lines.append(f"  ... and back to round {cycle_start}")
    return lines


# The name tests/verify/test_verify_sets.py imports (a cross-check test kept unchanged).
_Checker = Checker

__all__ = [
    "DEFAULT_MAX_STATES",
    "ControllerLoadError",
    "Method",
    "Step",
    "Verdict",
    "describe_play",
    "load_controller",
    "verify_controller",
]
