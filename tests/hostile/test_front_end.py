"""Front-end inputs that used to crash `tmpc check` / `tmpc fmt` (exit 70) or take minutes:
each is now an ordinary diagnostic with a span (exit 1), within a time bound."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.support import ROOT
from tmpdsl import errors
from tmpdsl.cli import main
from tmpdsl.driver import check_source
from tmpdsl.source import Source
from tmpdsl.syntax.parse import parse

DOOR = (ROOT / "specs" / "door.tmp").read_text()
GOAL = "goal through: eventually at == far_end"


def _with(extra: str) -> str:
    return DOOR + "\n" + extra + "\n"


CASES = {
    "4400_digits": (_with("param BIG = " + "1" * 4400), errors.NUMBER_RANGE),
    "int_above_1e308_times_real": (_with("param B = 1" + "0" * 320 + " * 1.5"), errors.NUMBER_RANGE),
    "int_above_1e308_divided": (_with("param B = 1" + "0" * 320 + " / 3"), errors.NUMBER_RANGE),
    "ceil_of_inf": (_with("param C = ceil(1e308 * 10)"), errors.NUMBER_RANGE),
    "round_of_nan": (_with("param C = round((1e15 * 1e15) - (1e15 * 1e15))"), errors.NUMBER_RANGE),
    "product_past_1e15": (_with("param A = 1e15\nparam C = A * A"), errors.NUMBER_RANGE),
    "coordinate_1e309": (DOOR.replace("place far_end = (5.25, 1.25)",
                                      "place far_end = (1e309, 1.25)"), errors.NUMBER_RANGE),
    "100k_nested_parentheses": (_with("param P = " + "(" * 100_000 + "1" + ")" * 100_000),
                                errors.TOO_DEEP),
    "outline_nested_987_deep": (_with("outline o = " + "(" * 987 + "move(home)" + ")" * 987),
                                errors.TOO_DEEP),
    "statement_of_20k_tokens": (_with("param S = " + " + ".join(["1"] * 10_000)), errors.TOO_DEEP),
    "param_cycle_of_2000": (_with("".join(f"param c{i} = c{i + 1} + 1\n" for i in range(2000))
                                  + "param c2000 = c0"), errors.NOT_CONSTANT),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_case_is_a_diagnostic_with_a_span(name: str) -> None:
    text, code = CASES[name]
    t0 = time.process_time()
    result = check_source(Source(text, f"{name}.tmp"))
    assert time.process_time() - t0 < 30  # CPU seconds, whatever the load (these took minutes)
    assert result.model is None
    found = [d for d in result.diagnostics if d.code == code]
    assert found, [(d.code, d.message) for d in result.diagnostics]
    assert all(d.span.line > 0 for d in found)


@pytest.mark.parametrize("name", ["4400_digits", "100k_nested_parentheses", "coordinate_1e309"])
def test_cli_check_and_fmt_exit_1(tmp_path: Path, name: str,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / f"{name}.tmp"
    spec.write_text(CASES[name][0])
    assert main(["check", str(spec)]) == 1
    if CASES[name][1] != errors.NUMBER_RANGE or "digits" in name:
        assert main(["fmt", str(spec)]) == 1
    assert "internal error" not in capsys.readouterr().err


def test_long_param_chains_fold_without_recursion() -> None:
    text = _with("".join(f"param p{i} = p{i + 1} + 1\n" for i in range(2000)) + "param p2000 = 1")
    result = check_source(Source(text, "chain.tmp"))
    assert result.model is not None, [d.message for d in result.diagnostics]


def test_100k_nested_parentheses_parse_in_under_a_second() -> None:
    source = Source(_with("param P = " + "(" * 100_000 + "1" + ")" * 100_000), "p.tmp")
    parse(Source(DOOR, "warm.tmp"))
    t0 = time.process_time()
    tree, diags = parse(source)
    assert time.process_time() - t0 < 1.0
    assert tree is None and diags[0].code == errors.TOO_DEEP


def test_error_recovery_does_not_reparse_the_file_per_error() -> None:
    parts = [DOOR]
    i = 0
    while sum(map(len, parts)) < 1_100_000:
        parts.append(f"\nagent a{i} {{\n  var v: bool = false\n  action x {{ pre v and and v }}\n"
                     "  action y { }\n}\n")
        i += 1
    source = Source("".join(parts), "big.tmp")
    t0 = time.process_time()
    tree, diags = parse(source)
    seconds = time.process_time() - t0
    assert tree is None and len(diags) == 20
    assert seconds < 15, seconds  # was 55-62 s: one full parse per error


@pytest.mark.parametrize("value", ["\u0663", "1_000", "\uff11\uff12", "1e400", "1" * 5000,
                                   "10000000000000000", "\u202e5"])
def test_overrides_accept_ascii_numbers_only(value: str) -> None:
    kitchen = Source((ROOT / "specs" / "kitchen.tmp").read_text(), "kitchen.tmp")
    result = check_source(kitchen, [("N", value)])
    assert result.model is None
    (d,) = [d for d in result.diagnostics if d.code == errors.BAD_OVERRIDE]
    assert d.message.isascii() and d.message.isprintable()


def test_diagnostics_escape_control_and_bidi_characters(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "evil\u202e\x1b[2J.tmp"
    spec.write_text('param a = "x\u202ey\x1b[31m" + 1\n' + DOOR)
    assert main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert "\u202e" not in err and "\x1b" not in err
    assert "\\u202e" in err


def test_long_lines_are_echoed_as_a_window(capsys: pytest.CaptureFixture[str]) -> None:
    from tmpdsl.source import render_pretty

    text = _with("param P = " + "(" * 100_000 + "1" + ")" * 100_000)
    _, diags = parse(Source(text, "p.tmp"))
    shown = render_pretty(diags[0], Source(text, "p.tmp"))
    assert max(len(line) for line in shown.split("\n")) < 400
