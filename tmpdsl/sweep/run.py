"""Run a sweep on Dask: points -> records, streamed to a store as they finish.

`run_sweep(source, axes, options, ...)` is the Python API behind `tmpc sweep`. It connects
to a scheduler (or starts a `LocalCluster` of single-threaded worker processes), builds each
distinct placement graph once (one task per graph-cache key; the points of that geometry
take the graph as an input and put it in their worker's cache), compiles every point not
already in the store, and returns the records in point order. With `refine=K` it then
bisects K times between neighbouring grid points whose verdicts differ (realizable against
unrealizable). A point whose worker dies is retried by Dask on another worker; one that
keeps killing workers, or fails in any other way, becomes an "error" record. Dask is
imported here only, so commands other than `tmpc sweep` never load it.
"""

from __future__ import annotations

import itertools
import os
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from decimal import Decimal
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from tmpdsl.sweep.params import Axis, Point, SweepUsageError, grid, midpoint
from tmpdsl.sweep.point import PointOptions, compile_point, error_record, spec_sha256
from tmpdsl.sweep.store import Record, Store, replace_atomically

if TYPE_CHECKING:
    from distributed import Client, Future

    from tmpdsl.motion.graph import PlacementGraph
    from tmpdsl.source import Source

    GraphBuild = tuple[PlacementGraph | None, float]  # what sweep.point.build_graph returns

Task = Callable[..., Record]  # compile_point's signature; a custom task must be picklable
VERDICTS = ("realizable", "unrealizable")


class Progress(Protocol):
    """What a display learns while a sweep runs (all calls from the calling thread)."""

    def total(self, points: int, done: int) -> None: ...
    def running(self, count: int) -> None: ...
    def finished(self, record: Record) -> None: ...


class _NoProgress:
    def total(self, points: int, done: int) -> None:
        pass

    def running(self, count: int) -> None:
        pass

    def finished(self, record: Record) -> None:
        pass


@dataclass(frozen=True)
class ClusterOptions:
    """Where points run: an existing scheduler, or a LocalCluster of `workers` processes."""

    scheduler: str | None = None
    workers: int | None = None  # None: one per core
    memory_limit: str | None = None  # per LocalCluster worker, e.g. "2GiB"; None: Dask's
    connect_timeout: float = 10.0


@dataclass
class SweepResult:
    records: list[Record]  # grid points in grid order, then refined points by value
    interrupted: bool = False
    computed: int = 0  # points compiled by this run (the rest came from the store)
    refined: list[Record] = field(default_factory=list)

    def count(self, status: str) -> int:
        return sum(1 for r in self.records if r.get("status") == status)


def controller_file(directory: Path, point_id: str) -> Path:
    """`--emit DIR`: DIR/N=6,safe=0.8.py (names and ASCII numbers only: safe on every OS)."""
    return directory / f"{point_id}.py"


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Start worker processes ignoring SIGINT: a Ctrl-C in the terminal reaches the whole
    process group, and the sweep (not each worker) decides how to stop."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def usable_cores() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


@contextmanager
def connect(cluster: ClusterOptions) -> Iterator[Client]:
    """A Dask client for the sweep, closed (with its LocalCluster) on the way out."""
    import logging

    from distributed import Client, LocalCluster

    if cluster.scheduler:
        try:
            client = Client(cluster.scheduler, timeout=cluster.connect_timeout)
        except (OSError, TimeoutError) as e:
            raise SweepUsageError(f"--scheduler {cluster.scheduler}: cannot connect "
                                  f"({type(e).__name__}: {e})") from None
        try:
            yield client
        finally:
            client.close()
        return
    workers = cluster.workers or usable_cores()
    extra: dict[str, Any] = {}
    if cluster.memory_limit is not None:
        extra["memory_limit"] = cluster.memory_limit
    with _sigint_ignored():
        # ":0": the scheduler's HTTP server on a free port (None would still try 8787)
        local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                             dashboard_address=":0", silence_logs=logging.CRITICAL, **extra)
        client = Client(local)
    try:
        yield client
    finally:
        client.close()
        local.close()


def _run_point(task: Task, source_text: str, source_path: str, point_id: str,
               params: dict[str, str], origin: str, options: PointOptions, graph_key: str | None,
               built: tuple[Any, float] | None) -> Record:
    """The task Dask runs: `built` is the graph task's result, resolved by Dask."""
    shared = None if graph_key is None or built is None else (graph_key, built[0], built[1])
    return task(source_text, source_path, point_id, params, origin, options, shared)


def graph_key_of(source: Source, params: dict[str, str]) -> str | None:
    """The placement-graph cache key of a point, or None if its spec does not check (the
    point's compile reports why) or the key cannot be computed."""
    from tmpdsl.driver import check_source
    from tmpdsl.motion import cache

    checked = check_source(source, list(params.items()))
    if checked.model is None:
        return None
    try:
        return cache.graph_key(checked.model)
    except cache.CacheKeyError:
        return None


class _Runner:
    """Submits points, gathers records into the store, keeps what is known."""

    POLL_S = 0.25

    def __init__(self, client: Client, source: Source, options: PointOptions, store: Store,
                 known: dict[str, Record], progress: Progress, task: Task,
                 emit_dir: Path | None):
        self.client = client
        self.source = source
        self.options = options
        self.store = store
        self.known = known
        self.progress = progress
        self.task = task
        self.emit_dir = emit_dir
        self.graphs: dict[str, Future[GraphBuild]] = {}  # graph-cache key -> the one build of it
        self.computed = 0

    def _graph_future(self, point: Point) -> tuple[str | None, Future[GraphBuild] | None]:
        if not self.options.use_cache:
            return None, None
        # The key needs the checked model: ~10-50 ms a point, here on the client, while the
        # workers already compile the points submitted before it.
        key = graph_key_of(self.source, dict(point.params))
        if key is None:
            return None, None
        if key not in self.graphs:
            from tmpdsl.sweep.point import build_graph

            self.graphs[key] = self.client.submit(
                build_graph, self.source.text, self.source.path, point.params, self.options,
                key=f"tmpc-graph-{key[:16]}", pure=False, priority=10)
        return key, self.graphs[key]

    def _record(self, record: Record) -> None:
        controller = record.pop("controller", None)
        if self.emit_dir is not None and isinstance(controller, str):
            path = controller_file(self.emit_dir, str(record["point"]))
            replace_atomically(path, controller.encode("utf-8"))
        self.known[str(record["point"])] = record
        self.store.add(record)
        self.computed += 1
        self.progress.finished(record)

    def run(self, points: list[Point], origin: str) -> None:
        """Compile the points not known yet; returns when all have records. Raises
        KeyboardInterrupt through, after cancelling what was still to run."""
        from distributed import TimeoutError as DaskTimeout
        from distributed import wait

        futures: dict[Future[Record], Point] = {}
        submitted: set[str] = set()
        try:
            for point in points:
                if point.id in self.known or point.id in submitted:
                    continue
                submitted.add(point.id)
                key, graph = self._graph_future(point)
                future = self.client.submit(
                    _run_point, self.task, self.source.text, self.source.path, point.id,
                    dict(point.params), origin, self.options, key, graph,
                    key=f"tmpc-point-{point.id}-{len(self.known)}-{time.monotonic_ns()}",
                    pure=False)
                futures[future] = point
            pending = set(futures)
            while pending:
                try:
                    done, pending = wait(list(pending), timeout=self.POLL_S,
                                         return_when="FIRST_COMPLETED")
                except DaskTimeout:
                    done = set()
                for future in sorted(done, key=lambda f: futures[f].id):
                    self._record(self._outcome(future, futures[future], origin))
                pending = set(pending)
                self.progress.running(self._running(pending))
        except BaseException:
            self.client.cancel(list(futures), force=True)
            raise

    def _outcome(self, future: Future[Record], point: Point, origin: str) -> Record:
        from distributed import KilledWorker

        params = dict(point.params)
        try:
            record = future.result()
        except KilledWorker:
            return error_record(point.id, params, origin, self.source.text, self.options,
                                "the worker process died while compiling this point, on "
                                "every retry (out of memory? see --memory-limit)")
        except Exception as e:  # noqa: BLE001 - e.g. a worker without tmpc: this point's report
            return error_record(point.id, params, origin, self.source.text, self.options,
                                f"{type(e).__name__}: {e}")
        assert isinstance(record, dict)
        return record

    def _running(self, pending: set[Future[Record]]) -> int:
        try:
            processing = self.client.processing()
        except OSError:
            return 0
        keys = {f.key for f in pending}
        return sum(1 for tasks in processing.values() for k in tasks if k in keys)


# ---------------------------------------------------------------- resume and order


def _matches(record: Record, source: Source, options: PointOptions) -> bool:
    return (record.get("spec_sha256") == spec_sha256(source.text)
            and record.get("engine") == options.engine
            and record.get("timeout") == options.timeout)


def resumable(records: list[Record], source: Source, options: PointOptions,
              output: str) -> dict[str, Record]:
    """The earlier run's records worth keeping: all but errors (which are tried again).
    Records of another spec text or other options make the file unusable for this sweep."""
    foreign = [r for r in records if not _matches(r, source, options)]
    if foreign:
        raise SweepUsageError(
            f"--resume: {output} holds results of another spec text or other options "
            f"(point {foreign[0].get('point')}: engine {foreign[0].get('engine')}, timeout "
            f"{foreign[0].get('timeout')}); write to another file or remove it")
    return {str(r["point"]): r for r in records if r.get("status") != "error"}


def _value_key(record: Record) -> tuple[Decimal, ...]:
    params = record.get("params") or {}
    assert isinstance(params, dict)
    return tuple(Decimal(str(v)) for v in params.values())


def ordered(records: dict[str, Record], points: list[Point]) -> list[Record]:
    """Grid points in grid order, then the rest (refined points) by their values."""
    in_grid = {p.id for p in points}
    first = [records[p.id] for p in points if p.id in records]
    rest = sorted((r for k, r in records.items() if k not in in_grid),
                  key=lambda r: (_value_key(r), str(r["point"])))
    return first + rest


# ---------------------------------------------------------------- refinement


def boundaries(axes: tuple[Axis, ...], records: dict[str, Record]
               ) -> list[tuple[str, Point, Point]]:
    """Neighbouring grid points (along one axis, by value) with opposite verdicts."""
    found = []
    for axis in axes:
        if not axis.swept:
            continue
        values = sorted(axis.values, key=Decimal)
        others = tuple(a for a in axes if a.name != axis.name)
        for rest in grid(others) if others else [Point(())]:
            base = dict(rest.params)
            for low, high in itertools.pairwise(values):
                a = Point(tuple((x.name, low if x.name == axis.name else base[x.name])
                                for x in axes))
                b = a.with_value(axis.name, high)
                sa = records.get(a.id, {}).get("status")
                sb = records.get(b.id, {}).get("status")
                if sa in VERDICTS and sb in VERDICTS and sa != sb:
                    found.append((axis.name, a, b))
    return found


def refine(runner: _Runner, axes: tuple[Axis, ...], rounds: int) -> None:
    """Bisect every boundary `rounds` times, all boundaries of a round in parallel."""
    integral = {a.name: a.integral for a in axes}
    active = boundaries(axes, runner.known)
    for _ in range(rounds):
        mids: list[tuple[str, Point, Point, Point]] = []
        for name, a, b in active:
            mid = midpoint(a.value(name), b.value(name), integral[name])
            if mid is not None:
                mids.append((name, a, b, a.with_value(name, mid)))
        if not mids:
            return
        runner.progress.total(len(runner.known) + len({m.id for *_, m in mids
                                                      if m.id not in runner.known}),
                              len(runner.known))
        runner.run([m for *_, m in mids], "refine")
        active = []
        for name, a, b, m in mids:
            status = runner.known[m.id].get("status")
            if status == runner.known[a.id].get("status"):
                active.append((name, m, b))
            elif status == runner.known[b.id].get("status"):
                active.append((name, a, m))
            # a limit or an error between the two: the boundary is not a single line here


# ---------------------------------------------------------------- the API


def run_sweep(source: Source, axes: tuple[Axis, ...], options: PointOptions | None = None, *,
              store: Store, cluster: ClusterOptions | None = None, resume: bool = False,
              output_name: str = "", refine_rounds: int = 0, emit_dir: Path | None = None,
              progress: Progress | None = None, task: Task = compile_point,
              client: Client | None = None) -> SweepResult:
    """Compile every point of `axes` (see the module docstring). `client` reuses a Dask
    client (its cluster is left running); otherwise `cluster` says what to connect to. On
    Ctrl-C the store keeps every finished point and the result says `interrupted`."""
    opts = options or PointOptions()
    if emit_dir is not None:
        opts = replace(opts, keep_controller=True)
    points = grid(axes)
    known = resumable(store.load(), source, opts, output_name) if resume else {}
    shown = progress or _NoProgress()
    interrupted = False

    def work(c: Client) -> _Runner:
        # Only once connected: a scheduler that cannot be reached leaves the file alone.
        store.begin(ordered(known, points))
        shown.total(len(points), sum(1 for p in points if p.id in known))
        runner = _Runner(c, source, opts, store, known, shown, task, emit_dir)
        try:
            runner.run(points, "grid")
            if refine_rounds > 0:
                refine(runner, axes, refine_rounds)
        except KeyboardInterrupt:
            nonlocal interrupted
            interrupted = True
        return runner

    runner: _Runner | None = None
    try:
        if client is not None:
            runner = work(client)
        else:
            with connect(cluster or ClusterOptions()) as own:
                runner = work(own)
    finally:
        final = ordered(known, points)
        if runner is not None or known:
            store.finish(final)
    grid_ids = {p.id for p in points}
    assert runner is not None
    return SweepResult(final, interrupted, runner.computed,
                       [r for r in final if r["point"] not in grid_ids])
