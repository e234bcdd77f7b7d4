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


def _fixtures(kitchen: int, room1: int, room2: int) -> list[tuple[str, tuple[tuple[str, str], ...]]]:
    """The fixture specs with distances, at the given sizes."""
    return [("specs/kitchen.tmp", (("N", str(kitchen)),)), ("specs/kitchen_energy.tmp", ()),
            ("specs/room.tmp", (("chefs", "1"), ("N", str(room1)))),
            ("specs/room.tmp", (("chefs", "2"), ("N", str(room2)))), ("specs/warehouse.tmp", ())]


@pytest.mark.parametrize("spec, overrides", _fixtures(12, 16, 8) + [("examples/yard.tmp", ())])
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


# ---------------------------------------------------------------- orderings by bounds


def _orderings(game) -> list[model.Compare]:
    return sorted({node for e in game_expressions(game) for node in e.walk()
                   if isinstance(node, model.Compare) and node.op in ("<", "<=", ">", ">=")
                   and (isinstance(node.left, model.Distance) or isinstance(node.right, model.Distance))},
                  key=repr)


def _flipped(node: model.Compare) -> model.Compare:
    """The same test with its sides swapped (`a >= b` as `b <= a`)."""
    flip = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}
    return model.Compare(flip[node.op], node.right, node.left)


@pytest.mark.parametrize("spec, overrides", _fixtures(40, 40, 16))
def test_distance_orderings_by_bounds_equal_the_exact_tables(spec, overrides, monkeypatch):
    """The bounded ordering (sqrt, then `hypot_exact` only near the bound) gives the table
    the exact distances give, at the specs' own bounds and at bounds placed exactly on the
    distances of their cells (so many cells are undecided by the bounds)."""
    from tmpdsl.game import vectorize

    result = compile_spec(Source.from_file(ROOT / spec),
                          CompileOptions(overrides=overrides, until="lower", use_cache=False))
    game = result.game
    assert game is not None
    undecided = []
    exact_fn = vectorize.hypot_exact

    def counting(dx, dy):
        undecided.append(np.size(dx))
        return exact_fn(dx, dy)

    tests = []
    for node in _orderings(game):
        tests += [node, _flipped(node)]
        # Bounds on the distances themselves: some cell's exact distance, and that +- EPS.
        distance = node.left if isinstance(node.left, model.Distance) else node.right
        values = np.unique(np.asarray(Vectorizer(game).value(distance).arr))
        for v in (values[len(values) // 3], values[len(values) // 2]):
            for bound in (float(v), float(v) + model.EPS, float(v) - model.EPS):
                for op in ("<", "<=", ">", ">="):
                    tests.append(model.Compare(op, distance, model.Const(bound, model.RealT())))
    assert tests
    for test in tests:
        monkeypatch.setattr(vectorize, "hypot_exact", counting)
        fast = Vectorizer(game).boolean(test)
        monkeypatch.setattr(vectorize, "_BOUNDED_MIN", 1 << 62)  # the exact tables
        monkeypatch.setattr(vectorize, "hypot_exact", exact_fn)
        exact = Vectorizer(game).boolean(test)
        monkeypatch.undo()
        assert fast.shape == exact.shape and np.array_equal(fast, exact), test
    if spec != "specs/warehouse.tmp":
        assert sum(undecided) > 0  # the bounds left cells to the exact distances
