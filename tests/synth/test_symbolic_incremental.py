"""The incremental controllable predecessor (`fixpoint.Predecessors`) against the one computed
from scratch, on random games and sequences of targets that grow, shrink and jump."""

from __future__ import annotations

import random

import pytest

from tests.support.random_games import random_games
from tmpdsl.game import semantics as sem
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Encoding, Function
from tmpdsl.synth.symbolic.transitions import SymbolicGame, build

GAMES = [*random_games(40, 0), *random_games(20, 500, extras=True)]


def _set(enc: Encoding, states: list[tuple[int, ...]]) -> Function:
    out = enc.bdd.false
    for state in states:
        out |= enc.bdd.cube(enc.assignment(state))
    return out


def _targets(g: SymbolicGame, seed: int) -> list[Function]:
    """Targets in the order a solver could ask for them: random sets, each followed by a
    larger one, a smaller one, itself, and the sets the solvers start from."""
    rng = random.Random(seed)
    enc = g.enc
    states = list(sem.all_states(enc.game))
    out: list[Function] = []
    for _ in range(4):
        x = _set(enc, rng.sample(states, rng.randint(0, len(states))))
        grown = x | _set(enc, rng.sample(states, max(1, len(states) // 10)))
        shrunk = grown & ~_set(enc, rng.sample(states, max(1, len(states) // 10)))
        out += [x, grown, shrunk, shrunk, g.safe & shrunk]
    return out + [g.safe, g.safe & g.goal, enc.bdd.false, g.domain]


@pytest.mark.parametrize("seed,game", GAMES, ids=[f"seed{s}" for s, _ in GAMES])
def test_incremental_predecessors_equal_the_ones_from_scratch(seed, game):
    g = build(game)
    incremental = fixpoint.Predecessors(g)
    named = fixpoint.Predecessors(g)  # every step named: updates from the named ones too
    targets = _targets(g, seed)
    for k, target in enumerate(targets + targets[::-1]):
        phi = fixpoint.env_answer(g, g.enc.prime(target))
        for step in (incremental.step(target), named.step(target, key=k % 3)):
            assert step.target == target
            assert step.answer == phi
            assert step.pre == fixpoint.robot_step(g, phi)
        assert incremental.answer(target) == phi  # kept
    fresh = fixpoint.Predecessors(g)
    assert all(fresh.answer(t) == fixpoint.env_answer(g, g.enc.prime(t)) for t in targets)


def test_the_games_exercise_both_paths():
    """Games without member actions take the incremental path, the others the whole one."""
    kinds = {not any(m.actions for m in game.members) for _, game in GAMES}
    assert kinds == {True, False}
