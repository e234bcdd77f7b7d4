"""The agents' moves on their grids as array operations (arrays over cells -> arrays).

A member moves at most `step` cells along each axis per round, clipped at the grid's edge,
so "every answer" and "some answer" over its cell moves are separable min/max filters along
the cell axes: `window_filter`, shared by the exact engine, the ranked engine, the CEGIS
generalization and the set-based verifier.
"""

from __future__ import annotations

import numpy as np


def _sl(ndim: int, axis: int, start: int | None, stop: int | None) -> tuple[slice, ...]:
    idx = [slice(None)] * ndim
    idx[axis] = slice(start, stop)
    return tuple(idx)


def window_filter(a: np.ndarray, axis: int, s: int, op: np.ufunc, identity: object) -> np.ndarray:
    """out[i] = op over a[j] for |j - i| <= s along `axis`, clipped at the edges (a new
    array). `op` is np.logical_and (erosion of bools) or np.maximum (dilation of ranks)."""
    n = a.shape[axis]
    nd = a.ndim
    if s <= 0 or n == 1:
        same: np.ndarray = a.copy()
        return same
    if s >= n - 1:  # the window always covers the whole axis
        red = op.reduce(a, axis=axis, keepdims=True)
        whole: np.ndarray = np.broadcast_to(red, a.shape).copy()
        return whole
    if s <= 2:
        out: np.ndarray = a.copy()
        for d in range(1, s + 1):
            lo, hi = out[_sl(nd, axis, None, -d)], out[_sl(nd, axis, d, None)]
            op(lo, a[_sl(nd, axis, d, None)], out=lo)
            op(hi, a[_sl(nd, axis, None, -d)], out=hi)
        return out
    # Doubling without padding: F[j] = op a[j .. min(j + s, n - 1)] (windows of s + 1,
    # clipped at the end), built from power-of-two windows; then
    # out[i] = F[max(0, i - s)] op F[min(i, n - 1 - s)], which covers exactly
    # [max(0, i - s), min(n - 1, i + s)] (both halves lie inside it and overlap or touch).
    F = a.copy()
    T = np.empty_like(a)  # ping-pong buffer: in-place shifted ops would copy their input

    def shift_op(F: np.ndarray, T: np.ndarray, k: int) -> None:
        op(F[_sl(nd, axis, 0, n - k)], F[_sl(nd, axis, k, n)], out=T[_sl(nd, axis, 0, n - k)])
        T[_sl(nd, axis, n - k, n)] = F[_sl(nd, axis, n - k, n)]

    length = 1
    while 2 * length <= s + 1:
        shift_op(F, T, length)
        F, T = T, F
        length *= 2
    d = s + 1 - length
    if d:
        shift_op(F, T, d)
        F, T = T, F
    del T
    out = np.empty_like(a)
    out[_sl(nd, axis, 0, n - s)] = F[_sl(nd, axis, 0, n - s)]
    out[_sl(nd, axis, n - s, n)] = F[_sl(nd, axis, n - 1 - s, n - s)]
    head = out[_sl(nd, axis, s, n)]
    op(head, F[_sl(nd, axis, 0, n - s)], out=head)
    tail = out[_sl(nd, axis, 0, s)]
    op(tail, F[_sl(nd, axis, 0, 1)], out=tail)
    return out



__all__ = ["window_filter"]
