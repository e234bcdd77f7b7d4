"""The emitted controller with memory plays its policy: on random small GR(1) games the
module's own `Controller.decide(state, memory)` (states and memories as users see them),
run in the reference closed loop against every environment, wins every play; and it
answers as the `MemoryPolicy` it was emitted from, state by state in every mode."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from tests.support.random_games import random_spec
from tmpdsl import emit
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import check_closed_loop
from tmpdsl.game.game import Game, State
from tmpdsl.game.lower import lower
from tmpdsl.synth.policy import MemoryPolicy
from tmpdsl.synth.symbolic.gr1 import solve_gr1
from tmpdsl.synth.symbolic.gr1_trees import extract_memory_policy


def _module(text: str, path: Path) -> ModuleType:
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def _move_index(game: Game, action: Any) -> int:
    return next(i for i, m in enumerate(game.robot_moves)
                if m.action == action.name and dict(m.args) == dict(action.args))


def _emitted(seed: int, tmp_path: Path, readable: bool) -> tuple[Game, MemoryPolicy, ModuleType] | None:
    spec, graph = random_spec(seed, max_states=150, gr1=True)
    game = lower(spec, graph)
    result = solve_gr1(game)
    if not game.is_gr1 or not result.realizable:
        return None
    policy = extract_memory_policy(game, result)
    text = emit.emit(game, policy, graph, spec, readable_size=10_000 if readable else 0)
    return game, policy, _module(text, tmp_path / f"gr1_controller_{seed}.py")


def _memory_value(policy: MemoryPolicy, memory: tuple[int, int]) -> Any:
    flags, pursued = memory
    met = tuple(n for i, n in enumerate(policy.reach_goals) if flags >> i & 1)
    return met, policy.recurrence_goals[pursued] if policy.recurrence_goals else None


def _check(seed: int, tmp_path: Path) -> bool:
    made = _emitted(seed, tmp_path, readable=seed % 2 == 0)
    if made is None:
        return False
    game, policy, module = made
    controller = module.Controller

    def decide(state: State, memory: Any) -> tuple[int, Any] | None:
        try:
            answer = controller.decide(game.state_mapping(state), memory)
        except module.OutsideWinningRegion:
            return None
        if answer is None:
            return None
        action, next_memory = answer
        return _move_index(game, action), next_memory

    verdict = check_closed_loop(game, decide, controller.INITIAL_MEMORY)
    assert verdict.wins, (seed, verdict.reason, verdict.prefix, verdict.cycle)
    # The module answers as the policy it was emitted from, in every mode.
    for mode in policy.modes:
        for state in sem.all_states(game):
            if sem.reach_flags(game, state) & ~mode.memory[0]:
                continue
            want = policy.decide_state(game, state, mode.memory)
            got = decide(state, _memory_value(policy, mode.memory))
            assert got == (None if want is None else (want[0], _memory_value(policy, want[1]))), \
                (seed, state, mode.memory)
    return True


def test_emitted_gr1_controllers_win_default_sample(tmp_path: Path) -> None:
    assert sum(_check(seed, tmp_path) for seed in range(12)) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12, 212))
def test_emitted_gr1_controllers_win(seed: int, tmp_path: Path) -> None:
    _check(seed, tmp_path)
