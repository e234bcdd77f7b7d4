"""The CEGIS engine against the exact engine and the reference semantics.

Soundness is checked independently of the engine: every policy CEGIS calls winning is
replayed with `tmpdsl.game.semantics` (every state it claims is safe, picks an enabled move,
and every environment answer stays in the claimed region; the plays from the initial states
form an acyclic graph, so every play reaches a goal state). CEGIS may give up, but never
on a game it could have solved with generalization and not without, and it never answers
"unrealizable".
"""

from __future__ import annotations

import time

import pytest

from tests.support.game_fixtures import corridor_spec, line_graph
from tests.support.random_games import random_game, random_spec
from tmpdsl import model as m
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower
from tmpdsl.synth import exact
from tmpdsl.synth.cegis import synthesize
from tmpdsl.synth.policy import Policy

PLACES = [("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]
N_RANDOM = 150


def policy_problems(game, policy: Policy) -> list[str]:
    """Why `policy` does not win from every initial state (empty if it does)."""
    problems = []
    for s in sem.all_states(game):
        if not policy.in_region(s):
            continue
        if not sem.is_safe(game, s):
            problems.append(f"unsafe state in the region: {s}")
            continue
        if sem.is_goal(game, s):
            continue
        move = policy.decide_state(game, s)
        if move is None or sem.robot_step(game, s, move) is None:
            problems.append(f"no enabled move at {s}")
            continue
        for t in sem.successors(game, s, move):
            if not policy.in_region(t):
                problems.append(f"{s} --{move}--> {t} leaves the region")
                break
    init = sem.initial_states(game)
    problems += [f"initial state {s} outside the region" for s in init if not policy.in_region(s)]
    # Plays from the initial states: no cycle before a goal state (so each play is finite
    # and, staying in the region, ends in a goal state).
    colour: dict[tuple[int, ...], int] = {}

    def visit(s: tuple[int, ...]) -> bool:
        stack = [(s, iter(()))]
        colour[s] = 1
        first = True
        while stack:
            node, it = stack[-1]
            if first:
                succ = [] if sem.is_goal(game, node) else sem.successors(game, node, policy.decide_state(game, node))
                it = iter(succ)
                stack[-1] = (node, it)
                first = False
            nxt = next(it, None)
            if nxt is None:
                colour[node] = 2
                stack.pop()
                continue
            c = colour.get(nxt, 0)
            if c == 1:
                return False
            if c == 0:
                colour[nxt] = 1
                stack.append((nxt, iter(())))
                first = True
        return True

    if not problems:
        for s in init:
            if colour.get(s, 0) == 0 and not visit(s):
                problems.append(f"a play from {s} can cycle before reaching the goal")
                break
    return problems


def _realizable(game) -> bool:
    return exact.solve(game).realizable


@pytest.fixture(scope="module")
def random_results():
    out = []
    for seed in range(N_RANDOM):
        game = random_game(seed)
        real = _realizable(game)
        with_gen = synthesize(game)
        without = synthesize(game, generalize=False, deadline=time.monotonic() + 1.5)
        out.append((seed, game, real, with_gen, without))
    return out


def test_cegis_is_sound_on_random_games(random_results):
    for seed, game, real, res, _ in random_results:
        assert res.status in ("realizable", "gave_up"), seed
        if res.status == "realizable":
            assert real, f"seed {seed}: CEGIS found a policy for an unrealizable game"
            assert res.policy is not None and res.policy.engine == "cegis"
            assert policy_problems(game, res.policy) == [], seed
        else:
            assert res.policy is None and res.reason


def test_cegis_without_generalization_is_sound_and_agrees(random_results):
    compared = 0
    for seed, game, real, with_gen, without in random_results:
        assert without.status in ("realizable", "gave_up")
        if without.status == "realizable":
            assert real
            assert policy_problems(game, without.policy) == [], seed
        if "time limit" not in without.reason:
            compared += 1
            assert with_gen.status == without.status, f"seed {seed}: {with_gen.reason} / {without.reason}"
    assert compared >= N_RANDOM * 0.8


def test_random_games_cover_the_features_and_cegis_solves_most(random_results):
    solved = [(g, r) for _, g, real, r, _ in random_results if r.status == "realizable"]
    realizable = [1 for *_, real, _, _ in random_results if real]
    assert len(solved) >= 0.8 * len(realizable) and len(solved) >= 30

    def has(g, name):
        return any(c.name == name for c in g.components)

    assert sum(1 for g, _ in solved if len(g.members) >= 2) >= 5
    assert sum(1 for g, _ in solved if has(g, "energy")) >= 3
    assert sum(1 for g, _ in solved if g.outline is not None) >= 3
    assert sum(1 for _, g, real, _, _ in random_results if not real) >= 20


def test_exact_generalization_never_misses(random_results):
    for seed, _, _, res, _ in random_results:
        if res.stats.get("factored"):
            assert res.stats["missed_by_generalization"] == 0, seed


# ---------------------------------------------------------------- hand-made games


def _corridor(**kw):
    return lower(corridor_spec(**kw), line_graph(PLACES))


def test_a_reachable_corridor_is_solved_and_the_policy_wins():
    game = _corridor(clearance=0.6)
    res = synthesize(game)
    assert res.status == "realizable"
    assert policy_problems(game, res.policy) == []
    assert res.policy.region_size == sum(1 for s in sem.all_states(game) if res.policy.in_region(s))


def test_a_blocked_corridor_gives_up_relative_to_the_ranking():
    game = _corridor(clearance=1.6)
    assert not _realizable(game)
    for gen in (True, False):
        res = synthesize(game, generalize=gen)
        assert res.status == "gave_up" and "ranking" in res.reason
        assert res.policy is None


def test_energy_limits_are_respected():
    # 3 units of energy: dock -> mid -> sink costs 2 + 2 (rounded up) and `energy > 0`
    # must hold, so the robot cannot make it; with 5 it can.
    assert synthesize(_corridor(clearance=0.6, energy=3)).status == "gave_up"
    game = _corridor(clearance=0.6, energy=5)
    res = synthesize(game)
    assert res.status == "realizable" and policy_problems(game, res.policy) == []


def test_an_outline_restricts_the_policy():
    walk = m.ORepeat(m.OAction("move", None), "*")
    ok = _corridor(clearance=0.6, outline=m.OSeq((walk, m.OAction("pick", None))))
    res = synthesize(ok)
    assert res.status == "realizable" and policy_problems(ok, res.policy) == []
    # An outline without `pick` never reaches the goal.
    never = _corridor(clearance=0.6, outline=walk)
    assert synthesize(never).status == "gave_up"


def test_a_waiting_policy_is_outside_the_ranking_but_never_called_unrealizable():
    # The chef can sit next to `mid` for ever; the exact engine knows the robot loses, and a
    # ranking-decreasing policy cannot exist either: CEGIS gives up, it does not decide.
    game = _corridor(clearance=1.2, cols=3, rows=1)
    res = synthesize(game)
    assert res.status in ("realizable", "gave_up")
    if res.status == "realizable":
        assert _realizable(game) and policy_problems(game, res.policy) == []


def test_synthesis_is_deterministic():
    game = random_game(5)
    a, b = synthesize(game), synthesize(game)
    assert a.status == b.status == "realizable"
    assert a.policy.decide == b.policy.decide and a.policy.region == b.policy.region
    assert (a.iterations, a.counterexamples) == (b.iterations, b.counterexamples)


def test_a_deadline_in_the_past_gives_up_with_a_time_reason():
    res = synthesize(random_game(5), deadline=time.monotonic() - 1.0)
    assert res.status == "gave_up" and "time" in res.reason


# ---------------------------------------------------------------- the encoding itself


def _z3_successors(engine, s, move):
    """Every successor of (s, move) the solver allows (models enumerated with blocking
    literals, so the persistent solver is not changed for later queries)."""
    import z3

    lits = [z3.Not(engine.dis), engine.mv[move]] + engine.S.equals(s, range(len(s)))
    found = set()
    while engine.solver.check(*lits) == z3.sat:
        t = engine.T.decode(engine.solver.model())
        assert t not in found
        found.add(t)
        block = z3.Bool(f"test.block.{len(found)}.{move}.{s}")
        engine.solver.add(z3.Implies(block, z3.Not(z3.And(engine.T.equals(t, range(len(t)))))))
        lits.append(block)
    return found


def _door_writing_spec(seed: int):
    """A random game with a door whose `pick` also closes the door (a robot effect on an
    agent's variable, which the door's own action may override in the same round)."""
    import dataclasses

    from tests.support.random_games import random_spec

    spec, graph = random_spec(seed)
    door_open = m.AgentVar("door", None, "open", m.BOOL)
    actions = tuple(
        dataclasses.replace(a, effects=a.effects + (m.Effect(door_open, m.Const(False, m.BOOL)),))
        if a.name == "pick" else a for a in spec.robot.actions)
    return lower(dataclasses.replace(spec, robot=dataclasses.replace(spec.robot, actions=actions)), graph)


DOOR_SEEDS = [s for s in range(80)
              if any(a.name == "door" for a in random_spec(s)[0].agents)][:4]


@pytest.mark.parametrize("seed", DOOR_SEEDS)
def test_the_z3_transition_relation_is_the_reference_one(seed):
    from tmpdsl.synth.cegis import _Cegis, _GiveUp

    for game in (random_game(seed), _door_writing_spec(seed)):
        engine = _Cegis(game, True, None, None)
        try:
            engine.setup()
        except _GiveUp:  # the goal is unreachable even ignoring the agents: nothing encoded
            continue
        writes_agents = {i for i, mv in enumerate(game.robot_moves)
                         if any(game.components[c].owner == "agent" for c, _ in mv.effects)}
        budget = {True: 8, False: 8}
        for s in sem.all_states(game):
            part = engine.rank.part(s)
            for move in engine.options.get(part, ()):
                kind = move in writes_agents
                if budget[kind] == 0 or sem.robot_step(game, s, move) is None:
                    continue
                assert _z3_successors(engine, s, move) == set(sem.successors(game, s, move)), (s, move)
                budget[kind] -= 1
            if not any(budget.values()):
                break
        res = synthesize(game)
        if res.status == "realizable":
            assert policy_problems(game, res.policy) == []
