"""`tmpc sweep` as a user runs it: usage errors, a sweep killed with SIGKILL and resumed
(the finished points kept, only the rest compiled, the same verdicts), the map and the
emitted controllers, and Ctrl-C stopping cleanly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.support import ROOT, SPECS

KITCHEN = str(SPECS / "kitchen.tmp")
GRID = ["-D", "N=5,10", "-D", "chef_step=1", "-D", "clearance=1.4,1.6"]
EXPECTED = {  # see test_sweep_cluster.py, where the same points are checked
    "N=5,chef_step=1,clearance=1.4": "realizable",
    "N=5,chef_step=1,clearance=1.6": "realizable",
    "N=10,chef_step=1,clearance=1.4": "realizable",
    "N=10,chef_step=1,clearance=1.6": "unrealizable",
}


@pytest.mark.parametrize("args, status, message", [
    ([], 2, "nothing to sweep"),
    (["-D", "N=1:5:0"], 2, "the step of a range cannot be 0"),
    (["-D", "N=5", "--resume"], 2, "--resume needs -o FILE"),
    (["-D", "N=5", "-o", "r.txt"], 2, "must end in one of"),
    (["-D", "N=5,6", "-D", "chef_step=1,2", "-D", "clearance=1,2", "--plot", "m.png"], 2,
     "one or two swept params"),
    (["-D", "N=5,6", "--plot", "m.pdf"], 2, ".png or .svg"),
    (["-D", "N=5", "--workers", "0"], 2, "--workers must be at least 1"),
    (["-D", "N=5", "--timeout", "nan"], 2, "--timeout takes a finite number"),
    (["-D", "N=5", "--memory", "lots"], 2, "--memory"),
    (["-D", "speed=1,2"], 1, "the spec has no param 'speed'"),
    (["-D", "N=5.5,6.5"], 1, "must be an integer"),
])
def test_usage_and_spec_errors_stop_before_any_cluster(tmpc, tmp_path, args, status, message):
    done = tmpc("sweep", KITCHEN, *args, cwd=tmp_path, timeout=120)
    assert done.returncode == status, done.stderr
    assert message in done.stderr
    assert "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_missing_spec_is_reported(tmpc, tmp_path):
    done = tmpc("sweep", "nope.tmp", "-D", "N=1,2", cwd=tmp_path, timeout=120)
    assert done.returncode == 1 and "nope.tmp: error: no such file" in done.stderr


def start_sweep(tmp_path, *extra):
    """`tmpc sweep` on one worker (points one after another), in its own session (its
    cluster's processes share its process group)."""
    return subprocess.Popen(
        [sys.executable, "-m", "tmpdsl", "sweep", KITCHEN, *GRID, "--workers", "1",
         "--cache-dir", str(tmp_path / "cache"), *extra],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)


def wait_for_lines(path, count, process, timeout=240):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        if path.exists() and path.read_text().count("\n") >= count:
            return True
        time.sleep(0.02)
    return False


def gone(pgid: int, timeout: float = 30) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def records(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_a_killed_sweep_resumes_where_it_stopped(tmpc, tmp_path):
    out = tmp_path / "r.jsonl"
    process = start_sweep(tmp_path, "-o", str(out))
    try:
        reached = wait_for_lines(out, 2, process)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep and its workers, as a crash would
        process.communicate(timeout=60)
    assert reached, "the sweep finished or failed before two points were done"
    assert gone(process.pid)
    before = records(out)
    assert 2 <= len(before) < 4
    assert all(EXPECTED[r["point"]] == r["status"] for r in before)

    done = tmpc("sweep", KITCHEN, *GRID, "--workers", "1", "--cache-dir",
                str(tmp_path / "cache"), "-o", str(out), "--resume", "--plot",
                str(tmp_path / "map.png"), "--emit", str(tmp_path / "ctl"), "--quiet",
                timeout=600)
    assert done.returncode == 0, done.stderr
    after = records(out)
    assert [r["point"] for r in after] == list(EXPECTED)  # every point, in grid order
    assert {r["point"]: r["status"] for r in after} == EXPECTED
    by_id = {r["point"]: r for r in after}
    for r in before:  # kept as they were, not compiled again
        assert by_id[r["point"]] == r
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    emitted = sorted(p.name for p in (tmp_path / "ctl").iterdir())
    recompiled = {r["point"] for r in after} - {r["point"] for r in before}
    assert emitted == sorted(f"{p}.py" for p in recompiled if EXPECTED[p] == "realizable")


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_the_finished_points(tmp_path):
    out = tmp_path / "r.csv"
    process = start_sweep(tmp_path, "-o", str(out))
    try:
        reached = wait_for_lines(out, 3, process)  # the header and two points
        os.killpg(process.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert reached
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr
    assert "Traceback" not in stderr
    assert gone(process.pid)
    rows = out.read_text().splitlines()
    assert rows[0].startswith("point,param.N,param.chef_step,param.clearance,")
    assert 2 <= len(rows) - 1 <= 4
