"""`run_sweep` on a real Dask LocalCluster of two worker processes: known verdicts over a
12-point kitchen grid, one graph build for the whole grid, determinism, a worker killed in
the middle of a point (retried, nothing lost), a point that kills every worker it runs on
(reported as an error, the sweep goes on), a point stuck in native code (a limit record at
its timeout, no worker lost), `--refine` bisection and a GR(1) sweep (patrol)."""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from tests.support import SPECS
from tmpdsl.source import Source
from tmpdsl.sweep.params import parse_axis
from tmpdsl.sweep.point import VOLATILE_FIELDS, PointOptions, compile_point
from tmpdsl.sweep.run import run_sweep
from tmpdsl.sweep.store import JsonLinesStore

distributed = pytest.importorskip("distributed")

KITCHEN = Source.from_file(SPECS / "kitchen.tmp")
AXES = (parse_axis("N=5,10"), parse_axis("chef_step=1:2:1"), parse_axis("clearance=1.2:1.6:0.2"))
# Checked one by one with `tmpc specs/kitchen.tmp -D ...` (exit 0 / 3). At N = 5 (cells
# of 1.04 m) a chef of step 2 always reaches the robot's pass first, whatever the clearance; at
# N = 10 a clearance of 1.6 m around both chefs leaves no way through.
EXPECTED = {
    "N=5,chef_step=1,clearance=1.2": "realizable",
    "N=5,chef_step=1,clearance=1.4": "realizable",
    "N=5,chef_step=1,clearance=1.6": "realizable",
    "N=5,chef_step=2,clearance=1.2": "unrealizable",
    "N=5,chef_step=2,clearance=1.4": "unrealizable",
    "N=5,chef_step=2,clearance=1.6": "unrealizable",
    "N=10,chef_step=1,clearance=1.2": "realizable",
    "N=10,chef_step=1,clearance=1.4": "realizable",
    "N=10,chef_step=1,clearance=1.6": "unrealizable",
    "N=10,chef_step=2,clearance=1.2": "realizable",
    "N=10,chef_step=2,clearance=1.4": "realizable",
    "N=10,chef_step=2,clearance=1.6": "unrealizable",
}


@pytest.fixture(scope="module")
def client():
    """Two single-threaded worker processes, small memory; a point that kills its worker
    twice is given up (allowed-failures 1), so the test of that case stays short."""
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           memory_limit="1.5GiB", dashboard_address=":0",
                                           silence_logs=50)
        c = distributed.Client(cluster)
        try:
            yield c
        finally:
            c.close()
            cluster.close()


@pytest.fixture(scope="module")
def reference(client, tmp_path_factory):
    """The 12-point sweep, once, for the tests that read its records."""
    directory = tmp_path_factory.mktemp("reference")
    store = JsonLinesStore(directory / "results.jsonl")
    result = run_sweep(KITCHEN, AXES, PointOptions(cache_dir=str(directory / "cache")),
                       store=store, client=client)
    return result, directory


def stable(records):
    return [{k: v for k, v in r.items() if k not in VOLATILE_FIELDS} for r in records]


def test_twelve_points_have_their_known_verdicts(reference):
    result, _ = reference
    assert not result.interrupted and result.computed == 12
    assert [r["point"] for r in result.records] == list(EXPECTED)  # grid order
    assert {r["point"]: r["status"] for r in result.records} == EXPECTED
    for r in result.records:
        assert r["decided_by"] in ("ranked", "cegis", "exact")
        assert r["states"] > 0 and r["peak_rss_mib"] > 0 and r["total_s"] > 0
        if r["status"] == "realizable":
            assert len(r["controller_sha256"]) == 64 and r["controller_bytes"] > 1000
            assert r["explanation"] is None
        else:
            assert r["controller_sha256"] is None
            assert "prevent 'served'" in r["explanation"]


def test_the_grid_shares_one_placement_graph(reference):
    """N, chef_step and clearance do not shape the robot's graph: one build, one entry."""
    result, directory = reference
    assert len(list((directory / "cache" / "graphs").glob("*.json"))) == 1
    assert len({r["graph_build_s"] for r in result.records}) == 1  # the one build's time


def test_the_results_file_is_the_records_in_grid_order(reference):
    result, directory = reference
    on_disk = JsonLinesStore(directory / "results.jsonl").load()
    assert on_disk == result.records


@pytest.mark.slow
def test_same_inputs_give_the_same_records(client, reference, tmp_path):
    """A second sweep (another store, another cache) matches but for timings and worker.
    (The resume and worker tests below compare their recompiled points the same way.)"""
    first, _ = reference
    again = run_sweep(KITCHEN, AXES, PointOptions(cache_dir=str(tmp_path / "cache")),
                      store=JsonLinesStore(tmp_path / "r.jsonl"), client=client)
    assert stable(again.records) == stable(first.records)
    assert (tmp_path / "r.jsonl").read_text().count("\n") == 12


def test_resume_compiles_only_the_missing_points(client, reference, tmp_path):
    first, _ = reference
    path = tmp_path / "r.jsonl"
    kept = first.records[:4] + first.records[5:10]
    path.write_text("".join(json.dumps(r) + "\n" for r in kept) + '{"point": "N=10,c')  # torn
    result = run_sweep(KITCHEN, AXES, PointOptions(cache_dir=str(tmp_path / "cache")),
                       store=JsonLinesStore(path), client=client, resume=True)
    assert result.computed == 3  # points 4, 10 and 11, compiled again: the same records
    assert stable(result.records) == stable(first.records)
    assert result.records[:4] + result.records[5:10] == kept  # kept, not recompiled


# ---------------------------------------------------------------- workers that die


MARKER_ENV = "TMPC_TEST_SWEEP_MARKER"


def die_once(source_text, source_path, point_id, params, origin, options, shared):
    """A task that, for one point, hangs on its first attempt (so that the test can kill
    its worker) and compiles normally when Dask runs it again."""
    marker = Path(options.cache_dir) / "started"
    if point_id == "N=10,chef_step=2,clearance=1.4" and not marker.exists():
        marker.write_text(str(os.getpid()))
        time.sleep(120)
    return compile_point(source_text, source_path, point_id, params, origin, options, shared)


def die_always(source_text, source_path, point_id, params, origin, options, shared):
    """A task whose one point takes its worker down on every attempt."""
    if point_id == "N=5,chef_step=1,clearance=1.4":
        os._exit(1)
    return compile_point(source_text, source_path, point_id, params, origin, options, shared)


@pytest.fixture
def by_value():
    """Send this module's task functions to the workers by value (they cannot import it)."""
    import cloudpickle

    module = sys.modules[__name__]
    cloudpickle.register_pickle_by_value(module)
    yield
    cloudpickle.unregister_pickle_by_value(module)


def test_a_worker_killed_mid_point_loses_nothing(client, reference, tmp_path, by_value):
    import threading

    first, _ = reference
    killed: list[int] = []

    def kill_when_started() -> None:
        marker = tmp_path / "started"
        deadline = time.monotonic() + 120
        while not marker.exists() or not marker.read_text():
            if time.monotonic() > deadline:
                return
            time.sleep(0.05)
        pid = int(marker.read_text())
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    killer = threading.Thread(target=kill_when_started, daemon=True)
    killer.start()
    axes = (parse_axis("N=10"), parse_axis("chef_step=2"), AXES[2])
    result = run_sweep(KITCHEN, axes, PointOptions(cache_dir=str(tmp_path)),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client, task=die_once)
    killer.join(5)
    assert killed, "the hanging point never started"
    assert stable(result.records) == stable(first.records[9:])  # all 3, the same verdicts
    retried = next(r for r in result.records if r["point"] == "N=10,chef_step=2,clearance=1.4")
    assert f"pid {killed[0]}" not in retried["worker"]


@pytest.mark.slow  # two worker restarts
def test_a_point_that_kills_every_worker_is_reported(client, reference, tmp_path, by_value):
    first, _ = reference
    axes = (parse_axis("N=5"), parse_axis("chef_step=1"), AXES[2])
    result = run_sweep(KITCHEN, axes, PointOptions(cache_dir=str(tmp_path)),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client,
                       task=die_always)
    assert [r["status"] for r in result.records] == ["realizable", "error", "realizable"]
    failed = result.records[1]
    assert failed["point"] == "N=5,chef_step=1,clearance=1.4"
    assert "worker process died" in failed["message"]
    assert stable([result.records[0], result.records[2]]) == stable([first.records[0],
                                                                     first.records[2]])


def test_refine_bisects_between_opposite_verdicts(client, tmp_path):
    """At N = 10 and chef_step 1, clearance 1.4 is realizable and 1.6 unrealizable: two
    bisections close in on the threshold, the interval halving each time."""
    axes = (parse_axis("N=10"), parse_axis("chef_step=1"), parse_axis("clearance=1.4,1.6"))
    result = run_sweep(KITCHEN, axes, PointOptions(cache_dir=str(tmp_path)),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client,
                       refine_rounds=2)
    values = [r["params"]["clearance"] for r in result.records]
    statuses = [r["status"] for r in result.records]
    assert values[:2] == ["1.4", "1.6"] and statuses[:2] == ["realizable", "unrealizable"]
    assert all(r["origin"] == "refine" for r in result.refined)
    refined = {r["params"]["clearance"]: r["status"] for r in result.refined}
    # checked with tmpc: 1.5 realizable, then (1.5, 1.6) halved: 1.55 unrealizable
    assert refined == {"1.5": "realizable", "1.55": "unrealizable"}
    assert [r["point"] for r in result.records] == [
        "N=10,chef_step=1,clearance=1.4", "N=10,chef_step=1,clearance=1.6",
        "N=10,chef_step=1,clearance=1.5", "N=10,chef_step=1,clearance=1.55"]


def test_tmpc_sweep_runs_on_a_named_scheduler(client, reference, tmp_path, tmpc):
    """`--scheduler ADDRESS`: the command line on this fixture's running cluster."""
    first, _ = reference
    out = tmp_path / "r.json"
    done = tmpc("sweep", str(SPECS / "kitchen.tmp"), "-D", "N=5", "-D", "chef_step=2",
                "-D", "clearance=1.2", "--scheduler", client.scheduler.address, "-o", str(out),
                "--cache-dir", str(tmp_path / "cache"), "--quiet", timeout=600)
    assert done.returncode == 0, done.stderr
    records = json.loads(out.read_text())
    assert stable(records) == stable([first.records[3]])
    assert len(client.scheduler_info()["workers"]) >= 1  # the cluster outlives the sweep


def test_a_point_whose_spec_does_not_check_is_a_record_not_the_end(client, reference, tmp_path):
    first, _ = reference
    axes = (parse_axis("N=0,5"), parse_axis("chef_step=2"), parse_axis("clearance=1.2"))
    result = run_sweep(KITCHEN, axes, PointOptions(cache_dir=str(tmp_path)),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client)
    bad, good = result.records
    assert bad["status"] == "spec_error" and bad["point"] == "N=0,chef_step=2,clearance=1.2"
    assert bad["message"].startswith("24:57: E") and "cell count must be at least 1" in bad["message"]
    assert stable([good]) == stable([first.records[3]])


def test_a_point_past_its_time_limit_is_a_limit_record(client, tmp_path):
    """--timeout is each point's whole compile (tmpdsl.limits, as `tmpc SPEC --timeout`):
    0 s stops every point at its first checkpoint, a verdict like any other."""
    axes = (parse_axis("N=10"), parse_axis("chef_step=1"), parse_axis("clearance=1.2,1.4"))
    result = run_sweep(KITCHEN, axes, PointOptions(cache_dir=str(tmp_path), timeout=0.0),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client)
    assert [r["status"] for r in result.records] == ["limit", "limit"]
    for r in result.records:  # the stage that noticed says so in its own words
        assert re.search(r"time limit|deadline", r["message"]) and r["timeout"] == 0.0


# ---------------------------------------------------------------- a point stuck in native code


def stuck_in_native_check(source_text, source_path, point_id, params, origin, options, shared):
    """A task whose one point blocks in C (libc's sleep, holding the interpreter lock) at
    the check stage; the other points compile as usual on the same workers."""
    import ctypes

    import tmpdsl.driver

    if point_id != "N=5,chef_step=1,clearance=1.4":
        return compile_point(source_text, source_path, point_id, params, origin, options, shared)
    real = tmpdsl.driver.check_source
    tmpdsl.driver.check_source = lambda *_, **__: ctypes.PyDLL(None).sleep(600)
    try:
        return compile_point(source_text, source_path, point_id, params, origin, options, shared)
    finally:
        tmpdsl.driver.check_source = real


@pytest.mark.slow  # the stuck point waits for its 30 s timeout
def test_a_point_stuck_in_native_code_ends_at_its_timeout(client, reference, tmp_path, by_value):
    first, _ = reference
    workers = set(client.scheduler_info()["workers"])
    axes = (parse_axis("N=5"), parse_axis("chef_step=1"), AXES[2])
    start = time.monotonic()
    result = run_sweep(KITCHEN, axes, PointOptions(cache_dir=str(tmp_path), timeout=30.0),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client,
                       task=stuck_in_native_check)
    assert time.monotonic() - start < 30 * 1.1 + 1 + 30  # the hard stop, plus the others
    assert [r["status"] for r in result.records] == ["realizable", "limit", "realizable"]
    stuck = result.records[1]
    assert "reached while checking the spec (stuck in native code" in stuck["message"]
    assert stuck["total_s"] < 30 * 1.1 + 1 + 1
    assert set(client.scheduler_info()["workers"]) == workers  # no worker was lost
    assert [r["worker"].split()[0] in workers for r in result.records] == [True] * 3
    assert stable([result.records[0], result.records[2]]) == stable(
        [{**r, "timeout": 30.0} for r in (first.records[0], first.records[2])])


# ---------------------------------------------------------------- GR(1) specs


@pytest.mark.slow  # two GR(1) compiles of about 10 s each
def test_a_sweep_of_patrol_records_its_memory_modes(client, tmp_path):
    """specs/patrol.tmp (two recurrence goals): at N = 5 a chef of one cell a round leaves a
    patrol between the sink and the dock, one of two cells does not (both checked with
    `tmpc specs/patrol.tmp -D N=5 -D chef_step=...`, exit 0 / 3)."""
    patrol = Source.from_file(SPECS / "patrol.tmp")
    axes = (parse_axis("N=5"), parse_axis("chef_step=1,2"))
    result = run_sweep(patrol, axes, PointOptions(cache_dir=str(tmp_path)),
                       store=JsonLinesStore(tmp_path / "r.jsonl"), client=client)
    won, lost = result.records
    assert (won["status"], lost["status"]) == ("realizable", "unrealizable")
    for r in result.records:  # auto: exact below 20,000 states, else symbolic
        assert r["decided_by"] == ("exact" if r["states"] < 20_000 else "symbolic")
    assert won["memory_modes"] >= 2 and won["controller_bytes"] > 1000
    assert len(won["controller_sha256"]) == 64 and won["explanation"] is None
    assert lost["memory_modes"] is None and lost["controller_sha256"] is None
    assert lost["explanation"].startswith("the environment wins from the initial state at=dock")
