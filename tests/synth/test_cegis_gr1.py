"""CEGIS on GR(1) games (docs/cegis.md, "Recurrence goals"): recurrence goals on the robot
get a policy per goal mode over a shared invariant, a MemoryPolicy that wins in closed loop
(`check_closed_loop`); CEGIS never answers where the reference (`semantics.solve_gr1`) says
unrealizable, and gives up there ("limit", never "unrealizable"). What it does not take
(fairness, `eventually` goals beside recurrence or several of them, goals reading an agent)
is a clean refusal naming the construct and its place in the spec (exit 4 in the CLI)."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import pytest

from tests.support.controllers import load_module
from tests.support.random_games import random_game, random_spec
from tmpdsl import model as m
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import Verdict, check_closed_loop
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.source import Source
from tmpdsl.synth import synthesize
from tmpdsl.synth.cegis import gr1
from tmpdsl.synth.policy import MemoryPolicy

SPECS = Path(__file__).resolve().parents[2] / "specs"


def recurrence_game(seed: int, max_states: int = 600) -> Game:
    """The random GR(1) game of `seed` with every goal made `always eventually` and its
    fairness assumptions left out: a game of the class CEGIS takes."""
    spec, graph = random_spec(seed, max_states=max_states, gr1=True)
    goals = tuple(m.Goal(g.name, "always eventually", g.body, g.span) for g in spec.goals)
    assumes = tuple(a for a in spec.assumes if a.kind != "always eventually")
    return lower(dataclasses.replace(spec, goals=goals, assumes=assumes), graph)


def _closed_loop(game: Game, policy: MemoryPolicy) -> Verdict:
    return check_closed_loop(game, lambda s, mem: policy.decide_state(game, s, mem),
                             policy.initial_memory)


def _cross_check(seeds: range) -> tuple[int, int]:
    """(answered, realizable) over the seeds; every answer is a winning MemoryPolicy on a
    realizable game, every other outcome a limit that says CEGIS gave up."""
    answered = realizable_count = 0
    for seed in seeds:
        game = recurrence_game(seed)
        assert gr1.refusal(game) is None, seed
        reference = sem.solve_gr1(game)
        realizable = all(reference.wins(game, s) for s in sem.initial_states(game))
        realizable_count += realizable
        outcome = synthesize(game, engine="cegis")
        if outcome.status == "realizable":
            assert realizable, f"seed {seed}: CEGIS answered an unrealizable game"
            policy = outcome.policy
            assert isinstance(policy, MemoryPolicy) and policy.engine == "cegis"
            assert outcome.decided_by == "cegis"
            assert len(policy.modes) == len(game.objective().recurrence)
            verdict = _closed_loop(game, policy)
            assert verdict.wins, (seed, verdict.reason, verdict.prefix, verdict.cycle)
            answered += 1
        else:
            assert outcome.status == "limit" and outcome.policy is None, seed
            assert "CEGIS gave up" in outcome.message and "unrealizable:" in outcome.message
    return answered, realizable_count


def test_random_recurrence_games() -> None:
    """12 games (about half realizable): sound, and here complete on every realizable one."""
    answered, realizable = _cross_check(range(12))
    assert realizable >= 5 and answered == realizable


@pytest.mark.slow
def test_random_recurrence_games_large_batch() -> None:
    answered, realizable = _cross_check(range(12, 100))
    assert realizable >= 30 and answered >= 0.9 * realizable


def test_one_goal_and_overlapping_goals() -> None:
    """A goal that holds where the mode is entered still needs a step to count (one goal;
    goals holding together): the seeds below have those shapes and are won in closed loop."""
    shapes = set()
    for seed in (5, 11, 24, 25):
        game = recurrence_game(seed)
        goals = game.objective().recurrence
        together = any(all(sem.holds(game, g.body, s) for g in goals[:2]) for s in sem.all_states(game))
        shapes.add("one" if len(goals) == 1 else "together" if together else "apart")
        outcome = synthesize(game, engine="cegis")
        assert outcome.status == "realizable", (seed, outcome.message)
        policy = outcome.policy
        assert isinstance(policy, MemoryPolicy)
        assert _closed_loop(game, policy).wins, seed
    assert shapes == {"one", "together"}


def test_refuses_what_it_does_not_take() -> None:
    kinds = set()
    for seed in range(60):
        game = random_game(seed, max_states=150, gr1=True)
        if not game.is_gr1 or gr1.refusal(game) is None:
            continue
        outcome = synthesize(game, engine="cegis")
        assert outcome.status == "limit" and outcome.policy is None and outcome.decided_by is None
        assert outcome.message == gr1.refusal(game)
        assert "CEGIS engine takes GR(1) specs whose goals are all `always eventually`" in outcome.message
        objective = game.objective()
        if objective.fairness:
            named, kind = objective.fairness[0], "fairness"
        elif objective.recurrence:
            named, kind = objective.reach[0], "reach beside recurrence"
        else:
            named, kind = objective.reach[1], "several reach"
        kinds.add(kind)
        assert f"`{named.name}` (line {named.span.line}, column {named.span.col})" in outcome.message
    assert kinds == {"fairness", "reach beside recurrence", "several reach"}, kinds


def test_refuses_a_goal_on_an_agent() -> None:
    spec, graph = next(random_spec(seed, max_states=600, gr1=True) for seed in range(40)
                       if any(a.moves is not None for a in random_spec(seed, max_states=600, gr1=True)[0].agents))
    agent = next(a for a in spec.agents if a.moves is not None)
    cell = m.AgentCell(agent.name, None if agent.count is None else 0, "col")
    goal = m.Goal("watch", "always eventually", m.Compare("==", cell, m.Const(0, m.INT)))
    assumes = tuple(a for a in spec.assumes if a.kind != "always eventually")
    game = lower(dataclasses.replace(spec, goals=(goal,), assumes=assumes), graph)
    message = gr1.refusal(game)
    assert message is not None and "goal `watch`" in message and "reads an agent" in message
    outcome = synthesize(game, engine="cegis")
    assert outcome.status == "limit" and outcome.message == message


@pytest.mark.slow
def test_patrol_controller_with_memory(tmpc: Any, tmp_path: Path) -> None:
    """patrol.tmp at N = 6 (N = 4 has no initial state) with `--engine cegis`: the policy
    with memory wins in closed loop, the controller is byte-identical on a second compile,
    has the memory API, and `tmpc verify` agrees."""
    options = CompileOptions(overrides=(("N", "6"),), engine="cegis")
    result = compile_spec(Source.from_file(SPECS / "patrol.tmp"), options)
    assert result.status == "realizable" and result.decided_by == "cegis", result.message
    game, policy = result.game, result.policy
    assert game is not None and isinstance(policy, MemoryPolicy)
    assert policy.recurrence_goals == ("fetch", "deliver") and len(policy.modes) == 2
    verdict = _closed_loop(game, policy)
    assert verdict.wins, (verdict.reason, verdict.prefix, verdict.cycle)
    again = compile_spec(Source.from_file(SPECS / "patrol.tmp"), options)
    assert again.controller == result.controller
    assert result.controller is not None
    out = tmp_path / "patrol.py"
    out.write_text(result.controller)
    ctl = load_module(out).Controller()
    assert ctl.INITIAL_MEMORY == ((), "fetch") and ctl.memory == ctl.INITIAL_MEMORY
    assert copy.deepcopy(ctl).memory == ctl.memory
    done = tmpc("verify", str(SPECS / "patrol.tmp"), str(out), "-D", "N=6")
    assert done.returncode == 0, done.stdout + done.stderr


def test_cli_fairness_is_refused_with_its_place(tmpc: Any, tmp_path: Path) -> None:
    done = tmpc(str(SPECS / "kitchen_fair.tmp"), "-D", "N=4", "--engine", "cegis", "-o",
                str(tmp_path / "c.py"))
    assert done.returncode == 4, done.stderr
    assert "(line " in done.stderr and "fairness" in done.stderr
    assert "--engine exact, ranked or symbolic" in done.stderr
    assert not (tmp_path / "c.py").exists()
