"""examples/: the plain control loop runs against generated controllers (from a fresh
interpreter, without tmpc on the path); the ROS 2 node parses and runs where rclpy exists."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def _compile(spec: str | Path, out: Path, *extra: str) -> None:
    done = subprocess.run([sys.executable, "-m", "tmpdsl", str(ROOT / "specs" / spec), "-o", str(out),
                           "--quiet", *extra], capture_output=True, text=True, check=False, cwd=ROOT)
    assert done.returncode == 0, done.stderr


def _loop(controller: Path, *args: str) -> subprocess.CompletedProcess[str]:
    # A clean environment and another working directory: the controller needs only the
    # standard library, so the example must run where tmpc is not importable.
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "PYTHONNOUSERSITE": "1"}
    return subprocess.run([sys.executable, "-I", str(EXAMPLES / "embed_loop.py"), str(controller),
                           *args], capture_output=True, text=True, check=False, cwd=controller.parent, env=env)


@pytest.fixture(scope="module")
def yard_controller(tmp_path_factory: pytest.TempPathFactory) -> Path:
    controller = tmp_path_factory.mktemp("yard") / "yard_controller.py"
    _compile(EXAMPLES / "yard.tmp", controller)
    return controller


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_embed_loop_reaches_the_goal_among_moving_agents(yard_controller: Path, seed: int) -> None:
    done = _loop(yard_controller, "--rounds", "80", "--seed", str(seed))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("controller for 'yard' (tmpc ")
    assert lines[-1] == "  goal reached"
    assert any("execute move(to=" in line for line in lines)
    assert any("execute pick()" in line for line in lines)


GUARDED = """\
workspace {
  bounds (0, 0) .. (5, 3)
  region prep = rect (0, 1) .. (2, 2) cells 2 x 1
}
robot r {
  body disc 0.2
  roadmap none
  place dock = (0.5, 0.5)
  place sink = (3.5, 0.5)
  link dock -- sink
  start dock
  var holding: bool = false
  action move(to: place) { pre adjacent(to); eff at := to }
  action pick { pre at == sink and not holding; eff holding := true }
  action wait { }
}
agent chef {
  body disc 0.3
  moves in prep step 1
  start at (1, 0)
}
assume stays: always chef.col == 1
require clear: always distance(r, chef) >= 1.2
goal served: eventually holding
"""


def test_embed_loop_stops_when_the_world_breaks_an_assumption(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from tests.support.controllers import load_module

    spec = tmp_path / "guarded.tmp"
    spec.write_text(GUARDED)
    controller = tmp_path / "guarded_controller.py"
    done = subprocess.run([sys.executable, "-m", "tmpdsl", str(spec), "-o", str(controller),
                           "--quiet", "--no-cache"], capture_output=True, text=True, check=False, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    example = load_module(EXAMPLES / "embed_loop.py")
    module = example.load_controller(str(controller))
    # A world that keeps the spec's assumptions: the chef stays in column 1.
    monkeypatch.setattr(example.ToyWorld, "sense", lambda self: {"chef": (1, 0)})
    assert example.run(module, 10, 0) == "goal"
    # The world breaks the spec's assumption: the chef steps next to the dock.
    monkeypatch.setattr(example.ToyWorld, "sense", lambda self: {"chef": (0, 0)})
    monkeypatch.setattr(example.ToyWorld, "first_observation", lambda self, c: {"chef": (0, 0)})
    capsys.readouterr()
    # The controller reports the broken assumption (not OutsideWinningRegion: the world, not
    # the proof, is at fault) and the loop stops and hands over.
    assert example.run(module, 10, 0) == "assumption"
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("  stop: the world broke ") and "handing over" in out[-1], out
    assert not any("execute" in line for line in out)  # it stopped before moving


def test_embed_loop_uses_only_the_standard_library() -> None:
    tree = ast.parse((EXAMPLES / "embed_loop.py").read_text())
    allowed = set(sys.stdlib_module_names) | {"__future__"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert all(a.name.split(".")[0] in allowed for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.module is not None and node.module.split(".")[0] in allowed


def test_ros2_node_parses_and_documents_its_topics() -> None:
    source = (EXAMPLES / "ros2_node.py").read_text()
    tree = ast.parse(source)
    doc = ast.get_docstring(tree) or ""
    for topic in ("tmpc/observation", "tmpc/action", "tmpc/status", "tmpc/reset"):
        assert topic in doc and topic in source


def test_ros2_node_runs_with_rclpy(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    import json

    import rclpy
    from std_msgs.msg import String

    controller = tmp_path / "door_controller.py"
    _compile("door.tmp", controller)
    sys.path.insert(0, str(EXAMPLES))
    rclpy.init(args=["--ros-args", "-p", f"controller:={controller}"])
    try:
        import ros2_node  # type: ignore[import-not-found]

        node = ros2_node.TmpcControllerNode()
        sent: list[str] = []
        node.actions.publish = lambda msg: sent.append(msg.data)  # type: ignore[method-assign]
        node.on_observation(String(data=json.dumps(
            {"door.open": False, "door.locked": False, "door.propped": False})))
        assert json.loads(sent[-1])["name"] == "move"
        node.destroy_node()
    finally:
        rclpy.shutdown()
        sys.path.remove(str(EXAMPLES))
