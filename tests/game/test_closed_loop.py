"""The reference closed-loop checker and the reference GR(1) strategy with memory
(tmpdsl/game/closed_loop.py): the strategy read off `semantics.solve_gr1` wins every play
on realizable random GR(1) games, and the checker finds the fair losing lasso of a policy
that does not patrol."""

from __future__ import annotations

import dataclasses

import pytest

from tests.game.test_gr1_semantics import PATROL, _model
from tests.support.random_games import random_game
from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import check_closed_loop, reference_strategy
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_graph_uncached


def _check_random(seed: int, gr1: bool = True) -> bool:
    game = random_game(seed, max_states=100, gr1=gr1)
    sol = sem.solve_gr1(game)
    realizable = all(sol.wins(game, s) for s in sem.initial_states(game))
    decide, memory = reference_strategy(game, sol)
    verdict = check_closed_loop(game, decide, memory)
    assert verdict.wins == realizable, (seed, verdict.reason)
    if not realizable:  # a policy that always plays its first enabled move loses too
        first = check_closed_loop(game, lambda s, m: next(
            ((i, m) for i in sem.enabled_moves(game, s)), None), None)
        assert not first.wins
    return realizable


def test_reference_strategy_wins_exactly_the_realizable_sample() -> None:
    verdicts = [_check_random(seed) for seed in range(12)]
    assert 2 <= sum(verdicts) <= 10, verdicts


def test_reference_strategy_on_reach_games() -> None:
    """One reach goal (finite plays): the strategy plays the attractor down to the goal."""
    verdicts = [_check_random(seed, gr1=False) for seed in range(8)]
    assert any(verdicts) and not all(verdicts), verdicts


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12, 72))
def test_reference_strategy_on_random_gr1_games(seed: int) -> None:
    _check_random(seed)


def test_a_policy_that_stays_home_misses_the_patrol_on_a_fair_lasso() -> None:
    spec = _model(PATROL + "assume leaves: always eventually chef.row == 2\n")
    game = lower(spec, build_graph_uncached(spec))
    decide, memory = reference_strategy(game)
    assert check_closed_loop(game, decide, memory).wins
    # Against an environment that is never fair the robot only has to stay safe: that
    # strategy waits at the dock and, under the real assumption, never patrols.
    never = dataclasses.replace(game, fairness=(model.Assume("never", "always eventually",
                                                             model.Const(False, model.BOOL)),))
    lazy, lazy_memory = reference_strategy(never)
    verdict = check_closed_loop(game, lazy, lazy_memory)
    assert not verdict.wins and verdict.goal in ("a", "b") and verdict.cycle
    assert "fair for the environment" in verdict.reason
    assert any(game.state_mapping(s)["chef"][1] == 2 for s in verdict.cycle)  # type: ignore[index]
