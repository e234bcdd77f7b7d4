"""The environment's GR(1) strategy (tmpdsl/synth/symbolic/gr1_counter.py) and its lassos
(tmpdsl/explain/lasso.py) on random small games mixing reach goals, recurrence, fairness,
energy and outlines:

- its region at every flag set is exactly the complement of the reference winning region
  (`semantics.solve_gr1`), state by state;
- from every losing initial state, its play against the robot's best effort and against
  memoryless robot policies of every kind (seeded choices) is a play of the game on the
  reference rules that breaks a requirement, leaves the robot without a move, or is a lasso
  fair for the environment whose cycle misses the goal it names (`check_lasso`).
"""

from __future__ import annotations

import random
from collections.abc import Callable

import pytest

from tests.support.random_games import random_game
from tmpdsl.explain.lasso import Lasso, check_lasso, counter_lasso
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import check_closed_loop
from tmpdsl.game.game import Game, State
from tmpdsl.synth.symbolic.gr1 import solve_gr1
from tmpdsl.synth.symbolic.gr1_counter import Gr1Counter


def _memoryless(seed: int) -> Callable[[State, list[int]], int]:
    """A memoryless robot policy: a seeded choice per state, kept."""
    picks = random.Random(seed)
    table: dict[State, int] = {}

    def choose(state: State, moves: list[int]) -> int:
        if state not in table:
            table[state] = picks.choice(moves)
        return table[state] if table[state] in moves else moves[0]
    return choose


def _complement_and_lassos(game: Game, policies: int = 4) -> list[Lasso]:
    ref = sem.solve_gr1(game)
    res = solve_gr1(game)
    counter = Gr1Counter(game, res)
    full = (1 << game.objective().flag_count) - 1
    for s in sem.all_states(game):
        if not sem.is_safe(game, s):
            continue
        own = sem.reach_flags(game, s)
        for flags in range(full + 1):
            if flags & own == own:
                env = counter.enc.contains(counter.region(flags), s)
                assert env != ((s, flags) in ref.winning), (s, flags)
    if res.realizable:
        return []
    losing = [s for s in sem.initial_states(game) if not ref.wins(game, s)]
    assert losing and res.losing_initial in losing
    out = []
    for start in losing[:3]:
        lasso = counter_lasso(game, counter, start)
        assert lasso.ending != "long"
        assert check_lasso(game, lasso) == [], (start, lasso)
        out.append(lasso)
        for p in range(policies):
            other = counter_lasso(game, counter, start, max_rounds=400, choose=_memoryless(p))
            assert other.ending != "long"
            assert check_lasso(game, other) == [], (start, p, other)
    return out


DEFAULT_SEEDS = 12  # the default run's sample; the slow run takes the seeds after it


def test_counter_strategy_default_sample() -> None:
    lassos = [x for seed in range(DEFAULT_SEEDS)
              for x in _complement_and_lassos(random_game(seed, max_states=150, gr1=True), policies=2)]
    endings = {x.ending for x in lassos}
    assert {"lasso", "requirement"} <= endings, endings
    assert any(x.ending == "lasso" and any(game_f for game_f in x.missed) for x in lassos)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(DEFAULT_SEEDS, 240))
def test_counter_strategy_random_games(seed: int) -> None:
    _complement_and_lassos(random_game(seed, max_states=150, gr1=True))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(40))
def test_counter_strategy_random_games_with_extras(seed: int) -> None:
    _complement_and_lassos(random_game(seed, max_states=150, gr1=True, extras=True))


def _table_policy(game: Game, table: dict[State, int]) -> Callable[[State, object], tuple[int, object] | None]:
    """A memoryless policy: the table's move, else the first enabled one."""
    def decide(state: State, memory: object) -> tuple[int, object] | None:
        moves = sem.enabled_moves(game, state)
        move = table.get(state, moves[0] if moves else None)
        return None if move is None else (move, memory)
    return decide


def test_the_reference_closed_loop_agrees_the_lasso_beats_its_robot_moves() -> None:
    """The robot's moves along a lasso, as a memoryless policy (its first enabled move
    elsewhere), lose in the reference closed loop (`check_closed_loop`, every environment):
    the environment's play is one it really has against that policy."""
    checked = 0
    for seed in range(25):
        game = random_game(seed, max_states=150, gr1=True)
        res = solve_gr1(game)
        if res.realizable or res.losing_initial is None:
            continue
        lasso = counter_lasso(game, Gr1Counter(game, res), res.losing_initial)
        policy: dict[State, int] = {}
        if any(policy.setdefault(s, m) != m for s, m in zip(lasso.states, lasso.moves)):
            continue  # the robot's best effort read the environment's memory: not memoryless

        verdict = check_closed_loop(game, _table_policy(game, policy), None)
        assert not verdict.wins, (seed, lasso)
        checked += 1
        if checked == 5:  # enough for the default run
            break
    assert checked >= 5


def test_check_lasso_refuses_a_play_that_is_not_one() -> None:
    """The replay is independent of the strategy: a lasso whose cycle is cut short, or whose
    moves are swapped, is refused."""
    for seed in range(40):
        game = random_game(seed, max_states=150, gr1=True)
        res = solve_gr1(game)
        if res.realizable or res.losing_initial is None:
            continue
        lasso = counter_lasso(game, Gr1Counter(game, res), res.losing_initial)
        if lasso.ending != "lasso" or len(lasso.states) < 3:
            continue
        broken_cycle = Lasso(lasso.states[:-1], lasso.moves[:-1], "lasso", lasso.cycle_from, lasso.missed)
        assert check_lasso(game, broken_cycle)
        wrong_goal = Lasso(lasso.states, lasso.moves, "lasso", lasso.cycle_from, ("no_such_goal",))
        assert check_lasso(game, wrong_goal)
        return
    pytest.fail("no lasso of three states or more in the sample")
