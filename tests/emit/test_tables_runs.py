"""The vectorized run encoding of policy tables writes the same text as the exact loop."""

from __future__ import annotations

import itertools
import random

from tmpdsl.emit import tables
from tmpdsl.emit.filters import _escape_char, py_string


def test_vectorized_runs_equal_the_exact_encoding() -> None:
    rng = random.Random(3)
    for _ in range(400):
        sizes = [rng.randint(1, 9) for _ in range(rng.randint(0, 3))]
        keys = list(itertools.product(*[range(n) for n in sizes]))
        chosen = rng.sample(keys, rng.randint(0, len(keys)))
        entries = [(k, rng.randint(0, 2)) for k in chosen]
        exact = tables._encode_runs_exact(entries, sizes)
        assert tables.encode_runs(entries, sizes) == exact
        if len(sizes) == 2:
            cells = frozenset(chosen)
            expected = tables._encode_runs_exact([(c, 1) for c in cells], sizes)
            assert tables.encode_cells(cells, sizes) == expected



def test_cell_runs_on_large_grids_equal_the_exact_encoding() -> None:
    """GR(1) decide trees list large cell sets (whole column stretches of a 40 x 40 grid):
    both paths of `encode_cells` (sorted keys below 64 cells, arrays above) write what the
    exact loop writes."""
    rng = random.Random(5)
    for _ in range(300):
        cols, rows = rng.choice([(40, 40), (1, 200), (200, 1), (13, 7)])
        cells: set[tuple[int, int]] = set()
        for _ in range(rng.randint(0, 6)):  # a few blocks, so runs are long
            c0, r0 = rng.randrange(cols), rng.randrange(rows)
            cells |= {(c, r) for c in range(c0, min(cols, c0 + rng.randint(1, 12)))
                      for r in range(r0, min(rows, r0 + rng.randint(1, 30)))}
        cells |= {(rng.randrange(cols), rng.randrange(rows)) for _ in range(rng.randint(0, 80))}
        expected = tables._encode_runs_exact([(c, 1) for c in cells], [cols, rows])
        assert tables.encode_cells(frozenset(cells), [cols, rows]) == expected


def test_string_literal_fast_path_equals_the_escaping_loop() -> None:
    rng = random.Random(4)
    alphabet = [chr(c) for c in range(128)] + ["é", "\u2028", "\U0001f600"]
    for _ in range(3000):
        text = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 10)))
        quote = "'" if text.count('"') > text.count("'") else '"'
        assert py_string(text) == quote + "".join(_escape_char(c, quote) for c in text) + quote


def test_cell_sets_from_masks_encode_as_their_cells() -> None:
    """The ranked engine's `CellSet` (a mask's dense keys) equals and hashes as the frozenset
    of its cells, answers membership as it does, keeps its keys through copy and pickle, and `encode_cells` writes from those
    keys exactly what the exact loop writes for the cells."""
    import copy
    import pickle

    import numpy as np

    from tmpdsl.synth.policy import CellSet

    rng = np.random.default_rng(6)
    for _ in range(200):
        cols, rows = int(rng.integers(1, 41)), int(rng.integers(1, 41))
        mask = rng.random((cols, rows)) < rng.random()
        if not mask.any():
            mask[rng.integers(cols), rng.integers(rows)] = True
        cells = CellSet.from_mask(mask)
        plain = frozenset(zip(*(a.tolist() for a in np.nonzero(mask))))
        assert cells == plain and plain == cells and hash(cells) == hash(plain)
        assert len(cells) == len(plain) and set(cells) == plain
        assert all(c in cells for c in plain) and (cols, 0) not in cells
        assert cells != frozenset(list(plain)[1:]) and cells != CellSet.from_mask(~mask)
        # Two CellSets compare by their keys when their grids have the same rows, else by
        # their cells (the same cells on a taller grid are other keys).
        fewer = mask.copy()
        fewer[tuple(np.argwhere(mask)[0])] = False
        assert cells == CellSet.from_mask(mask.copy()) and cells != CellSet.from_mask(fewer)
        taller = np.zeros((cols, rows + 1), dtype=bool)
        taller[:, :rows] = mask
        assert cells == CellSet.from_mask(taller) and hash(cells) == hash(CellSet.from_mask(taller))
        expected = tables._encode_runs_exact([(c, 1) for c in plain], [cols, rows])
        assert tables.encode_cells(cells, [cols, rows]) == expected
        for other in (copy.deepcopy(cells), pickle.loads(pickle.dumps(cells))):
            assert isinstance(other, CellSet) and other == plain
            assert other.rows == rows and np.array_equal(other.dense, cells.dense)
            assert tables.encode_cells(other, [cols, rows]) == expected


def test_cell_sets_encoded_together_as_one_by_one() -> None:
    """`encode_cell_sets` (one vectorized pass over many sets, as `encode_tree` runs it for
    a whole tree) writes each set's `encode_cells` text: sets of one cell, of a whole grid,
    runs that end where the next set's begin, and repeated sets."""
    import numpy as np

    from tmpdsl.synth.policy import CellSet

    rng = np.random.default_rng(7)
    for _ in range(60):
        cols, rows = int(rng.integers(1, 41)), int(rng.integers(1, 41))
        sets = []
        for _ in range(int(rng.integers(1, 12))):
            mask = rng.random((cols, rows)) < rng.choice([0.05, 0.5, 0.95, 1.0])
            if not mask.any():
                mask[rng.integers(cols), rng.integers(rows)] = True
            sets.append(CellSet.from_mask(mask))
        sets.append(sets[0])
        expected = [tables.encode_cells(cells, [cols, rows]) for cells in sets]
        assert tables.encode_cell_sets(sets) == expected
    assert tables.encode_cell_sets([]) == []


def test_encoded_tree_equals_its_tests_encoded_one_by_one() -> None:
    """`encode_tree` encodes a tree's cell tests up front (`CellRuns.prepare`, equal sets
    once) and writes the same text as encoding each test where it is met: CellSets and
    plain frozensets, shared subtrees, an empty cell set, repeated sets."""
    from types import SimpleNamespace

    import numpy as np

    from tmpdsl.synth import policy as pol
    from tmpdsl.synth.policy import CellSet

    class OneByOne(tables.CellRuns):
        def prepare(self, tests: object, game: object) -> None:  # encode where met
            pass

    game = SimpleNamespace(components=[SimpleNamespace(size=30), SimpleNamespace(size=20)])
    rng = np.random.default_rng(8)
    masks = [rng.random((30, 20)) < rng.random() for _ in range(8)] + [np.zeros((30, 20), bool)]
    prepared_some = False
    for _ in range(30):
        tree: pol.Tree = pol.Leaf(0)
        shared = tree
        for k in range(int(rng.integers(1, 30))):
            mask = masks[int(rng.integers(len(masks)))]
            cells: pol.CellSet | frozenset[tuple[int, int]] = CellSet.from_mask(mask)
            if rng.random() < 0.3:
                cells = frozenset(zip(*(a.tolist() for a in np.nonzero(mask))))
            tree = pol.Branch(pol.InCells(0, 1, cells), pol.Leaf(k + 1), tree if k % 3 else shared)
            if k % 4 == 2:
                shared = tree
        runs = tables.CellRuns()
        text = tables.encode_tree(tree, game, runs)  # type: ignore[arg-type]
        assert text == tables.encode_tree(tree, game, OneByOne())  # type: ignore[arg-type]
        prepared_some |= bool(runs._by_keys)
    assert prepared_some
