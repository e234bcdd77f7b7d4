"""`Controller.step` checks each observation against what the proof assumed (issue #11):
`assume always`/`initially`, the agents' steps and grids raise `AssumptionViolated`;
malformed observations raise `InvalidState`; `decide` stays the pure policy."""

from __future__ import annotations

import itertools
import types
from pathlib import Path

import numpy as np
import pytest

from tests.support.controllers import write_controller
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game import semantics
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def kitchen(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    path = ROOT / "specs" / "kitchen.tmp"
    source = Source.from_file(path)
    result = compile_spec(source, CompileOptions())
    assert result.controller is not None and result.game is not None
    module = write_controller(tmp_path_factory.mktemp("kitchen"), result.controller, "kitchen")
    return result.game, module


def _robot(module: types.ModuleType, place: str) -> dict[str, object]:
    return {"at": place, "holding": False}


@pytest.mark.slow
def test_a_chef_breaking_assume_always_is_refused_not_answered(kitchen) -> None:  # type: ignore[no-untyped-def]
    """The issue's measurement: states in which a chef breaks `assume at_pass` were answered
    with a move. Now every one raises AssumptionViolated naming `at_pass`."""
    game, module = kitchen
    cols, rows = game.components[game.component_index["chef[0].col"]].size, \
        game.components[game.component_index["chef[0].row"]].size
    cells = list(itertools.product(range(cols), range(rows)))
    breaking = answered_by_policy = 0
    for place in ("dock", "front_mid"):
        for c0, c1 in itertools.product(cells, cells):
            observation = {"chef[0]": c0, "chef[1]": c1}
            state = game.state_from_mapping({**_robot(module, place), **observation})
            if semantics.holds(game, game.env_invariant, state):
                continue
            breaking += 1
            try:  # what the old step() did: answer whatever the pure policy answers
                answered_by_policy += module.Controller.decide(game.state_mapping(state)) is not None
            except module.OutsideWinningRegion:
                pass
            ctl = module.Controller(_robot(module, place))
            with pytest.raises(module.AssumptionViolated) as info:
                ctl.step(observation)
            assert info.value.assumption == "at_pass"
            assert info.value.observation == observation
            assert ctl.state == _robot(module, place)  # nothing tracked changed
    assert breaking > 15_000
    assert answered_by_policy > 1_000  # the states the controller used to act on


def test_the_documented_example_observation_keeps_the_assumptions(kitchen) -> None:  # type: ignore[no-untyped-def]
    _, module = kitchen
    with pytest.raises(module.AssumptionViolated) as info:  # the example the docs used to show
        module.Controller().step({"chef[0]": (3, 4), "chef[1]": (7, 1)})
    assert info.value.assumption == "at_pass"
    assert "at_pass" in str(info.value) and "(3, 4)" in str(info.value)
    assert info.value.state == {"at": "dock", "holding": False,
                                "chef[0]": (3, 4), "chef[1]": (7, 1)}
    import ast as python_ast
    import re

    for doc in ("README.md", "docs/controller.md", "docs/language.md"):  # the examples shown
        text = (ROOT / doc).read_text(encoding="utf-8")
        for literal in re.findall(r"ctl\.step\((\{.*?\})\)", text):
            action = module.Controller().step(python_ast.literal_eval(literal))
            assert action is not None and action.name == "move", (doc, literal)


def test_agents_move_at_most_their_step_and_start_where_assumed(kitchen) -> None:  # type: ignore[no-untyped-def]
    _, module = kitchen
    ctl = module.Controller()
    assert ctl.step({"chef[0]": (4, 4), "chef[1]": (5, 9)}) is not None
    before = ctl.state
    with pytest.raises(module.AssumptionViolated) as info:  # chef_step is 1 at N = 10
        ctl.step({"chef[0]": (4, 5), "chef[1]": (5, 4)})
    assert info.value.assumption == "chef[1]"
    assert "more than" in str(info.value) or "farther than" in str(info.value)
    assert ctl.state == before
    assert ctl.step({"chef[0]": (5, 5), "chef[1]": (4, 8)}) is not None  # within a step
    with pytest.raises(module.AssumptionViolated) as info:
        ctl.step({"chef[0]": (5, 12), "chef[1]": (4, 8)})  # off the 10 x 10 grid
    assert info.value.assumption == "chef[0]"
    with pytest.raises(module.AssumptionViolated) as info:  # `apart`: initially >= 2 m
        module.Controller().step({"chef[0]": (0, 5), "chef[1]": (5, 9)})
    assert info.value.assumption in ("apart", "at_pass")


def test_malformed_observations_are_invalid_states(kitchen) -> None:  # type: ignore[no-untyped-def]
    _, module = kitchen
    cases = [
        {"chef[0]": None, "chef[1]": (5, 9)},
        {"chef[0]": (True, 4), "chef[1]": (5, 9)},
        {"chef[0]": (4.5, 4), "chef[1]": (5, 9)},
        {"chef[0]": ("4", 4), "chef[1]": (5, 9)},
        {"chef[0]": (4, 4)},
        {"chef[0]": (4, 4), "chef[1]": (5, 9), "chef[2]": (0, 0)},
        {"chef[0]": (4, 4), "chef[1]": (5, 9), "holding": True},
    ]
    for observation in cases:
        ctl = module.Controller()
        with pytest.raises(module.InvalidState) as info:
            ctl.step(observation)
        assert not isinstance(info.value, module.AssumptionViolated)
        assert str(info.value)
    assert not issubclass(module.AssumptionViolated, module.OutsideWinningRegion)
    assert not issubclass(module.OutsideWinningRegion, module.AssumptionViolated)
    ctl = module.Controller()  # numpy integers are integers
    assert ctl.step({"chef[0]": (np.int64(4), np.int32(4)), "chef[1]": (5, np.int16(9))})


def test_decide_stays_the_pure_policy(kitchen) -> None:  # type: ignore[no-untyped-def]
    game, module = kitchen
    state = {"at": "dock", "holding": False, "chef[0]": (3, 4), "chef[1]": (7, 1)}
    assert not semantics.holds(game, game.env_invariant, game.state_from_mapping(state))
    try:
        module.Controller.decide(state)  # no assumption check: an answer or the region
    except module.OutsideWinningRegion:
        pass


def _plays_accepted(game, module, policy, depth: int, budget: int) -> int:  # type: ignore[no-untyped-def]
    """Drive `module.Controller()` along every closed-loop play of `policy` (to `depth`
    rounds, at most `budget` observations): each observation the reference semantics allows
    must be accepted by `step` (no AssumptionViolated). Returns how many were checked."""
    import copy

    robot = {c.name for c in game.components if c.owner in ("robot", "outline")}

    def observe(state):  # type: ignore[no-untyped-def]
        return {k: v for k, v in game.state_mapping(state).items() if k not in robot}

    checked = 0
    frontier = []
    for s in semantics.initial_states(game):
        if policy.in_region(s):
            frontier.append((module.Controller(), s, 0))
    while frontier and checked < budget:
        ctl, s, k = frontier.pop()
        checked += 1
        if semantics.is_goal(game, s) or not semantics.is_safe(game, s):
            continue
        action = ctl.step(observe(s))  # raises AssumptionViolated on a false alarm
        move = policy.decide_state(game, s)
        if action is None or move is None or k >= depth:
            continue
        for t in semantics.successors(game, s, move):
            frontier.append((copy.deepcopy(ctl), t, k + 1))
    return checked


def test_every_observation_the_semantics_allows_is_accepted(tmp_path: Path) -> None:
    """No false alarms: along the plays of random games (agents on grids, door-like agents
    with actions, `assume always`), step() accepts every successor the semantics allows."""
    from tests.support.controllers import explicit_policy
    from tests.support.random_games import random_spec
    from tmpdsl import emit
    from tmpdsl.game.lower import lower

    checked = 0
    for seed in range(16):
        spec, graph = random_spec(seed, max_states=600)
        game = lower(spec, graph)
        policy = explicit_policy(game)
        module = write_controller(tmp_path, emit.emit(game, policy, graph, spec), f"p{seed}")
        checked += _plays_accepted(game, module, policy, depth=4, budget=400)
    assert checked > 500


def test_an_agent_variable_changed_by_no_enabled_action_is_refused(tmp_path: Path) -> None:
    path = ROOT / "specs" / "door.tmp"
    result = compile_spec(Source.from_file(path), CompileOptions())
    assert result.controller is not None
    module = write_controller(tmp_path, result.controller, "door")
    closed = {"door.open": False, "door.locked": False, "door.propped": False}
    ctl = module.Controller()
    assert ctl.step(closed) is not None
    with pytest.raises(module.AssumptionViolated) as info:  # `lock` needs a closed door,
        ctl.step({**closed, "door.open": True, "door.locked": True})  # `swing` an unlocked one
    assert info.value.assumption == "door"
    assert ctl.step({**closed, "door.open": True}) is not None  # one swing: allowed
