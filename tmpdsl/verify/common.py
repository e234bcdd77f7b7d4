"""What both exhaustive checks of a controller share (verify.states, verify.sets).

The verdict values (`Verdict`, `Step`, `Failure`), loading a controller module, and the
`Checker` that asks the controller for its move in a state and checks the answer against
the reference semantics (`tmpdsl.game.semantics`): a robot move of the game, enabled, and,
where the module supports `step()`, tracked as the move's effects say.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from collections.abc import Hashable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from tmpdsl.game import semantics
from tmpdsl.game.game import Game, State

Failure = Literal["unsafe", "outside", "error", "no_action", "unknown_action", "disabled",
                  "tracking", "loop"]

class ControllerLoadError(Exception):
    """The controller file cannot be imported or lacks the controller interface."""


@dataclass(frozen=True)
class Step:
    """One round of a play: the state, and the move the controller chose in it (None at
    the end of the play)."""

    state: State
    move: int | None
    memory: str | None = None  # the controller's memory on arrival (repr), with memory only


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


def move_index(game: Game) -> dict[tuple[str, tuple[tuple[str, object], ...]], int]:
    return {(m.action, tuple(sorted(m.args))): i for i, m in enumerate(game.robot_moves)}


def action_key(action: object) -> tuple[str, tuple[tuple[str, object], ...]] | None:
    name = getattr(action, "name", None)
    args = getattr(action, "args", None)
    if not isinstance(name, str):
        return None
    try:
        items = tuple(sorted(dict(args or {}).items()))
    except (TypeError, ValueError):
        return None
    return name, items


class Checker:
    """Asks a controller module for its move, state by state, and judges the answer."""

    def __init__(self, game: Game, module: types.ModuleType, check_step: bool):
        self.game = game
        self.controller = module.Controller
        self.outside = getattr(module, "OutsideWinningRegion", None)
        self.moves = move_index(game)
        self.check_step = check_step
        self.robot_names = [c.name for c in game.components if c.owner in ("robot", "outline")]
        # The contract: INITIAL_MEMORY None for a memoryless controller, whose decide(state)
        # returns the action alone; else decide(state, memory) -> (action, next_memory).
        self.initial_memory: Hashable = getattr(self.controller, "INITIAL_MEMORY", None)
        self.has_memory = self.initial_memory is not None

    def choose(self, state: State) -> tuple[int | None, Failure | None, str]:
        """The controller's move in a non-goal state, or the failure it makes there."""
        game = self.game
        mapping = game.state_mapping(state)
        try:
            action = self.controller.decide(mapping)
        except MemoryError:
            raise  # the memory budget, not the controller's fault
        except Exception as e:  # noqa: BLE001 - a controller's fault is a verdict
            if self.outside is not None and isinstance(e, self.outside):
                return None, "outside", "the controller says the state is outside its winning region"
            return None, "error", f"decide raised {type(e).__name__}: {e}"
        if action is None:
            return None, "no_action", "the controller plays nothing, but the goal does not hold"
        return self.judge(state, mapping, action)

    def choose_with_memory(self, state: State, memory: Hashable
                           ) -> tuple[int | None, Hashable, Failure | None, str]:
        """The move and next memory of a controller with memory (or of a memoryless one,
        whose memory stays None) in a state where the play goes on, or the failure it
        makes there."""
        game = self.game
        mapping = game.state_mapping(state)
        try:
            answer = self.controller.decide(mapping, memory) if self.has_memory \
                else self.controller.decide(mapping)
        except MemoryError:
            raise  # the memory budget, not the controller's fault
        except Exception as e:  # noqa: BLE001 - a controller's fault is a verdict
            if self.outside is not None and isinstance(e, self.outside):
                return None, memory, "outside", ("the controller says the state is outside its "
                                                 "winning region")
            return None, memory, "error", f"decide raised {type(e).__name__}: {e}"
        next_memory: Hashable = None
        action = answer
        if self.has_memory:
            if not (isinstance(answer, tuple) and len(answer) == 2):
                return None, memory, "error", (f"decide(state, memory) returned {answer!r}, not "
                                               "(action, next_memory)")
            action, next_memory = answer
            try:
                hash(next_memory)
            except TypeError:
                return None, memory, "error", f"the next memory {next_memory!r} is not hashable"
        if action is None:
            return None, memory, "no_action", "the controller plays nothing, but the play goes on"
        move, failure, message = self.judge(state, mapping, action, memory, next_memory)
        return move, next_memory, failure, message

    def judge(self, state: State, mapping: dict[str, object], action: object,
              memory: Hashable = None, next_memory: Hashable = None
              ) -> tuple[int | None, Failure | None, str]:
        """The controller's `action` in `state`: its move, or the failure it is."""
        game = self.game
        key = action_key(action)
        if key is None or key not in self.moves:
            return None, "unknown_action", f"the controller plays {action!r}, not a robot action of the spec"
        move = self.moves[key]
        if semantics.robot_step(game, state, move) is None:
            return move, "disabled", f"the controller plays {game.robot_moves[move].label}, which is not enabled here"
        if self.check_step:
            problem = self.check_tracking(state, mapping, move, memory, next_memory)
            if problem:
                return move, "tracking", problem
        return move, None, ""

    def check_tracking(self, state: State, mapping: dict[str, object], move: int,
                       memory: Hashable = None, next_memory: Hashable = None) -> str:
        """What is wrong with `Controller(robot).step(observation)` in `state` (started
        with `memory` for a controller with memory): its action is not `move`, its tracked
        state is not the move's effects, its memory is not `next_memory`; "" if nothing."""
        game = self.game
        robot = {k: mapping[k] for k in self.robot_names if k in mapping}
        observation = {k: v for k, v in mapping.items() if k not in robot}
        try:
            ctl = self.controller(robot)
            if self.has_memory:
                ctl.memory = memory  # resume with this memory, as after a restart
        except (TypeError, AttributeError):
            self.check_step = False  # this module cannot start from a given state
            return ""
        try:
            action = ctl.step(observation)
            tracked = dict(ctl.state)
        except MemoryError:
            raise  # the memory budget, not the controller's fault
        except Exception as e:  # noqa: BLE001
            return f"step raised {type(e).__name__}: {e}"
        if action_key(action) != action_key_of_move(game, move):
            return f"step plays {action!r} where decide plays {game.robot_moves[move].label}"
        if self.has_memory and getattr(ctl, "memory", None) != next_memory:
            return (f"after {game.robot_moves[move].label} the controller's memory is "
                    f"{getattr(ctl, 'memory', None)!r}, where decide gives {next_memory!r}")
        half = semantics.robot_step(game, state, move)
        assert half is not None
        expected = game.state_mapping(tuple(half))
        wrong = sorted(k for k in robot if tracked.get(k) != expected[k])
        if wrong:
            got = ", ".join(f"{k} = {tracked.get(k)!r}" for k in wrong)
            want = ", ".join(f"{k} = {expected[k]!r}" for k in wrong)
            return f"after {game.robot_moves[move].label} the controller tracks {got}, the spec gives {want}"
        return ""


def describe_memory(game: Game, memory: Hashable) -> str:
    """A controller's memory as shown in traces: its value, and what it means where it is
    the engines' (reach flags, index of the recurrence goal pursued;
    `tmpdsl.synth.policy.MemoryPolicy`). The emitted controller's memory (the names of
    the reach goals met, the name of the goal pursued) reads as it is."""
    text = repr(memory)
    objective = game.objective()
    if not (isinstance(memory, tuple) and len(memory) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in memory)):
        return text
    recurrence = [g.name for g in objective.recurrence]
    reach = [g.name for g in objective.reach]
    flags, index = memory
    if not 0 <= flags < 1 << len(reach):
        return text
    met = [name for i, name in enumerate(reach) if flags >> i & 1]
    pursued = recurrence[index] if recurrence and 0 <= index < len(recurrence) else None
    parts = []
    if pursued is not None:
        parts.append(f"pursuing {pursued}")
    if met:
        parts.append(f"met {', '.join(met)}")
    return f"{text}: {'; '.join(parts)}" if parts else text


def action_key_of_move(game: Game, move: int) -> tuple[str, tuple[tuple[str, object], ...]]:
    m = game.robot_moves[move]
    return m.action, tuple(sorted(m.args))


__all__ = [
    "Checker",
    "ControllerLoadError",
    "Failure",
    "Step",
    "Verdict",
    "action_key",
    "action_key_of_move",
    "describe_memory",
    "load_controller",
    "move_index",
]
