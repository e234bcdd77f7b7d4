"""The game lowering and the reference semantics on hand-built games with known answers."""

from __future__ import annotations

from tests.support.game_fixtures import corridor_spec, line_graph
from tmpdsl import model as m
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower
from tmpdsl.game.outline import compile_outline

PLACES = [("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]


def _realizable(game) -> bool:
    rank = sem.solve_explicit(game)
    return all(s in rank for s in sem.initial_states(game))


def test_components_and_moves_follow_the_spec_order():
    game = lower(corridor_spec(), line_graph(PLACES))
    assert [c.name for c in game.components] == ["at", "holding", "chef.col", "chef.row"]
    assert [mv.label for mv in game.robot_moves] == [
        "move(dock)", "move(mid)", "move(sink)", "pick", "wait"]
    assert game.state_mapping((0, 0, 2, 0)) == {"at": "dock", "holding": False, "chef": (2, 0)}
    assert game.state_from_mapping({"at": "dock", "holding": False, "chef": (2, 0)}) == (0, 0, 2, 0)


def test_a_chef_that_can_reach_the_corridor_blocks_it():
    # The chef's cells are 1 m above the robot's row; 1.6 m clearance cannot be kept at `mid`.
    assert _realizable(lower(corridor_spec(clearance=0.6), line_graph(PLACES)))
    assert not _realizable(lower(corridor_spec(clearance=1.6), line_graph(PLACES)))


def test_moves_need_an_edge_and_effects_must_stay_in_range():
    game = lower(corridor_spec(energy=3), line_graph(PLACES))
    start = sem.initial_states(game)[0]
    labels = [game.robot_moves[i].label for i in sem.enabled_moves(game, start)]
    assert "move(sink)" not in labels  # no edge dock--sink
    assert "move(mid)" in labels and "wait" in labels
    # dock -> mid costs 2 of 3 energy; mid -> sink would go below 0: not enabled.
    move_mid = [mv.label for mv in game.robot_moves].index("move(mid)")
    after = sem.successors(game, start, move_mid)[0]
    later = [game.robot_moves[i].label for i in sem.enabled_moves(game, after)]
    assert "move(sink)" not in later


def test_energy_budget_decides_realizability():
    assert not _realizable(lower(corridor_spec(energy=3, clearance=0.6), line_graph(PLACES)))
    assert _realizable(lower(corridor_spec(energy=5, clearance=0.6), line_graph(PLACES)))


def test_chef_moves_are_boxes_clipped_to_the_grid():
    game = lower(corridor_spec(cols=5, rows=3, step=1), line_graph(PLACES))
    state = game.state_from_mapping({"at": "dock", "holding": False, "chef": (0, 0)})
    succ = sem.successors(game, state, 4)  # wait
    assert sorted(game.state_mapping(s)["chef"] for s in succ) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_outline_restricts_moves_and_unknowns_bind_once():
    game = lower(corridor_spec(), line_graph(PLACES))
    regex = m.OSeq((m.OAction("move", (m.UnknownArg("x"),)), m.OAction("move", (m.UnknownArg("x"),))))
    outline = m.Outline("twice", regex, (("x", m.ParamSpec("x", m.PLACE)),))
    delta, count = compile_outline(outline, game.robot_moves)
    first = {mi for (q, mi) in delta if q == 0}
    assert first == {0, 1, 2}  # move to any place first
    q1 = delta[(0, 1)]
    assert {mi for (q, mi) in delta if q == q1} == {1}  # then the same place again
    assert count == 5


def test_outline_in_the_game_forbids_actions_outside_the_language():
    regex = m.OSeq((m.ORepeat(m.OAction("move", None), "*"), m.OAction("pick", None)))
    game = lower(corridor_spec(outline=regex, clearance=0.6), line_graph(PLACES))
    start = sem.initial_states(game)[0]
    labels = {game.robot_moves[i].label for i in sem.enabled_moves(game, start)}
    assert "wait" not in labels
    assert _realizable(game)
