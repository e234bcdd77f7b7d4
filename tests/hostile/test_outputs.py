"""`tmpdsl.outputs`: outputs never clobber what is not a regular file, inputs never block.

Unit tests of the module and, for each command that writes, one run through the CLI."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support import ROOT
from tmpdsl.cli import main
from tmpdsl.driver import format_source
from tmpdsl.outputs import (
    InputError,
    OutputError,
    read_input_bytes,
    read_input_text,
    resolve_output,
    write_output,
)
from tmpdsl.source import Source

DOOR = ROOT / "specs" / "door.tmp"


def test_write_replaces_regular_file_keeps_mode_and_leaves_no_temporaries(tmp_path: Path) -> None:
    out = tmp_path / "out.py"
    out.write_text("old")
    out.chmod(0o600)
    write_output(out, "new")
    assert out.read_text() == "new"
    assert stat.S_IMODE(out.stat().st_mode) == 0o600
    assert os.listdir(tmp_path) == ["out.py"]


def test_write_goes_through_symlinks_to_their_target(tmp_path: Path) -> None:
    real = tmp_path / "real.py"
    real.write_text("old")
    link = tmp_path / "link.py"
    link.symlink_to(real)
    chain = tmp_path / "chain.py"
    chain.symlink_to(link)
    write_output(chain, "new")
    assert chain.is_symlink() and link.is_symlink()
    assert real.read_text() == "new"
    dangling = tmp_path / "dangling.py"
    dangling.symlink_to(tmp_path / "made.py")
    write_output(dangling, "made")
    assert dangling.is_symlink() and (tmp_path / "made.py").read_text() == "made"


@pytest.mark.parametrize("kind", ["fifo", "directory", "device", "symlink-to-device"])
def test_refuses_non_regular_targets_and_leaves_them(tmp_path: Path, kind: str) -> None:
    if kind == "fifo":
        target = tmp_path / "pipe"
        os.mkfifo(target)
    elif kind == "directory":
        target = tmp_path / "dir"
        target.mkdir()
    elif kind == "device":
        target = Path(os.devnull)
    else:
        target = tmp_path / "null-link"
        target.symlink_to(os.devnull)
    before = os.stat(target)
    with pytest.raises(OutputError, match="refusing to write"):
        write_output(target, "x")
    after = os.stat(target)
    assert stat.S_IFMT(after.st_mode) == stat.S_IFMT(before.st_mode)
    assert after.st_ino == before.st_ino
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_refuses_an_input_by_name_link_or_hard_link(tmp_path: Path) -> None:
    spec = tmp_path / "a.tmp"
    spec.write_text("x")
    (tmp_path / "link.py").symlink_to(spec)
    os.link(spec, tmp_path / "hard.py")
    for path in (spec, tmp_path / "link.py", tmp_path / "hard.py", tmp_path / "." / "a.tmp"):
        with pytest.raises(OutputError, match="over the input"):
            resolve_output(path, [spec])
    assert spec.read_text() == "x"


def test_missing_directory_is_refused_not_created(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="no directory"):
        write_output(tmp_path / "nope" / "x.py", "x")
    assert not (tmp_path / "nope").exists()


def test_inputs_must_be_regular_bounded_files(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="FIFO"):
        read_input_bytes(fifo)  # returns at once: opened without blocking
    with pytest.raises(InputError, match="character device"):
        read_input_bytes("/dev/zero")
    with pytest.raises(InputError, match="directory"):
        read_input_bytes(tmp_path)
    big = tmp_path / "big.tmp"
    big.write_bytes(b" " * 1001)
    with pytest.raises(InputError, match="over the limit"):
        read_input_bytes(big, limit=1000)
    bad = tmp_path / "bad.tmp"
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(InputError, match="not UTF-8"):
        read_input_text(bad)
    crlf = tmp_path / "crlf.tmp"
    crlf.write_bytes(b"a\r\nb\rc")
    assert read_input_text(crlf) == "a\nb\nc"


def _run(*args: str, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tmpdsl", *args], capture_output=True,
                          text=True, timeout=120, check=False, **kw)  # type: ignore[call-overload]


@pytest.mark.parametrize("argv", [
    ["SPEC", "--quiet", "-o", "OUT"],
    ["graph", "SPEC", "--json", "OUT"],
    ["graph", "SPEC", "--plot", "OUT"],
    ["export", "SPEC", "--to", "slugs", "-o", "OUT"],
])
@pytest.mark.parametrize("out", ["devnull", "fifo", "dir", "spec"])
def test_every_writing_command_refuses_before_working(tmp_path: Path, argv: list[str],
                                                      out: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "door.tmp"
    spec.write_text(DOOR.read_text())
    target = {"devnull": Path(os.devnull), "fifo": tmp_path / "pipe", "dir": tmp_path,
              "spec": spec}[out]
    if out == "fifo":
        os.mkfifo(target)
    before = os.stat(target)
    args = [str(spec) if a == "SPEC" else str(target) if a == "OUT" else a for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "refusing to write" in err
    after = os.stat(target)
    assert (after.st_ino, stat.S_IFMT(after.st_mode)) == (before.st_ino, stat.S_IFMT(before.st_mode))
    assert spec.read_text() == DOOR.read_text()


def test_fmt_write_goes_through_a_symlinked_spec(tmp_path: Path) -> None:
    real = tmp_path / "real.tmp"
    real.write_text(DOOR.read_text() + "\n\n\n")
    link = tmp_path / "link.tmp"
    link.symlink_to(real)
    assert main(["fmt", "--write", str(link)]) == 0
    assert link.is_symlink()
    assert real.read_text() == format_source(Source(DOOR.read_text()))[0]


def test_fifo_spec_does_not_block(tmp_path: Path) -> None:
    fifo = tmp_path / "spec.tmp"
    os.mkfifo(fifo)
    done = _run("check", str(fifo))
    assert done.returncode == 1
    assert "FIFO" in done.stderr


def test_closed_or_full_stdout_is_an_error_not_a_crash(tmp_path: Path) -> None:
    closed = subprocess.run([sys.executable, "-m", "tmpdsl", "fmt", str(DOOR)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            timeout=120, check=False, preexec_fn=lambda: os.close(1))
    assert closed.returncode == 1
    assert "standard output is closed" in closed.stderr
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "tmpdsl", "fmt", str(DOOR)], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120, check=False)
    assert done.returncode == 1
    assert "No space left" in done.stderr and "Traceback" not in done.stderr
    both = subprocess.run([sys.executable, "-m", "tmpdsl", "fmt", str(DOOR)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120,
                          check=False, preexec_fn=lambda: (os.close(1), os.close(2)))
    assert both.returncode == 1


def test_broken_pipe_is_not_a_crash() -> None:
    reader = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read(1)"],
                              stdin=subprocess.PIPE)
    assert reader.stdin is not None
    done = subprocess.run([sys.executable, "-m", "tmpdsl", "graph", str(ROOT / "specs" / "kitchen.tmp"),
                           "--json", "-", "--no-cache"], stdout=reader.stdin, stderr=subprocess.PIPE,
                          text=True, timeout=300, check=False)
    reader.stdin.close()
    reader.wait()
    assert done.returncode in (0, 1), done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
