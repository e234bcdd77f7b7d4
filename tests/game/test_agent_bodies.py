"""Agents' bodies mean something (LANGUAGE.md, *Agents*; issue #11): an agent with `body disc r`
never overlaps the robot's body, in every state and along the robot's motion in each round.
Before, `body disc` changed nothing: a 3 m cart gave the same game as a 0.1 m one."""

from __future__ import annotations

import itertools
from pathlib import Path
import math

import numpy as np
import pytest

from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game import semantics as sem
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.source import Source

# The robot drives a -> b -> c along y = 1; a cart stands still (step 0) beside the road.
ROAD = """
workspace {
  bounds (0, 0) .. (12, 6)
  region yard = rect (5, 2) .. (7, 4) cells 2 x 2
}
robot r {
  body disc 0.3
  roadmap none
  place a = (1, 1)
  place b = (6, 1)
  place c = (11, 1)
  link a -- b
  link b -- c
  start a
  action move(to: place) { pre adjacent(to); eff at := to }
}
agent cart {
  body disc RADIUS
  moves in yard step STEP
  start at (0, 0)
}
goal there: eventually at == c
"""


def _compile(radius: float, step: int = 0, engine: str = "exact", until: str = "emit"):
    text = ROAD.replace("RADIUS", str(radius)).replace("STEP", str(step))
    return compile_spec(Source(text, "road.tmp"), CompileOptions(engine=engine, until=until,
                                                                 use_cache=False))


@pytest.mark.parametrize("engine", ["exact", "cegis", "ranked", "symbolic"])
def test_a_big_cart_blocks_the_road_a_small_one_does_not(engine):
    # The cart's centre is at (5.5, 2.5): 1.58 m from b, 1.5 m from the road's line.
    small = _compile(0.5, engine=engine)
    assert small.status == "realizable", small.diagnostics
    big = _compile(1.5, engine=engine)
    assert big.status != "realizable"
    if engine == "exact":
        assert big.status == "unrealizable"


def test_the_built_in_requirement_is_named_after_the_agent_and_checked_in_states():
    game = _compile(1.5, until="lower").game
    assert [r.name for r in game.requires] == ["cart"]
    at_b = game.state_from_mapping({"at": "b", "cart": (0, 0)})
    at_a = game.state_from_mapping({"at": "a", "cart": (0, 0)})
    assert not sem.is_safe(game, at_b)  # 1.58 m < 0.3 + 1.5
    assert sem.is_safe(game, at_a)


def test_the_sweep_is_checked_between_two_clear_ends():
    # The cart (radius 0.9, it never moves) stands near the road from b to c. Its cell's
    # centre (8.5, 2.6) is 1.6 m from the road: realizable.
    far = ROAD.replace("region yard = rect (5, 2) .. (7, 4) cells 2 x 2",
                       "region yard = rect (7.5, 1.6) .. (9.5, 5.6) cells 1 x 2").replace(
        "RADIUS", "0.9").replace("STEP", "0")
    assert compile_spec(Source(far, "road.tmp"), CompileOptions(engine="exact", use_cache=False)
                        ).status == "realizable"
    # At (8.5, 1.8) it is 2.6 m from b and 2.63 m from c, both clear of 0.3 + 0.9, but only
    # 0.8 m from the road between them: the robot cannot pass.
    near = far.replace("rect (7.5, 1.6) .. (9.5, 5.6)", "rect (7.5, 0.8) .. (9.5, 4.8)")
    result = compile_spec(Source(near, "road.tmp"), CompileOptions(engine="exact", use_cache=False))
    assert result.status == "unrealizable"
    game = compile_spec(Source(near, "road.tmp"), CompileOptions(until="lower", use_cache=False)).game
    at_b = game.state_from_mapping({"at": "b", "cart": (0, 0)})
    at_c = game.state_from_mapping({"at": "c", "cart": (0, 0)})
    assert sem.is_safe(game, at_b) and sem.is_safe(game, at_c)
    to_c = next(i for i, m in enumerate(game.robot_moves) if m.args == (("to", "c"),))
    assert to_c not in sem.enabled_moves(game, at_b)


def test_the_sweep_counts_every_cell_the_agent_may_move_to():
    # A cart one cell beside the road's middle is clear of the sweep where it stands but can
    # step onto it during the round: the move is refused.
    text = ROAD.replace("region yard = rect (5, 2) .. (7, 4) cells 2 x 2",
                        "region yard = rect (7.5, 1) .. (9.5, 5) cells 1 x 2").replace(
        "RADIUS", "0.9").replace("STEP", "1").replace("start at (0, 0)", "start at (0, 1)")
    game = compile_spec(Source(text, "road.tmp"), CompileOptions(until="lower", use_cache=False)).game
    to_c = next(i for i, m in enumerate(game.robot_moves) if m.args == (("to", "c"),))
    at_b_far = game.state_from_mapping({"at": "b", "cart": (0, 1)})  # centre (8.5, 4)
    assert sem.is_safe(game, at_b_far)
    assert to_c not in sem.enabled_moves(game, at_b_far)  # it may step to (8.5, 2), 1 m off


def test_disc_tables_match_the_closed_form_and_every_evaluator():
    game = _compile(1.0, step=1, until="lower").game
    geo = game.geometry
    vec = Vectorizer(game)
    body = game.requires[0].body
    table = np.broadcast_to(vec.boolean(body), game.shape)
    for place, col, row in itertools.product(range(3), range(2), range(2)):
        px, py = geo.place_xy[place]
        cx, cy = geo.cell_xy("yard", col, row)
        state = (place, col, row)
        expected = math.hypot(px - cx, py - cy) >= 0.3 + 1.0 - 1e-9
        assert sem.is_safe(game, state) == expected == bool(table[state])


def _kitchen(name: str, n: int):
    source = Source.from_file(f"specs/{name}.tmp")
    return compile_spec(source, CompileOptions(overrides=(("N", str(n)),)))


def test_kitchen_verdicts_keep_with_bodies():
    assert _kitchen("kitchen", 10).status == "realizable"
    assert _kitchen("kitchen_blocked", 10).status == "unrealizable"


@pytest.mark.slow
@pytest.mark.parametrize("n", [20, 40])
def test_kitchen_verdicts_keep_with_bodies_at_larger_n(n):
    assert _kitchen("kitchen", n).status == "realizable"
    assert _kitchen("kitchen_blocked", n).status == "unrealizable"


# ---------------------------------------------------------------- URDF robots

ARM = (Path(__file__).resolve().parents[2] / "specs" / "mobile_arm.tmp")


def _arm_game(cells: int = 8):
    text = ARM.read_text().replace("cells 4 x 4", f"cells {cells} x {cells}") + (
        "agent chef {\n  body disc 0.3\n  moves in foodprep step 1\n}\n")
    return compile_spec(Source(text, str(ARM)), CompileOptions(until="lower")).game


def test_urdf_state_table_is_fcl_on_every_link():
    import fcl

    from tmpdsl.motion.urdf import load_robot

    game = _arm_game()
    table = game.geometry.cell_tables["chef"]
    robot = load_robot(str(ARM.parent / "robots" / "arm3.urdf"))
    nodes = [game.geometry.place_xy[i] for i in range(len(game.geometry.place_names))]
    assert table.shape == (len(nodes), 8, 8) and (~table).any() and table.any()
    graph = compile_spec(Source(ARM.read_text(), str(ARM)), CompileOptions(until="graph")).graph
    transforms = robot.forward(np.array([n.pose for n in graph.nodes]))
    disc = fcl.CollisionObject(fcl.Cylinder(0.3, 1000.0))
    rng = np.random.default_rng(3)
    for q, c, w in zip(rng.integers(0, len(nodes), 300), rng.integers(0, 8, 300), rng.integers(0, 8, 300)):
        disc.setTranslation(np.array([*game.geometry.cell_xy("foodprep", int(c), int(w)), 0.0]))
        hit = False
        for k, g in enumerate(robot.geometries):
            obj = fcl.CollisionObject(g.shape)
            obj.setRotation(transforms[q, k, :3, :3])
            obj.setTranslation(transforms[q, k, :3, 3])
            hit |= fcl.collide(obj, disc, fcl.CollisionRequest(), fcl.CollisionResult())
        assert bool(table[q, c, w]) == (not hit)


def test_urdf_sweep_is_conservative_against_sampled_motions():
    import fcl

    from tmpdsl.motion.urdf import load_robot
    from tmpdsl.motion.world import angle_diff

    game = _arm_game()
    geo = game.geometry
    graph = compile_spec(Source(ARM.read_text(), str(ARM)), CompileOptions(until="graph")).graph
    robot = load_robot(str(ARM.parent / "robots" / "arm3.urdf"))
    disc = fcl.CollisionObject(fcl.Cylinder(0.3, 1000.0))
    objects = [fcl.CollisionObject(g.shape) for g in robot.geometries]
    centre = np.array([geo.cell_xy("foodprep", 4, 4)])
    # the edges passing nearest the grid's middle
    edges = sorted(graph.edges, key=lambda e: np.min(np.hypot(*(np.array(e.path)[:, :2] - centre).T)))[:6]
    checked = 0
    for e in edges:
        sweep = geo.cell_tables[f"chef to {geo.place_names[e.b]}"][e.a]
        path = np.array(e.path, dtype=float)
        for u, v in zip(path[:-1], path[1:]):
            step = v - u
            step[2] = angle_diff(u[2], v[2])
            transforms = robot.forward(u + np.linspace(0, 1, 25)[:, None] * step)
            for c, w in itertools.product(range(8), range(8)):
                disc.setTranslation(np.array([*geo.cell_xy("foodprep", c, w), 0.0]))
                for n, k in itertools.product(range(25), range(len(objects))):
                    objects[k].setRotation(transforms[n, k, :3, :3])
                    objects[k].setTranslation(transforms[n, k, :3, 3])
                    if fcl.collide(objects[k], disc, fcl.CollisionRequest(), fcl.CollisionResult()):
                        assert not sweep[c, w]  # a touching configuration: never called clear
                        checked += 1
                        break
    assert checked > 0


def test_hypot32_is_numpy_hypot_bit_for_bit() -> None:
    """The swept-motion bounds' fast hypot (squares before broadcasting) must equal
    np.hypot exactly, or the URDF tables (and the controllers) would change."""
    import numpy as np

    from tmpdsl.game.bodies import hypot32

    rng = np.random.default_rng(7)
    for scale in (1e-3, 0.1, 1.0, 10.0):
        dx = (rng.random((3, 5, 200, 1)) * scale).astype(np.float32)
        dy = (rng.random((3, 5, 1, 300)) * scale).astype(np.float32)
        dx[0, 0, :10] = 0
        assert np.array_equal(hypot32(dx, dy), np.hypot(dx, dy))
