"""Swept parameters: `-D NAME=VALUES` texts -> axes of exact decimal values -> points.

VALUES is a comma-separated list whose items are numbers (`10`, `-0.5`, `1e-3` is not one:
ASCII decimal numbers only) or inclusive ranges `start:stop:step`. A range's values are
`start + k * step` computed in decimal arithmetic, so `0.8:1.6:0.1` is exactly 0.8, 0.9, ...,
1.6 (nine values, no 1.5999999): the stop is included when the steps land on it, and never
passed. Values are kept as canonical text (`0.80` and `.8` are both `0.8`) because the checker
takes `-D` values as text and the results name points by them.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation

# ASCII only: Decimal() and float() would also take '٣', 'NaN', 'Infinity' and '1e5'.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)\Z", re.ASCII)
_NAME = re.compile(r"[A-Za-z_][A-Za-z_0-9]*\Z", re.ASCII)
MAX_POINTS = 100_000  # a typo such as 0:1000:0.001 should be an error, not a day's sweep


class SweepUsageError(ValueError):
    """A malformed `-D` or sweep option: reported as a usage error (exit 2)."""


@dataclass(frozen=True)
class Axis:
    """One swept (or fixed, with a single value) parameter."""

    name: str
    values: tuple[str, ...]

    @property
    def swept(self) -> bool:
        return len(self.values) > 1

    @property
    def integral(self) -> bool:
        return all("." not in v for v in self.values)


@dataclass(frozen=True)
class Point:
    """A point of the sweep: one value per axis, in axis order."""

    params: tuple[tuple[str, str], ...]

    @property
    def id(self) -> str:
        return ",".join(f"{n}={v}" for n, v in self.params)

    def value(self, name: str) -> str:
        return dict(self.params)[name]

    def with_value(self, name: str, value: str) -> Point:
        return Point(tuple((n, value if n == name else v) for n, v in self.params))


def canonical(number: Decimal) -> str:
    """Shortest plain text of a decimal: 0.80 -> 0.8, 10 -> 10, -0 -> 0 (never exponents)."""
    text = format(number.normalize(), "f")
    return "0" if text in ("-0", "+0") else text


def parse_number(text: str, what: str) -> Decimal:
    text = text.strip()
    if not _NUMBER.match(text):
        raise SweepUsageError(f"{what}: {text!r} is not a number (ASCII digits, an optional sign "
                              "and decimal point)")
    try:
        return Decimal(text)
    except InvalidOperation:  # unreachable after the regular expression; kept for safety
        raise SweepUsageError(f"{what}: {text!r} is not a number") from None


def range_values(start: Decimal, stop: Decimal, step: Decimal, what: str) -> list[Decimal]:
    """`start:stop:step`, stop included when reached; a negative step counts down."""
    if step == 0:
        raise SweepUsageError(f"{what}: the step of a range cannot be 0")
    if (stop - start) * step < 0:
        raise SweepUsageError(f"{what}: a range from {canonical(start)} to {canonical(stop)} "
                              f"needs a {'positive' if stop > start else 'negative'} step")
    count = int((stop - start) / step) + 1  # Decimal division: exact for decimal inputs
    if count > MAX_POINTS:
        raise SweepUsageError(f"{what}: {count:,} values (more than {MAX_POINTS:,})")
    return [start + k * step for k in range(count)]


def parse_axis(text: str) -> Axis:
    """`NAME=ITEM,ITEM,...` where an ITEM is a number or `start:stop:step`."""
    name, sep, values_text = text.partition("=")
    name = name.strip()
    if not sep or not _NAME.match(name):
        raise SweepUsageError(f"-D expects NAME=VALUES, got {text!r}")
    what = f"-D {name}"
    values: list[str] = []
    for item in values_text.split(","):
        item = item.strip()
        if not item:
            raise SweepUsageError(f"{what}: empty value in {values_text!r}")
        parts = item.split(":")
        if len(parts) == 1:
            numbers = [parse_number(item, what)]
        elif len(parts) == 3:
            start, stop, step = (parse_number(p, what) for p in parts)
            numbers = range_values(start, stop, step, what)
        else:
            raise SweepUsageError(f"{what}: {item!r}: a range is start:stop:step")
        for number in numbers:
            value = canonical(number)
            if value not in values:  # the first occurrence keeps its place
                values.append(value)
    return Axis(name, tuple(values))


def merge_axes(axes: list[Axis]) -> tuple[Axis, ...]:
    """The last `-D` for a name wins (as in `tmpc SPEC -D`), keeping its first position."""
    by_name: dict[str, Axis] = {}
    for axis in axes:
        by_name[axis.name] = axis
    order = list(dict.fromkeys(a.name for a in axes))
    return tuple(by_name[n] for n in order)


def grid(axes: tuple[Axis, ...]) -> list[Point]:
    """The cartesian product, the first axis varying slowest (as nested loops read)."""
    total = 1
    for axis in axes:
        total *= len(axis.values)
    if total > MAX_POINTS:
        raise SweepUsageError(f"the sweep has {total:,} points (more than {MAX_POINTS:,})")
    names = [a.name for a in axes]
    return [Point(tuple(zip(names, combo)))
            for combo in itertools.product(*(a.values for a in axes))]


def midpoint(low: str, high: str, integral: bool) -> str | None:
    """The value halfway between two (None when integers are adjacent or equal)."""
    a, b = Decimal(low), Decimal(high)
    if integral:
        if abs(b - a) <= 1:
            return None
        return canonical((a + b) // 2)  # Decimal // truncates toward 0: still between
    if a == b:
        return None
    return canonical((a + b) / 2)
