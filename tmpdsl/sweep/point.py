"""One point of a sweep, on a worker: (spec text, overrides, options) -> a result record.

The record is a flat dict of JSON values (see `FIELDS`); it never raises: a fault in the
compiler becomes a record with status "error". The placement graph arrives from the sweep's
one build per geometry (`build_graph`) and is written into the worker's own disk cache
before the compile, so `compile_spec` reads it there instead of building it again. The
compile itself runs in a child process of the worker (`tmpdsl.sweep.isolate`), so that a
point ends within its --timeout and --memory whatever a stage does.

Peak memory is the point's process's peak resident set size during the point: on Linux the
kernel's high-water mark (VmHWM), reset before the point through /proc/self/clear_refs;
elsewhere the largest RSS psutil sees, sampled every 10 ms. Either includes the worker's
own baseline (~100-200 MiB for Python, Dask, Z3 and OMPL): compare points, not programs.
"""

from __future__ import annotations

import hashlib
import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from typing_extensions import Self

if TYPE_CHECKING:
    from tmpdsl.driver import CompileResult
    from tmpdsl.motion.graph import PlacementGraph

# Every record has these keys, in this order (CSV columns and JSON key order).
FIELDS = (
    "point", "params", "origin", "status", "decided_by", "states", "controller_bytes",
    "controller_sha256", "memory_modes", "explanation", "message", "check_s", "graph_s", "lower_s", "synth_s",
    "emit_s", "total_s", "graph_build_s", "peak_rss_mib", "memory_method", "worker",
    "spec_sha256", "engine", "timeout",
)
# Fields that differ between two runs of the same sweep (the rest must not).
VOLATILE_FIELDS = frozenset({"check_s", "graph_s", "lower_s", "synth_s", "emit_s", "total_s",
                             "graph_build_s", "peak_rss_mib", "memory_method", "worker"})
# Statuses: compile_spec's verdicts, plus "error" for a point the sweep could not compile.
STATUSES = ("realizable", "unrealizable", "limit", "spec_error", "error")


@dataclass(frozen=True)
class PointOptions:
    """What every point is compiled with (the sweep's `tmpc SPEC` options)."""

    engine: str = "auto"
    timeout: float | None = None  # seconds for the whole compile of one point, every stage
    memory: int | None = None  # bytes: the point's budget for `tmpdsl.limits.need`
    generalize: bool = True
    cache_dir: str | None = None
    use_cache: bool = True
    keep_controller: bool = False  # return the controller text (for --emit)


def spec_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def base_record(point_id: str, params: dict[str, str], origin: str, source_text: str,
                options: PointOptions) -> dict[str, object]:
    record: dict[str, object] = dict.fromkeys(FIELDS)
    record.update(point=point_id, params=params, origin=origin,
                  spec_sha256=spec_sha256(source_text), engine=options.engine,
                  timeout=options.timeout)
    return record


def error_record(point_id: str, params: dict[str, str], origin: str, source_text: str,
                 options: PointOptions, message: str) -> dict[str, object]:
    record = base_record(point_id, params, origin, source_text, options)
    record.update(status="error", message=message)
    return record


# ---------------------------------------------------------------- memory


class PeakMemory:
    """The process's peak RSS over a `with` block, in MiB (see the module docstring)."""

    SAMPLE_S = 0.01

    def __init__(self) -> None:
        self.method = ""
        self.peak_mib: float | None = None
        self._stop = threading.Event()
        self._sampler: threading.Thread | None = None
        self._samples: list[int] = []

    def __enter__(self) -> Self:
        try:
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")  # 5: reset the peak RSS to the current RSS (Linux >= 4.0)
            self.method = "VmHWM"
            return self
        except OSError:
            pass
        try:
            import psutil
        except ImportError:
            return self
        process = psutil.Process()
        self.method = "psutil-sampled"

        def sample() -> None:
            while True:
                self._samples.append(process.memory_info().rss)
                if self._stop.wait(self.SAMPLE_S):
                    return

        self._sampler = threading.Thread(target=sample, daemon=True)
        self._sampler.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.method == "VmHWM":
            with open("/proc/self/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        self.peak_mib = round(int(line.split()[1]) / 1024, 1)
        elif self._sampler is not None:
            self._stop.set()
            self._sampler.join()
            self.peak_mib = round(max(self._samples) / 2**20, 1)


# ---------------------------------------------------------------- the worker's tasks


def _where(e: BaseException) -> str:
    tb = e.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return f" at {Path(tb.tb_frame.f_code.co_filename).name}:{tb.tb_lineno}" if tb else ""


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return f"{get_worker().address} pid {os.getpid()}"
    except (ImportError, ValueError):  # not on a Dask worker (a test calling us directly)
        return f"pid {os.getpid()}"


def build_graph(source_text: str, source_path: str, overrides: tuple[tuple[str, str], ...],
                options: PointOptions) -> tuple[PlacementGraph | None, float]:
    """The placement graph of one geometry (through the worker's disk cache) and the seconds
    it took; None when the point's spec does not check or the graph cannot be built within
    the sweep's per-point budget (the points' own compiles then report why). The build runs
    in a child process like a point's compile (`sweep.isolate`), so one stuck in native code
    is stopped; the child leaves the graph in the cache, where this process reads it."""
    from tmpdsl import limits
    from tmpdsl.driver import check_source
    from tmpdsl.motion import cache
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import CompileError, Source
    from tmpdsl.sweep.isolate import run_in_child

    start = time.monotonic()
    checked = check_source(Source(source_text, source_path), list(overrides))
    spec = checked.model
    if spec is None:
        return None, time.monotonic() - start
    try:
        key = cache.graph_key(spec)
    except cache.CacheKeyError:
        return None, time.monotonic() - start
    directory = Path(options.cache_dir) if options.cache_dir else cache.default_cache_dir()

    def build() -> dict[str, object]:
        try:
            build_placement_graph(spec, cache_dir=directory, use_cache=True)
        except CompileError:
            return {"built": False}
        return {"built": True}

    outcome = run_in_child(build, limits.Budget.start(options.timeout, options.memory))
    built = outcome.result is not None and outcome.result.get("built") is True
    return (cache.load(directory, key) if built else None), time.monotonic() - start


def _install_graph(graph: PlacementGraph, key: str, options: PointOptions) -> None:
    """Put a graph built elsewhere into this machine's cache, unless an intact entry is
    already there (the cache's own writes are atomic, so racing workers are harmless)."""
    from tmpdsl.motion import cache

    directory = Path(options.cache_dir) if options.cache_dir else cache.default_cache_dir()
    if cache.load(directory, key) is None:
        cache.store(directory, key, graph)


def compile_point(source_text: str, source_path: str, point_id: str, params: dict[str, str],
                  origin: str, options: PointOptions,
                  shared_graph: tuple[str, PlacementGraph | None, float] | None = None,
                  ) -> dict[str, object]:
    """Compile one point and describe the outcome as a record (never raises). The compile
    runs in a child process under the point's budget with a hard stop (`sweep.isolate`): a
    point past its --timeout or --memory is a "limit" record naming the stage, however it
    was stuck, and the worker goes on with its other points."""
    from tmpdsl import limits
    from tmpdsl.sweep.isolate import run_in_child

    preload()
    record = base_record(point_id, params, origin, source_text, options)
    record["worker"] = _worker_name()
    try:
        if shared_graph is not None:
            key, graph, build_s = shared_graph
            record["graph_build_s"] = round(build_s, 4)
            if graph is not None and options.use_cache:
                _install_graph(graph, key, options)
    except Exception as e:  # noqa: BLE001 - a cache fault is this point's report
        record.update(status="error",
                      message=f"internal error: {type(e).__name__}: {e}{_where(e)}")
        return record
    # The point's own budget, as `tmpc SPEC --timeout/--memory` has for the command: the
    # stages' checkpoints see it, and the child's watchdog and the parent enforce it.
    budget = limits.Budget.start(options.timeout, options.memory)
    outcome = run_in_child(lambda: compile_fields(source_text, source_path, params, options),
                           budget)
    if outcome.result is not None:
        record.update(outcome.result)
    elif outcome.limit is not None:
        record.update(status="limit", message=outcome.limit, total_s=round(outcome.seconds, 4))
    else:
        record.update(status="error", message=outcome.problem)
    return record


# What a compile imports on its way (compile_spec and synthesize import lazily): imported by
# the worker before its first fork, so that no point's budget pays for them.
PRELOAD = ("tmpdsl.driver", "tmpdsl.emit.controller", "tmpdsl.game.lower", "tmpdsl.game.vacuity",
           "tmpdsl.motion.roadmap", "tmpdsl.synth", "tmpdsl.synth.exact", "tmpdsl.synth.ranked",
           "tmpdsl.synth.cegis", "tmpdsl.synth.symbolic", "tmpdsl.synth.exact.gr1",
           "tmpdsl.synth.exact.gr1_policy", "tmpdsl.synth.symbolic.gr1",
           "tmpdsl.synth.symbolic.gr1_trees")


def preload() -> None:
    import importlib

    for name in PRELOAD:
        if name not in sys.modules:
            importlib.import_module(name)


def compile_fields(source_text: str, source_path: str, params: dict[str, str],
                   options: PointOptions) -> dict[str, object]:
    """The compile of one point under the running budget (in `compile_point`'s child): the
    record's verdict, size, time and memory fields."""
    from tmpdsl import limits
    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.source import Source

    fields: dict[str, object] = {}
    memory = PeakMemory()
    compile_options = CompileOptions(
        overrides=tuple(params.items()), engine=options.engine, generalize=options.generalize,
        timeout=options.timeout, cache_dir=options.cache_dir, use_cache=options.use_cache)
    start = time.monotonic()
    try:
        with memory:
            result = compile_spec(Source(source_text, source_path), compile_options)
    except limits.LimitExceeded as e:  # a stage stopped at the point's limit: its verdict
        fields.update(status="limit", message=str(e), total_s=round(time.monotonic() - start, 4),
                      peak_rss_mib=memory.peak_mib, memory_method=memory.method or None)
        return fields
    except MemoryError:  # the point's memory cap (RLIMIT_DATA) was reached
        fields.update(status="limit", total_s=round(time.monotonic() - start, 4),
                      message="out of memory: the point's memory budget (--memory) ran out "
                              f"while {limits.current_stage() or 'starting'}")
        return fields
    except Exception as e:  # noqa: BLE001 - a compiler fault is this point's report, not the sweep's end
        fields.update(status="error",
                      message=f"internal error: {type(e).__name__}: {e}{_where(e)}")
        return fields
    fields.update(total_s=round(time.monotonic() - start, 4), peak_rss_mib=memory.peak_mib,
                  memory_method=memory.method or None)
    describe_result(fields, result, options)
    return fields


def describe_result(record: dict[str, object], result: CompileResult,
                    options: PointOptions) -> None:
    """Fill a record's verdict fields from a compile's result."""
    from tmpdsl.synth.policy import MemoryPolicy

    record["status"] = result.status
    record["decided_by"] = result.decided_by
    for stage, seconds in result.timings:
        if f"{stage}_s" in FIELDS:
            record[f"{stage}_s"] = round(seconds, 4)
    states = result.stats.get("states")
    record["states"] = int(states) if isinstance(states, int) else None
    if isinstance(result.policy, MemoryPolicy):  # a GR(1) spec: one decide tree per mode
        record["memory_modes"] = len(result.policy.modes)
    if result.controller is not None:
        data = result.controller.encode("utf-8")
        record["controller_bytes"] = len(data)
        record["controller_sha256"] = hashlib.sha256(data).hexdigest()
        if options.keep_controller:
            record["controller"] = result.controller
    if result.explanation:
        record["explanation"] = result.explanation[0]
    if result.status == "spec_error":
        errors = [d for d in result.diagnostics if d.severity == "error"]
        if errors:
            d = errors[0]
            where = f"{d.span.line}:{d.span.col}: " if d.span.line > 0 else ""
            record["message"] = f"{where}{d.code}: {d.message}"
    elif result.message:
        record["message"] = result.message
