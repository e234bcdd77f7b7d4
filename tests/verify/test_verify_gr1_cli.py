"""`tmpc verify` and `tmpc simulate` on compiled GR(1) controllers: specs/patrol.tmp at a
small N compiles to a controller with memory that verifies; a hand-edited copy that never
moves on from its first goal fails with the lasso; simulate plays it with its memory
against fair and adversarial environments and renders the play."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import run_tmpc

# Each compile, verify and simulate is a child process of several seconds (about 60 s for
# the module on the shared machine): slow. tests/verify/test_verify_gr1.py covers the same
# checks in process on small games by default.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
PATROL = ROOT / "specs" / "patrol.tmp"
PATROL_N = 6  # the smallest N whose passes hold a chef


@pytest.fixture(scope="module")
def patrol_controller(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("patrol") / "patrol.py"
    done = run_tmpc(PATROL, "-D", f"N={PATROL_N}", "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    return out


def _stuck(controller: Path, tmp_path: Path) -> Path:
    """The controller edited by hand so that it never moves on to the next goal."""
    text = controller.read_text()
    advance = "        pursued = (pursued + 1) % len(_RECURRENCE_GOALS)\n"
    assert text.count(advance) == 1
    out = tmp_path / "stuck.py"
    out.write_text(text.replace(advance, "        pursued = pursued\n"))
    return out


def test_the_compiled_patrol_verifies(patrol_controller: Path) -> None:
    done = run_tmpc("verify", PATROL, patrol_controller)  # N from the module's SPEC_PARAMS
    assert done.returncode == 0, done.stdout + done.stderr
    assert "verified: every play from each of the" in done.stdout
    assert "stays safe forever and meets fetch and deliver again and again" in done.stdout
    assert "set-based, exhaustive, with the controller's memory" in done.stdout


def test_a_controller_that_never_moves_on_fails_with_its_lasso(patrol_controller: Path,
                                                                tmp_path: Path) -> None:
    done = run_tmpc("verify", PATROL, _stuck(patrol_controller, tmp_path))
    assert done.returncode == 3, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].endswith("FAILED: a play misses goal deliver forever")
    assert lines[1].endswith("then a cycle it repeats forever without meeting deliver:")
    assert lines[2].startswith("  0: at = dock, holding = false, chef[0] = (")
    assert "[memory ((), 'fetch')]" in lines[2]
    start = next(line for line in lines if line.startswith("  cycle, repeated forever from round"))
    assert lines[-1] == f"  ... and back to round {start.split()[-1].rstrip(':')}"
    assert any("holding = true" in line for line in lines[lines.index(start):])


def test_the_state_by_state_check_agrees(patrol_controller: Path, tmp_path: Path) -> None:
    ok = run_tmpc("verify", PATROL, patrol_controller, "--method", "states")
    assert ok.returncode == 0 and "state by state, exhaustive" in ok.stdout, ok.stdout + ok.stderr
    sets = run_tmpc("verify", PATROL, patrol_controller)
    count = ok.stdout.split("(")[1].split()[0]
    assert f"({count} closed-loop states" in sets.stdout
    bad = run_tmpc("verify", PATROL, _stuck(patrol_controller, tmp_path), "--method", "states")
    assert bad.returncode == 3 and "misses goal deliver forever" in bad.stdout


def test_a_budget_is_a_limit(patrol_controller: Path) -> None:
    done = run_tmpc("verify", PATROL, patrol_controller, "--max-states", "100")
    assert done.returncode == 4, done.stdout + done.stderr
    assert "more than 100 states" in done.stderr and "verified" not in done.stdout


def test_simulate_plays_the_patrol_with_its_memory(patrol_controller: Path, tmp_path: Path) -> None:
    picture = tmp_path / "patrol.png"
    done = run_tmpc("simulate", PATROL, patrol_controller, "--env", "fair", "--steps", "40",
                    "--seed", "2", "--render", picture)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("  0: at = dock, holding = false") and "[memory ((), 'fetch')]" in lines[0]
    assert any("[memory ((), 'deliver')]" in line for line in lines)
    assert any("goals: fetch" in line for line in lines)
    assert lines[-1].startswith("steps: 40 rounds played: fetch held ")
    assert picture.read_bytes().startswith(b"\x89PNG")
    hostile = run_tmpc("simulate", PATROL, patrol_controller, "--env", "adversarial",
                       "--steps", "30")
    assert hostile.returncode == 0, hostile.stdout + hostile.stderr
    assert hostile.stdout.splitlines()[-1].startswith("steps: 30 rounds played")
    stuck = run_tmpc("simulate", PATROL, _stuck(patrol_controller, tmp_path), "--env", "fair",
                     "--steps", "40", "--seed", "2")
    assert stuck.returncode == 0  # a patrol that stalls breaks no rule in a finite play
    rounds = stuck.stdout.splitlines()[:-1]
    picked = next(k for k, line in enumerate(rounds) if "holding = true" in line)
    assert all("goals: fetch  [" in line for line in rounds[picked:])  # deliver never again
