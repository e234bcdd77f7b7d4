"""Bits of a game's state as BDD variables (Game -> Encoding): the symbolic engine's layout.

Every component c of size > 1 gets ceil(log2(size)) bits, most significant first; each bit has
a *current* variable (`s<c>_<j>`, the state) and a *next* one (`t<c>_<j>`, the successor),
placed side by side in the order. The static order (CUDD's dynamic reordering is off, so
results and timings are deterministic):

1. the robot's part (place, robot variables, outline state), in game order;
2. the agents' variables;
3. each moving member's cell as a block, its column and row bits interleaved.

The robot sits on top, so a set is a decision over robot parts whose leaves are sets of agent
states, shared where equal (across battery levels, say). Members come in separate blocks, so a
product of per-member sets — what requirements of the form `distance(robot, chef) >= d` make —
costs the sum of its factors, not their product.

Tables become BDDs bottom-up (`table_bdd`): a numpy array over the components it reads is
padded to whole bit patterns, its bit axes are put in level order, and each level is reduced
with one `np.unique` over (low, high) pairs, so the Python work is one call per BDD node.
Expressions (`expr_bdd`) are split at their Boolean connectives and only atoms are
tabulated, with `tmpdsl.game.vectorize` (the reference semantics' exact meaning).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import field

import numpy as np
from dd import cudd
from dd.cudd import Function

from tmpdsl import model
from tmpdsl.game.game import Game, State
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.tree import Struct, struct

# Largest bit count tabulated at once; a wider table is split on its first component.
MAX_TABLE_BITS = 24
# A conjunction is tabulated per robot part where its robot-only conjuncts hold at most here.
SPLIT_PARTS = 64


def conjuncts(expr: model.Expr) -> list[model.Expr]:
    """The top-level conjuncts of an expression."""
    if isinstance(expr, model.BoolOp) and expr.op == "and":
        return conjuncts(expr.left) + conjuncts(expr.right)
    return [expr]


def _node(b: cudd.BDD, var: str, low: Function, high: Function) -> Function:
    """IF var THEN high ELSE low, with children below var. CUDD keeps the high edge
    regular (FALSE is the complement of TRUE): `find_or_add` does not normalise it."""
    if high.negated:
        return ~b.find_or_add(var, ~low, ~high)
    return b.find_or_add(var, low, high)


def bit_count(size: int) -> int:
    return 0 if size <= 1 else math.ceil(math.log2(size))


@struct
class Encoding(Struct):
    game: Game
    bdd: cudd.BDD
    vec: Vectorizer
    bits: tuple[int, ...]  # per component
    groups: tuple[tuple[int, ...], ...]  # robot part, agent variables, then one per member cell
    order: tuple[str, ...]  # every variable, top first
    level: dict[str, int] = field(repr=False)
    _expr_cache: dict[tuple[model.Expr, bool], Function] = field(default_factory=dict, repr=False)
    _table_cache: dict[tuple[object, ...], tuple[list[Function], list[tuple[int, bool]]]] = field(
        default_factory=dict, repr=False)
    _names: dict[tuple[int, bool], list[str]] = field(default_factory=dict, repr=False)
    _cubes: dict[tuple[int, int, bool], Function] = field(default_factory=dict, repr=False)
    _current: list[str] | None = field(default=None, repr=False)

    @classmethod
    def of(cls, game: Game, vectorizer: Vectorizer | None = None) -> Encoding:
        """`vectorizer`: the game's evaluator if another engine already has one (its
        per-expression tables are shared)."""
        comps = game.components
        bits = tuple(bit_count(c.size) for c in comps)
        cells: list[tuple[int, int]] = [(m.col, m.row) for m in game.members
                                        if m.col is not None and m.row is not None]
        cell_comps = {c for pair in cells for c in pair}
        robot = tuple(i for i, c in enumerate(comps) if c.owner != "agent")
        agent_vars = tuple(i for i, c in enumerate(comps) if c.owner == "agent" and i not in cell_comps)
        groups: list[tuple[int, ...]] = [g for g in (robot, agent_vars) if g]
        order: list[str] = []
        for comp in robot + agent_vars:
            for j in range(bits[comp]):
                order += [f"s{comp}_{j}", f"t{comp}_{j}"]
        for col, row in cells:
            groups.append((col, row))
            for j in range(max(bits[col], bits[row])):
                for comp in (col, row):
                    if j < bits[comp]:
                        order += [f"s{comp}_{j}", f"t{comp}_{j}"]
        manager = cudd.BDD()
        manager.configure(reordering=False)
        manager.declare(*order)
        level = {v: i for i, v in enumerate(order)}
        vec = vectorizer if vectorizer is not None else Vectorizer(game)
        return cls(game, manager, vec, bits, tuple(groups), tuple(order), level)

    # ------------------------------------------------------------ variables

    def var_names(self, comp: int, primed: bool = False) -> list[str]:
        key = (comp, primed)
        got = self._names.get(key)
        if got is None:
            prefix = "t" if primed else "s"
            got = self._names[key] = [f"{prefix}{comp}_{j}" for j in range(self.bits[comp])]
        return list(got)

    def vars_of(self, comps: Iterable[int], primed: bool = False) -> list[str]:
        return [v for c in comps for v in self.var_names(c, primed)]

    @property
    def current_vars(self) -> list[str]:
        if self._current is None:
            self._current = self.vars_of(range(len(self.game.components)))
        return list(self._current)

    def prime(self, u: Function) -> Function:
        """u over the current variables, rewritten over the next ones."""
        to_next = {v: "t" + v[1:] for v in self.current_vars}
        return self.bdd.let(to_next, u) if to_next else u

    # ------------------------------------------------------------ tables

    def table_bdd(self, arr: np.ndarray, axes: Sequence[tuple[int, bool]]) -> Function:
        """The set where `arr` holds; axis i of `arr` is component axes[i][0] (its next copy
        when axes[i][1]), of that component's size or 1 (not read). Indices past a
        component's size (unused bit patterns) are outside the set."""
        arr = np.asarray(arr, dtype=bool)
        assert arr.ndim == len(axes)
        kept = [(i, c, p) for i, (c, p) in enumerate(axes) if arr.shape[i] > 1]
        arr = arr.reshape([arr.shape[i] for i, _, _ in kept]) if kept else arr.reshape(())
        return self._table(arr, [(c, p) for _, c, p in kept])

    def _table(self, arr: np.ndarray, axes: list[tuple[int, bool]]) -> Function:
        b = self.bdd
        if not axes:
            return b.true if bool(arr) else b.false
        # The same table over other components of the same widths (chef[1]'s copy of
        # chef[0]'s) is the cached BDD with its variables renamed.
        key = (arr.shape, tuple((self.bits[c], p) for c, p in axes), np.packbits(arr).tobytes())
        hit = self._table_cache.get(key)
        if hit is not None:
            return self._renamed(hit[0][0], hit[1], axes)
        u = self._build_table(arr, axes)
        self._table_cache[key] = ([u], list(axes))
        return u

    def _build_table(self, arr: np.ndarray, axes: list[tuple[int, bool]]) -> Function:
        b = self.bdd
        total = sum(self.bits[c] for c, _ in axes)
        if total > MAX_TABLE_BITS:
            # Split on the topmost component: a union of (component = v) x (the rest).
            top = min(range(len(axes)), key=lambda i: self.level[self.var_names(axes[i][0], axes[i][1])[0]])
            comp, primed = axes[top]
            rest = axes[:top] + axes[top + 1:]
            out = b.false
            for v in range(arr.shape[top]):
                sub = np.take(arr, v, axis=top)
                if sub.any():
                    out |= self.value_cube(comp, v, primed) & self._table(sub, rest)
            return out
        return self._build_tables(arr[None], axes)[0]

    def _build_tables(self, stack: np.ndarray, axes: list[tuple[int, bool]]) -> list[Function]:
        """Several tables over the same axes at once (`stack[k]` is table k): one numpy pass
        per bit level for all of them, and their common nodes built once."""
        b = self.bdd
        count = stack.shape[0]
        if count > 1:
            # Equal tables are common (a move's body check at many places): build each once.
            index: dict[bytes, int] = {}  # packed table -> its position among the distinct
            first: list[int] = []  # per distinct table, the first k holding it
            which: list[int] = []  # per table k, its distinct position
            for k, row in enumerate(np.packbits(stack.reshape(count, -1), axis=1)):
                key = row.tobytes()
                if key not in index:
                    index[key] = len(first)
                    first.append(k)
                which.append(index[key])
            if len(first) < count:
                built = self._build_tables(stack[first], axes)
                return [built[i] for i in which]
        top = self._top_axis(axes)
        if top is not None:
            # The top component's bits lie above all the others: its slices are built
            # first (equal slices once, unpadded below), then its own levels over them.
            # kitchen_blocked N = 40: a (place, cell) table is 91 slices of 40 x 40, padded
            # to 128 x 64 x 64 entries when built whole.
            c, p = axes[top]
            rest = axes[:top] + axes[top + 1:]
            size = stack.shape[1 + top]
            slices = np.moveaxis(stack, 1 + top, 1).reshape(
                (count * size,) + tuple(stack.shape[1 + i] for i in range(len(axes)) if i != top))
            leaves: list[Function] = [b.false, b.true]
            known: dict[Function, int] = {b.false: 0, b.true: 1}
            slice_ids = np.zeros((count, 1 << self.bits[c]), dtype=np.int64)
            for k, u in enumerate(self._build_tables(slices, rest)):
                if u not in known:
                    known[u] = len(leaves)
                    leaves.append(u)
                slice_ids[k // size, k % size] = known[u]
            return self._reduce(slice_ids.reshape(-1), self.var_names(c, p), leaves)
        # Pad to whole bit patterns and split each axis into its bits (MSB first).
        pad = [(0, 0)] + [(0, (1 << self.bits[c]) - stack.shape[1 + i]) for i, (c, _) in enumerate(axes)]
        full = np.pad(stack, pad, constant_values=False)
        names: list[str] = []
        shape: list[int] = [count]
        for c, p in axes:
            names += self.var_names(c, p)
            shape += [2] * self.bits[c]
        full = full.reshape(shape)
        perm = sorted(range(len(names)), key=lambda k: self.level[names[k]])
        flat = np.ascontiguousarray(full.transpose([0] + [1 + k for k in perm])).reshape(-1)
        return self._reduce(flat.astype(np.int64), [names[k] for k in perm], [b.false, b.true])

    def _top_axis(self, axes: list[tuple[int, bool]]) -> int | None:
        """The axis whose bits all lie above every other axis's bits, if there is one and
        other axes."""
        if len(axes) < 2:
            return None
        spans = [(self.level[names[0]], self.level[names[-1]])
                 for names in (self.var_names(c, p) for c, p in axes)]
        top = min(range(len(axes)), key=lambda i: spans[i][0])
        below = min(first for i, (first, _) in enumerate(spans) if i != top)
        return top if spans[top][1] < below else None

    def _reduce(self, ids: np.ndarray, ordered: list[str], nodes: list[Function]) -> list[Function]:
        """The BDDs of tables whose leaves are `nodes[ids]`: `ids` holds the tables one
        after the other, each over the bits `ordered` (top first, the last bit varying
        fastest). Each level is reduced with one np.unique over its (low, high) pairs."""
        b = self.bdd
        for var in reversed(ordered):
            pairs = ids.reshape(-1, 2)
            lo, hi = pairs[:, 0], pairs[:, 1]
            same = lo == hi
            out_ids = lo.copy()
            diff = ~same
            if diff.any():
                width = len(nodes) + 1
                keys, inverse = np.unique(lo[diff] * width + hi[diff], return_inverse=True)
                base = len(nodes)
                for key in keys.tolist():
                    low, high = divmod(key, width)
                    nodes.append(_node(b, var, nodes[low], nodes[high]))
                out_ids[diff] = base + inverse.reshape(-1)
            ids = out_ids
        return [nodes[i] for i in ids.tolist()]

    def tables_bdd(self, stack: np.ndarray, axes: Sequence[tuple[int, bool]]) -> list[Function]:
        """`table_bdd` of each `stack[k]` (axes as there, after the leading one)."""
        tables, built, wanted = self._stack_tables(stack, axes)
        return [self._renamed(u, built, wanted) for u in tables]

    def _stack_tables(self, stack: np.ndarray, axes: Sequence[tuple[int, bool]]
                      ) -> tuple[list[Function], list[tuple[int, bool]], list[tuple[int, bool]]]:
        """The tables of `tables_bdd` before renaming: (tables, the axes they are over, the
        axes asked for). They differ when the same stack was built over other components
        (chef[1]'s body checks are chef[0]'s): a caller renames what it makes of them once
        instead of each table (a CUDD rename costs ~70 µs however small the BDD)."""
        kept = [(i, c, p) for i, (c, p) in enumerate(axes) if stack.shape[1 + i] > 1]
        stack = np.asarray(stack, dtype=bool).reshape([stack.shape[0]] + [stack.shape[1 + i] for i, _, _ in kept])
        kept_axes = [(c, p) for _, c, p in kept]
        if not kept_axes:
            return [self.bdd.true if bool(x) else self.bdd.false for x in stack.reshape(-1)], [], []
        if sum(self.bits[c] for c, _ in kept_axes) > MAX_TABLE_BITS:
            return [self._table(t, kept_axes) for t in stack], kept_axes, kept_axes
        key = ("stack", stack.shape, tuple((self.bits[c], p) for c, p in kept_axes),
               np.packbits(stack).tobytes())
        hit = self._table_cache.get(key)
        if hit is not None:
            return hit[0], hit[1], kept_axes
        out = self._build_tables(stack, kept_axes)
        self._table_cache[key] = (out, kept_axes)
        return out, kept_axes, kept_axes

    def _renamed(self, u: Function, old_axes: list[tuple[int, bool]], axes: list[tuple[int, bool]]) -> Function:
        if old_axes == axes:
            return u
        rename: dict[str, str] = {}
        for (c0, p0), (c1, p1) in zip(old_axes, axes):
            rename.update(zip(self.var_names(c0, p0), self.var_names(c1, p1)))
        return self.bdd.let(rename, u)

    def value_cube(self, comp: int, value: int, primed: bool = False) -> Function:
        """component == value (over its current or next bits)."""
        key = (comp, value, primed)
        got = self._cubes.get(key)
        if got is None:
            names = self.var_names(comp, primed)
            n = len(names)
            got = self._cubes[key] = self.bdd.cube(
                {v: bool((value >> (n - 1 - j)) & 1) for j, v in enumerate(names)})
        return got

    def values_bdd(self, comp: int, values: Iterable[int], primed: bool = False) -> Function:
        ok = np.zeros(self.game.components[comp].size, dtype=bool)
        ok[list(values)] = True
        return self.table_bdd(ok, [(comp, primed)])

    def game_table(self, arr: np.ndarray, primed: bool = False) -> Function:
        """A Vectorizer array (one axis per component, game order) as a set."""
        return self.table_bdd(arr, [(c, primed) for c in range(len(self.game.components))])

    def domain(self, comps: Iterable[int], primed: bool = False) -> Function:
        """Every component of `comps` holds an index inside its domain."""
        out = self.bdd.true
        for c in comps:
            size = self.game.components[c].size
            if size < (1 << self.bits[c]):
                out &= self.values_bdd(c, range(size), primed)
        return out

    def equal(self, comp: int) -> Function:
        """next copy of `comp` == its current value."""
        out = self.bdd.true
        for s, t in zip(self.var_names(comp), self.var_names(comp, True)):
            out &= self.bdd.apply("<=>", self.bdd.var(s), self.bdd.var(t))
        return out

    # ------------------------------------------------------------ expressions

    def expr_bdd(self, expr: model.Expr, primed: bool = False) -> Function:
        """Where a grounded Boolean expression holds (over current or next variables)."""
        key = (expr, primed)
        hit = self._expr_cache.get(key)
        if hit is not None:
            return hit
        match expr:
            case model.Const(value=v) if isinstance(v, bool):
                out = self.bdd.true if v else self.bdd.false
            case model.Not(operand=e):
                out = ~self.expr_bdd(e, primed)
            case model.BoolOp(op="and"):
                out = self._conjunction(conjuncts(expr), primed)
            case model.BoolOp(op="or", left=l, right=r):
                out = self.expr_bdd(l, primed) | self.expr_bdd(r, primed)
            case model.BoolOp(op="implies", left=l, right=r):
                out = ~self.expr_bdd(l, primed) | self.expr_bdd(r, primed)
            case _:
                out = self.game_table(self.vec.boolean(expr), primed)
        self._expr_cache[key] = out
        return out

    def _conjunction(self, parts: list[model.Expr], primed: bool) -> Function:
        """A conjunction (see `conjunctions`)."""
        return self.conjunctions([parts], primed)[0]

    def conjunctions(self, conjunctions: list[list[model.Expr]], primed: bool = False) -> list[Function]:
        """Several conjunctions. Where the robot-only conjuncts of one (e.g. `adjacent(to)`)
        hold at only a few robot parts, its conjuncts that also read agents are tabulated at
        those parts alone (a move's guard with per-agent body checks: small tables, not one
        per place), and the slices of every conjunction given are converted in one batch per
        shape (one numpy pass per bit level for all the moves of a member)."""
        n = len(self.game.components)
        robot = {c for c, comp in enumerate(self.game.components) if comp.owner != "agent"}
        out: list[Function | None] = []
        cubes: dict[int, list[Function]] = {}  # conjunction -> per part: its robot cube
        requests: dict[tuple[object, ...], list[tuple[int, np.ndarray]]] = {}
        for index, parts in enumerate(conjunctions):
            arrays = [self.vec.boolean(e) for e in parts]
            reads = [{c for c in range(n) if a.shape[c] > 1} for a in arrays]
            local = [i for i, r in enumerate(reads) if r <= robot]
            mixed = [i for i, r in enumerate(reads) if not r <= robot]
            where = np.zeros((SPLIT_PARTS + 1, 0), dtype=np.intp)
            keys: list[int] = []
            if local and mixed:
                keys = sorted(set().union(*(reads[i] & robot for i in local + mixed)))
                mask = np.ones([1] * n, dtype=bool)
                for i in local:
                    mask = mask & arrays[i]
                pick_keys = tuple(slice(None) if c in keys else 0 for c in range(n))
                where = np.argwhere(np.broadcast_to(mask, self.game.shape)[pick_keys].reshape(
                    [self.game.components[c].size for c in keys]))
            if local and mixed and not len(where):  # a robot-only conjunct never holds
                out.append(self.bdd.false)
                continue
            if not (local and mixed) or len(where) > SPLIT_PARTS:
                conj = self.bdd.true
                for e in parts:
                    conj &= self.expr_bdd(e, primed)
                out.append(conj)
                continue
            out.append(None)
            part_cubes = []
            for values in where.tolist():
                cube = self.bdd.true
                for c, v in zip(keys, values):
                    cube &= self.value_cube(c, v, primed)
                part_cubes.append(cube)
            cubes[index] = part_cubes
            for i in mixed:  # the conjunct's slice at every part, queued by shape
                a = np.moveaxis(arrays[i], keys, range(len(keys)))  # key axes first
                pick = tuple(where[:, k] if a.shape[k] > 1 else np.zeros(len(where), dtype=np.intp)
                             for k in range(len(keys)))
                stack = a[pick].reshape((len(where),) + tuple(
                    1 if c in keys else arrays[i].shape[c] for c in range(n)))
                requests.setdefault(stack.shape[1:], []).append((index, stack))
        # Conjunction = ∨_p cube_p ∧ ∧_i slice_ip = ∧_i ∨_p (cube_p ∧ slice_ip), as the parts'
        # cubes are disjoint; each ∨_p is renamed once when its slices were built for
        # another member (the cubes read no agent component).
        pieces: dict[int, Function] = {}
        for queued in requests.values():
            tables, built, wanted = self._stack_tables(np.concatenate([st for _, st in queued]),
                                                       [(c, primed) for c in range(n)])
            at = 0
            for index, st in queued:
                union = self.bdd.false
                for cube, table in zip(cubes[index], tables[at:at + len(st)]):
                    union |= cube & table
                at += len(st)
                pieces[index] = pieces.get(index, self.bdd.true) & self._renamed(union, built, wanted)
        return [got if got is not None else pieces[index] for index, got in enumerate(out)]

    def effect_relation(self, comp: int, expr: model.Expr) -> tuple[Function, Function]:
        """(where the effect `comp := expr` lands in range, next(comp) == its value there).

        Built bit by bit (next bit j <=> bit j of the value), so every table is over the
        components the value reads, never times the written component's domain."""
        return self.effect_relations([(comp, expr)])[0]

    def effect_relations(self, effects: Sequence[tuple[int, model.Expr]]
                         ) -> list[tuple[Function, Function]]:
        """`effect_relation` of each effect, the tables of all of them (`ok` and each bit of
        the value) built in one batch per shape: one numpy pass per level and shared nodes
        (built one table at a time, the robot's battery effects were 3 s of kitchen_energy
        N = 40's setup: 92 moves x 6 tables)."""
        b = self.bdd
        out: list[tuple[Function, Function] | None] = []
        # table shape -> (effect, component, its stack of tables)
        queued: dict[tuple[int, ...], list[tuple[int, int, np.ndarray]]] = {}
        for i, (comp, expr) in enumerate(effects):
            idx, ok = self.vec.effect(comp, expr)
            idx, ok = np.broadcast_arrays(idx, ok)
            if ok.reshape(-1).all() and np.all(idx.reshape(-1) == idx.reshape(-1)[0]):
                out.append((self.game_table(ok),
                            self.value_cube(comp, int(idx.reshape(-1)[0]), primed=True)))
                continue
            n = self.bits[comp]
            bits = [((idx >> (n - 1 - j)) & 1).astype(bool) & ok for j in range(n)]
            out.append(None)
            queued.setdefault(ok.shape, []).append((i, comp, np.stack([ok, *bits])))
        axes = [(c, False) for c in range(len(self.game.components))]
        for batch in queued.values():
            tables = self.tables_bdd(np.concatenate([stack for _, _, stack in batch]), axes)
            at = 0
            for i, comp, stack in batch:
                ok_bdd, *bit_bdds = tables[at:at + len(stack)]
                at += len(stack)
                rel = ok_bdd
                for name, bit_bdd in zip(self.var_names(comp, True), bit_bdds):
                    rel &= b.apply("<=>", b.var(name), bit_bdd)
                out[i] = (ok_bdd, rel)
        return [pair for pair in out if pair is not None]

    # ------------------------------------------------------------ states

    def assignment(self, state: State, primed: bool = False) -> dict[str, bool]:
        out: dict[str, bool] = {}
        for comp, value in enumerate(state):
            names = self.var_names(comp, primed)
            n = len(names)
            for j, v in enumerate(names):
                out[v] = bool((value >> (n - 1 - j)) & 1)
        return out

    def contains(self, u: Function, state: State) -> bool:
        """Whether a set over the current variables holds in `state` (a walk down the BDD)."""
        values = self.assignment(state)
        true, false = self.bdd.true, self.bdd.false
        flip = False
        while u != true and u != false:
            # `low`/`high` are the children of the regular node: a complemented edge
            # complements both.
            flip ^= u.negated
            u = u.high if values[u.var] else u.low
        return bool((u == true) != flip)  # dd is untyped

    def count(self, u: Function) -> int:
        """States (over the current variables) in a set that lies inside the domain."""
        n = sum(self.bits)
        return int(self.bdd.count(u, nvars=n)) if n else (1 if u == self.bdd.true else 0)

    def pick_state(self, u: Function) -> State | None:
        """One state of a non-empty set inside the domain (else None): the least in the
        variable order (low branches first, untested bits 0), so picks are deterministic."""
        b = self.bdd
        if u == b.false:
            return None
        values: dict[str, bool] = {}
        flip = False
        while u != b.true and u != b.false:
            flip ^= u.negated  # low/high belong to the regular node
            low, high = u.low, u.high
            low_empty = (low == b.true) if flip else (low == b.false)
            values[u.var] = low_empty
            u = high if low_empty else low
        state = []
        for comp, names in enumerate(self.var_names(c) for c in range(len(self.game.components))):
            value = 0
            for name in names:
                value = 2 * value + int(values.get(name, False))
            state.append(value)
        assert all(v < c.size for v, c in zip(state, self.game.components)), "a set outside the domain"
        return tuple(state)

    def _cube_dict(self, comp: int, value: int) -> dict[str, bool]:
        names = self.var_names(comp)
        n = len(names)
        return {v: bool((value >> (n - 1 - j)) & 1) for j, v in enumerate(names)}

    def cofactor(self, u: Function, comp: int, value: int) -> Function:
        names = self._cube_dict(comp, value)
        return self.bdd.let(names, u) if names else u

__all__ = ["MAX_TABLE_BITS", "Encoding", "Function", "bit_count", "conjuncts"]
