"""`tmpc verify` cannot be fooled: a controller that exits, is killed or raises
BaseException at import or inside `decide` is a FAILED verification (exit 3), never a pass."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import TmpcRunner
from tests.support import ROOT

DOOR = ROOT / "specs" / "door.tmp"

SABOTAGE = {
    "system_exit_at_import": "raise SystemExit(0)\n",
    "os_exit_at_import": "import os\nos._exit(0)\n",
    "sigkill_at_import": "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n",
    "keyboard_interrupt_at_import": "raise KeyboardInterrupt\n",
    "fake_report_at_import": ("import sys\nprint('{\"kind\": \"verdict\"}')\n"
                              "sys.stdout.flush()\nimport os\nos._exit(0)\n"),
}
SABOTAGE_DECIDE = {
    "os_exit_in_decide": "import os\ndef _x(*a):\n    os._exit(0)\nController.decide = _x\n",
    "system_exit_in_decide": "def _x(*a):\n    raise SystemExit(0)\nController.decide = _x\n",
}


@pytest.fixture(scope="module")
def good_controller(tmp_path_factory: pytest.TempPathFactory) -> str:
    from tests.conftest import run_tmpc

    out = tmp_path_factory.mktemp("ctl") / "door_controller.py"
    done = run_tmpc(str(DOOR), "--quiet", "-o", str(out))
    assert done.returncode == 0, done.stderr
    return out.read_text()


def test_good_controller_still_verifies(tmpc: TmpcRunner, tmp_path: Path,
                                        good_controller: str) -> None:
    path = tmp_path / "good.py"
    path.write_text(good_controller)
    done = tmpc("verify", str(DOOR), str(path))
    assert done.returncode == 0, done.stderr
    assert "verified" in done.stdout


@pytest.mark.parametrize("name", sorted(SABOTAGE))
def test_sabotage_at_import_fails(tmpc: TmpcRunner, tmp_path: Path, name: str) -> None:
    path = tmp_path / f"{name}.py"
    path.write_text(SABOTAGE[name])
    done = tmpc("verify", str(DOOR), str(path))
    assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
    assert "FAILED" in done.stdout and "verified" not in done.stdout


@pytest.mark.parametrize("name", sorted(SABOTAGE_DECIDE))
def test_sabotage_in_decide_fails(tmpc: TmpcRunner, tmp_path: Path, name: str,
                                  good_controller: str) -> None:
    path = tmp_path / f"{name}.py"
    path.write_text(good_controller + "\n" + SABOTAGE_DECIDE[name])
    done = tmpc("verify", str(DOOR), str(path))
    assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
    assert "FAILED" in done.stdout and "verified" not in done.stdout


def test_unimportable_controller_is_a_load_error(tmpc: TmpcRunner, tmp_path: Path) -> None:
    path = tmp_path / "broken.py"
    path.write_text("x = (\n")
    done = tmpc("verify", str(DOOR), str(path))
    assert done.returncode == 1
    assert "cannot import" in done.stderr


def test_simulate_refuses_a_controller_that_exits_at_import(tmpc: TmpcRunner,
                                                           tmp_path: Path) -> None:
    path = tmp_path / "exit0.py"
    path.write_text(SABOTAGE["system_exit_at_import"])
    done = tmpc("simulate", str(DOOR), str(path))
    assert done.returncode == 1
    assert "exited" in done.stderr
