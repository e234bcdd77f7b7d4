"""The symbolic GR(1) strategy as trees per memory mode (tmpdsl/synth/symbolic/gr1_trees.py).

On random small GR(1) games (tests/support/random_games.py, reach goals, recurrence,
fairness, energy, doors, outlines) the extracted `MemoryPolicy`:
- plays a move `Gr1Strategy.allowed` gives and exactly its memory in every state of every
  memory mode (the state's own goals within the mode's flags), and answers None exactly
  where it does;
- wins every play of the reference closed loop (`check_closed_loop`).
"""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import check_closed_loop
from tmpdsl.game.game import Game
from tmpdsl.synth.policy import MemoryPolicy
from tmpdsl.synth.symbolic.gr1 import Gr1Strategy, solve_gr1
from tmpdsl.synth.symbolic.gr1_trees import extract_memory_policy


def _policy(game: Game) -> tuple[MemoryPolicy, Gr1Strategy] | None:
    result = solve_gr1(game)
    if not result.realizable:
        return None
    return extract_memory_policy(game, result), Gr1Strategy(result)


def _same_as_strategy(game: Game, policy: MemoryPolicy, strategy: Gr1Strategy) -> int:
    """Compare state by state in every mode (and at every flag set and goal index, modes
    or not); returns how many decisions were compared."""
    full = policy.full_flags
    goals = max(1, len(policy.recurrence_goals))
    compared = 0
    for state in sem.all_states(game):
        own = sem.reach_flags(game, state)
        for flags in range(full + 1):
            if own & ~flags:
                continue
            for pursued in range(goals if flags == full else 1):
                memory = (flags, pursued)
                allowed = strategy.allowed(state, memory)
                got = policy.decide_state(game, state, memory)
                if allowed is None:
                    assert got is None, (state, memory, got)
                    continue
                moves, next_memory = allowed
                assert got is not None and got[0] in moves and got[1] == next_memory, (
                    state, memory, got, allowed)
                compared += 1
    return compared


def _check(seed: int, *, extras: bool = False) -> int | None:
    """Decisions compared on a realizable game (0 when every play is over at once: all
    reach goals hold initially), None for an unrealizable one."""
    game = random_game(seed, max_states=150, gr1=seed % 5 != 0, extras=extras)
    made = _policy(game)
    if made is None:
        return None
    policy, strategy = made
    compared = _same_as_strategy(game, policy, strategy)
    verdict = check_closed_loop(game, lambda s, m: policy.decide_state(game, s, m),  # type: ignore[arg-type]
                                policy.initial_memory)
    assert verdict.wins, (seed, verdict.reason, verdict.prefix, verdict.cycle)
    return compared


def test_trees_play_the_strategy_and_win_default_sample() -> None:
    results = [_check(seed) for seed in range(25)]
    assert sum(r is not None for r in results) >= 5, results
    assert sum(r or 0 for r in results) > 100, results  # not vacuous: many decisions compared


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(25, 225))
def test_trees_play_the_strategy_and_win(seed: int) -> None:
    _check(seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(40))
def test_trees_play_the_strategy_and_win_with_extras(seed: int) -> None:
    _check(seed, extras=True)


def test_modes_and_memory_are_data() -> None:
    """A realizable game with recurrence: the modes are sorted memories, the full flag
    set has one advancing mode per recurrence goal, the levels below none."""
    for seed in range(60):
        game = random_game(seed, max_states=150, gr1=True)
        if not game.objective().recurrence:
            continue
        made = _policy(game)
        if made is None:
            continue
        policy, _ = made
        memories = [m.memory for m in policy.modes]
        assert memories == sorted(memories)
        at_full = [m for m in policy.modes if m.memory[0] == policy.full_flags]
        assert [m.memory[1] for m in at_full] == list(range(len(policy.recurrence_goals)))
        assert all(m.advance for m in at_full)
        assert not any(m.advance for m in policy.modes if m.memory[0] != policy.full_flags)
        return
    pytest.fail("no realizable random game with recurrence in 60 seeds")


def test_state_counter_counts_as_cudd() -> None:
    """`StateCounter` (the trees' move ordering) gives CUDD's count on the sets the trees
    order: the solve's sets, their complements and intersections, on random games."""
    from tmpdsl.synth.symbolic.trees import StateCounter

    checked = 0
    for seed in range(12):
        result = solve_gr1(random_game(seed, max_states=150, gr1=True))
        enc = result.game.enc
        counter = StateCounter(enc)
        sets = [result.region, result.game.domain, result.game.safe, *result.reach_sets, *result.recurrence,
                *result.fairness]
        sets += [~u for u in sets] + [a & ~b for a in sets for b in sets]
        for u in sets:
            assert counter.count(u) == enc.count(u), seed
            checked += 1
    assert checked > 300


def test_shared_leaf_trees_decide_as_the_generic_builder() -> None:
    """`TreeBuilder(shared_leaves=True)` decides the last group from the exit rows at once
    (`_leaf_classes`) and [R, ¬R] from R's rows (`_complement_row`); on random games its
    trees give, in every state, the value the builder without shared leaves gives (the
    generic path: a sort and a decision per class), for decision lists of one, two and
    three sets with don't-cares."""
    from tmpdsl.synth import policy as P
    from tmpdsl.synth.symbolic.trees import TreeBuilder

    compared = 0
    for seed in range(14):
        game = random_game(seed, max_states=150, gr1=True)
        result = solve_gr1(game)
        g = result.game
        region, safe = result.region, g.safe
        decisions = [([region, ~region], [1, 0]), ([region, g.domain & ~region], [1, 0]),
                     ([safe & region], [5]), ([region & ~safe, safe, g.domain], [7, 3, 2])]
        for sets, labels in decisions:
            shared = TreeBuilder(g.enc, labels, shared_leaves=True).build(sets)
            generic = TreeBuilder(g.enc, labels).build(sets)
            assert (shared is None) == (generic is None), seed
            if shared is None or generic is None:
                continue
            cared = [s for s in sem.all_states(game)
                     if any(g.enc.contains(u, s) for u in sets)]
            for state in cared:
                first = next(label for label, u in zip(labels, sets) if g.enc.contains(u, state))
                assert P.evaluate(shared, state) == P.evaluate(generic, state) == first, (
                    seed, state)
                compared += 1
    assert compared > 1000
