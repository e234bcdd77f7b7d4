"""The disc robot's sweep windows and agent-body tables computed for many edges or members
at once (issue #13: a Python step per edge was most of the open room's lowering at N = 40)
equal the one-at-a-time computations they replace, cell for cell."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tmpdsl import model
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game.bodies import DiscBody, box_dilate, sweep_clear, sweep_clear_all
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]

SPECS = [
    ("specs/room.tmp", (("chefs", "1"), ("N", "12"))),
    ("specs/room.tmp", (("chefs", "2"), ("N", "8"))),
    ("specs/kitchen.tmp", (("N", "16"),)),
    ("specs/kitchen_energy.tmp", ()),
    ("specs/warehouse.tmp", ()),
]


def _lowered(spec: str, overrides):
    result = compile_spec(Source.from_file(ROOT / spec),
                          CompileOptions(overrides=overrides, until="lower", use_cache=False))
    assert result.game is not None and result.graph is not None and result.model is not None
    return result


def _grid(game, region: str) -> tuple[np.ndarray, np.ndarray]:
    geo = game.geometry
    cols, rows = geo.region_cells[region]
    return (np.array([geo.cell_xy(region, c, 0)[0] for c in range(cols)]),
            np.array([geo.cell_xy(region, 0, r)[1] for r in range(rows)]))


@pytest.mark.parametrize("spec, overrides", SPECS)
@pytest.mark.parametrize("radius", [0.05, 0.3, 1.1])
def test_batched_sweeps_equal_one_edge_at_a_time(spec, overrides, radius):
    result = _lowered(spec, overrides)
    body_spec = result.model.robot.body
    assert isinstance(body_spec, model.DiscBody)
    body = DiscBody(body_spec.radius, result.graph)
    region = sorted(result.game.geometry.region_cells)[0]
    xs, ys = _grid(result.game, region)
    edges = [(e.a, e.b) for e in result.graph.edges] + [(e.b, e.a) for e in result.graph.edges[:20]]
    batched = body.along_edges(edges, xs, ys, radius)
    assert set(batched) == set(edges)
    hits = 0
    for a, b in edges:
        want, got = body.along_edge(a, b, xs, ys, radius), batched[a, b]
        assert (got.cols, got.rows) == (want.cols, want.rows), (a, b)
        assert got.hit.shape == want.hit.shape and np.array_equal(got.hit, want.hit), (a, b)
        hits += int(want.hit.sum())
    assert hits > 0


def test_a_batch_of_far_edges_hits_nothing():
    result = _lowered(*SPECS[0])
    body = DiscBody(0.3, result.graph)
    xs, ys = _grid(result.game, sorted(result.game.geometry.region_cells)[0])
    far = body.along_edges([(e.a, e.b) for e in result.graph.edges], xs + 100.0, ys, 0.3)
    assert all(w.hit.size == 0 or not w.hit.any() for w in far.values())


@pytest.mark.parametrize("spec, overrides", SPECS[:3])
@pytest.mark.parametrize("step", [0, 1, 3])
def test_batched_sweep_checks_equal_one_window_at_a_time(spec, overrides, step):
    result = _lowered(spec, overrides)
    body = DiscBody(0.2, result.graph)
    region = sorted(result.game.geometry.region_cells)[0]
    xs, ys = _grid(result.game, region)
    edges = [(e.a, e.b) for e in result.graph.edges]
    windows = body.along_edges(edges, xs, ys, 0.3)
    rng = np.random.default_rng(step)
    allowed = rng.random((len(xs), len(ys))) > 0.2
    batched = sweep_clear_all([windows[e] for e in edges], allowed, step)
    blocked = 0
    for e, (grown, clear) in zip(edges, batched):
        want_grown, want_clear = sweep_clear(windows[e], allowed, step)
        assert grown == want_grown and np.array_equal(clear, want_clear), e
        blocked += int((~want_clear).sum())
    assert blocked > 0


def _dilate_by_shifts(mask: np.ndarray, step: int) -> np.ndarray:
    """The shift-and-or dilation `box_dilate` was (one pass per cell of the step)."""
    out = mask
    for axis in range(mask.ndim):
        grown = out.copy()
        n = out.shape[axis]
        for d in range(1, min(step, n - 1) + 1):
            lo = [slice(None)] * mask.ndim
            hi = [slice(None)] * mask.ndim
            lo[axis], hi[axis] = slice(0, n - d), slice(d, n)
            grown[tuple(lo)] |= out[tuple(hi)]
            grown[tuple(hi)] |= out[tuple(lo)]
        out = grown
    return out


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (7, 5), (30, 41), (3, 12, 9)])
@pytest.mark.parametrize("step", [0, 1, 2, 3, 4, 7, 40])
def test_box_dilate_is_the_shift_and_or_dilation(shape, step):
    rng = np.random.default_rng(len(shape) * 100 + step)
    for density in (0.02, 0.2):
        mask = rng.random(shape) < density
        want = _dilate_by_shifts(mask, step)
        assert np.array_equal(box_dilate(mask, step), want)
        if len(shape) == 3:  # a stack of grids: the leading axis left alone
            stacked = box_dilate(mask, step, axes=(1, 2))
            for k in range(shape[0]):
                assert np.array_equal(stacked[k], _dilate_by_shifts(mask[k], step))
