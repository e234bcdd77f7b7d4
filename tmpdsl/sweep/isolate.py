"""Run one point's work in a forked child of the worker, so that it ends on time whatever it does.

A Dask worker runs the point's compile in one of its threads, where nothing can stop code
stuck in native code (a solver, a collision check, a C loop holding the interpreter lock):
the point would never end and its worker would be lost to the sweep. So the worker forks,
and the child runs the work under the point's budget exactly as `tmpc SPEC --timeout
--memory` runs a compile (`tmpdsl.limits.run_limited`: the memory cap `RLIMIT_DATA`, the
checkpoints, the soft interrupt after the deadline and the child's own hard exit). The
parent only waits, reading the child's messages on a pipe: the stage the compile is in
(`limits.observe_stages`: sent as each stage starts) and finally the result. If the
child has not finished by `deadline + 10% of the timeout + 1 s` (its own hard exit is at
+6% + 0.2 s, so this is the case where even its watchdog thread could not run), the parent
kills it and reports a time limit in the last stage it heard of. Either way the worker
lives on, with the results of its other points.

The fork inherits what the worker already holds (the imported compiler, the placement
graph in its cache) at no cost. Modules the child had to import are imported by the worker
after it (`warm`), so that the next points do not pay for them again inside their budget; messages are JSON lines, so nothing the child sends can run
code in the parent. The child dies with the worker's thread that waits for it
(`PR_SET_PDEATHSIG`), so a worker that is shut down or killed leaves no compile behind.
Without `os.fork` (Windows) the work runs in the worker's thread, under the budget but
without a hard stop.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from tmpdsl import forked, limits

Result = dict[str, object]  # JSON values only: it crosses the pipe as JSON

_MAX_MESSAGES = 1 << 30  # a controller is a few MB; more is a child gone wrong
_PR_SET_PDEATHSIG = 1


def hard_stop_at(budget: limits.Budget) -> float | None:
    """When the parent kills a child that has not finished (None: no deadline)."""
    if budget.deadline is None or budget.timeout is None:
        return None
    return budget.deadline + 0.1 * budget.timeout + 1.0


@dataclass(frozen=True)
class ChildOutcome:
    """How the child's work ended: its `result`, or a `limit` message (its own watchdog's or
    the parent's hard stop), or a `problem` (the child died without either). `stage` is the
    last stage the child reported; `seconds` the wall time the parent waited."""

    result: Result | None
    limit: str | None
    problem: str | None
    stage: str
    seconds: float
    killed: bool = False  # the parent's hard stop ended it


def run_in_child(work: Callable[[], Result], budget: limits.Budget) -> ChildOutcome:
    """`work()` in a forked child under `budget` (see the module docstring)."""
    start = time.monotonic()
    imported = frozenset(sys.modules)
    if not hasattr(os, "fork"):
        with limits.active(budget):
            result = work()
        return ChildOutcome(result, None, None, limits.current_stage(), time.monotonic() - start)
    pid, read_fd = forked.fork_reporting(lambda write_fd: _child(write_fd, work, budget, imported))
    try:
        messages, killed = _wait_for(pid, read_fd, budget)
        _, wait_status = os.waitpid(pid, 0)
    except BaseException:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(OSError):
            os.waitpid(pid, 0)
        raise
    finally:
        os.close(read_fd)
    outcome = _judge(messages, killed, wait_status, budget, time.monotonic() - start)
    warm(messages)
    return outcome


def warm(messages: list[dict[str, object]]) -> None:
    """Import here what the child imported (its `modules` message): the next fork has them."""
    import importlib

    for m in messages:
        names = m.get("modules") if m.get("kind") == "modules" else None
        for name in names if isinstance(names, list) else ():
            if isinstance(name, str) and name not in sys.modules:
                with contextlib.suppress(Exception):
                    importlib.import_module(name)


# ---------------------------------------------------------------- the child


def _die_with_parent(parent: int) -> None:
    """Ask Linux to kill this child when the worker's thread that forked it goes away."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # it went away before the request took effect
        os._exit(70)


def _data_bytes() -> int:
    """This process's data segment (what RLIMIT_DATA counts), 0 where /proc does not say."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmData:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _child(fd: int, work: Callable[[], Result], budget: limits.Budget,
           imported: frozenset[str]) -> int:
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        _die_with_parent(parent)
    lock = threading.Lock()  # the compile's thread and the watchdog's share the pipe

    def send(message: dict[str, object]) -> None:
        with lock:
            forked.send(fd, message)

    # Each stage is sent as it starts, before its first native call could block the process.
    limits.observe_stages(lambda stage: send({"kind": "stage", "stage": stage}))

    def on_hard_stop(message: str) -> None:  # the child's own watchdog, just before exit 4
        send({"kind": "limit", "message": message})

    # The memory budget is the point's own: what the worker already held when it forked (its
    # imports, its caches, a test runner's heap) is not charged to it. RLIMIT_DATA is absolute,
    # so without this a big worker would leave a point no room even to start its thread.
    if budget.memory is not None:
        budget = replace(budget, memory=budget.memory + _data_bytes())
    try:
        result = limits.run_limited(work, budget, on_hard_stop)
    except limits.DeadlineInterrupt:  # the soft interrupt: Python code past the deadline
        send({"kind": "limit", "message": budget.time_message(limits.current_stage())})
        return 0
    except limits.LimitExceeded as e:
        send({"kind": "limit", "message": str(e)})
        return 0
    except MemoryError:
        send({"kind": "limit", "message": "out of memory: the point's memory budget (--memory) "
                                          f"ran out while {limits.current_stage() or 'starting'}"})
        return 0
    except BaseException as e:  # noqa: BLE001 - the parent reports what the work raised
        send({"kind": "crash", "message": f"{type(e).__name__}: {e}"})
        return 0
    send({"kind": "modules", "modules": _new_modules(imported)})
    send({"kind": "result", "result": result})
    return 0


def _new_modules(imported: frozenset[str]) -> list[str]:
    """Modules imported since the fork, public names only (no `__main__`, no `_private`)."""
    return sorted(name for name in set(sys.modules) - imported
                  if not any(part.startswith("_") for part in name.split(".")))


# ---------------------------------------------------------------- the parent


def _wait_for(pid: int, fd: int, budget: limits.Budget) -> tuple[list[dict[str, object]], bool]:
    """The child's messages until it closes the pipe, or until the hard stop (then it is
    killed: the second value is True)."""
    hard = hard_stop_at(budget)
    chunks: list[bytes] = []
    total = 0
    killed = False
    while True:
        wait = None if hard is None else max(0.0, hard - time.monotonic())
        ready, _, _ = select.select([fd], [], [], wait)
        if not ready:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
            killed = True
            break
        data = os.read(fd, 1 << 20)
        if not data:
            break
        total += len(data)
        if total > _MAX_MESSAGES:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
            chunks.append(b'\n{"kind":"crash","message":"the point\'s process sent too much"}\n')
            break
        chunks.append(data)
    messages = []
    for line in b"".join(chunks).splitlines():
        with contextlib.suppress(ValueError):
            message = json.loads(line)
            if isinstance(message, dict):
                messages.append(message)
    return messages, killed


def _judge(messages: list[dict[str, object]], killed: bool, wait_status: int,
           budget: limits.Budget, seconds: float) -> ChildOutcome:
    stage = ""
    for m in messages:
        if m.get("kind") == "stage":
            stage = str(m.get("stage", ""))
    final = {str(m.get("kind")): m for m in messages if m.get("kind") != "stage"}
    if killed:
        stuck = f"{stage} (stuck in native code: its process was stopped)" if stage else \
            "a stage was stuck in native code (its process was stopped)"
        return ChildOutcome(None, budget.time_message(stuck), None, stage, seconds, killed=True)
    if "limit" in final:
        return ChildOutcome(None, str(final["limit"].get("message", "")), None, stage, seconds)
    result = final.get("result", {}).get("result")
    if isinstance(result, dict) and os.WIFEXITED(wait_status) \
            and os.WEXITSTATUS(wait_status) == 0:
        return ChildOutcome(result, None, None, stage, seconds)
    if "crash" in final:
        return ChildOutcome(None, None, f"internal error: {final['crash'].get('message')}",
                            stage, seconds)
    if os.WIFSIGNALED(wait_status):
        sig = os.WTERMSIG(wait_status)
        name = signal.Signals(sig).name if sig in signal.valid_signals() else str(sig)
        ended = f"was killed by signal {name}"
    else:
        ended = f"exited with status {os.WEXITSTATUS(wait_status)}"
    during = f" while {stage}" if stage else ""
    return ChildOutcome(None, None, f"the point's process {ended}{during}", stage, seconds)
