"""`tmpc sweep`: its arguments, progress display and summary (the CLI layer of the sweep).

tmpdsl/cli.py dispatches `tmpc sweep ...` here. Exit status: 0 when every point has a
verdict (realizable, unrealizable, limit, or a spec error at that point); 1 when the spec
cannot be read or none of the first points checks; 2 a bad command line; 70 when some
points ended in an error record (the results still list every point); 130 interrupted
(finished points are kept: run again with --resume).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from typing_extensions import Self

from tmpdsl.sweep.params import Axis, SweepUsageError, merge_axes, parse_axis
from tmpdsl.sweep.point import STATUSES
from tmpdsl.sweep.store import Record

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from tmpdsl.source import Diagnostic, Source

    PrintDiagnostics = Callable[[Sequence[Diagnostic], Source], None]

EXIT_OK, EXIT_SPEC_ERROR, EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 70, 130
CHECKED_BEFORE_START = 20


# ---------------------------------------------------------------- progress


class ProgressDisplay:
    """A rich progress bar on a terminal (done, running, failed, ETA); one line per point
    otherwise, so logs of a long sweep show what finished."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = enabled and sys.stderr.isatty()
        self.done = self.failed = self.points = 0
        self._progress: Any = None  # rich.progress.Progress, imported only on a terminal
        self._task: Any = None

    def __enter__(self) -> Self:
        if self.tty:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[running]} running, {task.fields[failed]} failed"),
                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                console=Console(stderr=True), transient=False)
            self._progress.start()
            self._task = self._progress.add_task("sweep", total=None, running=0, failed=0)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()

    def total(self, points: int, done: int) -> None:
        self.points, self.done = points, done
        if self._progress is not None:
            self._progress.update(self._task, total=points, completed=done)

    def running(self, count: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, running=count)

    def finished(self, record: Record) -> None:
        self.done += 1
        if record.get("status") == "error":
            self.failed += 1
        if self._progress is not None:
            self._progress.update(self._task, completed=self.done, failed=self.failed)
            if record.get("status") == "error":
                self._progress.console.print(f"[red]{record['point']}: error:[/red] "
                                             f"{record.get('message')}", markup=True,
                                             highlight=False)
        elif self.enabled:
            print(f"[{self.done}/{self.points}] {describe(record)}", file=sys.stderr, flush=True)


def describe(record: Record) -> str:
    status = record.get("status")
    by = f" by {record['decided_by']}" if record.get("decided_by") else ""
    seconds = f" ({record['total_s']:.2f}s)" if isinstance(record.get("total_s"), float) else ""
    detail = ""
    if status in ("limit", "error", "spec_error") and record.get("message"):
        detail = f": {record['message']}"
    elif status == "unrealizable" and record.get("explanation"):
        detail = f": {record['explanation']}"
    return f"{record['point']}: {status}{by}{seconds}{detail}"


# ---------------------------------------------------------------- the command


def _axes(defines: list[str]) -> tuple[Axis, ...]:
    return merge_axes([parse_axis(text) for text in defines])


def _check_some_point(source: Source, axes: tuple[Axis, ...],
                      print_diagnostics: PrintDiagnostics) -> int | None:
    """If none of the first points checks (a -D naming no param, a broken spec), print the
    first point's diagnostics and return the exit status; None when one checks (points that
    do not check become spec_error records)."""
    from tmpdsl.driver import check_source
    from tmpdsl.sweep.params import grid

    first = None
    for point in grid(axes)[:CHECKED_BEFORE_START]:
        checked = check_source(source, list(point.params))
        if checked.model is not None:
            return None
        first = first or checked
    assert first is not None
    print_diagnostics(first.diagnostics, source)
    print(f"{source.path}: error: the spec does not check at the sweep's first points",
          file=sys.stderr)
    return EXIT_SPEC_ERROR


def cmd_sweep(args: argparse.Namespace, read_source: Callable[[str], Source | None],
              print_diagnostics: PrintDiagnostics) -> int:
    """`tmpc sweep`; tmpdsl.cli hands in its spec reader and diagnostic printer (so that this
    module, which cli imports, never imports cli)."""
    from tmpdsl.sweep.point import PointOptions
    from tmpdsl.sweep.run import ClusterOptions, run_sweep
    from tmpdsl.sweep.store import open_store

    try:
        axes = _axes(args.define)
        if not axes:
            raise SweepUsageError("nothing to sweep: give the params' values with "
                                  "-D NAME=VALUES (e.g. -D N=10,20,40)")
        if args.workers is not None and args.workers < 1:
            raise SweepUsageError("--workers must be at least 1")
        if args.refine < 0:
            raise SweepUsageError("--refine must be at least 0")
        if args.resume and args.output in (None, "-"):
            raise SweepUsageError("--resume needs -o FILE (the results to resume)")
        swept = [a for a in axes if a.swept]
        if args.plot:
            from tmpdsl.sweep.plot import check_plot_request

            check_plot_request(args.plot, swept)
        store = open_store(args.output, [a.name for a in axes])
    except SweepUsageError as e:
        print(f"tmpc sweep: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    failed = _check_some_point(source, axes, print_diagnostics)
    if failed is not None:
        return failed
    options = PointOptions(engine=args.engine, timeout=args.timeout, memory=args.memory,
                           generalize=not args.no_generalize, cache_dir=args.cache_dir,
                           use_cache=not args.no_cache)
    cluster = ClusterOptions(scheduler=args.scheduler, workers=args.workers,
                             memory_limit=args.memory_limit)
    started = time.monotonic()
    try:
        with ProgressDisplay(not args.quiet) as display:
            result = run_sweep(source, axes, options, store=store, cluster=cluster,
                               resume=args.resume, output_name=args.output or "",
                               refine_rounds=args.refine,
                               emit_dir=Path(args.emit) if args.emit else None,
                               progress=display)
    except SweepUsageError as e:
        print(f"tmpc sweep: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:  # during the cluster's start or stop
        print("tmpc sweep: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    seconds = time.monotonic() - started
    if not args.quiet:
        counts = ", ".join(f"{result.count(s)} {s}" for s in STATUSES if result.count(s))
        print(f"{args.spec}: {len(result.records)} points ({counts}); {result.computed} "
              f"compiled in {seconds:.1f}s" + (f", {len(result.refined)} from --refine"
                                               if result.refined else ""), file=sys.stderr)
    if args.plot and result.records:
        from tmpdsl.sweep.plot import plot_sweep

        try:
            plot_sweep(result.records, axes, args.plot, title=Path(args.spec).name)
        except OSError as e:
            print(f"{args.plot}: error: cannot write: {e.strerror}", file=sys.stderr)
            return EXIT_SPEC_ERROR
    if result.interrupted:
        where = f"; resume with --resume -o {args.output}" if args.output not in (None, "-") else ""
        print(f"tmpc sweep: interrupted: {len(result.records)} points kept{where}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_INTERNAL if result.count("error") else EXIT_OK
