"""The exact engine's all-moves-at-once paths for small games (issue #13's start-up: a loop
over the moves costs a dozen numpy calls per move, most of a small game's extraction) give
exactly what the loops over moves give: the same successor blocks, the same good-move
masks, the same case rows when a case is made from the previous one, and so the same
policy, tree for tree."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.random_games import random_games
from tmpdsl.synth import exact
from tmpdsl.synth.exact import extract, fixpoint


def _games(count: int, seed: int) -> list:
    return [g for _, g in random_games(count, seed=seed, max_grid=4, max_step=2, max_states=2500)]


def _loops_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Disable the all-moves paths: every move is visited in its own loop step."""
    monkeypatch.setattr(extract, "GOODS_ONCE", False)
    monkeypatch.setattr(extract, "MOVES_AT_ONCE", False)
    monkeypatch.setattr(fixpoint, "MOVES_AT_ONCE", False)


def test_successors_of_random_blocks_match_the_loop_over_moves() -> None:
    rng = np.random.default_rng(7)
    compared = 0
    for game in _games(30, seed=4100):
        res = exact.solve(game, extract=False)
        st = res.structure
        assert st is not None
        steps = st.moves_at_once()
        if steps is None:
            continue
        n_rows, n_cells = res.rank2.shape
        active = (res.rank2 >= 1) & (res.rank2 != exact.INF)
        # any move index, -1 included: the paths must agree on every array, not only on
        # the decisions of a checked policy
        chosen2 = rng.integers(-1, len(game.robot_moves), size=(n_rows, n_cells)).astype(np.int16)
        inv_b = st.vec.boolean(game.env_invariant)
        for _ in range(3):
            rows = np.flatnonzero(rng.random(n_rows) < 0.5).astype(np.intp)
            src = rng.random((len(rows), n_cells)) < 0.6
            fast = extract._post(st, rows, src, active, chosen2, inv_b, steps)
            slow = extract._post(st, rows, src, active, chosen2, inv_b, None)
            assert np.array_equal(fast[0], slow[0]) and np.array_equal(fast[1], slow[1])
            compared += 1
    assert compared >= 30


def test_good_moves_of_every_case_match_the_loop_over_moves() -> None:
    compared = 0
    for game in _games(20, seed=4200):
        res = exact.solve(game, extract=False)
        st = res.structure
        if not res.realizable or st is None:
            continue
        D2 = extract.worst_ranks(st, res.rank2)
        once = extract.GoodMoves(st, res.rank2, D2)
        key_comps, free_robot = extract.switch_and_free(st)
        sizes = tuple(game.components[c].size for c in key_comps)
        previous = None
        for rho in range(int(np.prod(sizes)) if key_comps else 1):
            key = tuple(int(v) for v in np.unravel_index(rho, sizes)) if key_comps else ()
            case = extract._Case(st, key_comps, free_robot, key)
            # a case made from the previous one: the same rows, tensor and grouping
            shared = extract._Case(st, key_comps, free_robot, key, like=previous)
            assert np.array_equal(shared.rows, case.rows) and shared.rows.dtype == case.rows.dtype
            assert (shared.tensor_comps, shared.tensor_shape, shared.order, shared.grouped_shape) \
                == (case.tensor_comps, case.tensor_shape, case.order, case.grouped_shape)
            previous = shared
            fast = extract._goods_for_case(st, case, res.rank2, D2, once)
            slow = extract._goods_for_case(st, case, res.rank2, D2, None)
            assert fast[1] == slow[1]
            assert fast[0].shape == slow[0].shape and np.array_equal(fast[0], slow[0])
            compared += 1
    assert compared >= 20


def test_policies_are_the_same_tree_for_tree(monkeypatch: pytest.MonkeyPatch) -> None:
    games = [g for g in _games(24, seed=4300)]
    fast = [exact.solve(g).policy for g in games]
    assert sum(p is not None for p in fast) >= 5
    _loops_only(monkeypatch)
    slow = [exact.solve(g).policy for g in games]
    for a, b in zip(fast, slow):
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            assert a.decide == b.decide and a.region == b.region
            assert a.region_size == b.region_size and a.stats["region"] == b.stats["region"]


def test_ranks_are_the_same_with_the_attractor_over_all_moves(monkeypatch: pytest.MonkeyPatch) -> None:
    games = _games(30, seed=4400)
    fast = [exact.solve(g, extract=False) for g in games]
    assert sum(r.structure is not None and r.structure.moves_at_once() is not None
               for r in fast) >= 20
    assert {r.realizable for r in fast} == {True, False}
    monkeypatch.setattr(fixpoint, "MOVES_AT_ONCE", False)
    for game, a in zip(games, fast):
        b = exact.solve(game, extract=False)
        assert np.array_equal(a.rank2, b.rank2) and a.iterations == b.iterations
        assert (a.realizable, a.winning_count, a.losing_initial) == \
            (b.realizable, b.winning_count, b.losing_initial)


def test_weighted_sums_equal_tensordot() -> None:
    """The learner's weighted pattern sums (matmul along each member axis) equal the
    tensordot they replace, exactly."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        m = int(rng.integers(1, 4))
        shape = tuple(int(n) for n in rng.integers(1, 6, size=m))
        arr = rng.random((int(rng.integers(1, 4)),) + shape) < 0.5
        ws = [rng.integers(0, 50, size=n).astype(np.float64) for n in shape]
        for keep in [None, *range(m)]:
            t = arr.astype(np.float64)
            for i in reversed(range(m)):
                if i != keep:
                    t = np.tensordot(t, ws[i], axes=([i + 1], [0]))
            want = np.rint(t).astype(np.int64)
            got = extract._wsum(arr, ws, keep)
            assert got.shape == want.shape and np.array_equal(got, want)
