"""A sweep point runs in a child of its worker (tmpdsl.sweep.isolate): it ends within its own
--timeout and --memory whatever the compile does, as a "limit" record naming the stage.

The stuck points block in real native code: libc's sleep() through ctypes, once holding
the interpreter lock (PyDLL: not even the child's watchdog thread can run, the parent
kills the child) and once releasing it (CDLL: the child's own watchdog ends it)."""

from __future__ import annotations

import ctypes
import os

import pytest

import tmpdsl.driver
from tests.support import SPECS
from tmpdsl import limits
from tmpdsl.sweep.isolate import hard_stop_at, run_in_child
from tmpdsl.sweep.point import PointOptions, compile_point

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the hard stop needs os.fork")

KITCHEN = (SPECS / "kitchen.tmp").read_text(encoding="utf-8")


def sleep_holding_the_gil(*_: object, **__: object) -> None:
    ctypes.PyDLL(None).sleep(60)


def sleep_releasing_the_gil(*_: object, **__: object) -> None:
    ctypes.CDLL(None).sleep(60)


@pytest.mark.parametrize("stuck", [sleep_holding_the_gil, sleep_releasing_the_gil])
def test_a_point_stuck_in_native_code_is_a_limit_record(monkeypatch, tmp_path, stuck):
    """The check stage blocks for 60 s in C; the point's 1 s timeout ends it in time."""
    monkeypatch.setattr(tmpdsl.driver, "check_source", stuck)
    options = PointOptions(timeout=1.0, cache_dir=str(tmp_path))
    record = compile_point(KITCHEN, "kitchen.tmp", "N=5", {"N": "5"}, "grid", options)
    assert record["status"] == "limit" and record["point"] == "N=5"
    assert "time limit of 1 s reached while checking the spec (stuck in native code" \
        in record["message"]
    # the fork to the end, as the worker waited: at most the parent's hard stop, plus slack
    assert 1.0 <= record["total_s"] < 1.0 * 1.1 + 1.0 + 1.0
    if stuck is sleep_holding_the_gil:
        assert "its process was stopped" in record["message"]  # the parent had to kill it


def test_the_compile_itself_runs_in_the_child_with_its_result(tmp_path):
    """An ordinary point: the record's verdict and stage times come back from the child."""
    options = PointOptions(timeout=120.0, cache_dir=str(tmp_path))
    record = compile_point(KITCHEN, "kitchen.tmp", "N=5", {"N": "5"}, "grid", options)
    assert record["status"] == "realizable" and record["decided_by"] == "ranked"
    assert record["states"] == 113750 and record["memory_modes"] is None
    assert all(record[f"{s}_s"] is not None for s in ("check", "graph", "lower", "synth", "emit"))
    assert record["worker"] == f"pid {os.getpid()}"  # the worker's name, not the child's


def test_the_child_reports_a_result_a_crash_or_its_death():
    unlimited = limits.Budget.start(None, None)
    assert run_in_child(lambda: {"answer": 42}, unlimited).result == {"answer": 42}

    def raises() -> dict[str, object]:
        raise ValueError("bad point")

    crashed = run_in_child(raises, unlimited)
    assert crashed.result is None and crashed.problem == "internal error: ValueError: bad point"

    def exits() -> dict[str, object]:
        limits.enter_stage("lowering the spec to a game")
        os._exit(3)

    died = run_in_child(exits, unlimited)
    assert died.problem == ("the point's process exited with status 3 while lowering the "
                            "spec to a game")


def test_the_memory_budget_caps_the_child():
    """--memory is the child's RLIMIT_DATA: an allocation past it is a limit, and the worker
    (this process) keeps its own address space."""
    def allocate() -> dict[str, object]:
        limits.enter_stage("synthesizing a policy")
        block = bytearray(4 << 30)
        return {"size": len(block)}

    # The worker's own heap (here 1 GiB of untouched address space, as a long-running test
    # process or a worker with big caches holds) is not charged to the point.
    held = bytearray(1 << 30)
    outcome = run_in_child(allocate, limits.Budget.start(None, 256 << 20))
    del held
    assert outcome.result is None
    assert outcome.limit == ("out of memory: the point's memory budget (--memory) ran out "
                             "while synthesizing a policy")
    assert len(bytearray(300 << 20)) == 300 << 20  # not capped here


def test_the_hard_stop_is_within_ten_percent_and_a_second():
    b = limits.Budget(deadline=100.0, memory=None, timeout=20.0)
    assert hard_stop_at(b) == 103.0
    assert hard_stop_at(limits.Budget.start(None, None)) is None


def test_the_shared_graph_build_runs_in_a_child_too(monkeypatch, tmp_path):
    """The one build per geometry: its graph comes back through the cache; a build stuck in
    native code is stopped at the sweep's timeout and leaves the points to report it."""
    import tmpdsl.motion.roadmap
    from tmpdsl.driver import check_source
    from tmpdsl.source import Source
    from tmpdsl.sweep.point import build_graph

    options = PointOptions(timeout=60.0, cache_dir=str(tmp_path))
    graph, seconds = build_graph(KITCHEN, "kitchen.tmp", (("N", "5"),), options)
    spec = check_source(Source(KITCHEN, "kitchen.tmp"), [("N", "5")]).model
    assert graph == tmpdsl.motion.roadmap.build_graph_uncached(spec) and seconds > 0

    monkeypatch.setattr(tmpdsl.motion.roadmap, "build_graph_uncached", sleep_holding_the_gil)
    stuck = PointOptions(timeout=1.0, cache_dir=str(tmp_path / "other"))
    graph, seconds = build_graph(KITCHEN, "kitchen.tmp", (("N", "5"),), stuck)
    assert graph is None and seconds < 1.0 * 1.1 + 1.0 + 3.0  # the hard stop, the check, slack
