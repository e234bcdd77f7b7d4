"""Row runs: convex shapes in the plane drawn on a grid of cell centres, column by column.

A convex set meets each column of a grid in one run of consecutive rows, so a shape costs
one interval per column it spans instead of one test per cell. `tmpdsl.game.bodies` uses
runs to find, for every piece of geometry and pose, the few cells near it where its exact
bounds must be evaluated and the many cells well inside it that are certainly hit.

The grid is given by its sorted column centres `xs` and row centres `ys`. Shapes come in
batches of M; a batch's columns are an (M, K) array, K the most columns any of them spans.
Every span function takes (M, K) x-coordinates (or anything broadcasting to them) and
returns the closed y-interval of the shape over that x; an empty interval is (inf, -inf).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Columns:
    """The grid columns each of M shapes may meet: `col` (M, K) indices, `x` their centres,
    `valid` those inside the shape's x-range (the rest pad the batch to K)."""

    col: np.ndarray
    x: np.ndarray
    valid: np.ndarray


@dataclasses.dataclass(frozen=True)
class Runs:
    """Row intervals [lo, hi) in column `col`, one per (shape, column) that meets a cell;
    `shape` is the index of the shape in its batch."""

    shape: np.ndarray
    col: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def columns(xs: np.ndarray, x0: np.ndarray, x1: np.ndarray) -> Columns:
    """The columns whose centres lie in [x0, x1] (one range per shape, arrays of M)."""
    lo = np.searchsorted(xs, x0, "left")
    hi = np.searchsorted(xs, x1, "right")
    width = int((hi - lo).max(initial=0)) if len(xs) else 0
    col = lo[:, None] + np.arange(width)[None, :]
    valid = col < hi[:, None]
    col = np.minimum(col, max(len(xs) - 1, 0))  # padding points at a real column, masked
    x = xs[col] if len(xs) else np.zeros(col.shape)
    return Columns(col, x, valid)


def _empty_where(gap2: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    missing = gap2 < 0
    return np.where(missing, np.inf, lo), np.where(missing, -np.inf, hi)


def disc_span(x: np.ndarray, cx: np.ndarray, cy: np.ndarray, radius: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The closed disc of `radius` about (cx, cy); a negative radius is the empty set."""
    gap2 = np.where(radius >= 0, radius * radius - (x - cx) ** 2, -1.0)
    half = np.sqrt(np.maximum(gap2, 0.0))
    return _empty_where(gap2, cy - half, cy + half)


def rounded_box_span(x: np.ndarray, cx: np.ndarray, cy: np.ndarray, hx: np.ndarray,
                     hy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The points within `radius` of the axis-aligned box (cx ± hx, cy ± hy)."""
    out = np.maximum(np.abs(x - cx) - hx, 0.0)
    gap2 = radius * radius - out * out if radius >= 0 else np.full(np.shape(out), -1.0)
    half = hy + np.sqrt(np.maximum(gap2, 0.0))
    return _empty_where(gap2, cy - half, cy + half)


def runs(cols: Columns, ys: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> Runs:
    """The rows whose centres lie in [y0, y1] at each shape's columns."""
    lo = np.searchsorted(ys, y0, "left")
    hi = np.searchsorted(ys, y1, "right")
    keep = cols.valid & (hi > lo)
    shape = np.nonzero(keep)[0]
    return Runs(shape, cols.col[keep], lo[keep], hi[keep])


def paint(found: Runs, n_cols: int, n_rows: int) -> np.ndarray:
    """The (n_cols, n_rows) cells that some run covers."""
    size = n_cols * (n_rows + 1)
    base = found.col * (n_rows + 1)
    edges = (np.bincount(base + found.lo, minlength=size)
             - np.bincount(base + found.hi, minlength=size))
    covered: np.ndarray = edges.reshape(n_cols, n_rows + 1).cumsum(axis=1)[:, :n_rows] > 0
    return covered


def cells(found: Runs, known: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(shape, col, row) of every cell of the runs that is not `known` (a bool grid): runs
    inside the known cells are skipped whole, counted by prefix sums per column."""
    prefix = np.zeros((known.shape[0], known.shape[1] + 1), dtype=np.int64)
    np.cumsum(known, axis=1, out=prefix[:, 1:])
    length = found.hi - found.lo
    unknown = prefix[found.col, found.hi] - prefix[found.col, found.lo] < length
    shape, col, lo, length = found.shape[unknown], found.col[unknown], found.lo[unknown], length[unknown]
    run = np.repeat(np.arange(len(length)), length)
    row = lo[run] + np.arange(int(length.sum())) - np.repeat(np.cumsum(length) - length, length)
    col = col[run]
    fresh = ~known[col, row]
    return shape[run][fresh], col[fresh], row[fresh]


__all__ = ["Columns", "Runs", "cells", "columns", "disc_span", "paint", "rounded_box_span", "runs"]
