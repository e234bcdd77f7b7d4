"""BDDs over a game's state -> `tmpdsl.synth.policy` trees (what the emitter consumes).

A tree follows the encoding's groups from the top: the robot's part and the agents' variables
become `Switch`es on their components, and each member's cell becomes a chain of `InCells`
tests. At a group the BDDs of a decision are read as *exit tables*: for every bit pattern of
the group, the node each BDD reaches below it (numpy arrays, one pass per BDD). Patterns
whose exits coincide share one subtree, so a tree has one branch per distinct continuation,
not per value. A decision is a vector of sets (C_1, …, C_n) meaning "the first i whose C_i
holds" (leaf `labels[i]`); where none holds the state is outside the care set and the tree
is free to answer anything there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tmpdsl.synth import policy as P
from tmpdsl.synth.symbolic.encoding import Encoding, Function

Exit = tuple[int, ...]  # node ids of a vector of BDDs


class StateCounter:
    """`Encoding.count` of many sets sharing nodes, with the count below each node kept:
    the trees order each decision list by these counts, thousands of sets per GR(1)
    compile whose nodes are mostly shared, where CUDD's count walks every set anew (patrol
    at N = 40: 1,650 sets, 237 k nodes walked, 92 k distinct; half the CPU). Exact
    integers, so the same order as CUDD's counts (exact doubles at these sizes). Nodes are
    remembered by their CUDD pointer (`int`), the cheapest key, and kept alive here so that
    a pointer is never reused for another node."""

    def __init__(self, enc: Encoding):
        self.enc = enc
        current = [v for v in enc.order if v.startswith("s")]  # the static order's levels
        bdd = enc.bdd
        self._pos = {bdd.var(v)._index: i for i, v in enumerate(current)}  # CUDD index -> level
        self._n = len(current)
        # node pointer -> (satisfying assignments of the current variables from its level
        # down, that level)
        self._below: dict[int, tuple[int, int]] = {int(bdd.true): (1, self._n),
                                                   int(bdd.false): (0, self._n)}
        self._alive: list[Function] = []

    def count(self, u: Function) -> int:
        """States (over the current variables) in `u`, as `Encoding.count`."""
        try:
            below, level = self._count(u)
        except KeyError:  # a set over other variables too: CUDD's count
            return self.enc.count(u)
        return below << level

    def _count(self, v: Function) -> tuple[int, int]:
        below_of = self._below
        key = int(v)
        got = below_of.get(key)
        if got is not None:
            return got
        level = self._pos[v._index]  # KeyError: a variable that is not a current one
        lo_node, hi_node = v.low, v.high  # the regular node's children
        lo_got = below_of.get(int(lo_node))
        lo, lo_level = lo_got if lo_got is not None else self._count(lo_node)
        hi_got = below_of.get(int(hi_node))
        hi, hi_level = hi_got if hi_got is not None else self._count(hi_node)
        below = (lo << (lo_level - level - 1)) + (hi << (hi_level - level - 1))
        got = ((1 << (self._n - level)) - below if v.negated else below, level)
        below_of[key] = got
        self._alive.append(v)
        return got


@dataclass
class TreeBuilder:
    enc: Encoding
    labels: Sequence[int]  # leaf value of each set of a decision vector
    # One leaf object per value, so that decisions ending in the same value are one subtree
    # (a group's branches are merged by identity). The memoryless trees keep fresh leaves
    # (their controllers stay byte-identical); the GR(1) trees share them.
    shared_leaves: bool = False
    _leaves: dict[int, P.Leaf] = field(default_factory=dict)
    _ids: dict[int, int] = field(default_factory=dict)  # node pointer -> id (node in _nodes)
    _nodes: list[Function] = field(default_factory=list)
    _memo: dict[tuple[int, Exit], P.Tree | None] = field(default_factory=dict)
    _exits: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)  # at valid patterns
    _groups: dict[int, tuple[list[str], np.ndarray]] = field(default_factory=dict)
    # group's first variable -> node -> (its exit ids below its own level, that level) or
    # (None, its id): shared by every exit table of the group.
    # Nodes are keyed by their CUDD pointer (`int`), kept alive by `_nodes` and `_alive`.
    _below: dict[str, dict[int, tuple[np.ndarray | None, int]]] = field(default_factory=dict)
    _alive: list[Function] = field(default_factory=list)
    _filled: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)  # (width, id)
    _valid: dict[int, np.ndarray] = field(default_factory=dict)  # group -> its valid patterns
    _dense: dict[int, np.ndarray | None] = field(default_factory=dict)  # group -> `_cell_keys`
    # id -> the id of the node's complement (-1: not asked yet)
    _complements: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))

    def _id(self, u: Function) -> int:
        key = int(u)
        got = self._ids.get(key)
        if got is None:
            got = len(self._nodes)
            self._ids[key] = got
            self._nodes.append(u)
        return got

    def exit_table(self, u: Function, names: Sequence[str]) -> np.ndarray:
        """ids of the nodes `u` reaches below the variables `names` (a contiguous run of
        the order), for each of their 2^n patterns (first name = most significant)."""
        bdd = self.enc.bdd
        pos_of = {bdd.var(v)._index: i for i, v in enumerate(names)}  # CUDD index -> position
        n = len(names)
        # One entry per node met in the group (the decision sets share most of their
        # nodes), so a node's level and children are read from CUDD once per group: the
        # node's table below its own level and that level, or (None, its id) for a
        # constant or a node below the group.
        memo = self._below.setdefault(names[0] if names else "", {})
        filled = self._filled
        alive = self._alive

        def table(v: Function, pos: int) -> np.ndarray:
            # patterns of names[pos:], with v reached after fixing names[:pos]
            # The arrays are shared (memo, filled) and never written to.
            key = int(v)
            hit = memo.get(key)
            if hit is None:
                vpos = pos_of.get(v._index)  # None: a constant (its index is CUDD's
                if vpos is None:             # constant index) or a node below the group
                    hit = (None, self._id(v))
                else:
                    lo, hi = v.low, v.high
                    if v.negated:  # low/high belong to the regular node
                        lo, hi = ~lo, ~hi
                    hit = (np.concatenate((table(lo, vpos + 1), table(hi, vpos + 1))), vpos)
                    alive.append(v)
                memo[key] = hit
            got, level = hit
            if got is None:
                fill_key = (n - pos, level)  # level: the node's id here
                fill = filled.get(fill_key)
                if fill is None:  # node ids: far below 2^31
                    fill = filled[fill_key] = np.full(1 << (n - pos), level, dtype=np.int32)
                return fill
            return got if level == pos else np.concatenate((got,) * (1 << (level - pos)))

        return table(u, 0)

    def build(self, sets: Sequence[Function], group: int = 0,
              labels: Sequence[int] | None = None) -> P.Tree | None:
        """The tree of a decision vector from `group` down (None: nowhere cared for)."""
        labels = self.labels if labels is None else labels
        true, false = self.enc.bdd.true, self.enc.bdd.false
        kept_sets: list[Function] = []
        kept_labels: list[int] = []
        for label, u in zip(labels, sets):  # drop empty sets and everything after a full one
            if u == false:
                continue
            kept_sets.append(u)
            kept_labels.append(label)
            if u == true:
                break
        if not kept_sets:
            return None
        if kept_sets[0] == true:
            return self._leaf(kept_labels[0])
        key = (group, tuple(self._id(u) for u in kept_sets) + tuple(kept_labels))
        if key in self._memo:
            return self._memo[key]
        out = self._build(kept_sets, kept_labels, group)
        self._memo[key] = out
        return out

    def _leaf(self, value: int) -> P.Leaf:
        if not self.shared_leaves:
            return P.Leaf(value)
        leaf = self._leaves.get(value)
        if leaf is None:
            leaf = self._leaves[value] = P.Leaf(value)
        return leaf

    def _build(self, sets: Sequence[Function], labels: Sequence[int], group: int) -> P.Tree | None:
        if self.shared_leaves and group == len(self.enc.groups) - 1:
            return self._assemble(group, self._leaf_classes(sets, labels, group))
        subtrees = [(self.build(exit_sets, group + 1, labels), patterns)
                    for exit_sets, patterns in self._classes(sets, group)]
        return self._assemble(group, subtrees)

    def _leaf_classes(self, sets: Sequence[Function], labels: Sequence[int],
                      group: int) -> list[tuple[P.Tree | None, np.ndarray]]:
        """The last group's patterns by the leaf they reach: the first set holding there
        (below the last group every exit is true or false). With shared leaves this is what
        `_classes` and a `build` per class give once `_assemble` merges equal leaves, from a
        few array operations instead of a sort and a decision per class (most decisions
        of the GR(1) trees are at the last group: kitchen_fair at N = 40, 2,100 of 2,300)."""
        valid = self._group_valid(group)
        if len(valid) == 0:
            return []
        holds = self._exit_rows(sets, group) == self._id(self.enc.bdd.true)
        leaves: list[tuple[int, np.ndarray]]
        if len(sets) == 1:  # (most decisions have one or two sets: no argmax for them)
            leaves = [(labels[0], valid[holds[0]])]
        elif len(sets) == 2:
            leaves = [(labels[0], valid[holds[0]]), (labels[1], valid[holds[1] & ~holds[0]])]
        else:
            first = np.argmax(holds, axis=0)  # 0 where none holds: masked out below
            decided = holds[first, np.arange(holds.shape[1])]
            leaves = [(label, valid[decided & (first == i)]) for i, label in enumerate(labels)]
        return [(self._leaf(label), patterns) for label, patterns in leaves if len(patterns)]

    def build_per_part(self, sets: Sequence[Function],
                       scope: Callable[[list[Function]], tuple[list[int], list[Function]]]) -> P.Tree | None:
        """A tree whose first group (the robot's part) is decided here, and where each part's
        continuation is the decision `scope(sets reached at that part)` returns (its own
        labels and sets: e.g. a decision list ordered for that part)."""
        subtrees = []
        for exit_sets, patterns in self._classes(sets, 0):
            labels, part_sets = scope(exit_sets)
            subtrees.append((self.build(part_sets, 1, labels), patterns))
        return self._assemble(0, subtrees)

    def _group_valid(self, group: int) -> np.ndarray:
        """The group's valid bit patterns (its variables and their values read once)."""
        got = self._valid.get(group)
        if got is None:
            enc = self.enc
            comps = enc.groups[group]
            names = [v for v in enc.order if v.startswith("s") and int(v[1:].split("_")[0]) in comps]
            values = _pattern_values(enc, comps, names)  # (patterns, len(comps)); -1: invalid
            self._groups[group] = (names, values)
            got = self._valid[group] = np.flatnonzero(np.all(values >= 0, axis=1))
        return got

    def _exit_rows(self, sets: Sequence[Function], group: int) -> np.ndarray:
        """(sets, valid patterns): the id of the node each set reaches below the group."""
        names = self._groups[group][0]
        valid = self._valid[group]
        rows = []
        for u in sets:  # each set's exits at the valid patterns, kept for the other decisions
            key = (group, self._id(u))
            row = self._exits.get(key)
            if row is None:
                mapped = self._complement_row(u, group)
                row = mapped if mapped is not None else self.exit_table(u, names)[valid]
                self._exits[key] = row
            rows.append(row)
        return np.stack(rows)

    def _complement_row(self, u: Function, group: int) -> np.ndarray | None:
        """u's exits from those of ¬u when they are known (a region tree decides [R, ¬R]):
        ¬u reaches the complement of each node u reaches, so its row is a look-up of each
        exit's complement (`_complements`, by id) instead of a walk over the nodes."""
        negated = self._ids.get(int(~u))
        row = None if negated is None else self._exits.get((group, negated))
        if row is None:
            return None
        if len(self._complements) < len(self._nodes):
            grown = np.full(2 * len(self._nodes), -1, dtype=np.int32)
            grown[:len(self._complements)] = self._complements
            self._complements = grown
        mapped: np.ndarray = self._complements[row]
        if (mapped < 0).any():
            nodes = self._nodes
            for i in np.unique(row[mapped < 0]).tolist():
                self._complements[i] = self._id(~nodes[i])
            mapped = self._complements[row]
        return mapped

    def _classes(self, sets: Sequence[Function], group: int) -> list[tuple[list[Function], np.ndarray]]:
        """The group's valid bit patterns, grouped by the nodes the sets reach below it (in
        lexicographic order of those nodes' ids, each class's patterns ascending: a
        non-empty int64 array)."""
        valid = self._group_valid(group)
        if len(valid) == 0:
            return []
        table = self._exit_rows(sets, group)
        rows = list(table)
        # Equal columns as runs of one stable lexicographic sort (one pass, where a unique
        # per row cost ~4x more on the GR(1) trees: kitchen_fair N = 20 extraction -21 %).
        # One or two rows (most decisions) as one int64 key per column: the same order.
        if len(rows) == 1:
            order = np.argsort(rows[0], kind="stable")
        elif len(rows) == 2:  # node ids are below 2^31
            order = np.argsort((rows[0].astype(np.int64) << 32) | rows[1], kind="stable")
        else:
            order = np.lexsort(table[::-1])
        ordered = table[:, order]
        cuts = np.flatnonzero(np.any(ordered[:, 1:] != ordered[:, :-1], axis=0)) + 1
        bounds = [0, *cuts.tolist(), table.shape[1]]
        exits = ordered[:, bounds[:-1]].T.tolist()
        members = valid[order]
        nodes = self._nodes
        return [([nodes[i] for i in exits[k]], members[bounds[k]:bounds[k + 1]])
                for k in range(len(bounds) - 1)]

    def _assemble(self, group: int, subtrees: list[tuple[P.Tree | None, np.ndarray]]) -> P.Tree | None:
        """One node over the group's patterns from (subtree, patterns) pairs (None: don't care;
        each pattern array non-empty and ascending, as `_classes` gives them)."""
        comps = self.enc.groups[group]
        values = self._groups[group][1]
        # Merge equal subtrees; the largest becomes the default (don't-care patterns too).
        # Per subtree: its pattern arrays, their total size and least pattern (kept as the
        # arrays come, so no pass over the patterns here).
        merged: dict[int, tuple[P.Tree, list[np.ndarray], list[int]]] = {}
        for sub, patterns in subtrees:  # equal decisions are built once: identity suffices
            if sub is not None:
                got = merged.get(id(sub))
                least = int(patterns[0])
                if got is None:
                    merged[id(sub)] = (sub, [patterns], [len(patterns), least])
                else:
                    got[1].append(patterns)
                    got[2][0] += len(patterns)
                    got[2][1] = min(got[2][1], least)
        if not merged:
            return None
        ordered = sorted(merged.values(), key=lambda kv: (-kv[2][0], kv[2][1]))
        default = ordered[0][0]
        if len(ordered) == 1:
            return default
        rest = sorted(ordered[1:], key=lambda kv: kv[2][1])
        dense_of = self._cell_keys(group)
        if dense_of is not None:
            col, row = comps
            rows = self.enc.game.components[row].size
            tree: P.Tree = default
            for sub, lists, _ in reversed(rest):
                # The cells as their sorted dense keys (`P.CellSet`: no tuple per cell; the
                # emitter writes runs from the keys, ~10^6 cells at N = 40).
                dense = np.sort(dense_of[lists[0] if len(lists) == 1 else np.concatenate(lists)])
                tree = P.Branch(P.InCells(col, row, P.CellSet(dense, rows)), sub, tree)
            return tree
        # Distinct patterns decode to distinct values: the cases sort by their values alone.
        keyed = [(tuple(row), sub) for sub, lists, _ in rest
                 for row in values[np.concatenate(lists)].tolist()]
        keyed.sort(key=lambda case: case[0])
        return P.Switch(tuple(comps), tuple(keyed), default)

    def _cell_keys(self, group: int) -> np.ndarray | None:
        """For a group that is an agent's cell (col, row): each pattern's dense key
        col * rows + row (an InCells test's `CellSet` keys); None for other groups."""
        if group not in self._dense:
            comps = self.enc.groups[group]
            game = self.enc.game
            keys = None
            if any(m.col is not None and (m.col, m.row) == comps for m in game.members):
                values = self._groups[group][1]
                keys = values[:, 0] * game.components[comps[1]].size + values[:, 1]
            self._dense[group] = keys
        return self._dense[group]


def _pattern_values(enc: Encoding, comps: tuple[int, ...], names: Sequence[str]) -> np.ndarray:
    """Each bit pattern of `names` decoded into component values (-1 where out of range)."""
    n = len(names)
    patterns = np.arange(1 << n, dtype=np.int64)
    out = np.zeros((1 << n, len(comps)), dtype=np.int64)
    for k, comp in enumerate(comps):
        width = enc.bits[comp]
        for j in range(width):
            pos = names.index(f"s{comp}_{j}")
            bit = (patterns >> (n - 1 - pos)) & 1
            out[:, k] |= bit << (width - 1 - j)
        out[out[:, k] >= enc.game.components[comp].size, k] = -1
    return out
