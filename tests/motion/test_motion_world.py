"""The collision world: the exact disc fast path against analytic answers and against FCL;
the URDF forward kinematics against yourdfpy's own; URDF clearances against FCL."""

from __future__ import annotations

import math
import random
from pathlib import Path

import fcl
import numpy as np
import pytest

from tmpdsl import model
from tmpdsl.motion.urdf import load_robot
from tmpdsl.motion.world import (
    CollisionWorld,
    DiscChecker,
    UrdfChecker,
    angle_diff,
    point_rect_distance,
    segment_rect_distance,
    world_boxes,
)

SPECS = Path(__file__).resolve().parents[2] / "specs"


def workspace(obstacles, bounds=(0.0, 0.0, 10.0, 6.0)) -> model.Workspace:
    return model.Workspace(
        model.Rect(*bounds), (),
        tuple(model.Obstacle(f"o{i}", model.Rect(*r), h) for i, (r, h) in enumerate(obstacles)))


def random_workspace(rng: random.Random, n: int = 6) -> model.Workspace:
    obstacles = []
    for _ in range(n):
        x0, y0 = rng.uniform(0.5, 8.5), rng.uniform(0.5, 4.5)
        obstacles.append(((x0, y0, x0 + rng.uniform(0.1, 1.5), y0 + rng.uniform(0.1, 1.5)),
                          rng.choice([None, 0.9])))
    return workspace(obstacles)


def analytic_disc_box_distance(x, y, r, rect: model.Rect) -> float:
    """Signed distance from a disc to a rectangle, written independently of world.py."""
    cx, cy = (rect.x0 + rect.x1) / 2, (rect.y0 + rect.y1) / 2
    hx, hy = (rect.x1 - rect.x0) / 2, (rect.y1 - rect.y0) / 2
    qx, qy = abs(x - cx) - hx, abs(y - cy) - hy
    outside = math.hypot(max(qx, 0.0), max(qy, 0.0))
    inside = min(max(qx, qy), 0.0)
    return outside + inside - r


def test_point_rect_distance_is_the_analytic_one():
    rng = random.Random(3)
    for _ in range(2000):
        x0, y0 = rng.uniform(-3, 3), rng.uniform(-3, 3)
        rect = model.Rect(x0, y0, x0 + rng.uniform(0.01, 2), y0 + rng.uniform(0.01, 2))
        x, y = rng.uniform(-5, 5), rng.uniform(-5, 5)
        expected = max(analytic_disc_box_distance(x, y, 0.0, rect), 0.0)
        assert point_rect_distance(x, y, rect) == pytest.approx(expected, abs=1e-12)


def test_disc_checker_agrees_with_analytic_disc_box_distances_and_fcl():
    rng = random.Random(11)
    checked = 0
    for _ in range(40):
        ws = random_workspace(rng)
        r = rng.uniform(0.05, 0.6)
        disc = DiscChecker(ws, r)
        world = CollisionWorld(ws)
        for _ in range(60):
            x, y = rng.uniform(-0.5, 10.5), rng.uniform(-0.5, 6.5)
            d_obstacles = min(analytic_disc_box_distance(x, y, r, o.rect) for o in ws.obstacles)
            b = ws.bounds
            d_walls = min(x - b.x0, b.x1 - x, y - b.y0, b.y1 - y) - r
            d = min(d_obstacles, d_walls)
            if abs(d) < 1e-6:
                continue  # touching: either answer is right
            assert disc.valid(x, y) == (d > 0), (x, y, r, d)
            assert world.disc_collides(x, y, r) == (d < 0), (x, y, r, d)
            if d > 0:  # FCL's cylinder distances are good to about 0.1 mm
                assert world.disc_distance(x, y, r) == pytest.approx(d, abs=1e-4)
            checked += 1
    assert checked > 2000


def test_disc_motion_check_is_exact_against_dense_sampling():
    """A motion is accepted iff no point of the swept segment is closer than r (sampled at
    0.5 mm, with a tolerance of the sampling error)."""
    rng = random.Random(5)
    accepted = rejected = 0
    for _ in range(30):
        ws = random_workspace(rng, 8)
        r = rng.uniform(0.05, 0.4)
        disc = DiscChecker(ws, r)
        world = CollisionWorld(ws)
        for _ in range(30):
            a = (rng.uniform(r, 10 - r), rng.uniform(r, 6 - r))
            b = (rng.uniform(r, 10 - r), rng.uniform(r, 6 - r))
            length = math.dist(a, b)
            n = max(2, int(length / 0.0005))
            t = np.linspace(0.0, 1.0, n + 1)[:, None]
            points = np.asarray(a)[None] + t * (np.asarray(b) - np.asarray(a))[None]
            clearance = min(_dense_rect_distance(points, o.rect) for o in ws.obstacles)
            exact = min(segment_rect_distance(*a, *b, o.rect) for o in ws.obstacles)
            assert exact <= clearance + 1e-12
            assert clearance - exact <= 0.0005
            if abs(clearance - r) < 0.001:
                continue
            ok = disc.motion_valid(*a, *b)
            assert ok == (clearance > r), (a, b, r, clearance)
            if ok:
                accepted += 1
                # FCL agrees at the sampled poses (an independent implementation).
                for x, y in points[:: max(1, n // 20)]:
                    assert not world.disc_collides(float(x), float(y), r)
            else:
                rejected += 1
    assert accepted > 50 and rejected > 50


def _dense_rect_distance(points: np.ndarray, r: model.Rect) -> float:
    dx = np.maximum(np.maximum(r.x0 - points[:, 0], 0.0), points[:, 0] - r.x1)
    dy = np.maximum(np.maximum(r.y0 - points[:, 1], 0.0), points[:, 1] - r.y1)
    return float(np.hypot(dx, dy).min())


def test_world_boxes_stand_for_obstacles_and_bounds():
    ws = workspace([((1, 1, 2, 2), None), ((3, 3, 4, 4), 0.9)])
    boxes = world_boxes(ws)
    assert [b.name for b in boxes] == ["o0", "o1", "bounds", "bounds", "bounds", "bounds"]
    assert boxes[1].lo[2] == 0.0 and boxes[1].hi[2] == 0.9
    assert boxes[0].hi[2] > 10  # a 2-D obstacle is taller than any robot
    world = CollisionWorld(ws)
    assert world.disc_collides(0.1, 3, 0.2)  # through the west wall
    assert not world.disc_collides(0.3, 3, 0.2)


def test_angle_diff_is_the_short_way():
    assert angle_diff(0.0, 3.0) == pytest.approx(3.0)
    assert angle_diff(3.0, -3.0) == pytest.approx(2 * math.pi - 6.0)
    assert angle_diff(-3.0, 3.0) == pytest.approx(6.0 - 2 * math.pi)
    assert abs(angle_diff(0.0, math.pi)) == pytest.approx(math.pi)


# ---------------------------------------------------------------- URDF bodies


@pytest.mark.parametrize("name", ["arm3", "arm7"])
def test_forward_kinematics_match_yourdfpy(name):
    import yourdfpy

    path = SPECS / "robots" / f"{name}.urdf"
    robot = load_robot(str(path))
    ref = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False,
                             build_collision_scene_graph=False, load_collision_meshes=False)
    root = next(ln.name for ln in ref.robot.links
                if ln.name not in {j.child for j in ref.robot.joints})
    links = {ln.name: ln for ln in ref.robot.links}
    rng = np.random.default_rng(0)
    for _ in range(20):
        joints = rng.uniform(robot.lower, robot.upper)
        x, y, theta = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        ref.update_cfg(dict(zip(robot.joint_names, joints)))
        base = np.eye(4)
        base[:2, :2] = [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
        base[:2, 3] = (x, y)
        mine = robot.forward(np.array([[x, y, theta, *joints]]))[0]
        seen: dict[str, int] = {}
        for k, g in enumerate(robot.geometries):
            i = seen.get(g.link, 0)
            seen[g.link] = i + 1
            col = links[g.link].collisions[i]
            origin = np.eye(4) if col.origin is None else col.origin
            expected = base @ ref.get_transform(g.link, root) @ origin
            np.testing.assert_allclose(mine[k], expected, atol=1e-9)


def test_reach_bounds_every_geometry_displacement():
    """Moving one coordinate by d moves no corner of a geometry's bounding box farther than
    d * reach (checked on random small steps)."""
    robot = load_robot(str(SPECS / "robots" / "arm7.urdf"))
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 1),
                            rng.uniform(robot.lower, robot.upper)])
        step = rng.normal(size=q.shape) * 0.05
        t0, t1 = robot.forward(np.stack([q, q + step]))
        bound = robot.reach @ np.abs(step)
        for k, g in enumerate(robot.geometries):
            point = np.append(g.centre + g.radius * rng.normal(size=3) / 3, 1.0)
            moved = np.linalg.norm((t1[k] @ point - t0[k] @ point)[:3])
            assert moved <= bound[k] + 1e-9


def test_urdf_clearances_are_lower_bounds_of_fcl_distances():
    rng = random.Random(2)
    robot = load_robot(str(SPECS / "robots" / "arm3.urdf"))
    ws = random_workspace(rng, 8)
    world = CollisionWorld(ws)
    checker = UrdfChecker(world, robot)
    nrng = np.random.default_rng(2)
    configs = np.column_stack([nrng.uniform(0.5, 9.5, 300), nrng.uniform(0.5, 5.5, 300),
                               nrng.uniform(-3, 3, 300),
                               nrng.uniform(robot.lower, robot.upper, (300, robot.dof))])
    bounds = checker.clearances(configs, np.full(len(robot.geometries), 0.05))
    transforms = robot.forward(configs)
    for n in range(len(configs)):
        for k, g in enumerate(robot.geometries):
            obj = fcl.CollisionObject(g.shape)
            obj.setRotation(transforms[n, k, :3, :3])
            obj.setTranslation(transforms[n, k, :3, 3])
            exact = min(fcl.distance(obj, box, fcl.DistanceRequest(), fcl.DistanceResult())
                        for box in world.objects)
            collides = world.collides(obj)
            if exact > 1e-6:
                assert bounds[n, k] <= exact + 1e-6
                assert not collides
            if bounds[n, k] < 0.05 and exact > 1e-6:
                assert bounds[n, k] == pytest.approx(exact, abs=1e-5)  # computed exactly
            if collides:
                assert bounds[n, k] <= 1e-6
        hit = checker.blocker(tuple(configs[n]))
        assert (hit is not None) == any(
            world.collides(_posed(g, transforms[n, k])) for k, g in enumerate(robot.geometries))


def _posed(g, transform):
    obj = fcl.CollisionObject(g.shape)
    obj.setRotation(transform[:3, :3])
    obj.setTranslation(transform[:3, 3])
    return obj


def _checker_with(obstacles, name="arm3"):
    robot = load_robot(str(SPECS / "robots" / f"{name}.urdf"))
    return UrdfChecker(CollisionWorld(workspace(obstacles)), robot), robot


def test_certified_motion_rejects_a_sweep_through_a_thin_pole():
    """The arm (reaching 0.8 m from the mast at 0.85 m high) swings from pointing west to
    pointing east through north; a 2 cm pole north of the robot is hit only mid-swing."""
    checker, _ = _checker_with([((2.9, 3.68, 2.92, 3.7), None)])
    west = (3.0, 3.0, 0.0, 2.5, 0.0, 0.0)
    east = (3.0, 3.0, 0.0, 0.0, 0.0, 0.0)
    assert checker.valid(west) and checker.valid(east)
    # Yaw from 2.5 to 0 passes pi/2 (north), where the forearm crosses the pole.
    north = (3.0, 3.0, 0.0, math.pi / 2, 0.0, 0.0)
    assert not checker.valid(north)
    assert not checker.motion_valid(west, east)
    # Without the pole, the same swing is certified.
    free, _ = _checker_with([((8.0, 5.0, 8.5, 5.5), None)])
    assert free.motion_valid(west, east)


def test_certified_motion_rejects_driving_through_a_thin_wall():
    checker, _ = _checker_with([((4.99, 0.0, 5.01, 6.0), 0.2)])  # 2 cm wall, 20 cm high
    a = (3.5, 3.0, 0.0, 0.0, 0.0, 0.0)
    b = (6.5, 3.0, 0.0, 0.0, 0.0, 0.0)
    assert checker.valid(a) and checker.valid(b)
    assert not checker.motion_valid(a, b)
    # A wall only 1 cm from the base's path, parallel to it, leaves the motion valid.
    side, _ = _checker_with([((2.0, 3.26, 8.0, 3.27), 0.2)])
    assert side.motion_valid(a, b)


def test_motions_valid_answers_as_motion_valid_does():
    rng = random.Random(8)
    checker, robot = _checker_with([((4.0, 2.0, 4.3, 4.0), 0.9), ((6.0, 1.0, 6.1, 5.0), None),
                                    ((2.0, 4.5, 3.0, 4.6), 1.2)])
    nrng = np.random.default_rng(8)
    configs = [tuple(float(v) for v in (nrng.uniform(0.5, 9.5), nrng.uniform(0.5, 5.5),
                                        nrng.uniform(-3, 3), *nrng.uniform(robot.lower,
                                                                           robot.upper)))
               for _ in range(60)]
    configs = [c for c in configs if checker.valid(c)]
    motions = [(rng.choice(configs), rng.choice(configs)) for _ in range(40)]
    together = checker.motions_valid(motions)
    alone = [checker.motion_valid(a, b) for a, b in motions]
    assert list(together) == alone
    assert 5 < sum(alone) < 35  # both kinds occur
