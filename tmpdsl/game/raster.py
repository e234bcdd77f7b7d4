"""Row runs: convex shapes in the plane drawn on a grid of cell centres, column by column.

A convex set meets each column of a grid in one run of consecutive rows, so a shape costs
one interval per column it spans instead of one test per cell. `tmpdsl.game.bodies` uses
runs to find, for every piece of geometry and pose, the few cells near it where its exact
bounds must be evaluated and the many cells well inside it that are certainly hit.

The grid is given by its evenly spaced column and row centres (`Axis`). Shapes come in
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


@dataclasses.dataclass(frozen=True)
class Axis:
    """Evenly spaced cell centres `first + i * step`, i < count (a region's columns or rows).
    Indices come from arithmetic, not a search: exact up to ~1e-12 of a step, which callers
    cover by padding their shapes."""

    first: float
    step: float
    count: int

    @staticmethod
    def of(centres: np.ndarray) -> Axis:
        count = len(centres)
        first = float(centres[0]) if count else 0.0
        step = float(centres[-1] - centres[0]) / (count - 1) if count > 1 else 1.0
        if count > 1 and not (step > 0 and np.allclose(np.diff(centres), step, rtol=1e-9, atol=0)):
            raise ValueError("cell centres must be increasing and evenly spaced")
        return Axis(first, step, count)

    def part(self, indices: slice) -> Axis:
        """The centres indices.start .. indices.stop - 1 (a window of the grid)."""
        return Axis(self.first + indices.start * self.step, self.step, indices.stop - indices.start)

    def centres(self, index: np.ndarray) -> np.ndarray:
        at: np.ndarray = self.first + index * self.step
        return at

    def first_at_or_after(self, v: np.ndarray) -> np.ndarray:
        """The first index whose centre is >= v (count if none), per value."""
        at = np.ceil((np.asarray(v) - self.first) / self.step)
        index: np.ndarray = np.clip(at, 0, self.count).astype(np.int64)
        return index

    def after_last_at_or_before(self, v: np.ndarray) -> np.ndarray:
        """One past the last index whose centre is <= v (0 if none), per value."""
        at = np.floor((np.asarray(v) - self.first) / self.step) + 1
        index: np.ndarray = np.clip(at, 0, self.count).astype(np.int64)
        return index


def columns(xs: Axis, x0: np.ndarray, x1: np.ndarray) -> Columns:
    """The columns whose centres lie in [x0, x1] (one range per shape, arrays of M)."""
    lo = xs.first_at_or_after(x0)
    hi = xs.after_last_at_or_before(x1)
    width = int((hi - lo).max(initial=0))
    col = lo[:, None] + np.arange(width)[None, :]
    valid = col < hi[:, None]
    return Columns(col, xs.centres(col), valid)


def _span(cy: np.ndarray, gap2: np.ndarray, extra: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """[cy - h, cy + h] with h = extra + sqrt(gap2); empty where gap2 < 0."""
    half = np.sqrt(np.maximum(gap2, 0.0))
    half += extra
    np.copyto(half, -np.inf, where=gap2 < 0)  # (inf, -inf): no row
    return cy - half, cy + half


def disc_span(x: np.ndarray, cx: np.ndarray, cy: np.ndarray, radius: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The closed disc of `radius` about (cx, cy); a negative radius is the empty set."""
    dx = x - cx
    dx *= dx
    return _span(cy, radius * np.abs(radius) - dx, 0.0)


def rounded_box_span(x: np.ndarray, cx: np.ndarray, cy: np.ndarray, hx: np.ndarray,
                     hy: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The points within `radius` of the axis-aligned box (cx ± hx, cy ± hy); a negative
    radius is the empty set."""
    out = np.abs(x - cx)
    out -= hx
    np.maximum(out, 0.0, out=out)
    out *= out
    return _span(cy, radius * abs(radius) - out, hy)


def runs(cols: Columns, ys: Axis, y0: np.ndarray, y1: np.ndarray) -> Runs:
    """The rows whose centres lie in [y0, y1] at each shape's columns."""
    lo = ys.first_at_or_after(y0)
    hi = ys.after_last_at_or_before(y1)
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


__all__ = ["Axis", "Columns", "Runs", "cells", "columns", "disc_span", "paint", "rounded_box_span", "runs"]
