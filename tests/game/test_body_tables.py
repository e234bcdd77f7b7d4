"""The URDF body tables (tmpdsl.game.bodies, issue #11) are found through row runs
(tmpdsl.game.raster) instead of one bound per (piece, geometry, cell); these tests hold them
to the dense bounds they replace, cell for cell: a cell the dense test calls hit must stay
hit (else a promise would be wrong), and none may become hit either (the tables, and the
controllers built from them, stay the same)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game import raster
from tmpdsl.game.bodies import TOUCH, UrdfBody, Window
from tmpdsl.motion.world import angle_diff
from tmpdsl.source import Source

SPECS = Path(__file__).resolve().parents[2] / "specs"


# ---------------------------------------------------------------- the dense bounds (oracle)


def _dense_bounds(body: UrdfBody, transforms: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                  r: float) -> np.ndarray:
    """(N, G, cols, rows) distance lower bounds as the tables were computed before row runs:
    every geometry's bounding sphere and world-aligned box against every cell, float32."""
    geoms = body.robot.geometries
    rot, shift = transforms[..., :3, :3], transforms[..., :3, 3]
    centre = (np.einsum("ngij,gj->ngi", rot, np.stack([g.centre for g in geoms])) + shift)[..., :2]
    half = np.einsum("ngij,gj->ngi", np.abs(rot), np.stack([g.half for g in geoms]))[..., :2]
    centre, half = centre.astype(np.float32), half.astype(np.float32)
    dx = np.abs(xs.astype(np.float32)[None, None, :, None] - centre[..., 0, None, None])
    dy = np.abs(ys.astype(np.float32)[None, None, None, :] - centre[..., 1, None, None])
    radii = np.array([g.radius for g in geoms], dtype=np.float32)
    sphere = np.hypot(dx, dy) - radii[None, :, None, None]
    boxed = np.hypot(np.maximum(dx - half[..., 0, None, None], 0), np.maximum(dy - half[..., 1, None, None], 0))
    return np.maximum(sphere, boxed).astype(np.float64) - r - 1e-5


def _dense_sweep(body: UrdfBody, a: int, b: int, xs: np.ndarray, ys: np.ndarray, r: float) -> Window:
    path = np.array(body.graph.path(a, b), dtype=float)
    configs, sweeps = [path[:1]], []
    for u, v in itertools.pairwise(path):
        delta = v - u
        delta[2] = angle_diff(u[2], v[2])
        moved = np.abs(delta) @ body.robot.reach.T
        n = max(1, math.ceil(float(moved.max()) / body.PIECE))
        configs.append(u + np.linspace(0.0, 1.0, n + 1)[1:, None] * delta)
        sweeps += [moved / n] * n
    transforms = body.robot.forward(np.concatenate(configs))
    sweep = np.array(sweeps)
    geoms = body.robot.geometries
    centre = (np.einsum("ngij,gj->ngi", transforms[..., :3, :3], np.stack([g.centre for g in geoms]))
              + transforms[..., :3, 3])
    reach = max(g.radius for g in geoms) + r + float(sweep.max())
    window = Window.around(xs, ys, centre[..., 0].min() - reach, centre[..., 1].min() - reach,
                           centre[..., 0].max() + reach, centre[..., 1].max() + reach)
    bound = np.maximum(_dense_bounds(body, transforms, xs[window.cols], ys[window.rows], r), 0.0)
    hit = (bound[:-1] + bound[1:] <= (sweep + body.MARGIN)[:, :, None, None]).any(axis=(0, 1))
    return Window(window.cols, window.rows, hit)


def _dense_places(body: UrdfBody, xs: np.ndarray, ys: np.ndarray, r: float) -> np.ndarray:
    import fcl

    transforms = body.robot.forward(np.array([n.pose for n in body.graph.nodes], dtype=float))
    clear = np.ones((len(transforms), len(xs), len(ys)), dtype=bool)
    disc = fcl.CollisionObject(fcl.Cylinder(r, body.HEIGHT))
    for q, k, c, w in zip(*np.nonzero(_dense_bounds(body, transforms, xs, ys, r) <= TOUCH)):
        obj = fcl.CollisionObject(body.robot.geometries[k].shape)
        obj.setRotation(transforms[q, k, :3, :3])
        obj.setTranslation(transforms[q, k, :3, 3])
        disc.setTranslation(np.array([xs[c], ys[w], 0.0]))
        if fcl.collide(obj, disc, fcl.CollisionRequest(), fcl.CollisionResult()):
            clear[q, c, w] = False
    return clear


# ---------------------------------------------------------------- fixtures


def _body(spec: str, cells: int) -> tuple[UrdfBody, np.ndarray, np.ndarray]:
    path = SPECS / spec
    text = path.read_text().replace("cells 4 x 4", f"cells {cells} x {cells}")
    result = compile_spec(Source(text, str(path)), CompileOptions(until="graph"))
    assert result.graph is not None, result.diagnostics
    body = UrdfBody(str(path.parent / result.model.robot.body.path), result.graph)
    # foodprep = rect (3, 1) .. (7, 5) in these specs
    centres = (np.arange(cells) + 0.5) * 4.0 / cells
    return body, 3.0 + centres, 1.0 + centres


def _pr2_available() -> bool:
    from tmpdsl.motion.urdf import UrdfError, urdf_dependencies

    try:
        urdf_dependencies(str(SPECS / "robots" / "pr2_right_arm.urdf"))
    except UrdfError:
        return False
    return True


CASES = [("mobile_arm.tmp", 9, 0.3), ("mobile_arm.tmp", 16, 0.05),
         pytest.param("paper_arm.tmp", 12, 0.45, marks=pytest.mark.slow)]


def _edges_near_the_grid(body: UrdfBody, count: int) -> list[tuple[int, int]]:
    middle = np.array([5.0, 3.0])
    def gap(e) -> float:
        return float(np.min(np.hypot(*(np.array(e.path)[:, :2] - middle).T)))
    return [(e.a, e.b) for e in sorted(body.graph.edges, key=gap)[:count]]


@pytest.mark.parametrize(("spec", "cells", "radius"), CASES)
def test_sweeps_equal_the_dense_bounds_cell_for_cell(spec: str, cells: int, radius: float) -> None:
    body, xs, ys = _body(spec, cells)
    edges = _edges_near_the_grid(body, 12)  # every sweep, batched; the dense test on a dozen
    fast = body.along_edges([(e.a, e.b) for e in body.graph.edges], xs, ys, radius)
    hits = misses = 0
    for a, b in edges:
        want, got = _dense_sweep(body, a, b, xs, ys, radius), fast[a, b]
        assert (got.cols, got.rows) == (want.cols, want.rows)
        assert np.array_equal(got.hit, want.hit), (a, b)
        hits += int(want.hit.sum())
        misses += int((~want.hit).sum())
    assert hits > 0 and misses > 0
    a, b = edges[0]
    assert np.array_equal(body.along_edge(a, b, xs, ys, radius).hit, fast[a, b].hit)


@pytest.mark.parametrize(("spec", "cells", "radius"), CASES)
def test_place_tables_equal_the_dense_bounds_and_fcl(spec: str, cells: int, radius: float) -> None:
    body, xs, ys = _body(spec, cells)
    want = _dense_places(body, xs, ys, radius)
    assert (~want).any()
    assert np.array_equal(body.at_places(xs, ys, radius), want)


@pytest.mark.slow
@pytest.mark.skipif(not _pr2_available(), reason="the PR2's meshes need the pr2 extra")
def test_pr2_tables_equal_the_dense_bounds() -> None:
    body, xs, ys = _body("pr2_kitchen.tmp", 20)
    fast = body.along_edges([(e.a, e.b) for e in body.graph.edges], xs, ys, 0.3)
    for a, b in _edges_near_the_grid(body, 30):
        assert np.array_equal(fast[a, b].hit, _dense_sweep(body, a, b, xs, ys, 0.3).hit), (a, b)
    assert np.array_equal(body.at_places(xs, ys, 0.3), _dense_places(body, xs, ys, 0.3))


def test_a_sweep_far_from_the_grid_hits_nothing() -> None:
    body, xs, ys = _body("mobile_arm.tmp", 6)
    far = xs + 100.0  # a grid 100 m away: empty windows, no runs
    for e in body.graph.edges[:5]:
        window = body.along_edge(e.a, e.b, far, ys, 0.3)
        assert window.hit.size == 0 or not window.hit.any()
    assert body.at_places(far, ys, 0.3).all()


# ---------------------------------------------------------------- row runs


def _brute(xs: np.ndarray, ys: np.ndarray, inside) -> np.ndarray:
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    mask: np.ndarray = inside(X, Y)
    return mask


def test_runs_of_discs_and_rounded_boxes_are_their_cells() -> None:
    rng = np.random.default_rng(11)
    xs, ys = np.linspace(0.05, 4.95, 50), np.linspace(0.05, 2.95, 30)
    n = 40
    cx, cy = rng.uniform(-0.5, 5.5, n), rng.uniform(-0.5, 3.5, n)
    radius = rng.uniform(-0.1, 0.9, n)  # a negative radius is the empty set
    hx, hy = rng.uniform(0, 0.6, n), rng.uniform(0, 0.6, n)
    r = 0.25
    reach = np.maximum(radius, 0) + hx + r
    cols = raster.columns(raster.Axis.of(xs), cx - reach, cx + reach)
    d0, d1 = raster.disc_span(cols.x, cx[:, None], cy[:, None], radius[:, None])
    b0, b1 = raster.rounded_box_span(cols.x, cx[:, None], cy[:, None], hx[:, None], hy[:, None], r)
    both = raster.runs(cols, raster.Axis.of(ys), np.maximum(d0, b0), np.minimum(d1, b1))
    painted = raster.paint(both, len(xs), len(ys))
    expected = np.zeros_like(painted)
    for i in range(n):
        def inside(X, Y, i=i):
            disc = np.hypot(X - cx[i], Y - cy[i]) <= radius[i]
            box = np.hypot(np.maximum(np.abs(X - cx[i]) - hx[i], 0),
                           np.maximum(np.abs(Y - cy[i]) - hy[i], 0)) <= r
            return disc & box
        mine = _brute(xs, ys, inside)
        _, col, row = raster.cells(raster.Runs(*(np.asarray(f)[both.shape == i] for f in (
            both.shape, both.col, both.lo, both.hi))), np.zeros_like(painted))
        got = np.zeros_like(painted)
        got[col, row] = True
        assert np.array_equal(got, mine), i
        expected |= mine
    assert expected.any() and not expected.all()
    assert np.array_equal(painted, expected)


def test_cells_skips_what_is_known_and_lists_the_rest_once_per_run() -> None:
    xs = ys = np.arange(10) + 0.5
    cols = raster.columns(raster.Axis.of(xs), np.array([2.0, 2.0]), np.array([6.0, 4.0]))
    found = raster.runs(cols, raster.Axis.of(ys), np.full(cols.x.shape, 1.0), np.full(cols.x.shape, 5.0))
    known = np.zeros((10, 10), dtype=bool)
    known[2, :] = True  # column 2 is known: its runs are skipped whole
    known[3, 1] = True
    shape, col, row = raster.cells(found, known)
    listed = sorted(zip(shape.tolist(), col.tolist(), row.tolist()))
    expected = sorted((s, c, w) for s, last in ((0, 5), (1, 3)) for c in range(3, last + 1)
                      for w in range(1, 5) if (c, w) != (3, 1))
    assert listed == expected


def test_planar_kinematics_are_the_forward_rows_bit_for_bit() -> None:
    from tmpdsl.motion.urdf import load_robot

    robot = load_robot(str(SPECS / "robots" / "arm7.urdf"))
    rng = np.random.default_rng(5)
    configs = np.column_stack([rng.uniform(-5, 5, (300, 2)), rng.uniform(-4, 4, (300, 1)),
                               rng.uniform(robot.lower, robot.upper, (300, robot.dof))])
    assert np.array_equal(robot.planar(configs), robot.forward(configs)[..., :2, :])


def test_every_geometry_holds_its_inside_point() -> None:
    import fcl

    from tmpdsl.motion.urdf import load_robot

    names = ["arm3.urdf", "arm7.urdf"] + (["pr2_right_arm.urdf"] if _pr2_available() else [])
    for name in names:  # the PR2's are meshes: the inside point is its hull's vertex mean
        robot = load_robot(str(SPECS / "robots" / name))
        probe = fcl.CollisionObject(fcl.Sphere(1e-6))
        for g in robot.geometries:
            probe.setTranslation(np.asarray(g.inside, dtype=float))
            assert fcl.collide(fcl.CollisionObject(g.shape), probe, fcl.CollisionRequest(),
                               fcl.CollisionResult()), (name, g.link)
