"""Sets of states as products of per-member sets (CEGIS's removed and wrong sets).

A `Cube` is the states with one robot part whose member k's local state lies in `sets[k]`
(None: anywhere); a union of cubes is kept as a list of such products. These are the plain
operations on them: intersection, inclusion, a compaction that merges products differing
in one member, and the one-round dilation of a member's cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tmpdsl import model
from tmpdsl.game.game import State
from tmpdsl.game.grid import window_filter
from tmpdsl.synth.cegis.rank import Part


@dataclass(frozen=True)
class Cube:
    """The states with robot part `part` whose member k's local state lies in `sets[k]`
    (None: anywhere)."""

    part: Part
    sets: tuple[np.ndarray | None, ...]
    point: State | None = None  # set when the cube is the single state `point`


def conjuncts(e: model.Expr) -> list[model.Expr]:
    if isinstance(e, model.BoolOp) and e.op == "and":
        return conjuncts(e.left) + conjuncts(e.right)
    return [e]


def dilate(arr: np.ndarray, step: int, axes: tuple[int, ...]) -> np.ndarray:
    """Cells within `step` along each of `axes` of a True cell (Chebyshev dilation)."""
    out: np.ndarray = arr.copy()
    for ax in axes:
        out = window_filter(out, ax, step, np.logical_or, False)
    return out


def intersect(a: list[np.ndarray | None], b: list[np.ndarray | None] | tuple[np.ndarray | None, ...]
               ) -> list[np.ndarray | None] | None:
    out: list[np.ndarray | None] = []
    for x, y in zip(a, b):
        if x is None:
            out.append(y)
        elif y is None:
            out.append(x)
        else:
            z = x & y
            if not z.any():
                return None
            out.append(z)
    return out


def compact(pieces: list[list[np.ndarray | None]]) -> list[list[np.ndarray | None]]:
    """The same union of products with fewer products: merge products that agree on every
    member but one, drop duplicates and (for short lists) products inside another."""
    if not pieces:
        return pieces
    n = len(pieces[0])
    if n == 1:
        if any(p[0] is None for p in pieces):
            return [[None]]
        return [[np.logical_or.reduce([p[0] for p in pieces if p[0] is not None])]]
    if n == 2:
        return canonical_pair(pieces)

    def key_without(p: list[np.ndarray | None], k: int) -> tuple[object, ...]:
        return tuple(("*",) if j == k else (None if a is None else a.tobytes()) for j, a in enumerate(p))

    uniq: dict[tuple[object, ...], list[np.ndarray | None]] = {}
    for p in pieces:
        uniq.setdefault(key_without(p, -1), p)
    pieces = list(uniq.values())
    changed = True
    while changed and len(pieces) > 1:
        changed = False
        for k in range(n):
            groups: dict[tuple[object, ...], list[list[np.ndarray | None]]] = {}
            for p in pieces:
                groups.setdefault(key_without(p, k), []).append(p)
            if len(groups) == len(pieces):
                continue
            merged_list = []
            for g in groups.values():
                if len(g) == 1:
                    merged_list.append(g[0])
                    continue
                merged = list(g[0])
                if any(p[k] is None for p in g):
                    merged[k] = None
                else:
                    union = np.logical_or.reduce([x for x in (p[k] for p in g) if x is not None])
                    merged[k] = None if union.all() else union
                merged_list.append(merged)
            pieces = merged_list
            changed = True
    if len(pieces) <= 48:
        pieces = [p for i, p in enumerate(pieces)
                  if not any(j != i and subset(p, q) and (not subset(q, p) or j < i)
                             for j, q in enumerate(pieces))]
    return pieces


def canonical_pair(pieces: list[list[np.ndarray | None]]) -> list[list[np.ndarray | None]]:
    """A union of products over two members in canonical form: group the first (or the
    second, whichever gives fewer products) member's states by the set of the other
    member's states they pair with."""
    shapes: list[tuple[int, ...] | None] = []
    for k in range(2):
        shape = next((x.shape for x in (p[k] for p in pieces) if x is not None), None)
        shapes.append(shape)
    best: list[list[np.ndarray | None]] | None = None
    for k in (0, 1):
        o = 1 - k
        if shapes[k] is None or shapes[o] is None:
            # One member is unrestricted in every product: a single product suffices.
            other = [p[o] for p in pieces]
            if shapes[k] is None:
                if any(x is None for x in other):
                    out_o = None
                else:
                    out_o = np.logical_or.reduce(other)  # type: ignore[arg-type]
                res: list[np.ndarray | None] = [None, None]
                res[o] = out_o
                return [res]
            continue
        size_k, size_o = math.prod(shapes[k]), math.prod(shapes[o])  # type: ignore[arg-type]
        a = np.array([np.ones(size_k, dtype=np.bool_) if x is None else x.reshape(-1)
                      for x in (p[k] for p in pieces)])
        b = np.array([np.ones(size_o, dtype=np.bool_) if x is None else x.reshape(-1)
                      for x in (p[o] for p in pieces)])
        # Member-k states grouped by the products containing them, then by the member-o
        # states they pair with.
        signatures = np.ascontiguousarray(np.packbits(a, axis=0).T)
        width = signatures.shape[1]
        keys = signatures.view(np.dtype((np.void, width))).ravel()
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        by_slice: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        for g, state in enumerate(first.tolist()):
            inside = np.flatnonzero(a[:, state])
            if inside.size == 0:
                continue
            row = np.logical_or.reduce(b[inside], axis=0)
            key = row.tobytes()
            group = inverse == g
            if key in by_slice:
                by_slice[key][1][group] = True
            else:
                by_slice[key] = (row, group.copy())
        out: list[list[np.ndarray | None]] = []
        for row, flat in by_slice.values():
            mask = flat.reshape(shapes[k])
            res2: list[np.ndarray | None] = [None, None]
            res2[k] = None if mask.all() else mask
            res2[o] = None if row.all() else row.reshape(shapes[o])
            out.append(res2)
        if best is None or len(out) < len(best):
            best = out
    assert best is not None
    return best


def subset(a: list[np.ndarray | None], b: list[np.ndarray | None]) -> bool:
    for x, y in zip(a, b):
        if y is None:
            continue
        if x is None:
            if not y.all():
                return False
        elif (x & ~y).any():
            return False
    return True


def sets_key(sets: tuple[np.ndarray | None, ...] | list[np.ndarray | None]) -> tuple[object, ...]:
    return tuple(None if a is None else a.tobytes() for a in sets)


__all__ = ["Cube", "canonical_pair", "compact", "conjuncts", "dilate", "intersect", "sets_key", "subset"]
