"""`-D NAME=VALUES` for sweeps: lists, inclusive decimal ranges without float drift, ASCII
numbers only, grid order, bisection midpoints; and `tmpc check` never loading Dask."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support import ROOT
from tmpdsl.sweep.params import (
    Axis,
    Point,
    SweepUsageError,
    grid,
    merge_axes,
    midpoint,
    parse_axis,
)


@pytest.mark.parametrize("text, values", [
    ("N=10,20,40", ("10", "20", "40")),
    ("N=10:40:10", ("10", "20", "30", "40")),  # the stop is included when reached
    ("N=10:45:10", ("10", "20", "30", "40")),  # and never passed
    ("safe=0.8:1.6:0.1", ("0.8", "0.9", "1", "1.1", "1.2", "1.3", "1.4", "1.5", "1.6")),
    ("safe=0:1:0.3", ("0", "0.3", "0.6", "0.9")),
    ("x=1:-1:-0.5", ("1", "0.5", "0", "-0.5", "-1")),
    ("x=0.10, .2 ,+3", ("0.1", "0.2", "3")),  # canonical text
    ("x=1,1.0,2,1:2:1", ("1", "2")),  # duplicates keep their first place
    ("x=0.7", ("0.7",)),
    ("x=-0", ("0",)),
])
def test_values(text, values):
    assert parse_axis(text).values == values


def test_a_long_decimal_range_has_no_drift():
    values = parse_axis("x=0:10:0.01").values
    assert len(values) == 1001 and values[-1] == "10" and values[333] == "3.33"


@pytest.mark.parametrize("text, message", [
    ("N", "NAME=VALUES"),
    ("=1", "NAME=VALUES"),
    ("9N=1", "NAME=VALUES"),
    ("N=", "empty value"),
    ("N=1,,2", "empty value"),
    ("N=1:2", "start:stop:step"),
    ("N=1:5:0", "cannot be 0"),
    ("N=5:1:1", "negative step"),
    ("N=1:5:-1", "positive step"),
    ("N=1e3", "not a number"),
    ("N=nan", "not a number"),
    ("N=inf", "not a number"),
    ("N=\u0663", "not a number"),  # ARABIC-INDIC DIGIT THREE: Decimal() would take it
    ("N=1_000", "not a number"),
    ("N=0:1000000:1", "more than"),
])
def test_malformed_values_are_usage_errors(text, message):
    with pytest.raises(SweepUsageError, match=message):
        parse_axis(text)


def test_grid_is_the_product_first_axis_slowest():
    axes = merge_axes([parse_axis("a=1,2"), parse_axis("b=0.5:1:0.5"), parse_axis("c=7")])
    assert [p.id for p in grid(axes)] == ["a=1,b=0.5,c=7", "a=1,b=1,c=7", "a=2,b=0.5,c=7",
                                          "a=2,b=1,c=7"]


def test_the_last_define_of_a_name_wins_in_its_first_place():
    axes = merge_axes([parse_axis("a=1"), parse_axis("b=2"), parse_axis("a=3,4")])
    assert axes == (Axis("a", ("3", "4")), Axis("b", ("2",)))


def test_too_many_points_is_an_error():
    axes = (parse_axis("a=1:1000:1"), parse_axis("b=1:1000:1"))
    with pytest.raises(SweepUsageError, match="1,000,000 points"):
        grid(axes)


@pytest.mark.parametrize("low, high, integral, mid", [
    ("4", "8", True, "6"), ("4", "7", True, "5"), ("4", "5", True, None), ("-5", "-2", True, "-3"),
    ("0.6", "1", False, "0.8"), ("0.6", "0.65", False, "0.625"), ("1", "1", False, None),
])
def test_midpoint(low, high, integral, mid):
    assert midpoint(low, high, integral) == mid


def test_points_name_themselves():
    p = Point((("N", "6"), ("safe", "0.8")))
    assert p.id == "N=6,safe=0.8" and p.value("safe") == "0.8"
    assert p.with_value("N", "7").id == "N=7,safe=0.8"


def test_check_does_not_import_dask():
    """Start-up time: only `tmpc sweep` pays for Dask."""
    code = ("import sys; from tmpdsl.cli import main; rc = main(['check', 'specs/door.tmp']); "
            "print(rc, sorted(m for m in sys.modules if m.split('.')[0] in "
            "('dask', 'distributed', 'pyarrow')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120, check=False)
    assert done.stdout.strip().splitlines()[-1] == "0 []", done.stderr
