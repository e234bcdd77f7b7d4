"""GR(1) specs through the whole compile (issue 14): specs/patrol.tmp and specs/kitchen_fair.tmp
compile to controllers with memory, kitchen_unfair.tmp is unrealizable (exit 3), an engine
that does not decide a GR(1) spec answers with a limit (exit 4), never a wrong verdict.

The emitted controller is played against the game: along random plays of the environment
(moves the game allows, `assume` conditions kept) it plays the compiled `MemoryPolicy`'s
move and memory in every round, copies with `copy.deepcopy` into independent controllers,
and the same compile writes the same bytes.
"""

from __future__ import annotations

import copy
import itertools
import random
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from tests.support.controllers import write_controller
from tmpdsl.driver import CompileOptions, CompileResult, compile_spec
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State
from tmpdsl.source import Source
from tmpdsl.synth.policy import MemoryPolicy

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
PATROL_N = 6  # the passes need N >= 6 cells to hold a chef


def _compile(name: str, **params: int) -> CompileResult:
    source = Source.from_file(SPECS / name)
    options = CompileOptions(overrides=tuple((k, str(v)) for k, v in params.items()))
    return compile_spec(source, options)


@pytest.fixture(scope="module")
def patrol(tmp_path_factory: pytest.TempPathFactory) -> tuple[CompileResult, ModuleType]:
    result = _compile("patrol.tmp", N=PATROL_N)
    assert result.status == "realizable", (result.message, result.explanation)
    assert result.controller is not None
    return result, write_controller(tmp_path_factory.mktemp("gr1"), result.controller,
                                    "patrol_controller")


def _initial_states(game: Game, count: int, rng: random.Random) -> list[State]:
    """Initial states (robot at its start, agents anywhere the assumptions allow)."""
    robot = dict(game.init_robot)
    members = dict(game.init_members)
    choices = [[robot[k]] if k in robot else list(members.get(k, range(c.size)))
               for k, c in enumerate(game.components)]
    found = []
    for state in itertools.product(*choices):
        if sem.holds(game, game.initially, state) and sem.holds(game, game.env_invariant, state):
            found.append(tuple(state))
    assert found
    return rng.sample(found, min(count, len(found)))


def _observation(game: Game, state: State) -> dict[str, object]:
    mapping = game.state_mapping(state)
    robot = {c.name for c in game.components if c.owner in ("robot", "outline")}
    return {k: v for k, v in mapping.items() if k not in robot}


def _memory_value(policy: MemoryPolicy, memory: tuple[int, int]) -> Any:
    flags, pursued = memory
    met = tuple(n for i, n in enumerate(policy.reach_goals) if flags >> i & 1)
    return met, policy.recurrence_goals[pursued] if policy.recurrence_goals else None


def _play(result: CompileResult, module: ModuleType, rng: random.Random, starts: int,
          rounds: int) -> set[str]:
    """Random plays of the environment against the emitted controller: every round it plays
    the compiled MemoryPolicy's move and memory. Returns the goals seen holding."""
    game, policy = result.game, result.policy
    assert game is not None and isinstance(policy, MemoryPolicy)
    seen_goals: set[str] = set()
    for start in _initial_states(game, starts, rng):
        ctl = module.Controller()
        state, memory = start, policy.initial_memory
        for _ in range(rounds):
            decided = policy.decide_state(game, state, memory)
            assert decided is not None
            move, memory = decided
            action = ctl.step(_observation(game, state))
            want = game.robot_moves[move]
            assert (action.name, dict(action.args)) == (want.action, dict(want.args))
            assert ctl.memory == _memory_value(policy, memory)
            seen_goals.update(module.Controller.goals_holding(game.state_mapping(state)))
            state = rng.choice(sem.successors(game, state, move))
    return seen_goals


def test_patrol_controller_plays_the_policy(patrol: tuple[CompileResult, ModuleType]) -> None:
    result, module = patrol
    assert module.Controller.INITIAL_MEMORY == ((), "fetch")
    # both recurrence goals held along the plays
    assert _play(result, module, random.Random(7), 3, 25) == {"fetch", "deliver"}


def test_patrol_decide_is_pure_and_checks_its_input(patrol: tuple[CompileResult, ModuleType]) -> None:
    result, module = patrol
    game, policy = result.game, result.policy
    assert game is not None and isinstance(policy, MemoryPolicy)
    start = _initial_states(game, 1, random.Random(1))[0]
    full = game.state_mapping(start)
    action, memory = module.Controller.decide(full, module.Controller.INITIAL_MEMORY)
    move, want = policy.decide_state(game, start, policy.initial_memory)  # type: ignore[misc]
    assert action.name == game.robot_moves[move].action
    assert memory == _memory_value(policy, want)
    with pytest.raises(module.InvalidState):
        module.Controller.decide(full, ((), "nowhere"))
    with pytest.raises(module.InvalidState):
        module.Controller.decide(full, "fetch")


def test_patrol_controller_deepcopies(patrol: tuple[CompileResult, ModuleType]) -> None:
    result, module = patrol
    game, policy = result.game, result.policy
    assert game is not None and isinstance(policy, MemoryPolicy)
    rng = random.Random(3)
    state = _initial_states(game, 1, rng)[0]
    ctl = module.Controller()
    memory = policy.initial_memory
    for _ in range(4):
        ctl.step(_observation(game, state))
        decided = policy.decide_state(game, state, memory)
        assert decided is not None
        move, memory = decided
        state = rng.choice(sem.successors(game, state, move))
    twin = copy.deepcopy(ctl)
    assert twin.memory == ctl.memory and twin.state == ctl.state
    first = ctl.step(_observation(game, state))
    assert twin.step(_observation(game, state)) == first
    assert twin.memory == ctl.memory and twin.state == ctl.state
    kept = twin.memory
    ctl.memory = ((), None)  # the copy is independent of the original
    assert twin.memory == kept
    state_before = ctl.state
    with pytest.raises(module.InvalidState):  # not a memory of this spec: nothing changes
        ctl.step(_observation(game, state))
    assert ctl.state == state_before and ctl.memory == ((), None)


def test_patrol_outside_the_region_raises(patrol: tuple[CompileResult, ModuleType]) -> None:
    result, module = patrol
    game = result.game
    assert game is not None
    # A chef next to the robot breaks `clear`: no mode's region holds such a state.
    start = list(_initial_states(game, 1, random.Random(2))[0])
    lost = None
    for place in range(game.components[game.at].size):
        start[game.at] = place
        lost = next(iter(_unsafe_variants(game, tuple(start))), None)
        if lost is not None:
            break
    assert lost is not None
    with pytest.raises(module.OutsideWinningRegion):
        module.Controller.decide(game.state_mapping(lost), module.Controller.INITIAL_MEMORY)


def _unsafe_variants(game: Game, state: State) -> list[State]:
    out = []
    for m in game.members:
        if m.col is None or m.row is None:
            continue
        for c, r in itertools.product(range(game.components[m.col].size),
                                      range(game.components[m.row].size)):
            s = list(state)
            s[m.col], s[m.row] = c, r
            if not sem.is_safe(game, tuple(s)):
                out.append(tuple(s))
    return out


def test_patrol_emit_is_deterministic(patrol: tuple[CompileResult, ModuleType]) -> None:
    from tmpdsl.emit import emit

    result, _ = patrol
    assert result.game is not None and result.graph is not None and result.model is not None
    assert result.policy is not None
    again = emit(result.game, result.policy, result.graph, result.model)
    assert again == result.controller


@pytest.mark.slow
def test_patrol_compile_is_deterministic(patrol: tuple[CompileResult, ModuleType]) -> None:
    result, _ = patrol
    again = _compile("patrol.tmp", N=PATROL_N)
    assert again.controller == result.controller


@pytest.mark.slow
def test_kitchen_fair_compiles_realizable(tmp_path: Path) -> None:
    result = _compile("kitchen_fair.tmp")  # N = 10: coarser grids are unrealizable
    assert result.status == "realizable", (result.message, result.explanation)
    assert result.controller is not None
    module = write_controller(tmp_path, result.controller, "fair_controller")
    assert module.Controller.INITIAL_MEMORY == ((), None)  # a reach goal, no recurrence goal
    _play(result, module, random.Random(5), 2, 15)


def test_kitchen_unfair_is_unrealizable_exit_3(tmpc: Any, tmp_path: Path) -> None:
    done = tmpc(str(SPECS / "kitchen_unfair.tmp"), "-D", "N=6", "-o", str(tmp_path / "c.py"))
    assert done.returncode == 3, done.stderr
    assert not (tmp_path / "c.py").exists()


@pytest.mark.slow
def test_other_engines_never_misjudge_a_gr1_spec(tmpc: Any, tmp_path: Path) -> None:
    """An engine asked for with --engine either decides the (realizable) patrol or answers
    a limit with its reason (exit 4): never "unrealizable", never an internal error."""
    done = tmpc(str(SPECS / "patrol.tmp"), "-D", f"N={PATROL_N}", "--engine", "cegis",
                "--timeout", "30", "-o", str(tmp_path / "c.py"))
    assert done.returncode in (0, 4), done.stderr
    if done.returncode == 4:
        assert "GR(1)" in done.stderr or "gave up" in done.stderr or "time" in done.stderr
    else:
        assert (tmp_path / "c.py").exists()
