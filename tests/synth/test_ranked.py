"""The ranked product engine: sound on random games (its policies win every play), never
claims unrealizable, and agrees with known answers on hand-made games."""

from __future__ import annotations

import pytest

from tests.support.game_fixtures import corridor_spec, line_graph
from tests.support.random_games import random_games
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower
from tmpdsl.synth import ranked

PLACES = [("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]


def assert_policy_wins(game, policy) -> None:
    """Every play from every initial state under the policy stays safe, inside the proven
    region, with enabled moves, and reaches the goal (no cycle: the explored graph is a DAG)."""
    on_path: set = set()
    done: set = set()

    def play(state) -> None:
        assert state not in on_path, "a play under the policy loops"
        if state in done:
            return
        assert policy.in_region(state)
        assert sem.is_safe(game, state)
        if not sem.is_goal(game, state):
            move = policy.decide_state(game, state)
            assert move in sem.enabled_moves(game, state)
            on_path.add(state)
            for nxt in sem.successors(game, state, move):
                play(nxt)
            on_path.discard(state)
        done.add(state)

    for s in sem.initial_states(game):
        play(s)


@pytest.mark.parametrize("chunk", range(4))
def test_realizable_answers_are_right_and_their_policies_win(chunk):
    decided = 0
    for seed, game in random_games(240):
        if seed % 4 != chunk:
            continue
        result = ranked.synthesize(game)
        assert result.status in ("realizable", "gave_up")
        if result.status == "gave_up":
            assert result.policy is None and result.reason
            continue
        decided += 1
        rank = sem.solve_explicit(game)
        assert all(s in rank for s in sem.initial_states(game)), seed
        assert_policy_wins(game, result.policy)
    assert decided >= 5  # the generator must exercise the engine, not only its give-ups


def test_known_corridor_answers():
    easy = lower(corridor_spec(clearance=0.6), line_graph(PLACES))
    result = ranked.synthesize(easy)
    assert result.status == "realizable"
    assert_policy_wins(easy, result.policy)
    blocked = lower(corridor_spec(clearance=1.6), line_graph(PLACES))
    assert ranked.synthesize(blocked).status == "gave_up"


def test_energy_budget():
    small = lower(corridor_spec(energy=3, clearance=0.6), line_graph(PLACES))
    assert ranked.synthesize(small).status == "gave_up"
    large = lower(corridor_spec(energy=5, clearance=0.6), line_graph(PLACES))
    result = ranked.synthesize(large)
    assert result.status == "realizable"
    assert_policy_wins(large, result.policy)


def test_unsupported_games_give_up_with_a_reason():
    from tests.support.random_games import random_game

    reasons = set()
    for seed in range(60):
        result = ranked.synthesize(random_game(seed))
        if result.status == "gave_up":
            reasons.add(result.reason.split()[0])
    assert reasons  # some random games have doors (agents with actions)
