"""The GR(1) objective through the front end and the reference semantics (issue #14).

`assume NAME: always eventually E` parses, prints and checks; several goals, recurrence and
fairness are lowered into `Game.goals`/`Game.fairness`; `semantics.solve_gr1` decides the
whole objective on small explicit games. The compile takes GR(1) specs, so `tmpc check`
accepts them (no E0503).
"""

from __future__ import annotations

import dataclasses

import pytest

from tests.support.random_games import random_game, random_spec
from tmpdsl import errors, model
from tmpdsl.check import PASSES, build_model, check, run_passes
from tmpdsl.check.restrictions import check_restrictions
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.source import Source
from tmpdsl.syntax.parse import parse
from tmpdsl.syntax.printer import format_spec

PATROL = """\
workspace {
  bounds (0, 0) .. (6, 6)
  region prep = rect (2, 0) .. (4, 6) cells 1 x 3
}

robot r {
  body disc 0.1
  roadmap none
  place dock = (0.5, 1)
  place table = (5.5, 1)
  place mid = (3, 1)
  link dock -- mid
  link mid -- table
  start dock
  action move(to: place) { pre adjacent(to); eff at := to }
  action wait { }
}

agent chef {
  moves in prep step 1
  start in prep
}

goal a: always eventually at == dock
goal b: always eventually at == table
require clear: always distance(r, chef) >= 0.9
"""


def _model(text: str) -> model.Spec:
    """A checked model, without the restrictions pass (GR(1) is not compiled yet)."""
    source = Source(text, "t.tmp")
    tree, diags = parse(source)
    assert tree is not None, diags
    state = run_passes(tree, source, [], tuple(p for p in PASSES if p is not check_restrictions))
    assert not state.diags.has_errors, [d.message for d in state.diags.sorted()]
    return build_model(state)


def test_fairness_assumption_parses_prints_and_is_accepted_by_the_checker() -> None:
    text = PATROL + "assume leaves: always eventually chef.row == 0\n"
    source = Source(text, "t.tmp")
    tree, _ = parse(source)
    assert tree is not None
    assert format_spec(tree).endswith("assume leaves: always eventually chef.row == 0\n")
    kinds = [d.kind for d in tree.decls if hasattr(d, "kind")]
    assert "always eventually" in kinds
    spec, diags = check(tree, source, [])  # the compile takes GR(1) (issue 14): no E0503
    assert spec is not None, [d.message for d in diags]
    assert not [d for d in diags if d.code == errors.UNSUPPORTED]
    assert [a.name for a in spec.assumes if a.kind == "always eventually"] == ["leaves"]


def test_lowering_keeps_single_goal_games_and_carries_the_objective() -> None:
    spec, graph = random_spec(3)
    game = lower(spec, graph)
    assert game.goals == () and game.fairness == () and not game.is_gr1
    assert game.objective().reach[0].body == game.goal
    model_spec = _model(PATROL + "assume leaves: always eventually chef.row == 0\n")
    from tmpdsl.motion.roadmap import build_graph_uncached as build_graph
    gr1 = lower(model_spec, build_graph(model_spec))
    objective = gr1.objective()
    assert gr1.is_gr1 and objective.infinite
    assert [g.name for g in objective.recurrence] == ["a", "b"] and objective.reach == ()
    assert [a.name for a in objective.fairness] == ["leaves"]
    assert gr1.env_invariant == model.TRUE  # fairness is not an `assume always`


def _with(game: Game, goals: list[model.Goal], fairness: list[model.Expr] = ()) -> Game:
    return dataclasses.replace(game, goals=tuple(goals), fairness=tuple(
        model.Assume(f"f{j}", "always eventually", e) for j, e in enumerate(fairness)))


def _safety_region(game: Game) -> set[sem.State]:
    """νZ. safe ∧ Cpre Z, computed directly: the states from which the robot stays safe."""
    z = {s for s in sem.all_states(game) if sem.is_safe(game, s)}
    while True:
        keep = {s for s in z if any(all(t in z for t in sem.successors(game, s, m))
                                    for m in sem.enabled_moves(game, s))}
        if keep == z:
            return z
        z = keep


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_one_reach_goal_is_the_attractor(seed: int) -> None:
    game = random_game(seed, max_states=100)
    ref = sem.solve_explicit(game)
    sol = sem.solve_gr1(game)
    assert {s for s in sem.all_states(game) if sol.wins(game, s)} == set(ref)
    # Twice the same reach goal: the same game.
    twice = _with(game, [model.Goal("g", "eventually", game.goal),
                         model.Goal("h", "eventually", game.goal)])
    assert sem.solve_gr1(twice).winning >= {(s, 3) for s in ref if sem.is_goal(game, s)}
    assert {s for s in sem.all_states(game) if sem.solve_gr1(twice).wins(twice, s)} == set(ref)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_recurrence_of_true_and_unfair_environments_are_safety(seed: int) -> None:
    game = random_game(seed, max_states=100)
    safety = _safety_region(game)
    always_true = _with(game, [model.Goal("any", "always eventually", model.TRUE)])
    assert {s for s in sem.all_states(game) if sem.solve_gr1(always_true).wins(always_true, s)} == safety
    # An environment that never meets its fairness assumption loses every play it does
    # not win on safety: whatever the goal, the robot only has to stay safe.
    never_fair = _with(game, [model.Goal("g", "always eventually", game.goal)], [model.Const(False, model.BOOL)])
    assert {s for s in sem.all_states(game) if sem.solve_gr1(never_fair).wins(never_fair, s)} == safety


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20))
def test_fairness_and_goals_are_monotone(seed: int) -> None:
    """A fairness assumption only helps the robot; another goal only hurts it; recurrence
    of E is at least as hard as reaching E once."""
    game = random_game(seed, max_states=100, gr1=True)
    objective = game.objective()
    won = sem.solve_gr1(game).winning
    if objective.fairness:
        weaker = dataclasses.replace(game, fairness=objective.fairness[1:])
        assert sem.solve_gr1(weaker).winning <= won
    goals = game.goals
    if len(goals) > 1:
        fewer = dataclasses.replace(game, goals=goals[1:])
        assert {n[0] for n in won} <= {n[0] for n in sem.solve_gr1(fewer).winning}
    for i, g in enumerate(goals):
        if g.kind == "always eventually" and not objective.fairness:
            once = dataclasses.replace(game, goals=(*goals[:i], dataclasses.replace(
                g, kind="eventually"), *goals[i + 1:]))
            states_once = {s for s in sem.all_states(game) if sem.solve_gr1(once).wins(once, s)}
            states_rec = {s for s in sem.all_states(game) if sem.solve_gr1(game).wins(game, s)}
            if once.objective().infinite:
                assert states_rec <= states_once


def test_patrol_needs_fairness_when_the_chef_can_block_the_middle() -> None:
    """The chef (a point on a 1 x 3 grid across the only crossing, one row a round) may
    stay within a step of the crossing forever; with `always eventually chef.row == 2` (it
    goes to the far end again and again) the robot waits for it there and crosses."""
    from tmpdsl.motion.roadmap import build_graph_uncached as build_graph
    plain = _model(PATROL)
    game = lower(plain, build_graph(plain))
    init = sem.initial_states(game)
    assert not all(sem.solve_gr1(game).wins(game, s) for s in init)
    fair = _model(PATROL + "assume leaves: always eventually chef.row == 2\n")
    game = lower(fair, build_graph(fair))
    sol = sem.solve_gr1(game)
    assert all(sol.wins(game, s) for s in sem.initial_states(game))


def test_the_reach_engines_never_answer_a_gr1_game() -> None:
    """`synthesize` hands a GR(1) game only to engines that decide GR(1): `auto` (the
    symbolic GR(1) engine) agrees with the reference, and an engine that does not decide
    GR(1) yet answers "limit" with its reason, never a verdict on the reach goals'
    conjunction."""
    from tmpdsl.synth import synthesize

    for seed in range(1, 4):
        game = random_game(seed, max_states=100, gr1=True)
        assert game.is_gr1
        sol = sem.solve_gr1(game)
        realizable = all(sol.wins(game, s) for s in sem.initial_states(game))
        verdict = "realizable" if realizable else "unrealizable"
        assert synthesize(game, engine="auto").status == verdict
        for engine in ("exact", "ranked", "cegis"):
            outcome = synthesize(game, engine=engine)
            if outcome.status == "limit":
                assert "GR(1)" in outcome.message or "gave up" in outcome.message
            else:
                assert outcome.status == verdict and outcome.decided_by == engine