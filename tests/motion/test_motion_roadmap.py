"""Placement graphs: PRM, grid and explicit links exactly as LANGUAGE.md defines them; edges
that never pass through an obstacle (checked densely and independently, with FCL);
determinism across runs and processes; spec-positioned diagnostics; no OMPL noise."""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import fcl
import numpy as np
import pytest

from tmpdsl import errors
from tmpdsl.driver import check_source
from tmpdsl.motion.graph import planar_length
from tmpdsl.motion.roadmap import build_graph_uncached
from tmpdsl.motion.urdf import load_robot
from tmpdsl.motion.world import CollisionWorld
from tmpdsl.source import CompileError, Source

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"

KITCHEN = """
workspace {
  bounds (0, 0) .. (10, 6)
  obstacle counter = box (3.5, 5.4) .. (8.5, 6) height 0.9
  obstacle island  = box (4.5, 2.5) .. (6.5, 3.5) height 0.9
  obstacle fridge  = box (0, 4.8) .. (1.2, 6)
  obstacle wall    = box (2.8, 0) .. (3.0, 3.8)
}
"""


GOAL = "\ngoal g: eventually at == dock\n"


def spec_of(text: str, directory: Path = SPECS):
    if "goal " not in text:
        text = text + GOAL
    source = Source(textwrap.dedent(text), str(directory / "test.tmp"))
    result = check_source(source)
    assert result.model is not None, result.diagnostics
    return result.model


def moved(spec, **where: tuple[float, float]):
    """The spec with places moved, past the checker's own checks (this stage must catch
    them too: it also serves hand-built models and URDF bodies)."""
    places = tuple(replace(p, x=where[p.name][0], y=where[p.name][1]) if p.name in where
                   else p for p in spec.robot.places)
    return replace(spec, robot=replace(spec.robot, places=places))


def robot(body: str, roadmap: str, places: str, extra: str = "") -> str:
    return KITCHEN + f"""
robot r {{
  body {body}
  roadmap {roadmap}
{textwrap.indent(textwrap.dedent(places).strip(), "  ")}
  {extra}
  action move(to: place) {{ pre adjacent(to); eff at := to }}
}}
"""


DISC_PLACES = """
place dock = (1, 1)
place sink = (9.2, 1.4) facing -90
start dock
"""


def diagnostics_of(text_or_spec, directory: Path = SPECS):
    spec = spec_of(text_or_spec, directory) if isinstance(text_or_spec, str) else text_or_spec
    with pytest.raises(CompileError) as info:
        build_graph_uncached(spec)
    return info.value.diagnostics


# ---------------------------------------------------------------- PRM


def test_prm_nodes_are_named_places_then_samples():
    spec = spec_of(robot("disc 0.3", "prm 50 seed 4", DISC_PLACES))
    g = build_graph_uncached(spec)
    assert [n.name for n in g.nodes] == ["dock", "sink"] + [f"p{i}" for i in range(50)]
    assert [n.named for n in g.nodes[:3]] == [True, True, False]
    assert g.nodes[0].pose == (1.0, 1.0, 0.0)
    assert g.nodes[1].pose == (9.2, 1.4, -math.pi / 2)
    assert g.joint_names == ()
    assert [(e.a, e.b) for e in g.edges] == sorted({(e.a, e.b) for e in g.edges})
    assert all(e.a < e.b for e in g.edges)
    for e in g.edges:
        assert e.path[0] == g.nodes[e.a].pose
        assert e.path[-1][:2] == g.nodes[e.b].pose[:2]
        assert e.length == planar_length(e.path)
    # Each milestone was joined to at most `connect` (8) earlier ones, so at most 8 per node.
    assert len(g.edges) <= 8 * len(g.nodes)
    assert len(g.edges) > 3 * len(g.nodes)  # the kitchen is open: most attempts succeed


def test_prm_connect_limits_the_neighbours_tried():
    few = build_graph_uncached(spec_of(robot("disc 0.3", "prm 60 seed 2 connect 3",
                                             DISC_PLACES)))
    many = build_graph_uncached(spec_of(robot("disc 0.3", "prm 60 seed 2 connect 12",
                                              DISC_PLACES)))
    assert len(few.edges) <= 3 * 62 < len(many.edges)


def test_prm_same_seed_same_graph_other_seed_other_graph():
    text = robot("disc 0.3", "prm 40 seed 9", DISC_PLACES)
    a = build_graph_uncached(spec_of(text))
    other = build_graph_uncached(spec_of(robot("disc 0.3", "prm 40 seed 10", DISC_PLACES)))
    b = build_graph_uncached(spec_of(text))  # after another seed in the same process
    assert a == b
    assert a.to_json() == b.to_json()
    assert a != other


def _graph_digest_in_subprocess(spec_path: Path, hashseed: str) -> str:
    code = ("import hashlib, sys\n"
            "from tmpdsl.driver import check_source\n"
            "from tmpdsl.source import Source\n"
            "from tmpdsl.motion.roadmap import build_graph_uncached\n"
            f"spec = check_source(Source.from_file({str(spec_path)!r})).model\n"
            "g = build_graph_uncached(spec)\n"
            "sys.stdout.write(hashlib.sha256(g.to_json().encode()).hexdigest())\n")
    env = dict(os.environ, PYTHONHASHSEED=hashseed)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=120, check=True)
    return out.stdout


def test_prm_is_deterministic_across_processes(tmp_path):
    path = tmp_path / "k.tmp"
    path.write_text(robot("disc 0.3", "prm 40 seed 3", DISC_PLACES) + GOAL, encoding="utf-8")
    here = hashlib.sha256(
        build_graph_uncached(spec_of(path.read_text(), tmp_path)).to_json().encode()
    ).hexdigest()
    assert _graph_digest_in_subprocess(path, "1") == here
    assert _graph_digest_in_subprocess(path, "2") == here


def test_urdf_prm_is_deterministic_across_processes(tmp_path):
    path = SPECS / "mobile_arm.tmp"
    here = hashlib.sha256(
        build_graph_uncached(check_source(Source.from_file(path)).model).to_json().encode()
    ).hexdigest()
    assert _graph_digest_in_subprocess(path, "7") == here


def test_prm_reports_an_empty_free_space():
    text = KITCHEN.replace("bounds (0, 0) .. (10, 6)", "bounds (0, 0) .. (10, 6)\n"
                           "  obstacle most = box (0, 0) .. (10, 5.4)") + """
robot r {
  body disc 0.3
  roadmap prm 5 seed 1
  place dock = (9.65, 5.7)
  start dock
}
"""
    text = textwrap.dedent(text)
    (diag,) = diagnostics_of(text)
    assert diag.code == errors.ROADMAP_ERROR
    assert "free space" in diag.message
    assert diag.span.line == text.splitlines().index("  roadmap prm 5 seed 1") + 1


# ---------------------------------------------------------------- independent dense checks


def _dense_disc_check(g, text_spec, radius: float, step: float = 0.002) -> int:
    """Sample every edge every `step` metres and ask FCL (not the analytic checker)."""
    world = CollisionWorld(text_spec.workspace)
    checked = 0
    for e in g.edges:
        a, b = np.array(e.path[0][:2]), np.array(e.path[-1][:2])
        n = max(2, math.ceil(np.linalg.norm(b - a) / step))
        for t in np.linspace(0, 1, n + 1):
            x, y = a + t * (b - a)
            assert world.disc_distance(float(x), float(y), radius) > -1e-4, (e, t)
            checked += 1
    return checked


# Every edge sampled every 1 cm by default; the slow run samples every 2 mm.
@pytest.mark.parametrize("step, at_least", [(0.01, 2000),
                                            pytest.param(0.002, 10000, marks=pytest.mark.slow)])
def test_no_disc_edge_passes_through_an_obstacle(step, at_least):
    # A cluttered kitchen with narrow gaps, where a careless check would cut corners.
    clutter = "\n".join(
        f"  obstacle b{i}{j} = box ({1 + 2 * i}, {0.6 + 1.5 * j}) .. "
        f"({1.6 + 2 * i}, {1.3 + 1.5 * j})" for i in range(4) for j in range(3))
    text = f"""
workspace {{
  bounds (0, 0) .. (9, 5)
{clutter}
}}
robot r {{
  body disc 0.25
  roadmap prm 60 seed 5 connect 10
  place dock = (0.4, 0.4)
  start dock
}}
"""
    spec = spec_of(text)
    g = build_graph_uncached(spec)
    assert len(g.edges) > 100
    assert _dense_disc_check(g, spec, 0.25, step) > at_least


# No point of the arm moves more than 2 cm between checks by default, 5 mm in the slow run.
@pytest.mark.parametrize("spacing", [0.02, pytest.param(0.005, marks=pytest.mark.slow)])
def test_no_urdf_edge_passes_through_an_obstacle(spacing):
    """Every link at configurations spaced so that no point moves more than `spacing`,
    checked with FCL's broadphase manager (not the checker's own sphere broadphase)."""
    spec = spec_of(robot('urdf "robots/arm3.urdf"', "prm 30 seed 2 connect 6", """
        place dock = (1, 1)
        start dock
        """))
    g = build_graph_uncached(spec)
    assert g.joint_names == ("shoulder_yaw", "shoulder_pitch", "elbow")
    assert len(g.edges) > 40
    model = load_robot(str(SPECS / "robots" / "arm3.urdf"))
    world = CollisionWorld(spec.workspace)
    objects = [fcl.CollisionObject(geo.shape) for geo in model.geometries]
    for e in g.edges:
        a, b = np.array(e.path[0]), np.array(e.path[-1])
        n = max(2, math.ceil(float((model.reach @ np.abs(b - a)).max()) / spacing))
        configs = a[None] + np.linspace(0, 1, n + 1)[:, None] * (b - a)[None]
        for transforms in model.forward(configs):
            for obj, t in zip(objects, transforms):
                obj.setRotation(t[:3, :3])
                obj.setTranslation(t[:3, 3])
                assert not world.collides(obj), e


def test_urdf_nodes_carry_joint_values_within_limits():
    spec = spec_of(robot('urdf "robots/arm3.urdf"', "prm 20 seed 1", DISC_PLACES))
    g = build_graph_uncached(spec)
    model = load_robot(str(SPECS / "robots" / "arm3.urdf"))
    assert all(len(n.pose) == 6 for n in g.nodes)
    assert g.nodes[0].pose[3:] == model.home
    for n in g.nodes:
        assert all(lo <= q <= hi for q, lo, hi in zip(n.pose[3:], model.lower, model.upper))
    # Edge paths turn the short way: theta never jumps by more than pi along a path.
    for e in g.edges:
        assert abs(e.path[-1][2] - e.path[0][2]) <= math.pi + 1e-12


# ---------------------------------------------------------------- grid


GRID_WS = """
workspace {
  bounds (0, 0) .. (4, 3)
  obstacle block = box (1, 1) .. (2, 2)
}
"""


def grid_spec(connect: int, places: str = "place dock = (0.5, 0.5)", radius: float = 0.3):
    return spec_of(GRID_WS + f"""
robot r {{
  body disc {radius}
  roadmap grid 1 connect {connect}
  {places}
  start dock
}}
""")


def _cells(g):
    return {(round(n.pose[0] - 0.5), round(n.pose[1] - 0.5)): i for i, n in enumerate(g.nodes)}


def test_grid_nodes_are_free_cell_centres_in_row_major_order():
    g = build_graph_uncached(grid_spec(4))
    expected = [(c, r) for r in range(3) for c in range(4) if (c, r) != (1, 1)]
    assert [(round(n.pose[0] - 0.5), round(n.pose[1] - 0.5)) for n in g.nodes] == expected
    assert [n.name for n in g.nodes] == ["dock"] + [f"p{k}" for k in range(10)]
    assert g.nodes[0].named and not g.nodes[1].named


def test_grid_four_connected_edges():
    g = build_graph_uncached(grid_spec(4))
    cells = _cells(g)
    edges = {(g.nodes[e.a].name, g.nodes[e.b].name) for e in g.edges}
    expected = set()
    for (c, r), i in cells.items():
        for dc, dr in ((1, 0), (0, 1)):
            j = cells.get((c + dc, r + dr))
            if j is not None:
                expected.add((g.nodes[min(i, j)].name, g.nodes[max(i, j)].name))
    assert edges == expected
    assert len(edges) == 13  # 17 grid adjacencies minus the 4 of the blocked cell
    assert all(e.length == pytest.approx(1.0) for e in g.edges)


def test_grid_eight_connected_edges_block_corner_cutting():
    g = build_graph_uncached(grid_spec(8))
    cells = _cells(g)
    pairs = {(e.a, e.b) for e in g.edges}

    def joined(p, q):
        i, j = cells[p], cells[q]
        return (min(i, j), max(i, j)) in pairs

    # The diagonals of the four 2x2 blocks around the obstacle pass through its corners.
    for p, q in (((0, 1), (1, 0)), ((1, 0), (2, 1)), ((0, 1), (1, 2)), ((1, 2), (2, 1))):
        assert not joined(p, q), (p, q)
    # Diagonals away from it are edges, with length sqrt(2).
    for p, q in (((2, 0), (3, 1)), ((3, 0), (2, 1)), ((2, 1), (3, 2)), ((3, 1), (2, 2))):
        assert joined(p, q), (p, q)
    assert len(g.edges) == 13 + 8 - 4
    diagonal = [e for e in g.edges if abs(e.length - math.sqrt(2)) < 1e-12]
    assert len(diagonal) == 4


def test_grid_drops_cells_whose_disc_does_not_fit():
    # Radius 0.55: a disc at any cell centre reaches past the walls or the block.
    g = build_graph_uncached(spec_of(GRID_WS + """
robot r {
  body disc 0.45
  roadmap grid 1
  place dock = (3.5, 1.5)
  start dock
}
"""))
    # Only centres at least 0.45 from the walls and the block remain: (3, 1) and (0..3, *)
    # minus the blocked one and those within 0.45 of it or of a wall.
    for n in g.nodes:
        x, y = n.pose[:2]
        assert 0.45 <= x <= 3.55 and 0.45 <= y <= 2.55
        assert math.hypot(max(1 - x, 0, x - 2), max(1 - y, 0, y - 2)) >= 0.45


def test_grid_place_must_be_on_a_cell_centre():
    spec = grid_spec(8, "place dock = (0.5, 0.5)\n  place sink = (3.5, 2.5)")
    (diag,) = diagnostics_of(moved(spec, sink=(3.2, 2.5)))
    assert diag.code == errors.NOT_ON_GRID
    assert "'sink'" in diag.message
    assert diag.notes == ("the nearest centre is (3.5, 2.5)",)
    assert diag.span == spec.robot.place("sink").span


def test_grid_named_place_in_the_blocked_cell_is_an_error():
    spec = grid_spec(8)
    (diag,) = diagnostics_of(moved(spec, dock=(1.5, 1.5)))
    assert diag.code == errors.IN_COLLISION
    assert "block" in diag.message
    assert diag.span == spec.robot.place("dock").span


def test_grid_named_place_names_its_cell_node():
    g = build_graph_uncached(grid_spec(4, "place dock = (0.5, 0.5)\n  place sink = (2.5, 1.5)"))
    names = [n.name for n in g.nodes]
    # Row-major: row 0 = dock p0 p1 p2; row 1 = p3 (blocked cell) sink p4; row 2 = p5..p8.
    assert names == ["dock", "p0", "p1", "p2", "p3", "sink", "p4", "p5", "p6", "p7", "p8"]
    assert g.nodes[5].pose[:2] == (2.5, 1.5) and g.nodes[5].named


# ---------------------------------------------------------------- none and links


def test_roadmap_none_is_exactly_the_places_and_links():
    text = robot("disc 0.3", "none", """
        place dock = (1, 1)
        place hall = (1, 4)
        place sink = (9.2, 1.4) facing -90
        link dock -- hall
        link hall -- dock
        start dock
        """)
    g = build_graph_uncached(spec_of(text))
    assert [n.name for n in g.nodes] == ["dock", "hall", "sink"]
    assert [(e.a, e.b) for e in g.edges] == [(0, 1)]
    assert g.edges[0].length == pytest.approx(3.0)
    assert g.edges[0].path == ((1.0, 1.0, 0.0), (1.0, 4.0, 0.0))


def test_link_through_an_obstacle_is_an_error_at_its_line():
    text = robot("disc 0.3", "none", """
        place dock = (1, 1)
        place sink = (9.2, 1.4) facing -90
        link dock -- sink
        start dock
        """)
    (diag,) = diagnostics_of(text)
    assert diag.code == errors.IN_COLLISION
    assert "link dock -- sink" in diag.message and "wall" in diag.message
    assert diag.span.line == text.splitlines().index("  link dock -- sink") + 1


def test_links_join_prm_graphs_too():
    text = robot("disc 0.3", "prm 10 seed 1 connect 1", """
        place dock = (1, 1)
        place hall = (1, 4)
        link dock -- hall
        start dock
        """)
    g = build_graph_uncached(spec_of(text))
    assert g.edge(0, 1) is not None


def test_place_in_collision_is_an_error_at_its_line():
    spec = spec_of(robot("disc 0.3", "prm 10 seed 1", """
        place dock = (1, 1)
        place bad = (1, 2)
        place out = (1, 3)
        start dock
        """))
    diags = diagnostics_of(moved(spec, bad=(5.5, 3), out=(0.1, 3)))
    assert [d.code for d in diags] == [errors.IN_COLLISION, errors.IN_COLLISION]
    assert "island" in diags[0].message
    assert "bounds" in diags[1].message
    assert diags[0].span == spec.robot.place("bad").span
    assert diags[1].span == spec.robot.place("out").span


def test_urdf_place_in_collision_names_the_link():
    text = robot('urdf "robots/arm3.urdf"', "none", """
        place dock = (1, 1)
        place bad = (6, 5.0) facing 90
        start dock
        """)
    (diag,) = diagnostics_of(text)
    assert diag.code == errors.IN_COLLISION
    assert "counter" in diag.message and "link" in diag.message


def test_arm_reaches_over_low_obstacles_but_not_tall_ones():
    """Heights matter for URDF bodies: the arm (at 0.85 m) passes over a 0.5 m box and hits
    a 1.5 m one; a disc is blocked by both."""
    base = """
workspace {{
  bounds (0, 0) .. (4, 2)
  obstacle crate = box (1.6, 0.8) .. (2.0, 1.2) height {h}
}}
robot r {{
  body {body}
  roadmap none
  place dock = (1.0, 1.0)
  start dock
}}
"""
    low = build_graph_uncached(spec_of(base.format(h=0.5, body='urdf "robots/arm3.urdf"')))
    assert low.nodes[0].name == "dock"
    (diag,) = diagnostics_of(base.format(h=1.5, body='urdf "robots/arm3.urdf"'))
    assert diag.code == errors.IN_COLLISION and "obstacle 'crate' (link '" in diag.message
    build_graph_uncached(spec_of(base.format(h=1.5, body="disc 0.3")))  # the disc fits


# ---------------------------------------------------------------- quiet


def test_no_ompl_logging_and_no_leak_report_at_exit(tmp_path):
    code = ("from tmpdsl.driver import check_source\n"
            "from tmpdsl.source import Source\n"
            "from tmpdsl.motion.roadmap import build_graph_uncached\n"
            f"spec = check_source(Source.from_file({str(SPECS / 'mobile_arm.tmp')!r})).model\n"
            "build_graph_uncached(spec)\n"
            "build_graph_uncached(spec)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout == ""
    assert out.stderr == ""


def test_prm_joins_each_milestone_to_its_connect_nearest_earlier_ones():
    """The PRM's exact semantics for a disc (planar metric): in insertion order (p0 ... then
    the places), a milestone's edges to earlier milestones are exactly those of its M
    nearest earlier milestones whose straight motion is collision-free."""
    from tmpdsl.motion.world import DiscChecker

    spec = spec_of(robot("disc 0.3", "prm 45 seed 6 connect 5", DISC_PLACES))
    g = build_graph_uncached(spec)
    checker = DiscChecker(spec.workspace, 0.3)
    named = sum(1 for n in g.nodes if n.named)
    order = list(range(named, len(g.nodes))) + list(range(named))  # insertion order
    pairs = {(e.a, e.b) for e in g.edges}
    for rank, m in enumerate(order):
        earlier = order[:rank]
        x, y = g.nodes[m].pose[:2]
        nearest = sorted(earlier, key=lambda j: math.dist((x, y), g.nodes[j].pose[:2]))[:5]
        expected = {j for j in nearest
                    if checker.motion_valid(x, y, *g.nodes[j].pose[:2])}
        actual = {j for j in earlier if (min(j, m), max(j, m)) in pairs}
        assert actual == expected, (g.nodes[m].name, actual, expected)


def test_batched_motion_checks_give_the_one_at_a_time_graph(monkeypatch):
    from tmpdsl.motion import roadmap

    spec = spec_of(robot('urdf "robots/arm3.urdf"', "prm 25 seed 3 connect 6", DISC_PLACES))
    batched = build_graph_uncached(spec)
    monkeypatch.setattr(roadmap._MotionOracle, "check",
                        lambda self, a, b: self.body.motion_valid(a, b))
    assert build_graph_uncached(spec) == batched
