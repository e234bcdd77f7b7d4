"""`simulate` on GR(1) objectives with controllers with memory: the memory is carried from
step to step, patrols run their steps and tally their goals, the fair environment forces
an overdue `always eventually` assumption, the adversary keeps to the same rule, and the
renderings show the goals and the memory."""

from __future__ import annotations

import dataclasses
import io
import itertools
from pathlib import Path

import pytest

from tests.game.test_gr1_semantics import PATROL, _model
from tests.support.memory_controllers import write_table_controller
from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import reference_strategy
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.motion.roadmap import build_graph_uncached
from tmpdsl.play.render import render_gif, render_png
from tmpdsl.play.simulate import Trace, describe_trace, simulate
from tmpdsl.verify.states import load_controller

LEAVES = "assume leaves: always eventually chef.row == 2\n"


@pytest.fixture(scope="module")
def patrol() -> tuple[model.Spec, PlacementGraph, Game]:
    spec = _model(PATROL + LEAVES)
    graph = build_graph_uncached(spec)
    return spec, graph, lower(spec, graph)


def _controller(game: Game, tmp_path: Path, name: str, decide=None, memory=None):  # type: ignore[no-untyped-def]
    if decide is None:
        decide, memory = reference_strategy(game)
    return load_controller(write_table_controller(tmp_path / f"{name}.py", game, decide, memory))


def _rows_of_chef(game: Game, trace: Trace) -> list[int]:
    return [game.state_mapping(r.state)["chef"][1] for r in trace.rounds]  # type: ignore[index]


def _longest_wait(game: Game, trace: Trace) -> int:
    """The most consecutive states in which `leaves` does not hold."""
    rows = _rows_of_chef(game, trace)
    return max((len(list(g)) for held, g in itertools.groupby(rows, lambda r: r == 2) if not held),
               default=0)


def test_the_memory_is_carried_from_step_to_step(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, game = patrol
    decide, memory = reference_strategy(game)
    module = _controller(game, tmp_path, "ref", decide, memory)
    for seed in range(5):
        trace = simulate(game, module, env="fair", steps=30, seed=seed)
        assert trace.outcome == "steps", trace.message
        assert trace.rounds[0].memory == memory
        for a, b in itertools.pairwise(trace.rounds):
            assert a.move is not None
            assert b.state in sem.successors(game, a.state, a.move)
            assert decide(a.state, a.memory) == (a.move, b.memory)
        assert all(sem.is_safe(game, r.state) for r in trace.rounds)


def test_a_fair_environment_forces_an_overdue_assumption(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, game = patrol
    module = _controller(game, tmp_path, "ref")
    k = 4
    random_waits, fair_waits = [], []
    for seed in range(12):
        fair = simulate(game, module, env="fair", steps=60, seed=seed, fair_within=k)
        # Overdue after k states without it, the chef (one row a round) needs at most
        # two more rounds to reach row 2.
        fair_waits.append(_longest_wait(game, fair))
        assert fair_waits[-1] <= k + 2, (seed, describe_trace(game, fair))
        random_waits.append(_longest_wait(game, simulate(game, module, env="random", steps=60,
                                                         seed=seed)))
    assert max(random_waits) > k + 2  # without the rule, waits are longer
    assert any(r.forced for r in fair.rounds)


def test_the_patrol_goes_on_against_a_fair_adversary(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, game = patrol
    module = _controller(game, tmp_path, "ref")
    trace = simulate(game, module, env="adversarial", steps=40, seed=0, fair_within=3)
    assert trace.outcome == "steps"
    at = [game.state_mapping(r.state)["at"] for r in trace.rounds]
    assert at.count("table") >= 2 and at.count("dock") >= 2
    assert "a held" in trace.message and "b held" in trace.message
    assert "leaves" in trace.message


def test_a_controller_that_stops_pursuing_a_goal_is_seen_not_to_patrol(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, game = patrol
    only_a = dataclasses.replace(game, goals=game.goals[:1])
    decide, memory = reference_strategy(only_a)
    module = _controller(game, tmp_path, "only_a", decide, memory)
    trace = simulate(game, module, env="fair", steps=30, seed=1)
    assert trace.outcome == "steps"
    assert "b held 0 times" in trace.message


def test_a_play_with_reach_goals_only_ends_when_every_goal_has_held(tmp_path: Path) -> None:
    text = PATROL.replace("always eventually at == dock", "eventually at == dock").replace(
        "always eventually at == table", "eventually at == table").replace(
        "require clear: always distance(r, chef) >= 0.9\n", "")  # realizable without fairness
    spec = _model(text)
    game = lower(spec, build_graph_uncached(spec))
    module = _controller(game, tmp_path, "reach2")
    trace = simulate(game, module, env="random", steps=50, seed=2)
    assert trace.outcome == "goal" and trace.message == "every goal has held"
    seen = {game.state_mapping(r.state)["at"] for r in trace.rounds}
    assert {"dock", "table"} <= seen
    assert trace.rounds[-1].move is None


def test_the_trace_shows_goals_memory_and_the_fairness_rule(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, game = patrol
    module = _controller(game, tmp_path, "ref")
    trace = simulate(game, module, env="fair", steps=30, seed=0, fair_within=2)
    lines = describe_trace(game, trace)
    assert lines[0].startswith("  0: at = dock, chef = (0, ")
    assert "goals: a" in lines[0] and "[memory (0, 0): pursuing a]" in lines[0]
    assert any("(fair: leaves forced)" in line or "(fair: heading for leaves)" in line
               for line in lines)
    assert lines[-1].startswith("steps: 30 rounds played: a held ")


def test_the_gr1_picture(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    spec, graph, game = patrol
    module = _controller(game, tmp_path, "ref")
    trace = simulate(game, module, env="fair", steps=6, seed=0)
    png = render_png(spec, graph, game, trace)
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    assert render_png(spec, graph, game, trace) == png


@pytest.mark.slow
def test_the_gr1_animation(patrol, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    spec, graph, game = patrol
    module = _controller(game, tmp_path, "ref")
    trace = simulate(game, module, env="fair", steps=6, seed=0)
    gif = render_gif(spec, graph, game, trace)
    from PIL import Image

    with Image.open(io.BytesIO(gif)) as im:
        assert im.n_frames == len(trace.rounds)
