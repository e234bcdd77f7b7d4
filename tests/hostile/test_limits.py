"""Every limit is an exit 4 with a message, in every stage; bad limits are usage errors."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.support import ROOT
from tmpdsl import limits
from tmpdsl.cli import main

DOOR = (ROOT / "specs" / "door.tmp").read_text()
KITCHEN = (ROOT / "specs" / "kitchen.tmp").read_text()


def _tmpc(*args: str, timeout: float = 300) -> tuple[subprocess.CompletedProcess[str], float]:
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "tmpdsl", *args], capture_output=True,
                          text=True, timeout=timeout, check=False)
    return done, time.monotonic() - t0


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-1", "-0.5", "abc"])
def test_bad_timeouts_are_usage_errors(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main([str(ROOT / "specs" / "door.tmp"), f"--timeout={value}"])
    assert e.value.code == 2


@pytest.mark.parametrize("value", ["12", "1x", "-4G", "nanG"])
def test_bad_memory_sizes_are_usage_errors(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(["check", str(ROOT / "specs" / "door.tmp"), f"--memory={value}"])
    assert e.value.code == 2


def test_memory_sizes_parse() -> None:
    assert limits.parse_memory("4G") == 4 << 30
    assert limits.parse_memory("512M") == 512 << 20
    assert limits.parse_memory("1.5GiB") == 3 << 29
    default = limits.default_memory()
    assert default is None or default > 64 << 20


def test_budget_check_and_need() -> None:
    b = limits.Budget.start(0.01, 1000)
    b.need(999, "a table")
    with pytest.raises(limits.LimitExceeded, match="a table needs about 1001 bytes"):
        b.need(1001, "a table")
    time.sleep(0.02)
    with pytest.raises(limits.LimitExceeded, match="time limit of 0.01 s"):
        b.check("building")
    assert limits.budget() is limits.UNLIMITED
    with limits.active(b):
        assert limits.budget() is b
        with pytest.raises(limits.LimitExceeded):
            limits.checkpoint()


SIZES = {
    "15_agents": KITCHEN.replace("agent chef[2]", "agent chef[15]"),
    "17_variables": DOOR.replace("var propped: bool = false", "var propped: bool = false\n"
                                 + "\n".join(f"  var v{i}: 0..15 = 0" for i in range(17))),
    "61_components": DOOR.replace("var propped: bool = false", "var propped: bool = false\n"
                                  + "\n".join(f"  var b{i}: bool = false" for i in range(61))),
}


@pytest.mark.parametrize("name", sorted(SIZES))
@pytest.mark.parametrize("command", ["compile", "verify", "export"])
def test_games_too_large_to_index_are_exit_4(tmp_path: Path, name: str, command: str) -> None:
    spec = tmp_path / f"{name}.tmp"
    spec.write_text(SIZES[name])
    args = {"compile": [str(spec), "--quiet", "-o", str(tmp_path / "c.py")],
            "verify": ["verify", str(spec), str(tmp_path / "none.py")],
            "export": ["export", str(spec), "--to", "slugs", "-o", str(tmp_path / "g.slugs")]}
    done, _ = _tmpc(*args[command], "--no-cache")
    assert done.returncode == 4, done.stderr
    assert "2^62" in done.stderr or "at most 60" in done.stderr
    assert not (tmp_path / "c.py").exists() and not (tmp_path / "g.slugs").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name,text", [
    ("prm_1e6_samples", KITCHEN.replace("roadmap prm 80 seed 1", "roadmap prm 1000000 seed 1")),
    ("grid_spacing_0.001", DOOR.replace("roadmap grid 0.5 connect 4",
                                        f"roadmap grid {0.5 / 501!r} connect 4")),
    ("var_0_to_1e7", DOOR.replace("var propped: bool = false",
                                  "var propped: bool = false\n  var cnt: 0..10000000 = 0")),
])
def test_deadline_holds_in_every_stage(tmp_path: Path, name: str, text: str) -> None:
    spec = tmp_path / f"{name}.tmp"
    spec.write_text(text)
    _, startup = _tmpc("--version")
    deadline = 4.0
    done, seconds = _tmpc(str(spec), "--quiet", "--no-cache", "-o", str(tmp_path / "c.py"),
                          "--timeout", str(deadline))
    assert done.returncode == 4, done.stderr
    assert "time limit of 4 s" in done.stderr
    assert seconds - startup <= deadline * 1.1 + 0.5 + 0.5, seconds  # + the imports' time


@pytest.mark.slow
def test_out_of_memory_is_exit_4(tmp_path: Path) -> None:
    spec = tmp_path / "cells.tmp"
    spec.write_text(KITCHEN.replace("cells N x N", "cells 10000 x 10000"))
    done, _ = _tmpc(str(spec), "--quiet", "--no-cache", "--memory", "1G",
                    "-o", str(tmp_path / "c.py"), timeout=600)
    assert done.returncode == 4, done.stderr
    assert "memory" in done.stderr and "internal error" not in done.stderr
