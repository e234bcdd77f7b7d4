"""Controllers in tests: the corridor game, a reference policy, loading emitted modules and
checking them against their policy state by state."""

from __future__ import annotations

import importlib.util
import math
import sys
import types
from pathlib import Path

import pytest

from tests.support.game_fixtures import corridor_spec, line_graph
from tmpdsl.game import semantics
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.synth import policy as P

CORRIDOR_PLACES = [("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]


def explicit_policy(game: Game) -> P.Policy:
    """A winning policy from the reference solver: a Table choosing, in every winning
    non-goal state, the first enabled move whose successors all have a smaller rank."""
    rank = semantics.solve_explicit(game)
    decide = []
    for s, r in sorted(rank.items()):
        if r == 0:
            continue
        for m in semantics.enabled_moves(game, s):
            if all(rank.get(t, math.inf) < r for t in semantics.successors(game, s, m)):
                decide.append((s, m))
                break
    comps = tuple(range(len(game.components)))
    return P.Policy(P.Table(comps, tuple(decide), 0),
                    P.Table(comps, tuple((s, 1) for s in sorted(rank)), 0), "exact", len(rank))


def corridor(**kw: object) -> tuple[Game, PlacementGraph, object]:
    spec = corridor_spec(**kw)  # type: ignore[arg-type]
    graph = line_graph(CORRIDOR_PLACES)
    return lower(spec, graph), graph, spec


def load_module(path: Path) -> types.ModuleType:
    name = f"emitted_{path.stem}_{abs(hash(str(path)))}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def write_controller(tmp_path: Path, text: str, name: str = "controller") -> types.ModuleType:
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return load_module(path)


def stepped_values(tmp_path: Path, text: str, name: str, variable: str, steps: int
                   ) -> tuple[list[object], object]:
    """Load an emitted controller, step it `steps` times with an empty observation and give
    `variable`'s value after each step, and the controller."""
    ctl = write_controller(tmp_path, text, name).Controller()
    values = []
    for _ in range(steps):
        ctl.step({})
        values.append(ctl.state[variable])
    return values, ctl


def assert_matches_policy(game: Game, policy: P.Policy, module: types.ModuleType) -> int:
    """decide() agrees with the policy on every state; step() tracks like robot_step."""
    robot = [c.name for c in game.components if c.owner in ("robot", "outline")]
    checked = 0
    for s in semantics.all_states(game):
        mapping = game.state_mapping(s)
        want = policy.decide_state(game, s)
        if want is None:
            with pytest.raises(module.OutsideWinningRegion) as info:
                module.Controller.decide(mapping)
            assert info.value.state == mapping
            continue
        action = module.Controller.decide(mapping)
        if semantics.is_goal(game, s):
            assert action is None
            continue
        move = game.robot_moves[want]
        assert (action.name, tuple(action.args.items())) == (move.action, move.args)
        if semantics.robot_step(game, s, want) is None:
            continue  # arbitrary trees may pick disabled moves; effects are then meaningless
        ctl = module.Controller({k: mapping[k] for k in robot})
        observation = {k: v for k, v in mapping.items() if k not in robot}
        if not semantics.holds(game, game.env_invariant, s):
            # decide() is the pure policy; step() refuses what the proof never allowed
            with pytest.raises(module.AssumptionViolated):
                ctl.step(observation)
            assert ctl.state == {k: mapping[k] for k in robot}
            continue
        stepped = ctl.step(observation)
        assert stepped == action
        half = game.state_mapping(tuple(semantics.robot_step(game, s, want)))  # type: ignore[arg-type]
        assert ctl.state == {k: half[k] for k in robot}
        checked += 1
    return checked


def hand_tree(game: Game) -> tuple[P.Tree, P.Tree]:
    """Trees using every node kind and test kind on the corridor game."""
    at, holding, energy = (game.component_index[n] for n in ("at", "holding", "energy"))
    col, row = game.component_index["chef.col"], game.component_index["chef.row"]
    wait = next(i for i, m in enumerate(game.robot_moves) if m.action == "wait")
    pick = next(i for i, m in enumerate(game.robot_moves) if m.action == "pick")
    to_mid = next(i for i, m in enumerate(game.robot_moves) if m.label == "move(mid)")
    to_sink = next(i for i, m in enumerate(game.robot_moves) if m.label == "move(sink)")
    decide = P.Switch(
        (at,),
        (((0,), P.Branch(P.InCells(col, row, frozenset({(0, 0), (2, 0)})), P.Leaf(to_mid),
                         P.Leaf(wait))),
         ((1,), P.Branch(P.RelLe(col, at, (0, 1, 2), 0), P.Leaf(wait),
                         P.Branch(P.Le(energy, 3), P.Leaf(wait), P.Leaf(to_sink)))),
         ((2,), P.Table((holding, col), (((0, 0), pick), ((0, 1), pick), ((1, 2), wait)), wait))),
        P.Leaf(wait),
    )
    region = P.Branch(P.Eq(holding, 1), P.Leaf(1),
                      P.Branch(P.Le(energy, 1), P.Leaf(0),
                               P.Switch((at, col), (((0, 1), P.Leaf(0)),), P.Leaf(1))))
    return decide, region
