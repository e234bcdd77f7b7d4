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

import importlib.util
import sys
import time
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from tmpdsl.game import semantics
from tmpdsl.game.game import Game, State

Failure = Literal["unsafe", "outside", "error", "no_action", "unknown_action", "disabled",
                  "tracking", "loop"]

DEFAULT_MAX_STATES = 1_000_000


class ControllerLoadError(Exception):
    """The controller file cannot be imported or lacks the controller interface."""


@dataclass(frozen=True)
class Step:
    """One round of a play: the state, and the move the controller chose in it (None at
    the end of the play)."""

    state: State
    move: int | None


@dataclass(frozen=True)
class Verdict:
    status: Literal["verified", "failed", "limit"]
    states: int  # closed-loop states explored
    initial: int  # initial states
    failure: Failure | None = None
    message: str = ""
    play: tuple[Step, ...] = ()  # the first losing play (failed), from an initial state
    seconds: float = 0.0
    details: dict[str, object] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "verified"


def load_controller(path: str | Path) -> types.ModuleType:
    """Import a controller module from a file, under a private module name."""
    p = Path(path)
    if not p.is_file():
        raise ControllerLoadError(f"{path}: no such file")
    name = f"_tmpc_controller_{abs(hash(str(p.resolve())))}"
    spec = importlib.util.spec_from_file_location(name, p)
    if spec is None or spec.loader is None:
        raise ControllerLoadError(f"{path}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as e:
        sys.modules.pop(name, None)
        raise ControllerLoadError(f"{path}: cannot import: {type(e).__name__}: {e}") from e
    controller = getattr(module, "Controller", None)
    if controller is None or not callable(getattr(controller, "decide", None)):
        raise ControllerLoadError(f"{path}: defines no Controller with a decide(state) method")
    return module


def _move_index(game: Game) -> dict[tuple[str, tuple[tuple[str, object], ...]], int]:
    return {(m.action, tuple(sorted(m.args))): i for i, m in enumerate(game.robot_moves)}


def _action_key(action: object) -> tuple[str, tuple[tuple[str, object], ...]] | None:
    name = getattr(action, "name", None)
    args = getattr(action, "args", None)
    if not isinstance(name, str):
        return None
    try:
        items = tuple(sorted(dict(args or {}).items()))
    except (TypeError, ValueError):
        return None
    return name, items


class _Checker:
    def __init__(self, game: Game, module: types.ModuleType, check_step: bool):
        self.game = game
        self.controller = module.Controller
        self.outside = getattr(module, "OutsideWinningRegion", None)
        self.moves = _move_index(game)
        self.check_step = check_step
        self.robot_names = [c.name for c in game.components if c.owner in ("robot", "outline")]

    def choose(self, state: State) -> tuple[int | None, Failure | None, str]:
        """The controller's move in a non-goal state, or the failure it makes there."""
        game = self.game
        mapping = game.state_mapping(state)
        try:
            action = self.controller.decide(mapping)
        except Exception as e:  # noqa: BLE001 - a controller's fault is a verdict
            if self.outside is not None and isinstance(e, self.outside):
                return None, "outside", "the controller says the state is outside its winning region"
            return None, "error", f"decide raised {type(e).__name__}: {e}"
        if action is None:
            return None, "no_action", "the controller plays nothing, but the goal does not hold"
        key = _action_key(action)
        if key is None or key not in self.moves:
            return None, "unknown_action", f"the controller plays {action!r}, not a robot action of the spec"
        move = self.moves[key]
        if semantics.robot_step(game, state, move) is None:
            return move, "disabled", f"the controller plays {game.robot_moves[move].label}, which is not enabled here"
        if self.check_step:
            problem = self._check_step(state, mapping, move)
            if problem:
                return move, "tracking", problem
        return move, None, ""

    def _check_step(self, state: State, mapping: dict[str, object], move: int) -> str:
        game = self.game
        robot = {k: mapping[k] for k in self.robot_names if k in mapping}
        observation = {k: v for k, v in mapping.items() if k not in robot}
        try:
            ctl = self.controller(robot)
        except TypeError:
            self.check_step = False  # this module cannot start from a given state
            return ""
        try:
            action = ctl.step(observation)
            tracked = dict(ctl.state)
        except Exception as e:  # noqa: BLE001
            return f"step raised {type(e).__name__}: {e}"
        if _action_key(action) != _action_key_of_move(game, move):
            return f"step plays {action!r} where decide plays {game.robot_moves[move].label}"
        half = semantics.robot_step(game, state, move)
        assert half is not None
        expected = game.state_mapping(tuple(half))
        wrong = sorted(k for k in robot if tracked.get(k) != expected[k])
        if wrong:
            got = ", ".join(f"{k} = {tracked.get(k)!r}" for k in wrong)
            want = ", ".join(f"{k} = {expected[k]!r}" for k in wrong)
            return f"after {game.robot_moves[move].label} the controller tracks {got}, the spec gives {want}"
        return ""


def _action_key_of_move(game: Game, move: int) -> tuple[str, tuple[tuple[str, object], ...]]:
    m = game.robot_moves[move]
    return m.action, tuple(sorted(m.args))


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
    from tmpdsl.verify import sets as verify_sets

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
    checker = _Checker(game, module, check_step)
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


def describe_play(game: Game, play: tuple[Step, ...]) -> list[str]:
    """A play in the spec's names: one line per round."""
    from tmpdsl.game.describe import describe_state

    lines = []
    for k, step in enumerate(play):
        text = f"  {k}: {describe_state(game, step.state)}"
        if step.move is not None:
            text += f"  -> {game.robot_moves[step.move].label}"
        lines.append(text)
    return lines


__all__ = [
    "DEFAULT_MAX_STATES",
    "ControllerLoadError",
    "Step",
    "Verdict",
    "describe_play",
    "load_controller",
    "verify_controller",
]
