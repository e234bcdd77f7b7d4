"""The symbolic engine against the reference semantics, the exact engine and the kitchen specs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.random_games import random_games
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game
from tmpdsl.synth import exact, symbolic
from tmpdsl.synth import policy as P
from tmpdsl.synth.symbolic.encoding import Encoding
from tmpdsl.synth.symbolic.explain import successors

ROOT = Path(__file__).resolve().parents[2]

# (count, first seed, options): plain games, effects across owners, wide steps and grids.
SUITES = [
    (130, 0, {}),
    (50, 500, {"extras": True}),
    (30, 900, {"max_grid": 5, "max_step": 3, "max_states": 3000}),
]


def _suite() -> list[tuple[int, Game]]:
    out = []
    for count, first, options in SUITES:
        out.extend(random_games(count, first, **options))  # type: ignore[arg-type]
    return out


GAMES = _suite()


_REFERENCE: dict[int, dict[tuple[int, ...], int]] = {}


def _reference(seed: int, game: Game) -> dict[tuple[int, ...], int]:
    """The reference solver's ranks, computed once per game for all the tests below."""
    if seed not in _REFERENCE:
        _REFERENCE[seed] = sem.solve_explicit(game)
    return _REFERENCE[seed]


@pytest.mark.parametrize("seed,game", GAMES, ids=[f"seed{s}" for s, _ in GAMES])
def test_winning_region_and_ranks_equal_the_reference(seed, game):
    result = symbolic.solve(game, early_exit=False)
    reference = _reference(seed, game)
    for state in sem.all_states(game):
        assert result.rank(state) == reference.get(state), state
    initial = sem.initial_states(game)
    assert result.realizable == all(s in reference for s in initial)
    assert result.winning_count == len(reference)


def test_the_suites_mix_verdicts_and_features():
    verdicts = {all(s in _reference(seed, g) for s in sem.initial_states(g)) for seed, g in GAMES}
    assert verdicts == {True, False}
    assert any(g.outline is not None for _, g in GAMES)
    assert any(m.actions for _, g in GAMES for m in g.members)
    assert any(c.name == "energy" for _, g in GAMES for c in g.components)
    assert any(len(g.members) >= 2 for _, g in GAMES)


@pytest.mark.parametrize("seed,game", GAMES[1::6], ids=[f"seed{s}" for s, _ in GAMES[1::6]])
def test_verdict_and_early_exit_agree_with_the_exact_engine(seed, game):
    mine = symbolic.solve(game)
    theirs = exact.solve(game, extract=False)
    assert mine.realizable == theirs.realizable
    if not mine.realizable:
        assert mine.losing_initial is not None
        assert theirs.rank(mine.losing_initial) is None
        lines = symbolic.explain(game, mine)
        assert lines and "environment can prevent" in lines[0]
    else:
        # Early exit: the layers so far are exact ranks of the states they contain.
        for state in sem.initial_states(game):
            assert mine.rank(state) == theirs.rank(state)


@pytest.mark.parametrize("seed,game", GAMES[::4], ids=[f"seed{s}" for s, _ in GAMES[::4]])
def test_extracted_policy_wins_exhaustively(seed, game):
    result = symbolic.solve(game)
    if not result.realizable:
        assert symbolic.explain(game, result)
        return
    policy = symbolic.extract_policy(result)
    assert policy.engine == "symbolic"
    verdict = exact.check_policy(game, policy)
    assert verdict.ok, verdict.reason
    # And by the reference semantics, state by state: inside the region the policy plays an
    # enabled move whose every answer has a smaller reference rank.
    reference = _reference(seed, game)
    for state in sem.all_states(game):
        if not policy.in_region(state):
            continue
        rank = reference.get(state)
        assert rank is not None
        if rank == 0:
            continue
        move = P.evaluate(policy.decide, state)
        assert move in sem.enabled_moves(game, state)
        for t in sem.successors(game, state, move):
            r = reference.get(t)
            assert r is not None and r < rank


@pytest.mark.parametrize("seed,game", GAMES[2::8], ids=[f"seed{s}" for s, _ in GAMES[2::8]])
def test_successor_sets_equal_the_semantics(seed, game):
    result = symbolic.solve(game, early_exit=False)
    enc = result.enc
    back = {"t" + v[1:]: v for v in enc.current_vars}
    for i, state in enumerate(sem.all_states(game)):
        if i % 5:
            continue
        for move in sem.enabled_moves(game, state):
            expected = set(sem.successors(game, state, move))
            u = successors(result, state, move)
            current = enc.bdd.let(back, u) if back else u
            assert enc.count(current) == len(expected)
            assert all(enc.contains(current, t) for t in expected)


def test_tables_become_the_sets_they_describe():
    import numpy as np

    game = GAMES[0][1]
    enc = Encoding.of(game)
    rng = np.random.default_rng(3)
    shape = [c.size for c in game.components]
    table = rng.random(shape) < 0.4
    u = enc.game_table(table)
    assert enc.count(u) == int(table.sum())
    for state in list(sem.all_states(game))[::11]:
        assert enc.contains(u, state) == bool(table[state])


# ---------------------------------------------------------------- the kitchen specs


def _kitchen(name: str, **params: int) -> Game:
    from tmpdsl.driver import check_source
    from tmpdsl.game.lower import lower
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import Source

    checked = check_source(Source.from_file(ROOT / "specs" / f"{name}.tmp"),
                           [(k, str(v)) for k, v in params.items()])
    assert checked.model is not None, checked.diagnostics
    return lower(checked.model, build_placement_graph(checked.model))


SLOW = pytest.mark.slow
KITCHENS = [("kitchen", 6), ("kitchen_blocked", 6), pytest.param("kitchen_energy", 6, marks=SLOW),
            pytest.param("kitchen", 10, marks=SLOW), pytest.param("kitchen_blocked", 10, marks=SLOW),
            pytest.param("kitchen", 20, marks=SLOW), pytest.param("kitchen_blocked", 20, marks=SLOW),
            pytest.param("kitchen_energy", 10, marks=SLOW)]


@pytest.mark.parametrize("name,n", KITCHENS)
def test_kitchens_equal_the_exact_engine(name, n):
    game = _kitchen(name, N=n)
    mine = symbolic.solve(game, early_exit=False)
    theirs = exact.solve(game, extract=False)
    assert mine.realizable == theirs.realizable
    assert mine.winning_count == theirs.winning_count
    assert mine.iterations == theirs.iterations
    if mine.realizable:
        policy = symbolic.extract_policy(symbolic.solve(game))
        assert exact.check_policy(game, policy).ok
    else:
        assert symbolic.explain(game, mine)


@pytest.mark.slow
def test_kitchens_at_40_decide():
    assert symbolic.solve(_kitchen("kitchen", N=40)).realizable
    blocked = symbolic.solve(_kitchen("kitchen_blocked", N=40))
    assert not blocked.realizable
    assert symbolic.explain(blocked.game.enc.game, blocked)
    assert symbolic.solve(_kitchen("kitchen_energy", N=40)).realizable
    assert not symbolic.solve(_kitchen("kitchen_energy", N=40, emin=4)).realizable


# ---------------------------------------------------------------- GR(1) from the primitives


def _explicit_gr1(game: Game, goals: list[set], assumptions: list[set]) -> set:
    """The same nested fixpoint over explicit state sets, with the semantics' successors."""
    states = list(sem.all_states(game))
    safe = {s for s in states if sem.is_safe(game, s)}
    moves = {s: [sem.successors(game, s, m) for m in sem.enabled_moves(game, s)] for s in safe}

    def pre(x: set) -> set:
        return {s for s in safe if any(all(t in x for t in succ) for succ in moves[s])}

    z = set(safe)
    while True:
        z_next = set(safe)
        for goal in goals:
            to_goal = goal & pre(z)
            y: set = set()
            while True:
                y_next: set = set()
                for a in assumptions:
                    x = set(z)
                    while True:
                        x_next = to_goal | pre(y) | ((set(states) - a) & pre(x))
                        if x_next == x:
                            break
                        x = x_next
                    y_next |= x
                if y_next == y:
                    break
                y = y_next
            z_next &= y
        if z_next == z:
            return z
        z = z_next


@pytest.mark.parametrize("seed,game", GAMES[:60:6], ids=[f"seed{s}" for s, _ in GAMES[:60:6]])
def test_gr1_nested_fixpoint_composes_from_cpre(seed, game):
    from tmpdsl.synth.symbolic import fixpoint

    result = symbolic.solve(game, early_exit=False)
    g, enc = result.game, result.enc
    states = list(sem.all_states(game))
    goal = {s for s in states if sem.is_goal(game, s)}
    # A second goal and a fairness assumption read off the state: an agent-free half and
    # "the first component is even".
    other = {s for s in states if s[0] % 2 == 0}
    fair = {s for s in states if s[-1] % 2 == 0}

    def as_set(xs: set) -> object:
        u = enc.bdd.false
        for s in xs:
            u |= enc.bdd.cube(enc.assignment(s))
        return u

    expected = _explicit_gr1(game, [goal, other], [fair, set(states)])
    got = fixpoint.gr1(g, [as_set(goal), as_set(other)], [as_set(fair), g.domain], g.safe)
    assert enc.count(got.region) == len(expected)
    assert all(enc.contains(got.region, s) for s in expected)

