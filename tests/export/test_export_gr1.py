"""GR(1) objectives written for omega (tmpdsl/export/liveness.py: flags, system and
environment liveness) decide the same realizability as the reference
(`semantics.solve_gr1`) on random GR(1) games mixing reach goals, recurrence, fairness,
energy, doors and outlines."""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game

pytest.importorskip("omega")

from tmpdsl.export.liveness import omega_realizable, to_gr1_objective  # noqa: E402


def _reference(game: Game) -> bool:
    sol = sem.solve_gr1(game)
    return all(sol.wins(game, s) for s in sem.initial_states(game))


def test_default_sample_agrees_with_both_verdicts() -> None:
    verdicts = []
    for seed in range(12):
        game = random_game(seed, max_states=150, gr1=True)
        verdict = _reference(game)
        assert omega_realizable(game) == verdict, seed
        verdicts.append(verdict)
    assert any(verdicts) and not all(verdicts)


def test_liveness_sections_follow_the_objective() -> None:
    for seed in range(12):
        game = random_game(seed, max_states=150, gr1=True)
        objective = game.objective()
        g = to_gr1_objective(game)
        assert [v.name for v in g.base.vars if v.name.startswith("fl_")] == [
            f"fl_{i}" for i in range(len(objective.reach))]
        if objective.infinite:
            assert len(g.sys_liveness) == len(objective.recurrence) + bool(objective.reach)
            assert len(g.env_liveness) == len(objective.fairness)
        else:
            assert len(g.sys_liveness) == 1 and g.env_liveness == ()


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12, 92))
def test_omega_agrees_with_the_reference(seed: int) -> None:
    game = random_game(seed, max_states=150, gr1=True)
    assert omega_realizable(game) == _reference(game)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20))
def test_omega_agrees_with_the_reference_with_extras(seed: int) -> None:
    game = random_game(seed, max_states=150, gr1=True, extras=True)
    assert omega_realizable(game) == _reference(game)
