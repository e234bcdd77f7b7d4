"""The ranked engine's product pruning (`ranked._prune`: its containment tests on packed
bits) keeps exactly the products, in the order, of the unpacked reference below, on random
unions with empty, duplicate and dominated products."""

from __future__ import annotations

import math
import random

import numpy as np

from tmpdsl.synth import ranked

Products = list[tuple[int, tuple[np.ndarray, ...]]]


def _reference_prune(products: Products) -> Products:
    """The pruning as the bool rows computed it (before the packed containment tests)."""
    if not products:
        return []
    members = len(products[0][1])
    rows = (np.stack([np.concatenate([s.reshape(-1) for s in sets]) for _, sets in products])
            if members else np.zeros((len(products), 0), dtype=bool))
    ends = np.cumsum([s.size for s in products[0][1]])
    starts = [0, *ends[:-1].tolist()]
    counts = (np.stack([np.count_nonzero(rows[:, a:b], axis=1) for a, b in zip(starts, ends.tolist())])
              if members else None)
    sized = []
    for j, (move, sets) in enumerate(products):
        if counts is not None and counts[:, j].min() == 0:
            continue
        size = sum(math.log(int(c)) for c in counts[:, j]) if counts is not None else 0
        sized.append((size, move, sets, j))
    sized.sort(key=lambda t: -t[0])
    kept: Products = []
    outside = np.empty((ranked.MAX_PRODUCTS, rows.shape[1]), dtype=bool)
    for _, move, sets, j in sized:
        row = rows[j]
        if kept and not np.any(row[None, :] & outside[:len(kept)], axis=1).all():
            continue
        outside[len(kept)] = ~row
        kept.append((move, sets))
        if len(kept) >= ranked.MAX_PRODUCTS:
            break
    return kept


def _random_products(rng: random.Random, members: int, shape: tuple[int, int], count: int) -> Products:
    out: Products = []
    for _ in range(count):
        kind = rng.random()
        if out and kind < 0.2:  # a duplicate
            out.append(out[rng.randrange(len(out))])
            continue
        if out and kind < 0.45:  # inside an earlier product
            _, sets = out[rng.randrange(len(out))]
            out.append((rng.randrange(5), tuple(s & (np.random.default_rng(rng.randrange(1 << 30))
                                                      .random(shape) < 0.7) for s in sets)))
            continue
        gen = np.random.default_rng(rng.randrange(1 << 30))
        density = rng.choice([0.0, 0.2, 0.5, 0.6])
        out.append((rng.randrange(5), tuple(gen.random(shape) < density for _ in range(members))))
    return out


def _key(products: Products) -> list[tuple[int, tuple[bytes, ...]]]:
    return [(m, tuple(s.tobytes() for s in sets)) for m, sets in products]


def test_prune_keeps_what_the_reference_keeps() -> None:
    rng = random.Random(11)
    kept_sizes = set()
    for members, shape in [(0, (3, 3)), (1, (5, 7)), (2, (9, 4)), (2, (13, 13)), (3, (3, 11))]:
        for count in (1, 3, 10, 40, 80):
            products = _random_products(rng, members, shape, count)
            got = ranked._prune(products)
            assert _key(got) == _key(_reference_prune(products)), (members, shape, count)
            kept_sizes.add(len(got))
    assert len(kept_sizes) > 3 and max(kept_sizes) == ranked.MAX_PRODUCTS  # a cut at the cap met
