"""`-D NAME=VALUE` overrides: applied before folding, type-checked against the param, and
reported without a source position when they name no param or are not numbers."""

from __future__ import annotations

from pathlib import Path

import pytest

from tmpdsl import errors, model
from tmpdsl.driver import check_source
from tmpdsl.source import NO_SPAN, Source, render_pretty

KITCHEN = Path(__file__).resolve().parents[2] / "specs" / "kitchen.tmp"


def run(overrides: list[tuple[str, str]], text: str | None = None):
    source = Source(text, "t.tmp") if text is not None else Source.from_file(KITCHEN)
    return source, check_source(source, overrides)


@pytest.mark.parametrize("n", [10, 16, 20, 30, 40])
def test_kitchen_family(n: int) -> None:
    _, result = run([("N", str(n))])
    m = result.model
    assert m is not None and result.diagnostics == ()
    assert m.param("N") == n
    assert m.workspace.region("foodprep").cells == (n, n)
    # the chef's speed in metres per round stays about constant: ceil(N / 10) cells
    assert m.agent("chef").moves == model.Moves("foodprep", -(-n // 10))


def test_override_keeps_declaration_order_and_feeds_dependents() -> None:
    _, result = run([("N", "25")])
    assert result.model is not None
    assert result.model.params == (("clearance", 0.8), ("N", 25), ("chef_step", 3))


def test_a_derived_param_can_be_overridden_itself() -> None:
    _, result = run([("chef_step", "4")])
    assert result.model is not None
    assert result.model.agent("chef").moves.step == 4  # type: ignore[union-attr]


def test_last_override_wins() -> None:
    _, result = run([("N", "12"), ("N", "14")])
    assert result.model is not None and result.model.param("N") == 14


def test_unknown_name_has_no_span_and_suggests() -> None:
    source, result = run([("Nn", "3")])
    assert result.model is None
    (d,) = result.diagnostics
    assert d.code == errors.BAD_OVERRIDE and d.span == NO_SPAN
    assert d.message == "-D Nn=3: the spec has no param 'Nn'; did you mean 'N'?"
    assert render_pretty(d, source) == f"{KITCHEN}: error[{d.code}]: {d.message}"


def test_override_of_a_name_that_is_not_a_param() -> None:
    _, result = run([("foodprep", "3")])
    (d,) = result.diagnostics
    assert d.message == "-D foodprep=3: 'foodprep' is a region, not a param"


@pytest.mark.parametrize("value", ["abc", "", "1..2", "nan", "inf", "0x10"])
def test_non_numbers_are_rejected(value: str) -> None:
    _, result = run([("N", value)])
    (d,) = result.diagnostics
    assert d.code == errors.BAD_OVERRIDE and d.span == NO_SPAN
    assert d.message == f"-D N={value}: '{value}' is not a number"


def test_an_integer_param_needs_an_integer() -> None:
    _, result = run([("N", "12.5")])
    (d,) = result.diagnostics
    assert d.code == errors.BAD_OVERRIDE
    assert "param 'N' is an integer" in d.message


REAL = """
param r = 0.5
param k = 2
workspace { bounds (0, 0) .. (10, 6) }
robot bot {
  body disc r
  roadmap prm 10 * k seed 1
  place home = (1, 1)
  start home
}
goal g: eventually at == home
"""


def test_a_real_param_accepts_int_text() -> None:
    _, result = run([("r", "1")], REAL)
    m = result.model
    assert m is not None
    assert m.param("r") == 1.0 and isinstance(m.param("r"), float)
    assert m.robot.body == model.DiscBody(1.0)


def test_overridden_value_is_used_in_arithmetic() -> None:
    _, result = run([("k", "7"), ("r", "0.25")], REAL)
    m = result.model
    assert m is not None
    assert m.robot.roadmap == model.PrmRoadmap(70, 1, 8)
    assert m.robot.body == model.DiscBody(0.25)


STEP = """
param N = 20
param s = N / 10
workspace {
  bounds (0, 0) .. (10, 6)
  region floor = rect (1, 1) .. (5, 5) cells N x N
}
robot bot {
  body disc 0.3
  roadmap prm 10 seed 1
  place home = (0.5, 0.5)
  start home
}
agent chef {
  moves in floor step s
}
goal g: eventually at == home
"""


def test_an_override_can_make_the_spec_wrong_at_its_use() -> None:
    source, result = run([("N", "15")], STEP)
    assert result.model is None
    (d,) = result.diagnostics
    assert d.code == errors.TYPE_MISMATCH and d.span.line == 15
    assert source.text.splitlines()[14][d.span.col - 1:d.span.end_col - 1] == "s"
    assert "must be an integer, but this is 1.5" in d.message
    _, ok = run([("N", "30")], STEP)
    assert ok.model is not None and ok.model.agent("chef").moves.step == 3  # type: ignore


def test_an_integer_override_of_an_integer_param_from_a_derived_real() -> None:
    _, result = run([("chef_step", "1.5")])
    (d,) = result.diagnostics
    assert d.code == errors.BAD_OVERRIDE  # chef_step = ceil(...) is an integer param


def test_several_bad_overrides_are_all_reported() -> None:
    _, result = run([("A", "1"), ("N", "x"), ("B", "2")])
    assert [d.message.split(":")[0] for d in result.diagnostics] == ["-D A=1", "-D N=x", "-D B=2"]
