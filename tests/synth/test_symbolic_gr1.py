"""The symbolic GR(1) solve (tmpdsl/synth/symbolic/gr1.py) against the reference
(`semantics.solve_gr1`, the literal nested fixpoint over the explicit product with the reach
flags) on random small games mixing reach goals, recurrence, fairness, energy, doors and
outlines, realizable and not: the same winning states, state by state; and its strategy
with memory (`Gr1Strategy`) wins every play in the reference closed loop."""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import check_closed_loop
from tmpdsl.game.game import Game
from tmpdsl.synth.symbolic.gr1 import Gr1Strategy, solve_gr1


def _agree(game: Game) -> bool:
    ref = sem.solve_gr1(game)
    res = solve_gr1(game)
    for s in sem.all_states(game):
        assert res.wins(s) == ref.wins(game, s), s
    realizable = all(ref.wins(game, s) for s in sem.initial_states(game))
    assert res.realizable == realizable
    if not realizable:
        assert res.losing_initial is not None and not ref.wins(game, res.losing_initial)
    return realizable


def test_default_sample_has_both_verdicts() -> None:
    verdicts = [_agree(random_game(seed, max_states=100, gr1=True)) for seed in range(30)]
    assert 5 <= sum(verdicts) <= 25, verdicts


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(30, 230))
def test_random_gr1_games(seed: int) -> None:
    _agree(random_game(seed, max_states=150, gr1=True))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(40))
def test_random_gr1_games_with_extras(seed: int) -> None:
    _agree(random_game(seed, max_states=150, gr1=True, extras=True))


def _strategy_wins(seed: int) -> bool | None:
    """The symbolic strategy with memory wins every play (reference closed loop) of a
    realizable game; None for an unrealizable one."""
    game = random_game(seed, max_states=150, gr1=seed % 5 != 0)  # some plain reach games
    res = solve_gr1(game)
    if not res.realizable:
        return None
    strategy = Gr1Strategy(res)
    verdict = check_closed_loop(game, strategy.decide, strategy.INITIAL_MEMORY)
    assert verdict.wins, (seed, verdict.reason, verdict.prefix, verdict.cycle)
    return True


def test_strategy_wins_in_closed_loop_default_sample() -> None:
    assert sum(_strategy_wins(seed) is not None for seed in range(25)) >= 5


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(25, 225))
def test_strategy_wins_in_closed_loop(seed: int) -> None:
    _strategy_wins(seed)
