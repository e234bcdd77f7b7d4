"""A child process that reports back on a pipe: what `tmpc verify` (the controller under test)
and `tmpc sweep` (each point's compile) run their untrusted or unstoppable work in.

The child runs one function and leaves with `os._exit`, so it never returns into the
caller's code (no atexit handlers, no second copy of the caller's cleanup); it writes JSON
lines, so nothing it sends can run code in the parent. How long to wait and what the
messages mean is each caller's."""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Callable


def send(fd: int, message: dict[str, object]) -> None:
    """Write one JSON line to the pipe, whole."""
    data = json.dumps(message, separators=(",", ":")).encode("utf-8") + b"\n"
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _flush_std_streams() -> None:
    # Buffered output would be written twice (by the parent and by the forked copy) otherwise;
    # a closed stdout or stderr is not an error here.
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()


def fork_reporting(run: Callable[[int], int]) -> tuple[int, int]:
    """Fork: the child runs `run(write_fd)` and exits with the status it returns (70 if it
    raises); the parent gets `(pid, read_fd)` and owns closing `read_fd` and reaping `pid`."""
    _flush_std_streams()
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into the caller's code
        status = 70
        try:
            os.close(read_fd)
            status = run(write_fd)
        finally:
            _flush_std_streams()
            os._exit(status)
    os.close(write_fd)
    return pid, read_fd
