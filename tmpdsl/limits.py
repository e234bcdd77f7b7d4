"""Time and memory limits for every stage: one exception, one budget, one watchdog.

**Contract for stage authors** (graph builder, lowering, engines, verify, sweep points...):

- `LimitExceeded(kind, message)` is *the* limit exception (`kind` is "time", "memory" or
  "size"). Raise it from any stage with a message that names the numbers ("the game has
  2^70 states, over the 2^62 a state index can hold"); the CLI prints it and exits with
  status 4. Never turn it into another status, and never catch it with `except Exception`
  without re-raising it.
- `budget()` is the running command's `Budget` (deadline, memory). In every loop that can
  run long, call `checkpoint()` (a clock read; cheap enough per outer iteration) or
  `budget().check("what is running")`. Before allocating something whose size depends on
  the spec, call `need(nbytes, "what")`: it raises LimitExceeded("memory") when the
  estimate is over the budget, before the allocation is tried.
- Pass `budget().remaining()` to libraries that take a timeout (Z3, the engines'
  `timeout=`), so they stop on their own first.

The CLI (`run_limited`) also enforces both limits from outside, for the loops that forget:
the address space available for data is capped at the memory budget (`RLIMIT_DATA`), so an
allocation past it raises MemoryError, reported as exit 4; and a watchdog in the main thread
raises `DeadlineInterrupt` into the command's thread shortly after the deadline (at
`deadline + 2% + 0.05 s`) and, if the command is stuck in native code, ends the process with
status 4 (at `deadline + 6% + 0.2 s`, killing registered child processes first), so a run
ends within 10% + 0.5 s of its deadline. Commands run in a thread with a large stack and a
high recursion limit, so deep (but bounded: see `syntax.parse.MAX_NESTING`) trees recurse
safely.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import TypeVar

from tmpdsl.tree import Record, record

T = TypeVar("T")

DEFAULT_MEMORY_FRACTION = 0.8  # of the machine's (or the cgroup's) memory
STACK_BYTES = 256 * 1024 * 1024  # the command thread's stack (virtual; touched pages only)
RECURSION_LIMIT = 100_000
_RLIMIT_SLACK = 64 * 1024 * 1024  # the interpreter's own arenas beyond the budget


class LimitExceeded(Exception):
    """A time, memory or size limit was reached (CLI exit status 4); `str()` is the message."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind  # "time" | "memory" | "size"


class DeadlineInterrupt(BaseException):
    """Raised into the command's thread by the watchdog after the deadline. A BaseException
    so that `except Exception` in a stage (a controller's fault turned into a verdict, ...)
    cannot swallow it; the CLI reports it as LimitExceeded("time")."""


def format_bytes(n: float) -> str:
    for unit, size in (("TB", 1 << 40), ("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} bytes"


@record
class Budget(Record):
    """A deadline (a `time.monotonic()` value) and a memory budget in bytes; None is
    unlimited. `timeout` is the number of seconds the deadline was set from (for messages)."""

    deadline: float | None = None
    memory: int | None = None
    timeout: float | None = None

    @staticmethod
    def start(timeout: float | None, memory: int | None) -> Budget:
        deadline = None if timeout is None else time.monotonic() + timeout
        return Budget(deadline, memory, timeout)

    def remaining(self) -> float | None:
        """Seconds left (at least 0), or None without a deadline."""
        if self.deadline is None:
            return None
        return max(0.0, self.deadline - time.monotonic())

    def expired(self) -> bool:
        return self.deadline is not None and time.monotonic() >= self.deadline

    def check(self, what: str = "") -> None:
        """Raise LimitExceeded("time") once the deadline has passed."""
        if self.deadline is not None and time.monotonic() >= self.deadline:
            raise LimitExceeded("time", self.time_message(what))

    def time_message(self, what: str = "") -> str:
        during = f" while {what}" if what else ""
        return f"time limit of {self.timeout:g} s reached{during}: the --timeout deadline passed"

    def need(self, nbytes: float, what: str) -> None:
        """Raise LimitExceeded("memory") if `nbytes` (an estimate) is over the budget."""
        if self.memory is not None and nbytes > self.memory:
            raise LimitExceeded("memory", f"{what} needs about {format_bytes(nbytes)}, over the "
                                          f"memory budget of {format_bytes(self.memory)} "
                                          "(--memory)")


UNLIMITED = Budget()
_current = UNLIMITED
_children: set[int] = set()
_critical = [0]  # depth of `critical()` blocks in the command's thread
_stage = [""]  # what the command is doing now (`enter_stage`), for the watchdog's messages
_stage_observers: list[Callable[[str], None]] = []


def budget() -> Budget:
    """The running command's budget (UNLIMITED outside one)."""
    return _current


def checkpoint(what: str = "") -> None:
    """`budget().check(what)`: for every loop that can run long, in any stage."""
    _current.check(what)


def need(nbytes: float, what: str) -> None:
    """`budget().need(nbytes, what)`: before an allocation sized by the spec."""
    _current.need(nbytes, what)


def enter_stage(what: str) -> None:
    """Say what the command does from now on ("building the placement graph"): when the
    watchdog has to stop it, its message names that stage as a checkpoint's would."""
    _stage[0] = what
    for observer in _stage_observers:
        observer(what)


def observe_stages(observer: Callable[[str], None]) -> None:
    """Call `observer(stage)` at every `enter_stage`, in the stage's thread, before it goes
    on: a sweep point's child tells its parent the stage before a native call can block."""
    _stage_observers.append(observer)


def current_stage() -> str:
    return _stage[0]


@contextlib.contextmanager
def active(b: Budget) -> Iterator[Budget]:
    """Make `b` the running budget (what `budget()` and `checkpoint()` see) for a block."""
    global _current
    previous, _current = _current, b
    try:
        yield b
    finally:
        _current = previous


@contextlib.contextmanager
def critical() -> Iterator[None]:
    """A block the watchdog must not interrupt with an exception (writing an output file):
    it waits until the block ends (the hard stop still applies)."""
    _critical[0] += 1
    try:
        yield
    finally:
        _critical[0] -= 1


def register_child(pid: int) -> None:
    """A child process to kill if the hard stop ends this process."""
    _children.add(pid)


def unregister_child(pid: int) -> None:
    _children.discard(pid)


# ---------------------------------------------------------------- parsing the options


def parse_timeout(text: str) -> float:
    """`--timeout S`: a finite number of seconds, at least 0 (0: stop at the first check,
    exit 4); ValueError otherwise."""
    value = float(text)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"--timeout takes a finite number of seconds, at least 0, not {text!r}")
    return value


_SIZE = r"([0-9]+(?:\.[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?"  # compiled on first use (re's cache)


def parse_memory(text: str) -> int:
    """`--memory SIZE`: bytes with an optional k/M/G/T suffix (binary units), at least 64 MB
    (ValueError otherwise)."""
    m = re.fullmatch(_SIZE, text.strip(), re.ASCII)
    if not m:
        raise ValueError(f"--memory takes a size such as 4G or 512M, not {text!r}")
    scale = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}[m.group(2).lower()]
    value = float(m.group(1)) * scale
    if not math.isfinite(value) or value < 64 * (1 << 20):
        raise ValueError(f"--memory must be at least 64M, not {text!r}")
    return int(value)


def machine_memory() -> int | None:
    """The memory this process may use: the smaller of physical memory and a cgroup limit."""
    sizes: list[int] = []
    try:
        sizes.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        pass
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path, encoding="ascii") as f:
                text = f.read().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < (1 << 60):
            sizes.append(int(text))
    return min(sizes) if sizes else None


def default_memory() -> int | None:
    total = machine_memory()
    return None if total is None else int(total * DEFAULT_MEMORY_FRACTION)


# ---------------------------------------------------------------- running a command


def _async_raise(thread: threading.Thread, exc: type[BaseException]) -> None:
    import ctypes  # imported already by run_limited when there is a deadline; never at start-up otherwise

    if thread.ident is not None:
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident),
                                                   ctypes.py_object(exc))


@contextlib.contextmanager
def _memory_cap(memory: int | None) -> Iterator[None]:
    """Cap RLIMIT_DATA at the budget (plus the command thread's stack and some slack) for the
    block, and restore it after (tests call the CLI in-process)."""
    try:
        import resource
    except ImportError:  # not POSIX: the estimates (`need`) still apply
        yield
        return
    if memory is None:
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_DATA)
    wanted = memory + STACK_BYTES + _RLIMIT_SLACK
    if hard != resource.RLIM_INFINITY:
        wanted = min(wanted, hard)
    if soft != resource.RLIM_INFINITY:
        wanted = min(wanted, soft)
    try:
        resource.setrlimit(resource.RLIMIT_DATA, (wanted, hard))
    except (ValueError, OSError):
        yield
        return
    try:
        yield
    finally:
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_DATA, (soft, hard))


def run_limited(command: Callable[[], T], b: Budget, on_hard_stop: Callable[[str], None]) -> T:
    """Run `command` under budget `b`: in a thread with a deep stack, with the memory cap and
    the deadline watchdog described in the module docstring. `on_hard_stop(message)` is called
    (to print) just before the process exits with status 4 when the command cannot be
    interrupted. Exceptions of the command are re-raised here."""
    outcome: list[tuple[bool, object]] = []

    def body() -> None:
        try:
            with active(b):
                outcome.append((True, command()))
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
            outcome.append((False, e))

    if b.deadline is not None:
        # the watchdog's tools, imported here, before the command runs: importing them at
        # the deadline could wait on an import the interrupted command holds
        import ctypes  # noqa: F401
        import signal  # noqa: F401
    old_limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old_limit, RECURSION_LIMIT))
    _stage[0] = ""
    try:
        with _memory_cap(b.memory):
            try:
                old_size = threading.stack_size(STACK_BYTES)
            except (ValueError, RuntimeError):  # a platform without settable stacks
                old_size = threading.stack_size()
            try:
                worker = threading.Thread(target=body, name="tmpc-command", daemon=True)
                worker.start()
            finally:
                threading.stack_size(old_size)
            _watch(worker, b, on_hard_stop)
    finally:
        sys.setrecursionlimit(old_limit)
    ok, value = outcome[0]
    if ok:
        return value  # type: ignore[return-value]
    assert isinstance(value, BaseException)
    raise value


def _watch(worker: threading.Thread, b: Budget, on_hard_stop: Callable[[str], None]) -> None:
    if b.deadline is None or b.timeout is None:
        worker.join()
        return
    soft = b.deadline + 0.02 * b.timeout + 0.05
    hard = b.deadline + 0.06 * b.timeout + 0.2
    raised = False
    while worker.is_alive():
        now = time.monotonic()
        if not raised and now >= soft and not _critical[0]:
            _async_raise(worker, DeadlineInterrupt)
            raised = True
        if now >= hard:
            _hard_stop(b, on_hard_stop)
        worker.join(timeout=max(0.01, min(0.05, (soft if not raised else hard) - now)))


def _hard_stop(b: Budget, on_hard_stop: Callable[[str], None]) -> None:
    import signal

    for pid in list(_children):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(BaseException):
        stuck = (f"{_stage[0]} (stuck in native code)" if _stage[0]
                 else "a stage was stuck in native code")
        on_hard_stop(b.time_message(stuck))
    with contextlib.suppress(BaseException):
        sys.stdout.flush()
    with contextlib.suppress(BaseException):
        sys.stderr.flush()
    os._exit(4)


# ---------------------------------------------------------------- sizes


MAX_STATE_INDEX = 2**62  # states a flat int64 state index (and numpy's sizes) can hold
MAX_COMPONENTS = 60  # state components: one numpy dimension each, numpy allows 64


def check_game_size(state_count: int, components: int) -> None:
    """Refuse a game too large to index (LimitExceeded("size") with the numbers) before any
    stage allocates by its size: more states than an int64 index holds, or more components
    than numpy has dimensions."""
    if components > MAX_COMPONENTS:
        raise LimitExceeded("size", f"the game has {components} state components; tmpc indexes "
                                    f"at most {MAX_COMPONENTS} (one array dimension each)")
    if state_count > MAX_STATE_INDEX:
        raise LimitExceeded("size", f"the game has about 2^{state_count.bit_length() - 1} "
                                    f"states ({state_count:.3e}), over the 2^62 a state index "
                                    "holds: fewer agents, variables or cells")
