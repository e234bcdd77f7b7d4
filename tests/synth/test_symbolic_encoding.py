"""Tables and guards as BDDs (`symbolic.encoding`) against their arrays, state by state."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.support.random_games import random_games
from tmpdsl.game import semantics as sem
from tmpdsl.synth.symbolic.encoding import Encoding, conjuncts

GAMES = [*random_games(30, 0), *random_games(10, 500, extras=True)]


def _states(shape: tuple[int, ...], rng: np.random.Generator, most: int = 150) -> list[tuple[int, ...]]:
    """Every state, or `most` of them at random (the last and first included)."""
    total = int(np.prod(shape))
    if total <= most:
        return list(itertools.product(*(range(n) for n in shape)))
    picks = [tuple(int(v) for v in rng.integers(0, shape)) for _ in range(most - 2)]
    return picks + [tuple(0 for _ in shape), tuple(n - 1 for n in shape)]


@pytest.mark.parametrize("seed,game", GAMES, ids=[f"seed{s}" for s, _ in GAMES])
def test_tables_equal_their_arrays(seed, game):
    """Random tables over subsets of the components (the robot's on top, agents' below:
    the top component's slices are built first), one at a time and in a batch."""
    rng = np.random.default_rng(seed)
    enc = Encoding.of(game)
    n = len(game.components)
    states = _states(game.shape, rng)
    masks = sorted({(1 << n) - 1, 1, *(int(m) for m in rng.integers(1, 1 << n, size=10))})
    for mask in masks:
        shape = tuple(game.shape[c] if mask >> c & 1 else 1 for c in range(n))
        stack = rng.random((3,) + shape) < rng.random()
        stack[2] = stack[0]  # an equal table in the batch
        one = enc.game_table(stack[1])
        batch = enc.tables_bdd(stack, [(c, False) for c in range(n)])
        for state in states:
            index = tuple(v if mask >> c & 1 else 0 for c, v in enumerate(state))
            assert enc.contains(one, state) == bool(stack[1][index])
            for k in range(3):
                assert enc.contains(batch[k], state) == bool(stack[k][index])


@pytest.mark.parametrize("seed,game", GAMES, ids=[f"seed{s}" for s, _ in GAMES])
def test_guards_in_a_batch_equal_their_conjuncts_one_by_one(seed, game):
    """`conjunctions` (tabulated per robot part, batched per shape, renamed per member)
    is the conjunction of each conjunct's own BDD."""
    batched = Encoding.of(game)
    alone = Encoding.of(game)
    guards = batched.conjunctions([conjuncts(mv.guard) for mv in game.robot_moves])
    for mv, guard in zip(game.robot_moves, guards):
        expected = alone.bdd.true
        for part in conjuncts(mv.guard):
            expected &= alone.expr_bdd(part)
        for state in sem.all_states(game):
            assert batched.contains(guard, state) == alone.contains(expected, state)
