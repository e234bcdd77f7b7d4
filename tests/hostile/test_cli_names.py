"""Every line the CLI prints about a file names it escaped (`source.terminal_safe`, as the
diagnostics' echoes do): a spec, controller or output file name with escape sequences, line
breaks or bidirectional controls cannot rewrite the terminal or forge a second line."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support import SPECS
from tmpdsl.cli import main

HOSTILE = "e\x1b[31mvil\nforged: ok\u202edir"  # an escape sequence, a line break, a bidi control


def _printed(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str]:
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out + err


def _assert_escaped(text: str) -> None:
    for line in text.splitlines():
        assert not any(ord(c) < 0x20 or c == "\x7f" for c in line), repr(line)
        assert "\u202e" not in line
        assert not line.startswith("forged"), repr(text)  # no line begins inside a name
    assert "\\u001b" in text and "\\u000a" in text and "\\u202e" in text


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / f"{HOSTILE}.tmp"
    path.write_text((SPECS / "door.tmp").read_text(encoding="utf-8"), encoding="utf-8")
    return path


def test_compile_summary_and_export_lines(spec: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    controller = tmp_path / f"{HOSTILE}.py"
    status, text = _printed(capsys, [str(spec), "-o", str(controller)])
    assert status == 0 and ": realizable" in text
    _assert_escaped(text)
    status, text = _printed(capsys, ["export", str(spec), "--to", "slugs",
                                     "-o", str(tmp_path / f"{HOSTILE}.slugs")])
    assert status == 0 and "wrote the game" in text
    _assert_escaped(text)
    status, text = _printed(capsys, ["verify", str(spec), str(controller)])
    assert status == 0 and "verified" in text
    _assert_escaped(text)


def test_graph_and_fmt_lines(spec: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, text = _printed(capsys, ["graph", str(spec)])
    assert status == 0 and "placement graph of" in text
    _assert_escaped(text)
    spec.write_text(spec.read_text(encoding="utf-8").replace("\n", "\n\n\n", 1), encoding="utf-8")
    status, text = _printed(capsys, ["fmt", "--check", str(spec)])
    assert status == 1 and "would reformat" in text
    _assert_escaped(text)


def test_a_limit_names_the_spec_escaped(spec: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    status, text = _printed(capsys, [str(spec), "--timeout", "0", "-o", str(tmp_path / "c.py")])
    assert status == 4
    for line in text.splitlines():
        assert not any(ord(c) < 0x20 for c in line) and "\u202e" not in line, repr(line)
