"""The wheel carries grammar/ and codegen/ inside the package: a non-editable install works."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(out), str(ROOT)],
        capture_output=True, text=True,
    )
    if proc.returncode != 0 and "No module named" in proc.stderr and "hatchling" in proc.stderr:
        pytest.fail("hatchling (the build backend) is missing: pip install '.[test]'")
    assert proc.returncode == 0, proc.stderr
    wheels = list(out.glob("tmpc-*.whl"))
    assert len(wheels) == 1
    return wheels[0]


def test_wheel_contains_grammar_and_templates(wheel: Path):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "tmpdsl/grammar/tmp.lark" in names
    assert any(n.startswith("tmpdsl/codegen/") and n.endswith(".j2") for n in names)
    assert "tmpdsl/py.typed" in names


def test_installed_wheel_finds_its_data_outside_the_checkout(wheel: Path, tmp_path: Path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True)
    spec = tmp_path / "k.tmp"
    spec.write_text((ROOT / "specs" / "kitchen.tmp").read_text())
    code = (
        "import sys, tmpdsl, tmpdsl.resources as r\n"
        "from tmpdsl.cli import main\n"
        f"assert tmpdsl.__file__.startswith({str(target)!r}), tmpdsl.__file__\n"
        f"assert str(r.data_dir('grammar')).startswith({str(target)!r})\n"
        f"assert str(r.data_dir('codegen')).startswith({str(target)!r})\n"
        "sys.exit(main(['check', 'k.tmp']))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin",
                                          "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stdout + proc.stderr
