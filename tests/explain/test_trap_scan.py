"""The trap's fast paths give what the reference enumeration gives: the environment's answers
as one array (`trap.answer_rows`, filtered by `HoldsTest.holds_many`) are
`semantics.env_successors` in its order; the scan of them (`trap.scan_answers`) picks the
same unsafe and losing answers as the one-answer-at-a-time scan, whatever the scan limit;
and the robot-alone search's step (`causes.RobotAlone.step`, constant writes resolved once)
is the step read off the semantics."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from tmpdsl.driver import check_source
from tmpdsl.explain import trap
from tmpdsl import model
from tmpdsl.explain.causes import RobotAlone, goal_places_anywhere, reads_agents
from tmpdsl.explain.variants import tree_nodes
from tmpdsl.game.vacuity import conjuncts
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).resolve().parent / "specs"
GAMES = [
    (ROOT / "specs" / "kitchen_blocked.tmp", [("N", "6")]),
    (ROOT / "specs" / "room.tmp", [("N", "8"), ("chefs", "2")]),
    (ROOT / "specs" / "pursuit.tmp", []),
    (ROOT / "specs" / "kitchen_energy.tmp", [("N", "6")]),
    (FIXTURES / "door.tmp", []),  # an agent with actions: the reference enumeration serves
    (FIXTURES / "energy.tmp", []),
    (FIXTURES / "two_routes.tmp", []),
]


def _game(path: Path, overrides: list[tuple[str, str]]) -> Game:
    checked = check_source(Source.from_file(str(path)), overrides)
    assert checked.model is not None, checked.diagnostics
    return lower(checked.model, build_placement_graph(checked.model))


@pytest.fixture(scope="module", params=GAMES, ids=lambda g: f"{g[0].stem}{dict(g[1])}")
def game(request: pytest.FixtureRequest) -> Game:
    return _game(*request.param)


def _halves(game: Game, count: int, seed: int) -> list[tuple[State, int, list[int]]]:
    """Random admitted states with each enabled robot move's half step."""
    rng = random.Random(seed)
    out = []
    for _ in range(count * 4):
        state = tuple(rng.randrange(c.size) for c in game.components)
        if not sem.holds(game, game.env_invariant, state):
            continue
        for mi in sem.enabled_moves(game, state):
            half = sem.robot_step(game, state, mi)
            if half is not None:
                out.append((state, mi, half))
        if len(out) >= count:
            break
    return out[:count]


def test_answer_rows_are_the_environments_answers_in_order(game: Game) -> None:
    admitted = trap.HoldsTest(game, game.env_invariant)
    compared = 0
    for state, _mi, half in _halves(game, 40, seed=3):
        rows = trap.answer_rows(game, state, half)
        if rows is None:
            assert any(m.actions for m in game.members)
            continue
        inside = admitted.holds_many(rows)
        assert inside is not None
        got = [tuple(r) for r in rows[inside].tolist()]
        assert got == list(sem.env_successors(game, state, half))
        compared += 1
    assert compared or any(m.actions for m in game.members)


@pytest.mark.parametrize("scan_limit", [0, 3, trap.ANSWER_SCAN])
def test_the_scan_picks_the_reference_answers(game: Game, scan_limit: int,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(trap, "ANSWER_SCAN", scan_limit)
    admitted = trap.HoldsTest(game, game.env_invariant)
    is_safe = trap.SafetyTest(game)
    kinds = set()
    for salt in range(3):
        def losing(s: State, salt: int = salt) -> bool:  # any fixed predicate will do
            return (sum((i + 1) * (v + salt) for i, v in enumerate(s)) % 5) == 0

        for state, _mi, half in _halves(game, 25, seed=salt):
            for look in (True, False):
                got = trap.scan_answers(game, state, half, admitted, is_safe, losing, look)
                want = trap.scan_answers_reference(game, state, half, admitted, is_safe, losing, look)
                assert got == want, (state, half, look)
                kinds.add((got[0] is not None, got[1]))
    assert len(kinds) >= 2  # more than one outcome met


def test_guard_tests_keep_every_enabled_move(game: Game) -> None:
    """`GuardTests.maybe_enabled`, cut by `robot_step`, is `semantics.enabled_moves`."""
    from tmpdsl.game.vectorize import Vectorizer

    guards = trap.GuardTests(game, Vectorizer(game))
    rng = random.Random(9)
    counts = set()
    for _ in range(60):
        state = tuple(rng.randrange(c.size) for c in game.components)
        got = [mi for mi in guards.maybe_enabled(state) if sem.robot_step(game, state, mi) is not None]
        want = sem.enabled_moves(game, state)
        assert got == want, state
        counts.add(len(want))
    assert len(counts) > 1


def _reference_step(alone: RobotAlone, state: State, k: int) -> State | None:
    """`RobotAlone.step` as it read the semantics at every call (before its constant writes)."""
    game, mv = alone.game, alone.game.robot_moves[k]
    if alone.outline is not None and (state[alone.outline.component], k) not in alone.outline.delta:
        return None
    here = state[game.at]
    if not alone.teleport and mv.target_place is not None and mv.target_place != here \
            and (here, mv.target_place) not in game.geometry.adjacency:
        return None
    guards = [c for c in conjuncts(mv.guard) if not reads_agents(c)
              and not (alone.teleport and any(isinstance(n, model.Adjacent) for n in tree_nodes(c)))]
    if not alone.holds_all(guards, state):
        return None
    nxt = list(state)
    try:
        if not sem.apply_effects(game, [e for e in mv.effects if e[0] not in alone.frozen], state, nxt):
            return None
    except sem.EvalError:
        return None
    if any(c not in alone.robot for c, _ in mv.effects):
        return None
    if alone.outline is not None:
        nxt[alone.outline.component] = alone.outline.delta[(state[alone.outline.component], k)]
    out = tuple(nxt)
    return out if alone.holds_all(alone.requires, out) else None


def test_robot_alone_steps_are_the_reference_steps(game: Game) -> None:
    budgets = frozenset(c for c, comp in enumerate(game.components)
                        if comp.owner == "robot" and c != game.at)
    variants = [RobotAlone(game), RobotAlone(game, with_requirements=False, with_outline=False,
                                            frozen=budgets, teleport=True)]
    rng = random.Random(7)
    moved = 0
    for alone in variants:
        for _ in range(30):
            state = tuple(rng.randrange(c.size) for c in game.components)
            for k in range(len(game.robot_moves)):
                got = alone.step(state, k)
                assert got == _reference_step(alone, state, k), (state, k)
                moved += got is not None
    assert moved


def _reference_search(alone: RobotAlone) -> tuple[set[State], set[int]]:
    """`RobotAlone.search_to_goal` trying every move from every state it reaches."""
    start = alone.start()
    if not alone.holds_all(alone.requires, start):
        return set(), set()
    seen, queue, found = {start}, [start], set()
    while queue:
        s = queue.pop()
        if alone.holds_all(alone.goal, s):
            found.add(s[alone.game.at])
            continue
        for k in alone.moves_from[s[alone.game.at]]:
            t = _reference_step(alone, s, k)
            if t is not None and t not in seen:
                seen.add(t)
                queue.append(t)
    return seen, found


def test_the_goal_search_reaches_what_the_full_search_reaches(game: Game) -> None:
    budgets = frozenset(c for c, comp in enumerate(game.components)
                        if comp.owner == "robot" and c != game.at)
    for alone in [RobotAlone(game), RobotAlone(game, with_requirements=False),
                  RobotAlone(game, with_requirements=False, with_outline=False,
                             frozen=budgets, teleport=True)]:
        want = _reference_search(alone)
        assert alone.search_to_goal() == want
        assert alone.reaches_goal() is bool(want[1])  # the search stopped at its first goal


KEY_FIRST = """\
workspace {
  bounds (0, 0) .. (8, 4)
}
robot r {
  body disc 0.2
  roadmap none
  place a = (1, 2)
  place b = (3, 2)
  place c = (5, 2)
  place d = (7, 2)
  link a -- b
  link b -- c
  link c -- d
  start b
  var key: bool = false
  action move(to: place) { pre adjacent(to); eff at := to }
  action grab { pre at == a and not key; eff key := true }
}
goal opened: eventually at == d and key
"""


def test_the_goal_search_tries_moves_again_where_a_kept_value_changed(tmp_path: Path) -> None:
    """Teleporting `move`s are tried once per value of `key`: the goal needs the second."""
    spec = tmp_path / "key_first.tmp"
    spec.write_text(KEY_FIRST)
    game = _game(spec, [])
    alone = RobotAlone(game, with_requirements=False, with_outline=False, teleport=True)
    assert alone.search_to_goal() == _reference_search(alone)
    assert [game.geometry.place_names[p] for p in alone.search_to_goal()[1]] == ["d"]


def test_goal_places_of_the_open_room() -> None:
    """Two chefs at N = 8: the teleporting search finds the goal's one place."""
    game = _game(ROOT / "specs" / "room.tmp", [("N", "8"), ("chefs", "2")])
    places = goal_places_anywhere(game)
    assert [game.geometry.place_names[p] for p in places] == ["east"]


def test_safe_moves_cut_to_the_state_are_the_whole_sets_moves() -> None:
    """`SafeMoves` decides each move on the relation cut to the state: the same moves as
    `move_pre` over the whole relation, then the state's membership."""
    from tmpdsl.synth.symbolic import fixpoint
    from tmpdsl.synth.symbolic.gr1_counter import SafeMoves
    from tmpdsl.synth.symbolic.transitions import build

    game = _game(ROOT / "specs" / "kitchen_blocked.tmp", [("N", "6")])
    g = build(game)
    safe = SafeMoves(g)
    keep = fixpoint.greatest(lambda x: g.safe & fixpoint.cpre(g, x), g.safe)
    phis = [fixpoint.env_answer(g, g.enc.prime(keep)), fixpoint.env_answer(g, g.enc.prime(g.safe))]
    rng = random.Random(5)
    sizes = set()
    for _ in range(40):
        state = tuple(rng.randrange(c.size) for c in game.components)
        got = [safe(state), safe.answered_safely(state)]
        want = [frozenset(m.index for m in g.moves if g.enc.contains(m.enabled, state) and g.enc.contains(
            fixpoint.move_pre(g, m.enabled & m.relation, phi), state)) for phi in phis]
        assert got == want, state
        sizes.update(len(w) for w in want)
    assert len(sizes) > 1
