"""The ranked engine on GR(1) games (`ranked.synthesize_gr1`): sound on random small games
mixing reach goals, recurrence, fairness, energy and outlines (every policy with memory it
returns wins every play in the reference closed loop, `closed_loop.check_closed_loop`), it
never answers for an unrealizable game (the exact GR(1) solve says which are), and where its
proof rule does not apply it gives up with a reason."""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game.closed_loop import check_closed_loop
from tmpdsl.synth import ranked
from tmpdsl.synth.exact.gr1 import solve_gr1


def _sound(seed: int, extras: bool = False) -> str:
    """'won' (the policy wins in closed loop) or the reason the engine gave up."""
    game = random_game(seed, max_states=300, gr1=True, extras=extras)
    result = ranked.synthesize_gr1(game)
    if result.status == "gave_up":
        assert result.policy is None and result.reason
        return result.reason
    assert solve_gr1(game).realizable, seed
    policy = result.policy
    assert policy is not None and policy.engine == "ranked"
    verdict = check_closed_loop(game, lambda s, m: policy.decide_state(game, s, m),
                                policy.initial_memory)
    assert verdict.wins, (seed, verdict.reason, verdict.prefix, verdict.cycle)
    return "won"


def test_default_sample_is_sound_and_answers_some() -> None:
    outcomes = [_sound(seed) for seed in range(30)]
    assert outcomes.count("won") >= 8, outcomes


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "extras"),
                         [(seed, False) for seed in range(30, 230)] + [(seed, True) for seed in range(40)])
def test_random_gr1_games(seed: int, extras: bool) -> None:
    _sound(seed, extras)


def test_fairness_lets_the_robot_wait() -> None:
    """Games won only because the environment is fair: the engine proves some of them."""
    fair_wins = 0
    for seed in range(60):
        game = random_game(seed, max_states=300, gr1=True)
        if game.objective().fairness and _sound(seed) == "won":
            fair_wins += 1
    assert fair_wins >= 3


def test_gives_up_on_agents_with_variables() -> None:
    for seed in range(40):
        game = random_game(seed, max_states=300, gr1=True)
        if any(m.vars for m in game.members):
            result = ranked.synthesize_gr1(game)
            assert result.status == "gave_up" and "variables or actions" in result.reason
            return
    pytest.fail("no random game with a door in the first 40 seeds")


def test_engine_ranked_gives_a_limit_never_unrealizable() -> None:
    from tmpdsl.synth import synthesize

    statuses = set()
    for seed in range(20):
        game = random_game(seed, max_states=300, gr1=True)
        if not game.is_gr1:
            continue
        outcome = synthesize(game, engine="ranked")
        assert outcome.status in ("realizable", "limit")
        if outcome.status == "limit":
            assert "the ranked engine gave up" in outcome.message
        else:
            assert outcome.decided_by == "ranked"
        statuses.add(outcome.status)
    assert statuses == {"realizable", "limit"}
