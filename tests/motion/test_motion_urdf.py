"""URDF robots: clear diagnostics for missing, malformed and inconsistent files (at the
spec's `body` line); meshes; the optional real PR2 from example-robot-data."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tmpdsl import errors
from tmpdsl.driver import check_source
from tmpdsl.motion.roadmap import build_graph_uncached, build_placement_graph
from tmpdsl.motion.urdf import load_robot, resolve_resource, urdf_dependencies
from tmpdsl.source import CompileError, Source

SPECS = Path(__file__).resolve().parents[2] / "specs"

SPEC = """
workspace {
  bounds (0, 0) .. (6, 4)
  obstacle crate = box (4, 3) .. (5, 4) height 0.5
}
robot r {
  body urdf "robot.urdf"
  roadmap prm 10 seed 1
  place dock = (1, 1)
  start dock
}
goal g: eventually at == dock
"""

GOOD = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"><collision><origin xyz="0 0 0.1"/>
    <geometry><box size="0.4 0.4 0.2"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.2 0 0"/>
    <geometry>{geometry}</geometry></collision></link>
  <joint name="j" type="{jtype}"><parent link="{parent}"/><child link="arm"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>{limit}</joint>
</robot>
"""


def urdf(geometry='<box size="0.4 0.05 0.05"/>', jtype="revolute", parent="base",
         limit='<limit lower="-1" upper="1" effort="1" velocity="1"/>') -> str:
    return GOOD.format(geometry=geometry, jtype=jtype, parent=parent, limit=limit)


def build(tmp_path: Path, urdf_text: str | None):
    if urdf_text is not None:
        (tmp_path / "robot.urdf").write_text(urdf_text, encoding="utf-8")
    else:
        (tmp_path / "robot.urdf").write_text(urdf(), encoding="utf-8")
    source = Source(textwrap.dedent(SPEC), str(tmp_path / "spec.tmp"))
    result = check_source(source)
    assert result.model is not None, result.diagnostics
    return result.model


def error_of(tmp_path: Path, urdf_text: str, use_cache: bool = False):
    spec = build(tmp_path, urdf_text)
    with pytest.raises(CompileError) as info:
        build_placement_graph(spec, cache_dir=tmp_path / "cache", use_cache=use_cache)
    (diag,) = info.value.diagnostics
    assert diag.code == errors.URDF_ERROR
    assert diag.span.line == 7  # `body urdf "robot.urdf"`
    return diag.message


def test_a_good_urdf_builds(tmp_path):
    g = build_graph_uncached(build(tmp_path, urdf()))
    assert g.joint_names == ("j",)
    assert len(g.nodes) == 11


@pytest.mark.parametrize("use_cache", [False, True])
def test_malformed_xml(tmp_path, use_cache):
    message = error_of(tmp_path, "<robot name='x'><link name='a'>", use_cache)
    assert "robot.urdf" in message and "malformed" in message


def test_unknown_link_reference(tmp_path):
    message = error_of(tmp_path, urdf(parent="torso"))
    assert "joint 'j'" in message and "unknown parent link 'torso'" in message


def test_missing_limits(tmp_path):
    message = error_of(tmp_path, urdf(limit=""))
    assert "joint 'j'" in message and "limit" in message


def test_unsupported_joint_type(tmp_path):
    message = error_of(tmp_path, urdf(jtype="floating", limit=""))
    assert "floating" in message and "not supported" in message


@pytest.mark.parametrize("use_cache", [False, True])
def test_missing_mesh(tmp_path, use_cache):
    message = error_of(tmp_path, urdf(geometry='<mesh filename="meshes/arm.stl"/>'), use_cache)
    assert "link 'arm'" in message and "meshes/arm.stl" in message and "not found" in message


def test_unreadable_mesh(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "arm.stl").write_text("this is not a mesh", encoding="utf-8")
    message = error_of(tmp_path, urdf(geometry='<mesh filename="meshes/arm.stl"/>'))
    assert "arm.stl" in message


def test_bad_geometry_sizes(tmp_path):
    message = error_of(tmp_path, urdf(geometry='<cylinder radius="0" length="0.3"/>'))
    assert "cylinder" in message and "positive" in message


def test_two_roots(tmp_path):
    text = urdf().replace("</robot>", '<link name="stray"/></robot>')
    message = error_of(tmp_path, text)
    assert "root" in message and "stray" in message


def test_file_deleted_after_checking(tmp_path):
    spec = build(tmp_path, urdf())
    (tmp_path / "robot.urdf").unlink()
    with pytest.raises(CompileError) as info:
        build_graph_uncached(spec)
    assert "not found" in info.value.diagnostics[0].message


def test_mesh_geometry_is_its_convex_hull(tmp_path):
    import trimesh

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box((0.4, 0.05, 0.05)).export(tmp_path / "meshes" / "arm.stl")
    text = urdf(geometry='<mesh filename="package://tinybot/meshes/arm.stl" scale="1 2 2"/>')
    # package://tinybot/... resolves in an ancestor directory named like the package.
    pkg = tmp_path / "tinybot"
    pkg.mkdir()
    shutil.copytree(tmp_path / "meshes", pkg / "meshes")
    (pkg / "robot.urdf").write_text(text, encoding="utf-8")
    robot = load_robot(str(pkg / "robot.urdf"))
    arm = robot.geometries[1]
    assert arm.link == "arm"
    assert arm.radius == pytest.approx(np.linalg.norm([0.2, 0.05, 0.05]))
    assert urdf_dependencies(str(pkg / "robot.urdf"))[1].endswith("arm.stl")
    assert resolve_resource("package://tinybot/meshes/nope.stl", pkg) is None


def test_mimic_joints_follow_their_master(tmp_path):
    text = urdf().replace("</robot>", """
  <link name="finger"><collision><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="m" type="revolute"><parent link="arm"/><child link="finger"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><mimic joint="j" multiplier="-1" offset="0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>""")
    (tmp_path / "r.urdf").write_text(text, encoding="utf-8")
    robot = load_robot(str(tmp_path / "r.urdf"))
    assert robot.joint_names == ("j",)
    t = robot.forward(np.array([[0, 0, 0, 0.5]]))[0]
    finger = t[-1]
    np.testing.assert_allclose(finger[:3, :3], np.eye(3), atol=1e-12)  # 0.5 then -0.5


# ---------------------------------------------------------------- the real PR2 (optional)


def test_pr2_from_example_robot_data():
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        distribution("example-robot-data")
    except PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install 'tmpc[pr2]')")
    result = check_source(Source.from_file(SPECS / "pr2_kitchen.tmp"))
    assert result.model is not None, result.diagnostics
    g = build_graph_uncached(result.model)
    assert g.joint_names == ("r_shoulder_pan_joint", "r_shoulder_lift_joint",
                             "r_upper_arm_roll_joint", "r_forearm_roll_joint",
                             "r_elbow_flex_joint", "r_wrist_flex_joint", "r_wrist_roll_joint")
    assert len(g.nodes) == 83 and all(len(n.pose) == 10 for n in g.nodes)
    assert len(g.edges) > 200
    robot = load_robot(str(SPECS / "robots" / "pr2_right_arm.urdf"))
    assert sum(1 for f in robot.files if f.endswith(".stl")) >= 20


def test_not_a_robot_and_no_collision_geometry(tmp_path):
    assert "root element is <robt>" in error_of(tmp_path, "<robt name='x'/>")
    message = error_of(tmp_path, "<robot name='x'><link name='a'/></robot>")
    assert "no link has <collision>" in message


def test_example_robot_data_meshes_suggest_the_extra(tmp_path, monkeypatch):
    from tmpdsl.motion import urdf as urdf_module

    monkeypatch.setattr(urdf_module, "_example_robot_data_roots", lambda: ())
    uri = "package://example-robot-data/robots/pr2_description/meshes/base_v0/base.stl"
    message = error_of(tmp_path, urdf(geometry=f'<mesh filename="{uri}"/>'))
    assert "pip install 'tmpc[pr2]'" in message
