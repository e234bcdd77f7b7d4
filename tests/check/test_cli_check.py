"""`tmpc check` as a user runs it: exit codes, where diagnostics go, and a light import path."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted((ROOT / "specs").glob("*.tmp"))
BROKEN = ROOT / "tests" / "check" / "semantic_errors"
HEAVY = ("numpy", "z3", "ompl", "fcl", "trimesh", "yourdfpy", "jinja2", "matplotlib", "pygls")


def tmpc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tmpdsl", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=60, check=False)


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.stem)
def test_good_specs_exit_0_with_one_line(spec: Path) -> None:
    r = tmpc("check", str(spec))
    assert (r.returncode, r.stdout, r.stderr) == (0, f"{spec}: ok\n", "")  # one line


def test_semantic_errors_exit_1_with_a_count() -> None:
    r = tmpc("check", str(BROKEN / "types.tmp"))
    assert r.returncode == 1 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert lines[0].startswith(f"{BROKEN / 'types.tmp'}:13:18: error[E0301]: cannot compare place")
    assert lines[-1] == "11 errors"


def test_bad_override_exits_1() -> None:
    r = tmpc("check", "specs/kitchen.tmp", "-D", "NN=3")
    assert r.returncode == 1
    assert r.stderr == "specs/kitchen.tmp: error[E0305]: -D NN=3: the spec has no param 'NN'; " \
                       "did you mean 'N'?\n"


def test_good_override_exits_0() -> None:
    assert tmpc("check", "specs/kitchen.tmp", "-D", "N=40").returncode == 0


def test_missing_file_exits_1() -> None:
    r = tmpc("check", "specs/no_such.tmp")
    assert r.returncode == 1 and "no such file" in r.stderr


def test_usage_errors_exit_2() -> None:
    assert tmpc("check").returncode == 2
    assert tmpc("check", "specs/kitchen.tmp", "--format", "xml").returncode == 2


def test_malformed_define_is_a_usage_error() -> None:
    r = tmpc("check", "specs/kitchen.tmp", "-D", "foo")
    assert r.returncode == 2 and "NAME=VALUE" in r.stderr


def test_syntax_error_exits_1(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tmp"
    bad.write_text("robot {\n", encoding="utf-8")
    r = tmpc("check", str(bad))
    assert r.returncode == 1 and f"{bad}:1:" in r.stderr


def test_json_goes_to_stdout() -> None:
    r = tmpc("check", "--format", "json", str(BROKEN / "unknown_names.tmp"))
    assert r.returncode == 1 and r.stderr == ""
    records = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(records) == 6 and records[0]["code"] == "E0201"


def test_check_path_does_not_import_heavy_dependencies() -> None:
    code = ("import sys\nfrom tmpdsl.cli import main\n"
            "rc = main(['check', 'specs/kitchen.tmp'])\n"
            f"heavy = sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})\n"
            "print(rc, heavy)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=60, check=False)
    assert r.stdout.splitlines()[-1] == "0 []", r.stderr


def test_importing_the_checker_is_light() -> None:
    code = (f"import sys, tmpdsl.check\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=60, check=False)
    assert r.stdout.strip() == "[]", r.stderr
