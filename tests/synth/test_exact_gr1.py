"""The exact engine on GR(1) games (tmpdsl/synth/exact/gr1.py, gr1_policy.py) against the
reference (`semantics.solve_gr1`, the literal nested fixpoint over the explicit product with
the reach flags) on random small games mixing reach goals, recurrence, fairness, energy,
doors and outlines, realizable and not: the same winning product states (state, flags),
state by state; the same verdict; its strategy with memory, and the MemoryPolicy learned
from it, win every play in the reference closed loop (`closed_loop.check_closed_loop`)."""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import check_closed_loop
from tmpdsl.game.game import Game
from tmpdsl.synth.exact.gr1 import Gr1ExactStrategy, solve_gr1
from tmpdsl.synth.exact.gr1_policy import memory_policy


def _agree(game: Game) -> bool:
    """The exact GR(1) solve and the reference agree on every product state; its strategy
    and its MemoryPolicy win in closed loop when the game is realizable."""
    ref = sem.solve_gr1(game)
    res = solve_gr1(game)
    for s in sem.all_states(game):
        here = sem.reach_flags(game, s)
        for flags in range(res.full + 1):
            if flags & here == here:
                assert res.wins_with(s, flags) == ((s, flags) in ref.winning), (s, flags)
    realizable = all(ref.wins(game, s) for s in sem.initial_states(game))
    assert res.realizable == realizable
    if not realizable:
        assert res.losing_initial is not None and not ref.wins(game, res.losing_initial)
        return False
    strategy = Gr1ExactStrategy(res)
    verdict = check_closed_loop(game, strategy.decide, strategy.INITIAL_MEMORY)
    assert verdict.wins, (verdict.reason, verdict.prefix, verdict.cycle)
    policy = memory_policy(game, res)
    assert policy.engine == "exact" and policy.region_size == res.winning_count
    verdict = check_closed_loop(game, lambda s, m: policy.decide_state(game, s, m),
                                policy.initial_memory)
    assert verdict.wins, (verdict.reason, verdict.prefix, verdict.cycle)
    return True


# The default run: 25 games; the slow run: 200 more, and 40 with the extras (effects across
# owners, a door reading the robot's place).
SLOW_CASES = [(seed, False) for seed in range(25, 225)] + [(seed, True) for seed in range(40)]


def test_default_sample_has_both_verdicts() -> None:
    verdicts = [_agree(random_game(seed, max_states=150, gr1=True)) for seed in range(25)]
    assert 5 <= sum(verdicts) <= 20, verdicts


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "extras"), SLOW_CASES)
def test_random_gr1_games(seed: int, extras: bool) -> None:
    _agree(random_game(seed, max_states=150, gr1=True, extras=extras))


def test_plain_reach_games_agree_with_the_attractor() -> None:
    """On a one-goal reach game the GR(1) solve is the attractor of `exact.solve`."""
    from tmpdsl.synth import exact

    for seed in range(8):
        game = random_game(seed, max_states=300)
        res = solve_gr1(game)
        plain = exact.solve(game, extract=False)
        assert res.realizable == plain.realizable
        for s in sem.all_states(game):
            assert res.wins(s) == (plain.rank(s) is not None), (seed, s)


def test_memory_budget_is_a_limit() -> None:
    from tmpdsl.limits import LimitExceeded

    with pytest.raises(LimitExceeded):
        solve_gr1(random_game(1, max_states=150, gr1=True), memory_budget=1)


def test_synthesize_dispatches_gr1_games_to_the_exact_engine() -> None:
    """`--engine exact` and, on small games, `auto` decide GR(1) games with the exact engine:
    a MemoryPolicy when realizable, the explanation naming the losing initial state when not."""
    from tmpdsl.synth import AUTO_EXACT_GR1_STATES, synthesize

    seen = set()
    for seed in range(12):
        game = random_game(seed, max_states=150, gr1=True)
        if not game.is_gr1:
            continue
        realizable = solve_gr1(game).realizable
        for engine in ("exact", "auto"):
            outcome = synthesize(game, engine=engine)
            assert game.state_count <= AUTO_EXACT_GR1_STATES
            assert outcome.decided_by == "exact"
            assert outcome.status == ("realizable" if realizable else "unrealizable")
            if realizable:
                assert outcome.policy is not None and outcome.policy.engine == "exact"
            else:
                assert outcome.explanation[0].startswith("the environment wins from the initial state")
        seen.add(realizable)
    assert seen == {True, False}


@pytest.mark.slow
@pytest.mark.parametrize(("name", "realizable"), [("patrol.tmp", True), ("kitchen_fair.tmp", False)])
def test_gr1_kitchens_agree_with_the_symbolic_engine(name: str, realizable: bool) -> None:
    """specs/patrol.tmp and specs/kitchen_fair.tmp at N = 6 (235,872 states; the fair
    kitchen needs N = 10 to be realizable): the exact and symbolic GR(1) solves give the same
    verdict and the same won initial states; the exact policy has a mode per goal."""
    from tests.synth.test_gr1_specs import _game
    from tmpdsl.synth.symbolic import gr1 as symbolic_gr1

    game = _game(name, ("param N = 10", "param N = 6"))
    res = solve_gr1(game)
    sym = symbolic_gr1.solve_gr1(game)
    assert res.realizable == sym.realizable == realizable
    for s in sem.initial_states(game):
        assert res.wins(s) == sym.wins(s), s
    if realizable:
        policy = memory_policy(game, res)
        assert [m.memory for m in policy.modes] == [(0, 0), (0, 1)]
