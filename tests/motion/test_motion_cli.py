"""`tmpc graph`: JSON and PNG outputs from the command line and as package functions; spec
errors as diagnostics with exit status 1, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tmpdsl.cli import main
from tmpdsl.driver import check_source
from tmpdsl.motion.plot import plot_graph
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"

DISC = """workspace {
  bounds (0, 0) .. (10, 6)
  region prep = rect (3, 1) .. (7, 5) cells 4 x 4
  obstacle island = box (4.5, 2.5) .. (6.5, 3.5) height 0.9
  obstacle wall = box (2.8, 0) .. (3.0, 3.8)
}
robot r {
  body disc 0.3
  roadmap prm 40 seed 1
  place dock = (1, 1)
  place sink = (9.2, 1.4) facing -90
  start dock
  action move(to: place) { pre adjacent(to); eff at := to }
}
goal g: eventually at == sink
"""


@pytest.fixture
def disc_spec(tmp_path) -> Path:
    path = tmp_path / "kitchen.tmp"
    path.write_text(DISC, encoding="utf-8")
    return path


def test_graph_json_has_the_documented_shape(tmp_path, disc_spec, capsys):
    out = tmp_path / "g.json"
    code = main(["graph", str(disc_spec), "--json", str(out), "--cache-dir",
                 str(tmp_path / "cache")])
    assert code == 0
    assert "42 nodes (2 named)" in capsys.readouterr().out
    data = json.loads(out.read_text(encoding="utf-8"))
    assert set(data) == {"nodes", "edges"}
    names = [n["name"] for n in data["nodes"]]
    assert names[:3] == ["dock", "sink", "p0"] and len(names) == 42
    assert all(set(n) == {"name", "pose"} and len(n["pose"]) == 3 for n in data["nodes"])
    poses = {n["name"]: n["pose"] for n in data["nodes"]}
    seen = set()
    for e in data["edges"]:
        assert set(e) == {"a", "b", "length", "path"}
        assert (e["a"], e["b"]) not in seen and (e["b"], e["a"]) not in seen  # once each
        seen.add((e["a"], e["b"]))
        assert e["path"][0] == poses[e["a"]]
        assert e["path"][-1][:2] == poses[e["b"]][:2]
        assert e["length"] > 0
    # As a function of the package: the same graph, the same text.
    spec = check_source(Source.from_file(disc_spec)).model
    graph = build_placement_graph(spec, cache_dir=None, use_cache=False)
    assert graph.to_json() == out.read_text(encoding="utf-8")


def test_graph_json_to_stdout(disc_spec, capsys):
    assert main(["graph", str(disc_spec), "--json", "-", "--no-cache"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["nodes"]) == 42


def test_graph_plot_is_a_png(tmp_path, disc_spec):
    png = tmp_path / "g.png"
    assert main(["graph", str(disc_spec), "--plot", str(png), "--no-cache"]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(png) as im:
        width, height = im.size
        assert width > 600 and height > 300
        colours = im.convert("RGB").getcolors(1 << 20)
        assert colours is not None and len(colours) > 20  # drawn, not blank
    spec = check_source(Source.from_file(disc_spec)).model
    graph = build_placement_graph(spec, use_cache=False)
    assert plot_graph(spec, graph) == data  # deterministic, same as the function's


def test_urdf_graph_json_carries_joint_values(tmp_path, capsys):
    out = tmp_path / "arm.json"
    assert main(["graph", str(SPECS / "mobile_arm.tmp"), "--json", str(out), "--no-cache"]) == 0
    data = json.loads(out.read_text(encoding="utf-8"))
    assert all(len(n["pose"]) == 6 for n in data["nodes"])
    assert all(len(c) == 6 for e in data["edges"] for c in e["path"])


def test_spec_errors_are_diagnostics_with_exit_1(tmp_path, capsys):
    path = tmp_path / "bad.tmp"
    # dock (1, 1) -- far (5, 1) crosses the wall at x = 2.8 .. 3.0.
    path.write_text(DISC.replace(
        "  start dock", "  place far = (5, 1)\n  link dock -- far\n  start dock"),
        encoding="utf-8")
    assert main(["graph", str(path), "--no-cache", "--json", str(tmp_path / "x.json")]) == 1
    err = capsys.readouterr().err
    assert f"{path}:13:3: error[E0405]: link dock -- far is in collision" in err
    assert "wall" in err and "^" in err
    assert not (tmp_path / "x.json").exists()


def test_urdf_errors_point_at_the_body_line(tmp_path, capsys):
    (tmp_path / "r.urdf").write_text("<robot name='r'><link name='a'>", encoding="utf-8")
    path = tmp_path / "u.tmp"
    path.write_text(DISC.replace("body disc 0.3", 'body urdf "r.urdf"'), encoding="utf-8")
    assert main(["graph", str(path), "--no-cache"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:8:3: error[E0406]: r.urdf:1:32: malformed URDF" in err
    assert "Traceback" not in err


def test_unwritable_output_is_an_error_not_a_traceback(tmp_path, disc_spec, capsys):
    (tmp_path / "f").write_text("", encoding="utf-8")
    assert main(["graph", str(disc_spec), "--no-cache", "--json",
                 str(tmp_path / "f" / "g.json")]) == 1
    assert "cannot write" in capsys.readouterr().err


def test_command_line_is_quiet_and_cached(tmp_path, disc_spec):
    cmd = [sys.executable, "-m", "tmpdsl", "graph", str(disc_spec), "--cache-dir",
           str(tmp_path / "c"), "--json", str(tmp_path / "g.json")]
    first = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120,
                           check=False)
    assert first.returncode == 0 and first.stderr == "", first.stderr
    assert first.stdout.strip().endswith("edges")
    text = (tmp_path / "g.json").read_text(encoding="utf-8")
    second = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120,
                            check=False)
    assert second.returncode == 0 and second.stderr == ""
    assert (tmp_path / "g.json").read_text(encoding="utf-8") == text
    assert len(list((tmp_path / "c" / "graphs").glob("*.json"))) == 1


def test_check_and_the_graph_ir_do_not_load_ompl_fcl_or_matplotlib(disc_spec):
    code = ("import sys\n"
            "from tmpdsl.cli import main\n"
            "import tmpdsl.motion, tmpdsl.motion.graph\n"
            f"assert main(['check', {str(disc_spec)!r}]) == 0\n"
            "heavy = [m for m in ('ompl', 'fcl', 'matplotlib', 'yourdfpy', 'trimesh')\n"
            "         if m in sys.modules]\n"
            "assert not heavy, heavy\n"
            "from tmpdsl.motion import build_placement_graph, plot_graph\n"
            "assert callable(build_placement_graph) and callable(plot_graph)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
