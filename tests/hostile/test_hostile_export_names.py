"""Hostile spec and output file names cannot inject code or sections into any export.

Each name from `HOSTILE_NAMES` becomes the spec's file name and the `-o` name; the omega
module must be one docstring followed by the fixed code (checked with `ast`), must run
without creating any file, and the slugs file must have exactly the fixed sections."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.hostile.names import HOSTILE_NAMES
from tests.support import ROOT
from tmpdsl.cli import main

DOOR = ROOT / "specs" / "door.tmp"
SLUGS_SECTIONS = ["[INPUT]", "[OUTPUT]", "[ENV_INIT]", "[SYS_INIT]", "[ENV_TRANS]",
                  "[SYS_TRANS]", "[SYS_LIVENESS]"]


def _file_name(name: str, suffix: str) -> str:
    # A file name cannot hold "/" or NUL; everything else is fair game.
    return name.replace("/", "_").replace("\0", "_") + suffix


def _export(tmp_path: Path, name: str, to: str, suffix: str) -> Path:
    spec = tmp_path / _file_name(name, ".tmp")
    shutil.copyfile(DOOR, spec)
    out = tmp_path / _file_name(name, suffix)
    status = main(["export", str(spec), "--to", to, "-o", str(out)])
    assert status == 0
    return out


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_omega_module_is_docstring_plus_fixed_code(tmp_path: Path, name: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = _export(tmp_path, name, "omega", ".py")
    tree = ast.parse(out.read_text(encoding="utf-8"))
    first = tree.body[0]
    assert isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
    # The rest of the module is the template's: imports, constants and functions only.
    for stmt in tree.body[1:]:
        assert isinstance(stmt, (ast.Import, ast.ImportFrom, ast.Assign, ast.FunctionDef,
                                 ast.If)), ast.dump(stmt)[:200]
    assert "os.system" not in ast.unparse(ast.Module(tree.body[1:], []))


@pytest.mark.parametrize("name", HOSTILE_NAMES[:3])
def test_omega_module_runs_without_side_effects(tmp_path: Path, name: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("omega")
    out = _export(tmp_path, name, "omega", ".py")
    before = set(os.listdir(tmp_path))
    done = subprocess.run([sys.executable, str(out)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "realizable"
    assert set(os.listdir(tmp_path)) == before


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_slugs_sections_are_fixed(tmp_path: Path, name: str,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = _export(tmp_path, name, "slugs", ".slugs")
    text = out.read_bytes().decode("ascii")  # comments are printable ASCII only
    headers = [line for line in text.split("\n") if line.startswith("[")]
    assert headers == SLUGS_SECTIONS
    for line in text.split("\n"):
        assert "\r" not in line
        if line.startswith("#"):
            assert all(0x20 <= ord(c) < 0x7F for c in line)


def _outputs_for(tmp_path: Path, name: str) -> tuple[Path, Path, Path, Path]:
    spec = tmp_path / _file_name(name, ".tmp")
    shutil.copyfile(DOOR, spec)
    controller = tmp_path / _file_name(name, ".py")
    graph_json = tmp_path / _file_name(name, ".json")
    plot = tmp_path / _file_name(name, ".png")
    assert main([str(spec), "--quiet", "--no-cache", "-o", str(controller)]) == 0
    assert main(["graph", str(spec), "--no-cache", "--json", str(graph_json),
                 "--plot", str(plot)]) == 0
    return spec, controller, graph_json, plot


def _check_controller_graph_plot(tmp_path: Path, name: str) -> None:
    import json

    _, controller, graph_json, plot = _outputs_for(tmp_path, name)
    tree = ast.parse(controller.read_text(encoding="utf-8"))
    # Names only ever in string constants: no code mentions `system` (or PWNED).
    assert not any(isinstance(n, ast.Attribute) and n.attr == "system" for n in ast.walk(tree))
    assert not any(isinstance(n, ast.Name) and "PWNED" in n.id for n in ast.walk(tree))
    before = set(os.listdir(tmp_path))
    done = subprocess.run([sys.executable, "-c", "import runpy, sys; runpy.run_path(sys.argv[1])",
                           str(controller)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert set(os.listdir(tmp_path)) == before  # importing it ran nothing
    json.loads(graph_json.read_text(encoding="utf-8"))
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("name", HOSTILE_NAMES[:2])
def test_controller_graph_json_and_plot_with_hostile_names(
        tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]) -> None:
    _check_controller_graph_plot(tmp_path, name)


@pytest.mark.slow
@pytest.mark.parametrize("name", HOSTILE_NAMES[2:])
def test_controller_graph_json_and_plot_with_every_hostile_name(
        tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]) -> None:
    _check_controller_graph_plot(tmp_path, name)
