"""The exact engine against the reference semantics: winning sets, ranks, policies,
explanations and limits (tmpdsl.synth.exact, tmpdsl.synth.exact.extract, tmpdsl.game.vectorize)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from tests.support.game_fixtures import corridor_spec, line_graph
from tests.support.random_games import random_game, random_games
from tmpdsl import model as m
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.motion.graph import Edge, Node, PlacementGraph
from tmpdsl.synth import exact
from tmpdsl.synth import policy as P
from tmpdsl.synth.exact.extract import evaluate_many

PLACES = [("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]


def _check_against_reference(game) -> exact.ExactResult:
    ref = sem.solve_explicit(game)
    res = exact.solve(game)
    ranks = res.rank_array()
    for s in sem.all_states(game):
        got = int(ranks[s])
        assert (None if got == int(exact.INF) else got) == ref.get(s), s
    assert res.winning_count == len(ref)
    init = sem.initial_states(game)
    losing = [s for s in init if s not in ref]
    assert res.realizable == (not losing)
    assert res.initial_count == len(init)
    safe_losing = [s for s in losing if sem.is_safe(game, s)]
    assert res.losing_initial == (min(safe_losing or losing) if losing else None)
    if res.realizable:
        _check_policy(game, res, ref)
    else:
        assert res.policy is None
    return res


def _check_policy(game, res, ref) -> None:
    pol = res.policy
    assert pol is not None and pol.engine == "exact"
    region = {s for s in sem.all_states(game) if pol.in_region(s)}
    assert pol.region_size == len(region)
    assert region <= set(ref)  # proven winning
    assert all(s in region for s in sem.initial_states(game))
    if pol.stats["region"] == "W":
        assert region == set(ref)
    for s in sem.all_states(game):
        if s in ref and ref[s] >= 1:
            mv = pol.decide_state(game, s) if s in region else P.evaluate(pol.decide, s)
            assert mv in sem.enabled_moves(game, s), s
            succ = sem.successors(game, s, mv)
            assert all(t in ref and ref[t] < ref[s] for t in succ), s
            if s in region:  # closed under the policy
                assert all(t in region for t in succ), s


# ---------------------------------------------------------------- agreement


# 30 games by default (both answers); 120 in the slow run.
@pytest.mark.parametrize("chunk", [0, *(pytest.param(c, marks=pytest.mark.slow) for c in (1, 2, 3))])
def test_agrees_with_the_reference_on_random_games(chunk):
    outcomes = set()
    for _, game in random_games(30, seed=30 * chunk):
        outcomes.add(_check_against_reference(game).realizable)
    assert outcomes == {True, False}  # both kinds of answer are exercised


def test_agrees_on_wider_grids_and_longer_steps():
    # Grids up to 6x6 and steps up to 3 exercise the clipped and doubling window filters.
    for _, game in random_games(12, seed=900, max_grid=6, max_step=3, max_states=2500):
        _check_against_reference(game)


def test_agrees_on_effects_across_owners_and_cell_reading_effects():
    # The robot shuts the door, the door reads the robot's place and resets a robot var, a
    # robot var is set from a chef's cell (a per-state gather instead of a row gather).
    seen = set()
    for _, game in random_games(40, seed=2000, extras=True):
        seen.update(mv.action for mv in game.robot_moves)
        seen.update(a.action for mem in game.members for a in mem.actions)
        _check_against_reference(game)
    assert {"shut", "look", "reset"} <= seen


def test_random_games_cover_the_features():
    kinds = {"agents": set(), "outline": False, "actions": False, "energy": False}
    for _, game in random_games(120):
        kinds["agents"].add(sum(1 for mem in game.members if mem.col is not None))
        kinds["outline"] |= game.outline is not None
        kinds["actions"] |= any(mem.actions for mem in game.members)
        kinds["energy"] |= "energy" in game.component_index
    assert kinds["agents"] >= {0, 1, 2}
    assert kinds["outline"] and kinds["actions"] and kinds["energy"]


@pytest.mark.parametrize("s", [0, 1, 2, 3, 4, 5, 8])
@pytest.mark.parametrize("n", [1, 2, 3, 7, 12])
def test_window_filters_are_clipped_box_filters(s, n):
    rng = np.random.default_rng(10 * s + n)
    a = rng.random((3, n, 4)) < 0.8
    r = rng.integers(0, 9, size=(3, n, 4)).astype(np.uint16)
    got_and = exact.window_filter(a, 1, s, np.logical_and, True)
    got_max = exact.window_filter(r, 1, s, np.maximum, 0)
    for i in range(n):
        lo, hi = max(0, i - s), min(n - 1, i + s)
        assert np.array_equal(got_and[:, i], a[:, lo:hi + 1].all(axis=1))
        assert np.array_equal(got_max[:, i], r[:, lo:hi + 1].max(axis=1))


def test_vectorized_expressions_match_the_interpreter():
    for _, game in random_games(25, seed=400):
        order = list(range(len(game.components)))[::-1]  # a non-trivial axis order
        vec = Vectorizer(game, order)
        exprs = [game.initially, game.env_invariant, game.safety, game.goal]
        exprs += [mv.guard for mv in game.robot_moves]
        effects = [(c, e) for mv in game.robot_moves for c, e in mv.effects]
        effects += [(c, e) for mem in game.members for a in mem.actions for c, e in a.effects]
        states = list(sem.all_states(game))[::5]
        for e in exprs:
            arr = vec.boolean(e)
            for s in states:
                idx = tuple(s[c] if arr.shape[order[c]] > 1 else 0
                            for c in sorted(range(len(order)), key=lambda c: order[c]))
                assert bool(arr[idx]) == sem.holds(game, e, s)
        for comp, e in effects:
            ia, va = vec.effect(comp, e)
            for s in states:
                pos = [0] * len(order)
                for c, v in enumerate(s):
                    pos[order[c]] = v
                ii = tuple(p if ia.shape[k] > 1 else 0 for k, p in enumerate(pos))
                iv = tuple(p if va.shape[k] > 1 else 0 for k, p in enumerate(pos))
                want = sem._value_index(game, comp, sem.eval_expr(game, e, s))
                assert (int(ia[ii]) if va[iv] else None) == want


# ---------------------------------------------------------------- known games


def _corridor(**kw):
    return lower(corridor_spec(**kw), line_graph(PLACES))


def test_a_chef_that_can_block_the_corridor_makes_it_unrealizable():
    res = _check_against_reference(_corridor(clearance=1.6))
    assert not res.realizable
    text = "\n".join(exact.explain(_corridor(clearance=1.6), res))
    assert "at=dock" in text and "chef=" in text
    assert "'clear' is broken" in text and "move(mid)" in text


def test_a_wider_margin_makes_the_corridor_realizable():
    game = _corridor(clearance=0.6)
    res = _check_against_reference(game)
    assert res.realizable and exact.explain(game, res) == []
    # The robot walks dock -> mid -> sink and picks: the start has rank 3.
    start = sem.initial_states(game)[0]
    assert res.rank(start) == 3


def test_energy_budget_decides_realizability():
    small = _corridor(energy=3, clearance=0.6)
    res = _check_against_reference(small)
    assert not res.realizable
    text = exact.explain(small, res)
    assert any("energy=1" in line for line in text)
    assert _check_against_reference(_corridor(energy=5, clearance=0.6)).realizable


def _two_routes(step: int):
    """dock -> north|south -> sink; a chef on a 1x4 column between the routes blocks one of
    them (1.6 m clearance), and with step 1 it cannot threaten both in one round."""
    places = [("dock", 0.0, 3.0), ("north", 2.0, 6.0), ("south", 2.0, 0.0), ("sink", 4.0, 3.0)]
    nodes = tuple(Node(n, (x, y, 0.0), True) for n, x, y in places)
    edges = tuple(Edge(a, b, math.dist(nodes[a].pose[:2], nodes[b].pose[:2]),
                       (nodes[a].pose, nodes[b].pose)) for a, b in [(0, 1), (0, 2), (1, 3), (2, 3)])
    spec = corridor_spec(cols=1, rows=4, step=step, clearance=1.6, places=places)
    return lower(spec, PlacementGraph(nodes, edges))


def test_two_routes_need_a_reactive_policy():
    game = _two_routes(step=1)
    res = _check_against_reference(game)
    assert res.realizable
    decide = res.policy.decide
    assert isinstance(decide, P.Switch)
    at_dock = dict(decide.cases)[(0, 0)]
    # At the dock the robot looks at the chef: near the north route it goes south.
    assert isinstance(at_dock, P.Branch)
    labels = [mv.label for mv in game.robot_moves]
    north = game.state_from_mapping({"at": "dock", "holding": False, "chef": (0, 3)})
    south = game.state_from_mapping({"at": "dock", "holding": False, "chef": (0, 0)})
    assert labels[res.policy.decide_state(game, north)] == "move(south)"
    assert labels[res.policy.decide_state(game, south)] == "move(north)"


def test_a_faster_chef_blocks_both_routes():
    game = _two_routes(step=2)
    res = _check_against_reference(game)
    assert not res.realizable
    text = exact.explain(game, res)
    assert text[0].startswith("from the initial state at=dock")
    assert any("repeat" in line or "broken" in line for line in text)


def test_outline_and_door_games():
    seen_outline = seen_door = False
    for seed in range(300):
        game = random_game(seed)
        has_door = any(mem.actions for mem in game.members)
        if (game.outline is not None and not seen_outline) or (has_door and not seen_door):
            _check_against_reference(game)
            seen_outline |= game.outline is not None
            seen_door |= has_door
        if seen_outline and seen_door:
            break
    assert seen_outline and seen_door


# ---------------------------------------------------------------- policies


def test_policies_are_deterministic_and_compact():
    game = _two_routes(step=1)
    a, b = exact.solve(game), exact.solve(game)
    assert a.policy is not None and b.policy is not None
    assert a.policy.decide == b.policy.decide and a.policy.region == b.policy.region
    # Far smaller than one entry per winning state.
    assert P.tree_size(a.policy.decide) < a.winning_count


def test_evaluate_many_matches_evaluate():
    tree = P.Switch((0,), (
        ((0,), P.Branch(P.InCells(1, 2, frozenset({(0, 0), (1, 1)})), P.Leaf(3),
                        P.Branch(P.Le(1, 0), P.Leaf(4), P.Leaf(5)))),
        ((1,), P.Table((1, 2), (((0, 1), 7), ((1, 0), 8)), 9)),
        ((2,), P.Branch(P.RelLe(1, 0, (0, 0, 1), 0), P.Leaf(1), P.Branch(P.Eq(2, 1), P.Leaf(2), P.Leaf(6)))),
    ), P.Leaf(0))
    states = [(a, c, r) for a in range(4) for c in range(3) for r in range(2)]
    vals = [np.array([s[i] for s in states]) for i in range(3)]
    got = evaluate_many(tree, vals)
    assert list(got) == [P.evaluate(tree, s) for s in states]


# ---------------------------------------------------------------- limits


def test_memory_budget_and_deadline_raise_limit_exceeded():
    game = _corridor(cols=5, rows=3, clearance=1.2)
    with pytest.raises(exact.LimitExceeded) as e:
        exact.solve(game, memory_budget=1000)
    assert e.value.kind == "memory" and "GiB" in str(e.value)
    with pytest.raises(exact.LimitExceeded) as e:
        exact.solve(game, deadline=time.monotonic() - 1.0)
    assert e.value.kind == "time"


def test_progress_reports_rounds():
    seen = []
    exact.solve(_corridor(clearance=0.6), progress=lambda phase, k, n: seen.append((phase, k)))
    assert ("solve", 1) in seen and any(p == "extract" for p, _ in seen)


def test_unused_agent_without_position_is_fine():
    # A door-like agent without a grid: rows only, no cell axes.
    spec = corridor_spec(clearance=0.6)
    self_open = m.SelfVar("open", m.BOOL)
    door = m.Agent("door", None, None, None, None, (m.Var("open", m.BOOL, False),), (
        m.Action("open", (), m.Not(self_open), (m.Effect(self_open, m.Const(True, m.BOOL)),)),
        m.Action("close", (), self_open, (m.Effect(self_open, m.Const(False, m.BOOL)),)),
    ))
    robot = spec.robot
    acts = tuple(
        m.Action(a.name, a.params, m.BoolOp("and", a.pre, m.AgentVar("door", None, "open", m.BOOL)),
                 a.effects) if a.name == "pick" else a
        for a in robot.actions)
    import dataclasses

    spec = dataclasses.replace(spec, agents=spec.agents + (door,),
                               robot=dataclasses.replace(robot, actions=acts))
    game = lower(spec, line_graph(PLACES))
    res = _check_against_reference(game)
    # The door toggles every round, so the robot can wait at the sink for it to open.
    assert res.realizable


# ---------------------------------------------------------------- checking any policy


def test_check_policy_accepts_exact_policies_and_rejects_broken_ones():
    game = _two_routes(step=1)
    res = exact.solve(game)
    verdict = exact.check_policy(game, res.policy)
    assert verdict.ok and verdict.covers_initial and verdict.region_count == res.policy.region_size
    # Always going north loses when the chef guards the north route.
    labels = [mv.label for mv in game.robot_moves]
    north = P.Switch((0, 1), (((0, 0), P.Leaf(labels.index("move(north)"))),), res.policy.decide)
    broken = P.Policy(north, res.policy.region, "exact", res.winning_count)
    verdict = exact.check_policy(game, broken)
    assert not verdict.ok and verdict.counterexample is not None
    assert "move(north)" in verdict.reason
    # A region that misses the initial states is reported as such.
    empty = P.Policy(res.policy.decide, P.Leaf(0), "exact", 0)
    verdict = exact.check_policy(game, empty)
    assert not verdict.ok and not verdict.covers_initial and "outside the region" in verdict.reason


def test_check_policy_agrees_with_the_reference_on_random_policies():
    # Random decide tables against an explicit check of the same policy.
    import random

    for seed, game in random_games(25, seed=700):
        res = exact.solve(game)
        rng = random.Random(seed)
        states = list(sem.all_states(game))
        ref = sem.solve_explicit(game)
        table = {}
        for s in states:
            moves = sem.enabled_moves(game, s)
            if moves and rng.random() < 0.3:
                table[s] = rng.choice(moves)
            elif s in ref and ref[s] >= 1:
                table[s] = P.evaluate(res.policy.decide, s) if res.policy else (moves or [0])[0]
            else:
                table[s] = moves[0] if moves else 0
        comps = tuple(range(len(game.components)))
        decide = P.Table(comps, tuple(sorted(table.items())), 0)
        region = P.Table(comps, tuple(sorted((s, 1) for s in ref)), 0)
        policy = P.Policy(decide, region, "exact", len(ref))
        verdict = exact.check_policy(game, policy)
        # Explicit: the policy's own attractor within the region.
        won = {s for s in states if s in ref and ref[s] == 0}
        changed = True
        while changed:
            changed = False
            for s in ref:
                if s in won:
                    continue
                mv = table[s]
                if mv in sem.enabled_moves(game, s) and all(
                        t in won for t in sem.successors(game, s, mv)):
                    won.add(s)
                    changed = True
        init = sem.initial_states(game)
        expect = all(s in won for s in ref) and all(s in ref for s in init)
        assert verdict.ok == expect, seed
        assert verdict.won_count == len(won)


# ---------------------------------------------------------------- the real pipeline


def test_kitchen_spec_end_to_end_small_grid():
    # specs/kitchen.tmp through the checker, the PRM and the lowering, on a coarse grid.
    from pathlib import Path

    from tmpdsl.driver import check_source
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import Source

    path = Path(__file__).resolve().parents[2] / "specs" / "kitchen.tmp"
    checked = check_source(Source.from_file(path), [("N", "6")])
    assert checked.model is not None, checked.diagnostics
    game = lower(checked.model, build_placement_graph(checked.model, use_cache=False))
    res = exact.solve(game)
    assert res.winning_count > 0
    if res.realizable:
        verdict = exact.check_policy(game, res.policy)
        assert verdict.ok, verdict.reason
        # Spot-check the policy with the reference semantics on a sample of winning states.
        ranks = res.rank_array()
        won = np.argwhere((ranks != exact.INF) & (ranks >= 1))
        for s in map(tuple, won[:: max(1, len(won) // 300)]):
            s = tuple(int(v) for v in s)
            mv = P.evaluate(res.policy.decide, s)
            assert all(res.rank(t) is not None and res.rank(t) < res.rank(s)
                       for t in sem.successors(game, s, mv))
    else:
        assert exact.explain(game, res)


def test_the_policy_check_catches_wrong_trees(monkeypatch):
    from tmpdsl.synth.exact import extract

    game = _two_routes(step=1)
    real_learn = extract._learn

    def last_label(case, grouped, labels):  # a learner that ignores the data
        return P.Leaf(labels[-1]) if len(labels) > 2 or labels != [0, 1] else P.Leaf(1)

    monkeypatch.setattr(extract, "_learn", last_label)
    with pytest.raises(extract.PolicyCheckError):
        exact.solve(game)

    def wrong_branch(case, grouped, labels):  # correct decide trees, one test inverted
        tree = real_learn(case, grouped, labels)
        if isinstance(tree, P.Branch):
            return P.Branch(tree.test, tree.no, tree.yes)
        return tree

    monkeypatch.setattr(extract, "_learn", wrong_branch)
    with pytest.raises(extract.PolicyCheckError):
        exact.solve(game)


def test_region_is_w_itself_above_the_compaction_size(monkeypatch):
    from tmpdsl.synth.exact import extract

    monkeypatch.setattr(extract, "COMPACT_MAX_STATES", 0)
    for _, game in random_games(15, seed=60):
        res = _check_against_reference(game)
        if res.policy is not None:
            assert res.policy.stats["region"] == "W"
