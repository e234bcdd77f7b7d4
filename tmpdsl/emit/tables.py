"""Policy tables and trees -> compact encoded strings that the controller module decodes
(`gap length value` runs over dense keys; trees as `;`-separated integer nodes)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from tmpdsl.emit.filters import WIDTH, Joined
from tmpdsl.game.game import Game
from tmpdsl.synth import policy as pol

SMALL_TABLE = 24  # tables up to this many entries are written as dict literals
CHUNK = 72  # characters per line of an encoded table string


@dataclass(frozen=True)
class TableConst:
    """A module-level table a tree refers to: a small dict literal or an encoded run table."""

    name: str
    components: tuple[int, ...]
    entries: tuple[tuple[tuple[int, ...], int], ...]  # small tables only
    runs: tuple[str, ...]  # encoded lines (large tables only)
    default: int


def _dense_key(key: Sequence[int], sizes: Sequence[int]) -> int:
    k = 0
    for v, n in zip(key, sizes):
        k = k * n + v
    return k


# Dense keys below this bound fit numpy's int64 (with room for `key + 1`); larger tables
# (never met in practice) take the exact pure-Python path, and so do small ones (numpy's
# overhead per call is larger there).
_NUMPY_KEYS = 2**62
_SMALL_RUNS = 64


def encode_runs(entries: Iterable[tuple[tuple[int, ...], int]], sizes: Sequence[int]) -> str:
    """Entries of a table over components of the given sizes as runs of consecutive dense
    keys with one value: `gap length value` triples (gap from the previous run's end)."""
    items = list(entries)
    if len(items) < _SMALL_RUNS or math.prod(sizes) >= _NUMPY_KEYS:
        return _encode_runs_exact(items, sizes)
    keys, values = zip(*items)
    return _encode_runs_arrays(np.array(keys, dtype=np.int64).reshape(len(items), len(sizes)),
                               np.array(values, dtype=np.int64), sizes)


def encode_cells(cells: Collection[tuple[int, int]], sizes: Sequence[int]) -> str:
    """A set of grid cells (col, row) as runs of value 1 over `col * rows + row` (the
    `encode_runs` text of the entries (cell, 1), built without a tuple per entry: GR(1)
    decide trees list ~10^6 cells at N = 40)."""
    rows = sizes[1]
    if math.prod(sizes) < _NUMPY_KEYS and isinstance(cells, pol.CellSet) and cells.rows == rows \
            and len(cells):
        dense = cells.dense  # the engine's mask: already sorted distinct dense keys
    elif len(cells) < _SMALL_RUNS or math.prod(sizes) >= _NUMPY_KEYS:
        return _encode_runs_exact([(cell, 1) for cell in cells], sizes)
    else:
        flat = np.fromiter(itertools.chain.from_iterable(cells), dtype=np.int64, count=2 * len(cells))
        dense = np.sort(flat[0::2] * rows + flat[1::2])
    return _sorted_runs_text(dense, np.ones(len(dense), dtype=np.int64))


def _encode_runs_arrays(keys: np.ndarray, values: np.ndarray, sizes: Sequence[int]) -> str:
    # Vectorized (policy tables hold ~10^5 entries at kitchen N = 40): the same runs as
    # sorting (dense key, value) pairs and merging neighbours, without a Python loop per entry.
    dense = np.zeros(len(values), dtype=np.int64)
    for column, size in enumerate(sizes):
        dense = dense * size + keys[:, column]
    order = np.lexsort((values, dense))
    return _sorted_runs_text(dense[order], values[order])


def _sorted_runs_text(dense: np.ndarray, values: np.ndarray) -> str:
    """Entries sorted by (dense key, value), at least one, as `gap length value` runs."""
    starts_run = np.ones(len(dense), dtype=bool)
    starts_run[1:] = (dense[1:] != dense[:-1] + 1) | (values[1:] != values[:-1])
    first = np.flatnonzero(starts_run)
    lengths = np.diff(np.append(first, len(dense)))
    starts = dense[first]
    ends = starts + lengths
    gaps = starts - np.concatenate(([0], ends[:-1]))
    triples = np.stack((gaps, lengths, values[first]), axis=1).reshape(-1).tolist()
    # One %-format over every run: half the time of an f-string per run, the same text.
    return " ".join(["%d %d %d"] * len(first)) % tuple(triples)


def _encode_runs_exact(items: list[tuple[tuple[int, ...], int]], sizes: Sequence[int]) -> str:
    dense = sorted((_dense_key(k, sizes), v) for k, v in items)
    runs: list[list[int]] = []
    for key, value in dense:
        if runs and runs[-1][0] + runs[-1][1] == key and runs[-1][2] == value:
            runs[-1][1] += 1
        else:
            runs.append([key, 1, value])
    tokens = []
    end = 0
    for start, length, value in runs:
        tokens.append(f"{start - end} {length} {value}")
        end = start + length
    return " ".join(tokens)


def chunk(text: str, width: int = CHUNK) -> Joined:
    """Split an encoded string into literal-sized pieces (implicitly concatenated)."""
    if len(text) <= WIDTH - 6:  # fits as one literal on one (indented) line
        return Joined((text,))
    return Joined(text[i : i + width] for i in range(0, len(text), width))


def table_const(
    name: str,
    comps: tuple[int, ...],
    entries: Sequence[tuple[tuple[int, ...], int]],
    default: int,
    game: Game,
) -> TableConst:
    if len(entries) <= SMALL_TABLE:
        return TableConst(name, comps, tuple(sorted(entries)), (), default)
    sizes = [game.components[c].size for c in comps]
    return TableConst(name, comps, (), chunk(encode_runs(entries, sizes)), default)


def encode_cell_sets(sets: Sequence[pol.CellSet]) -> list[str]:
    """The `encode_cells` text of each of many non-empty `CellSet`s, from one vectorized
    pass over all their keys (a GR(1) decide tree tests thousands of cell sets: one numpy
    pass per set cost more than the runs themselves)."""
    if not sets:
        return []
    dense = np.concatenate([cells.dense for cells in sets])
    sizes = np.array([len(cells) for cells in sets], dtype=np.int64)
    set_start = np.zeros(len(dense), dtype=bool)
    set_start[np.cumsum(sizes)[:-1]] = True
    set_start[0] = True
    starts_run = set_start.copy()
    starts_run[1:] |= dense[1:] != dense[:-1] + 1
    first = np.flatnonzero(starts_run)
    lengths = np.diff(np.append(first, len(dense)))
    starts = dense[first]
    ends = starts + lengths
    gaps = starts - np.concatenate(([0], ends[:-1]))
    gaps[set_start[first]] = starts[set_start[first]]  # a set's first gap is from 0
    runs_per_set = np.bincount(np.cumsum(set_start[first]) - 1, minlength=len(sets)).tolist()
    numbers = np.stack((gaps, lengths), axis=1).reshape(-1).tolist()
    # One %-format over every run of every set (sets apart by a newline, which no run
    # text holds), the same text as `_sorted_runs_text` per set with value 1.
    template = "\n".join(["%d %d 1 " * count for count in runs_per_set])
    return [text[:-1] for text in (template % tuple(numbers)).split("\n")]


class CellRuns:
    """Encoded cell tests by test object, shared by the trees of one policy: the ranked
    engine's decide and region chains test the same sets (kitchen N = 40: 866 tests written,
    500 distinct), so each is encoded once; equal `CellSet`s of different tests are encoded
    once too (the GR(1) modes test the same sets in many places)."""

    def __init__(self) -> None:
        self._made: dict[int, tuple[pol.InCells, str]] = {}
        self._by_keys: dict[tuple[int, bytes], str] = {}

    def runs(self, test: pol.InCells, game: Game) -> str:
        hit = self._made.get(id(test))
        if hit is not None and hit[0] is test:
            return hit[1]
        sizes = [game.components[test.col].size, game.components[test.row].size]
        text = encode_cells(test.cells, sizes)
        self._made[id(test)] = (test, text)  # the test is kept, so its id is never reused
        return text

    def prepare(self, tests: Iterable[pol.InCells], game: Game) -> None:
        """Encode the tests not encoded yet whose cells are the `CellSet`s `encode_cells`
        writes from their keys, all at once (`encode_cell_sets`); `runs` then finds them."""
        todo: dict[tuple[int, bytes], list[pol.InCells]] = {}
        sizes = [c.size for c in game.components]
        made, by_keys = self._made, self._by_keys
        for test in tests:
            hit = made.get(id(test))
            if hit is not None and hit[0] is test:
                continue
            cells = test.cells
            rows = sizes[test.row]
            if not (isinstance(cells, pol.CellSet) and cells.rows == rows and len(cells.dense)
                    and sizes[test.col] * rows < _NUMPY_KEYS):
                continue
            key = (rows, cells.dense.tobytes())
            text = by_keys.get(key)
            if text is not None:
                made[id(test)] = (test, text)
            else:
                todo.setdefault(key, []).append(test)
        keys = list(todo)
        texts = encode_cell_sets([todo[key][0].cells for key in keys])  # type: ignore[misc]
        for key, text in zip(keys, texts):
            self._by_keys[key] = text
            for test in todo[key]:
                self._made[id(test)] = (test, text)


def _cell_tests(tree: pol.Tree) -> list[pol.InCells]:
    """The cell tests of a tree (a DAG: each node once), in no particular order."""
    out: list[pol.InCells] = []
    seen: set[int] = set()
    stack = [tree]
    while stack:
        t = stack.pop()
        if id(t) in seen:
            continue
        seen.add(id(t))
        if isinstance(t, pol.Branch):
            if isinstance(t.test, pol.InCells):
                out.append(t.test)
            stack.append(t.yes)
            stack.append(t.no)
        elif isinstance(t, pol.Switch):
            stack.extend(sub for _, sub in t.cases)
            stack.append(t.default)
    return out


def encode_tree(tree: pol.Tree, game: Game, cell_runs: CellRuns | None = None) -> str:
    """A whole tree as `;`-separated nodes of integers, read by the module's `_Tree`:
    0 v | 1 c v yes no (==) | 2 c v yes no (<=) | 3 c b k yes no offsets... (relative) |
    4 c r yes no runs... (cells) | 5 default m comps... runs... (switch to nodes) |
    6 default m comps... runs... (table of values)."""
    nodes: list[str] = []
    # A subtree shared by several parents (policies are DAGs: the ranked engine's product
    # chains share their fallbacks) is written once; expanding it would grow exponentially.
    done: dict[int, tuple[pol.Tree, int]] = {}
    cells = cell_runs if cell_runs is not None else CellRuns()
    cells.prepare(_cell_tests(tree), game)

    def add(t: pol.Tree) -> int:
        hit = done.get(id(t))
        if hit is not None and hit[0] is t:
            return hit[1]
        index = len(nodes)
        done[id(t)] = (t, index)
        nodes.append("")
        match t:
            case pol.Leaf(value=v):
                nodes[index] = f"0 {v}"
            case pol.Branch(test=test, yes=y, no=n):
                yes, no = add(y), add(n)
                match test:
                    case pol.Eq(component=c, value=v):
                        nodes[index] = f"1 {c} {v} {yes} {no}"
                    case pol.Le(component=c, value=v):
                        nodes[index] = f"2 {c} {v} {yes} {no}"
                    case pol.RelLe(component=c, base=b, offset=off, bound=k):
                        nodes[index] = f"3 {c} {b} {k} {yes} {no} " + " ".join(map(str, off))
                    case pol.InCells(col=c, row=r):
                        # The cells as runs over col * rows + row (a region of the grid
                        # is a few runs per column, not a list of every cell).
                        nodes[index] = f"4 {c} {r} {yes} {no} {cells.runs(test, game)}".rstrip()
                    case _:
                        raise TypeError(test)
            case pol.Switch(components=comps, cases=cases, default=d):
                children = [(key, add(sub)) for key, sub in cases]
                default = add(d)
                sizes = [game.components[c].size for c in comps]
                head = f"5 {default} {len(comps)} " + " ".join(map(str, comps))
                nodes[index] = (head + " " + encode_runs(children, sizes)).rstrip()
            case pol.Table(components=comps, entries=entries, default=d):
                sizes = [game.components[c].size for c in comps]
                head = f"6 {d} {len(comps)} " + " ".join(map(str, comps))
                nodes[index] = (head + " " + encode_runs(entries, sizes)).rstrip()
            case _:
                raise TypeError(t)
        return index

    add(tree)
    return ";".join(nodes)
