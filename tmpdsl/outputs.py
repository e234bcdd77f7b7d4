"""Every file tmpc writes goes through here; every spec it reads is opened here.

A compiler is run on strangers' files, in CI, as root: an output path must never turn a
device node, a FIFO or a directory into a regular file, a symlink is written through to
its target (as `cat > link` would), a command never overwrites its own input spec, and a
failed write leaves the old file as it was (temporary file in the target's directory,
fsync, rename, fsync of the directory). `-` means standard output where a command allows it.

Reading is just as careful: a spec must be a regular file (a FIFO with no writer would
block forever, a device could be endless) of at most `MAX_SPEC_BYTES`, opened without
blocking and checked on the open descriptor, so the check and the read see the same file.
"""

from __future__ import annotations

import errno
import os
import stat
import sys
from collections.abc import Iterable
from pathlib import Path

STDOUT = "-"
MAX_SPEC_BYTES = 16 * 1024 * 1024  # far above any real spec (the kitchen is 3 kB)


class _PathError(OSError):
    """A refusal or failure about one path: `str()` is the one-line message to print,
    `strerror` the reason alone (so `except OSError` handlers that print it keep working)."""

    def __init__(self, path: str, reason: str):
        super().__init__(reason)
        self.filename = path
        self.strerror = reason

    def __str__(self) -> str:
        from tmpdsl.source import terminal_safe

        return terminal_safe(f"{self.filename}: error: {self.strerror}")


class OutputError(_PathError):
    """An output that tmpc refuses to write (`refused`: a non-regular file or an input; a
    usage error), or that failed (a missing directory, no permission, a full disk)."""

    def __init__(self, path: str, reason: str, refused: bool = False):
        super().__init__(path, reason)
        self.refused = refused


class InputError(_PathError):
    """An input that tmpc refuses to read, or that failed."""


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def resolve_output(path: str | os.PathLike[str],
                   inputs: Iterable[str | os.PathLike[str]] = ()) -> Path:
    """The regular file a write to `path` must replace: symlinks followed to their final
    target; refused (OutputError) when that is a directory, device, FIFO or socket, when it
    is one of `inputs`, or when its directory does not exist."""
    shown = os.fspath(path)
    target = Path(os.path.realpath(shown))
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise OutputError(shown, f"cannot write: {e.strerror}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        hint = " (use `-o -` to write to standard output)" if not stat.S_ISDIR(st.st_mode) else ""
        raise OutputError(shown, f"refusing to write: it is {_kind(st.st_mode)}, "
                          f"and tmpc writes only regular files{hint}", refused=True)
    for given in inputs:
        try:
            same = st is not None and os.path.samefile(given, target)
        except OSError:
            same = False
        if same or os.path.realpath(given) == str(target):
            raise OutputError(shown, f"refusing to write over the input {os.fspath(given)}",
                              refused=True)
    if not target.parent.is_dir():
        raise OutputError(shown, f"cannot write: no directory {target.parent}")
    return target


def write_output(path: str | os.PathLike[str], data: str | bytes,
                 inputs: Iterable[str | os.PathLike[str]] = (), allow_stdout: bool = True
                 ) -> None:
    """Write `data` to `path` (str is written as UTF-8) atomically, or to standard output
    when `path` is `-` and `allow_stdout`. Raises OutputError with a printable message."""
    from tmpdsl.limits import critical

    payload = data.encode("utf-8") if isinstance(data, str) else data
    if os.fspath(path) == STDOUT and allow_stdout:
        write_stdout(payload)
        return
    with critical():  # the deadline watchdog waits: never half a write or a stray temporary
        _replace(path, payload, inputs)


def _replace(path: str | os.PathLike[str], payload: bytes,
             inputs: Iterable[str | os.PathLike[str]]) -> None:
    import tempfile  # here: `tmpc check` and `fmt` to stdout write no file (start-up)

    target = resolve_output(path, inputs)
    shown = os.fspath(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:64]}.",
                                   suffix=".tmp")
    except OSError as e:
        raise OutputError(shown, f"cannot write: {e.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        try:
            mode = os.stat(target).st_mode & 0o777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        # The path may have changed since `resolve_output`: never rename over a non-file.
        try:
            now = os.lstat(target)
        except FileNotFoundError:
            now = None
        if now is not None and not stat.S_ISREG(now.st_mode):
            raise OutputError(shown, f"refusing to write: it became "
                              f"{_kind(now.st_mode)} while tmpc was writing")
        os.replace(tmp, target)
    except OSError as e:
        _unlink_quietly(tmp)
        raise OutputError(shown, f"cannot write: {e.strerror}") from None
    except BaseException:
        _unlink_quietly(tmp)
        raise
    _fsync_directory(target.parent)


def write_stdout(payload: bytes) -> None:
    """Bytes to standard output; a closed or full stdout is an OutputError."""
    stream = sys.stdout
    if stream is None:
        raise OutputError("-", "cannot write: standard output is closed")
    try:
        stream.flush()
        buffer = getattr(stream, "buffer", None)
        if buffer is not None:
            buffer.write(payload)
            buffer.flush()
        else:
            stream.write(payload.decode("utf-8"))
            stream.flush()
    except (OSError, ValueError) as e:
        reason = getattr(e, "strerror", None) or "standard output is closed"
        raise OutputError("-", f"cannot write: {reason}") from None


def _unlink_quietly(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable; file systems that cannot fsync a directory are fine."""
    try:
        dfd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def read_input_bytes(path: str | os.PathLike[str], limit: int = MAX_SPEC_BYTES) -> bytes:
    """The bytes of a regular file of at most `limit` bytes; InputError otherwise. Opened
    with O_NONBLOCK so a FIFO is refused rather than waited on."""
    shown = os.fspath(path)
    try:
        fd = os.open(shown, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise InputError(shown, "no such file") from None
    except IsADirectoryError:
        raise InputError(shown, "is a directory, not a spec file") from None
    except OSError as e:
        if e.errno == errno.ENXIO:  # a socket, or a FIFO opened for writing only
            raise InputError(shown, "refusing to read: not a regular file") from None
        raise InputError(shown, f"cannot read: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputError(shown, "is a directory, not a spec file")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(shown, f"refusing to read: it is {_kind(st.st_mode)}, "
                             "and tmpc reads specs from regular files only")
        if st.st_size > limit:
            raise InputError(shown, f"refusing to read: {st.st_size:,} bytes is over "
                             f"the limit of {limit:,} bytes for a spec")
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > limit:  # the file grew while being read
                raise InputError(shown, f"refusing to read: over the limit of "
                                 f"{limit:,} bytes for a spec")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as e:
        raise InputError(shown, f"cannot read: {e.strerror}") from None
    finally:
        os.close(fd)


def read_input_text(path: str | os.PathLike[str], limit: int = MAX_SPEC_BYTES) -> str:
    """`read_input_bytes` decoded as UTF-8 with universal newlines (as `Path.read_text`);
    InputError if not UTF-8."""
    data = read_input_bytes(path, limit)
    try:
        return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as e:
        raise InputError(os.fspath(path), f"not UTF-8 text ({e.reason} at byte "
                         f"{e.start})") from None


# ---------------------------------------------------------------- the standard streams


def guard_standard_streams() -> None:
    """Put /dev/null on any of fds 0-2 that is closed, so no file tmpc opens later lands on
    fd 1 or 2 and receives its messages. Python has already set the matching `sys.std*` to
    None: printing to a closed stderr is then silent and writing to a closed stdout is an
    OutputError (`write_stdout`)."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)


def finish_stdout() -> str | None:
    """Flush stdout at the end of a command; on failure (a closed pipe, a full device) send
    what remains to /dev/null so the interpreter's own exit flush cannot fail too, and
    return the reason to report."""
    stream = sys.stdout
    if stream is None:
        return None
    try:
        stream.flush()
        return None
    except (OSError, ValueError) as e:
        reason = getattr(e, "strerror", None) or str(e)
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, stream.fileno())
        os.close(null)
    except (OSError, ValueError, AttributeError):
        pass
    return reason
