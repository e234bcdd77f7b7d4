"""What each command imports (issue #13's start-up: heavy libraries only when a stage needs
them; docs/architecture.md, "What is imported when"). Each command runs the real `main` in a
fresh interpreter, which then lists the modules loaded; nothing is timed, so these hold on
a loaded machine too."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"

# Libraries of the later stages: numpy (game, engines, emit), Z3 (CEGIS), OMPL and FCL
# (motion planning, collisions), matplotlib (plots, renders), Jinja (emit), CUDD (symbolic
# engine), Dask (sweep), pygls (language server).
HEAVY = ("numpy", "z3", "ompl", "fcl", "matplotlib", "jinja2", "dd", "dask", "pygls", "scipy")

_CHILD = """
import json, sys
from tmpdsl.cli import main
try:
    status = main(sys.argv[1:])
except SystemExit as e:  # argparse's usage errors
    status = e.code
top = sorted({name.partition(".")[0] for name in sys.modules})
record = {"status": status, "modules": top,
          "tmpdsl": sorted(n for n in sys.modules if n.startswith(("tmpdsl", "numpy.ma")))}
sys.stdout.flush()
print("\\n" + json.dumps(record))
"""


def _imports(tmp_path: Path, *argv: str) -> tuple[int, set[str], set[str]]:
    """(exit status, top-level modules, tmpdsl modules and numpy.ma) after `tmpc ARGV` in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _CHILD, *argv], cwd=tmp_path,
                         capture_output=True, text=True, timeout=600, check=False)
    assert out.stdout.strip(), out.stderr
    record = json.loads(out.stdout.strip().splitlines()[-1])
    return record["status"], set(record["modules"]), set(record["tmpdsl"])


@pytest.mark.parametrize("spec", ["door.tmp", "pursuit.tmp", "kitchen.tmp"])
def test_check_imports_no_heavy_library(tmp_path: Path, spec: str) -> None:
    status, modules, ours = _imports(tmp_path, "check", str(SPECS / spec))
    assert status == 0
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))
    # the front end only: no stage after the checker is loaded
    later = {"tmpdsl.game", "tmpdsl.motion", "tmpdsl.synth", "tmpdsl.emit", "tmpdsl.export",
             "tmpdsl.verify", "tmpdsl.explain", "tmpdsl.play", "tmpdsl.lsp"}
    assert not ours & later, sorted(ours & later)
    assert "difflib" not in modules  # did-you-mean suggestions: only for a wrong name


def test_fmt_imports_no_heavy_library(tmp_path: Path) -> None:
    status, modules, ours = _imports(tmp_path, "fmt", str(SPECS / "door.tmp"))
    assert status == 0
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))
    assert "tmpdsl.check" not in ours  # formatting needs the parser and printer only
    assert "difflib" not in modules


def test_bad_command_line_imports_nothing_of_the_pipeline(tmp_path: Path) -> None:
    status, modules, ours = _imports(tmp_path, "check")  # SPEC missing: argparse exits 2
    assert status == 2
    assert "lark" not in modules and "tmpdsl.syntax.parse" not in ours


def test_small_compile_loads_only_what_its_stages_need(tmp_path: Path) -> None:
    """door.tmp (a small realizable game, the exact engine): numpy and Jinja, never Z3,
    OMPL, FCL, matplotlib, CUDD or numpy's masked arrays."""
    status, modules, ours = _imports(tmp_path, str(SPECS / "door.tmp"), "-o",
                                     str(tmp_path / "door.py"), "--quiet")
    assert status == 0 and (tmp_path / "door.py").is_file()
    assert {"numpy", "jinja2"} <= modules
    unexpected = modules & {"z3", "ompl", "fcl", "matplotlib", "dd", "dask", "pygls", "scipy"}
    assert not unexpected, sorted(unexpected)
    assert "tmpdsl.synth.cegis" not in ours and "tmpdsl.synth.symbolic" not in ours
    assert "numpy.ma" not in ours  # np.unique's masked-array check (tens of ms)
    assert "difflib" not in modules


def test_a_wrong_name_still_gets_its_suggestion(tmp_path: Path) -> None:
    """difflib is imported where a did-you-mean is made, not at start-up."""
    spec = tmp_path / "typo.tmp"
    spec.write_text((SPECS / "door.tmp").read_text().replace("at == far_end", "at == far_edn"))
    out = subprocess.run([sys.executable, "-m", "tmpdsl", "check", str(spec)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=600, check=False)
    assert out.returncode != 0 and "did you mean 'far_end'?" in out.stderr, out.stderr
