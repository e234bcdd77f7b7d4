"""`vectorize.hypot_exact`: `math.hypot`'s bits on arrays (issue #13: the Python call per
element was half of the ranked engine's safety tables at kitchen N = 100). The distance
tables decide cells by comparisons with literals, so a last-bit difference could move a
cell; these tests compare bit for bit with `math.hypot` and, on the fixture specs, every
`distance` table of the vectorizer with `math.hypot` of its offsets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tmpdsl import model
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game.vectorize import Vectorizer, game_expressions, hypot_exact
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]


def _python_hypot(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    array: np.ndarray = np.frompyfunc(math.hypot, 2, 1)(dx, dy).astype(np.float64)
    return array


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a.view(np.int64), b.view(np.int64)))


def _offsets(kind: str, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    if kind == "uniform":
        return rng.random(n) * 20.0, rng.random(n) * 20.0
    if kind == "decimals":  # grid offsets such as 0.1 * k: many exact ties and squares
        return np.round(rng.random(n) * 200.0) / 10.0, np.round(rng.random(n) * 200.0) / 10.0
    if kind == "skewed":
        return rng.random(n) * 1e-3, rng.random(n) * 1e5
    if kind == "log":
        return np.exp(rng.normal(size=n) * 30.0), np.exp(rng.normal(size=n) * 30.0)
    if kind == "signed":
        return rng.normal(size=n) * 5.0, rng.normal(size=n) * 5.0
    assert kind == "integers"
    return rng.integers(0, 60, n).astype(np.float64), rng.integers(0, 60, n).astype(np.float64)


@pytest.mark.parametrize("kind", ["uniform", "decimals", "skewed", "log", "signed", "integers"])
def test_hypot_exact_has_the_bits_of_math_hypot(kind):
    rng = np.random.default_rng(13)
    dx, dy = _offsets(kind, rng, 300_000)
    ours = hypot_exact(dx, dy)
    assert _same_bits(ours, _python_hypot(dx, dy))
    # The same offsets in the other order: hypot's summation order decides the last bit.
    assert _same_bits(hypot_exact(dy, dx), _python_hypot(dy, dx))


def test_the_naive_formulas_would_differ():
    """The tests above can fail: the obvious vectorized formulas differ in the last bit."""
    rng = np.random.default_rng(13)
    dx, dy = _offsets("uniform", rng, 300_000)
    python = _python_hypot(dx, dy)
    assert not _same_bits(np.hypot(dx, dy), python)
    assert not _same_bits(np.sqrt(dx * dx + dy * dy), python)


def test_hypot_exact_broadcasts_and_keeps_zeros():
    rng = np.random.default_rng(5)
    dx = np.abs(rng.random((7, 30, 1)) * 10.0 - 3.0)
    dy = np.abs(rng.random((7, 1, 40)) * 10.0 - 3.0)
    dx[0, :5, 0] = 0.0
    dy[0, 0, :5] = 0.0
    ours = hypot_exact(dx, dy)
    assert ours.shape == (7, 30, 40)
    assert _same_bits(ours, _python_hypot(dx, dy))
    assert ours[0, 0, 0] == 0.0 and not np.signbit(ours[0, 0, 0])


@pytest.mark.parametrize("special", [math.inf, math.nan, 5e-324, 1e-300, 1e300, 2.0 ** -600])
def test_values_outside_the_exact_range_fall_back_to_math_hypot(special):
    dx = np.array([3.0, special, 0.0, 1.5])
    dy = np.array([4.0, 2.0, special, special])
    ours = hypot_exact(dx, dy)
    python = _python_hypot(dx, dy)
    assert np.array_equal(np.isnan(ours), np.isnan(python))
    keep = ~np.isnan(python)
    assert _same_bits(ours[keep], python[keep])


def _distance_nodes(expr: model.Expr) -> list[model.Distance]:
    return [node for node in expr.walk() if isinstance(node, model.Distance)]


@pytest.mark.parametrize("spec, overrides", [
    ("specs/kitchen.tmp", (("N", "12"),)),
    ("specs/kitchen_energy.tmp", ()),
    ("specs/room.tmp", (("chefs", "1"), ("N", "16"))),
    ("specs/room.tmp", (("chefs", "2"), ("N", "8"))),
    ("specs/warehouse.tmp", ()),
    ("examples/yard.tmp", ()),
])
def test_distance_tables_of_the_fixture_specs_are_math_hypot(spec, overrides):
    """Every `distance(...)` of a lowered fixture spec, over its whole state space: the
    vectorizer's table against `math.hypot` of the same rectangle offsets."""
    result = compile_spec(Source.from_file(ROOT / spec),
                          CompileOptions(overrides=overrides, until="lower", use_cache=False))
    game = result.game
    assert game is not None, result.diagnostics
    vec = Vectorizer(game)
    nodes = {node for e in game_expressions(game) for node in _distance_nodes(e)}
    assert nodes, f"{spec} has no distance to test"
    for node in sorted(nodes, key=repr):
        ra, rb = vec._rect(node.a, None), vec._rect(node.b, None)
        dx = np.maximum(np.maximum(rb[0] - ra[2], ra[0] - rb[2]), 0.0)
        dy = np.maximum(np.maximum(rb[1] - ra[3], ra[1] - rb[3]), 0.0)
        table = vec.value(node).arr
        expected = _python_hypot(*np.broadcast_arrays(dx, dy))
        assert _same_bits(np.broadcast_to(table, expected.shape).copy(), expected), node
