"""The symbolic GR(1) solve (tmpdsl/synth/symbolic/gr1.py) against the reference
(`semantics.solve_gr1`, the literal nested fixpoint over the explicit product with the reach
flags) on random small games mixing reach goals, recurrence, fairness, energy, doors and
outlines, realizable and not: the same winning states, state by state."""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game
from tmpdsl.synth.symbolic.gr1 import solve_gr1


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
