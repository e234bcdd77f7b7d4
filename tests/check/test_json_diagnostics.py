"""The JSON diagnostic records of `tmpc check --format json`: one object per line with file,
line, col, end_line, end_col, severity, code and message, for every broken spec."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tmpdsl import errors
from tmpdsl.cli import main

ROOT = Path(__file__).resolve().parents[2]
BROKEN = sorted((ROOT / "tests" / "check" / "semantic_errors").glob("*.tmp"))
KEYS = ["file", "line", "col", "end_line", "end_col", "severity", "code", "message"]
CODES = {v for k, v in vars(errors).items() if k.isupper() and isinstance(v, str)}


def records(*args: str) -> tuple[int, list[dict]]:
    r = subprocess.run([sys.executable, "-m", "tmpdsl", "check", "--format", "json", *args],
                       capture_output=True, text=True, cwd=ROOT, timeout=60, check=False)
    assert r.stderr == ""
    return r.returncode, [json.loads(line) for line in r.stdout.splitlines()]


def in_process(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, list[dict]]:
    """The same CLI entry point without a new interpreter (fast enough for every spec)."""
    rc = main(["check", "--format", "json", *args])
    out, err = capsys.readouterr()
    assert err == ""
    return rc, [json.loads(line) for line in out.splitlines()]


def test_schema_on_every_broken_spec(capsys: pytest.CaptureFixture[str]) -> None:
    for path in BROKEN:
        rc, recs = in_process(capsys, str(path))
        assert rc == 1 and recs, path.name
        lines = path.read_text(encoding="utf-8").splitlines()
        for rec in recs:
            assert [k for k in rec if k != "notes"] == KEYS
            assert rec["file"] == str(path)
            assert all(isinstance(rec[k], int) for k in KEYS[1:5])
            assert rec["severity"] == "error" and rec["code"] in CODES
            assert isinstance(rec["message"], str) and rec["message"]
            assert 1 <= rec["line"] <= rec["end_line"] <= len(lines)
            assert (rec["end_line"], rec["end_col"]) > (rec["line"], rec["col"])


def test_record_points_at_the_offending_name() -> None:
    path = ROOT / "tests" / "check" / "semantic_errors" / "unknown_names.tmp"
    _, recs = records(str(path))
    first = recs[0]
    assert first == {"file": str(path), "line": 11, "col": 9, "end_line": 11, "end_col": 12,
                     "severity": "error", "code": errors.UNKNOWN_NAME,
                     "message": "unknown place 'dok'; did you mean 'dock'?"}


@pytest.mark.parametrize("define", ["Q=1", "N=zz"])
def test_override_records_have_line_0(define: str) -> None:
    rc, recs = records("specs/kitchen.tmp", "-D", define)
    assert rc == 1
    (rec,) = recs
    assert (rec["line"], rec["col"], rec["end_line"], rec["end_col"]) == (0, 0, 0, 0)
    assert rec["code"] == errors.BAD_OVERRIDE and rec["file"] == "specs/kitchen.tmp"


def test_clean_spec_prints_nothing() -> None:
    assert records("specs/kitchen.tmp") == (0, [])
