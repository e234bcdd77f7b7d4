"""Grounded expressions as numpy arrays over a game's states (Expr -> broadcastable array).

The one vectorized evaluator of `tmpdsl.model.Expr` over a `Game`. A `Vectorizer` evaluates
an expression either at every state at once (`value`, `boolean`, `effect`) or at given
component indices (`value_at`, `boolean_at`, `effect_at`, `tabulate`: ints or integer
arrays that broadcast together, such as the index grids of a member's cells with the robot
at one place).

Over the whole state space the result has one axis per component (in the axis order the
caller picks: `axis_of[c]` is the axis of component c); an axis the expression does not read
has length 1, so results stay as small as the atoms they touch and broadcast against each
other. For example `distance(robot, chef[0]) >= 1.0` becomes a bool table over (at,
chef[0].col, chef[0].row). At given indices the result has the broadcast shape of the
indices the expression reads.

The meaning is exactly `tmpdsl.game.semantics.eval_expr`, state by state:
- values are bools, numbers (int64 or float64, as Python would have int or float) or
  *categorical* values (place names and enum values), kept as codes into one sorted table
  of every string of the game, so `==` and the order of strings are those of Python;
- real comparisons use `semantics.compare`'s EPS tolerance (the same float operations);
- distances are `math.hypot`'s bits (`hypot_exact`: CPython's algorithm step by step on
  arrays), not `np.hypot`'s, whose last bit can differ;
- `Floor` is `floor(v + EPS)`; an effect whose value lies outside its component's domain, or
  has the wrong kind, is reported invalid (`Vectorizer.effect`), as `semantics._value_index`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tmpdsl import model
from tmpdsl.exhaustive import assert_never
from tmpdsl.game.game import CellTable, Game
from tmpdsl.game.semantics import EvalError
from tmpdsl.model import EPS
from tmpdsl.tree import Node


@dataclass(frozen=True)
class Val:
    """A vectorized value: `kind` is "bool", "num" (int64/float64) or "cat" (string codes)."""

    arr: np.ndarray
    kind: str

    @property
    def is_float(self) -> bool:
        return self.kind == "num" and self.arr.dtype.kind == "f"


def _strings_of(exprs: Sequence[model.Expr], out: set[str]) -> None:
    """The string constants and place names in `exprs`, each shared subtree read once (the
    moves' guards share most of theirs; walking every copy was most of a Vectorizer's
    construction)."""
    read: set[int] = set()
    stack: list[Node] = list(exprs)
    while stack:
        node = stack.pop()
        if id(node) in read:  # every node stays alive in `exprs` meanwhile: ids are unique
            continue
        read.add(id(node))
        if isinstance(node, model.Const) and isinstance(node.value, str):
            out.add(node.value)
        elif isinstance(node, model.PlaceLit):
            out.add(node.name)
        stack.extend(node.children())


# Component indices to evaluate at: one int or integer array per component (broadcasting).
Indices = Sequence["int | np.ndarray"]


def game_expressions(game: Game) -> list[model.Expr]:
    out = [game.initially, game.env_invariant, game.safety, game.goal]
    for mv in game.robot_moves:
        out.append(mv.guard)
        out.extend(e for _, e in mv.effects)
    for mem in game.members:
        for act in mem.actions:
            out.append(act.guard)
            out.extend(e for _, e in act.effects)
    return out


class Vectorizer:
    """Evaluates a game's grounded expressions over its whole state space."""

    def __init__(self, game: Game, axis_of: Sequence[int] | None = None,
                 reads: Sequence[model.Expr] | None = None):
        """`reads`: the only expressions it will be asked about (default: the game's), whose
        strings, with the places' and the components' labels, make the sorted code table."""
        self.game = game
        n = len(game.components)
        self.ndim = n
        self.axis_of = list(axis_of) if axis_of is not None else list(range(n))
        if sorted(self.axis_of) != list(range(n)):
            raise ValueError("axis_of must be a permutation of the components")
        strings: set[str] = set(game.geometry.place_names)
        for comp in game.components:
            # A component's labels are of one kind (one domain), as `_label_values` reads
            # them: only names are strings (an energy's thousands of numbers are not).
            if comp.labels and isinstance(comp.labels[0], str):
                strings.update(v for v in comp.labels if isinstance(v, str))
        _strings_of(game_expressions(game) if reads is None else reads, strings)
        self.strings: list[str] = sorted(strings)
        self.code: dict[str, int] = {s: i for i, s in enumerate(self.strings)}
        geo = game.geometry
        self._place_of_code = np.full(len(self.strings), -1, dtype=np.int64)
        for i, name in enumerate(geo.place_names):
            self._place_of_code[self.code[name]] = i
        npl = len(geo.place_names)
        self._place_x = np.array([p[0] for p in geo.place_xy], dtype=np.float64)
        self._place_y = np.array([p[1] for p in geo.place_xy], dtype=np.float64)
        adj = np.zeros((npl, npl), dtype=bool)
        length = np.full((npl, npl), math.inf)
        for (a, b) in geo.adjacency:
            adj[a, b] = True
        for (a, b), ln in geo.edge_length.items():
            length[a, b] = ln
        np.fill_diagonal(length, 0.0)
        self._adj = adj
        self._length = length
        self._cache: dict[model.Expr, Val] = {}
        self._by_id: dict[int, tuple[model.Expr, Val]] = {}
        self._lookups: dict[tuple[int, int], np.ndarray] = {}
        self._labels = [self._label_values(c) for c in range(n)]

    @property
    def adjacency(self) -> np.ndarray:
        """adjacency[a, b]: the placement graph has an edge a -> b (read only: shared)."""
        return self._adj

    # ------------------------------------------------------------ component axes

    def along(self, comp: int, values: np.ndarray) -> np.ndarray:
        """`values` (one per index of component `comp`) laid along that component's axis."""
        shape = [1] * self.ndim
        shape[self.axis_of[comp]] = len(values)
        return np.asarray(values).reshape(shape)

    def index(self, comp: int) -> np.ndarray:
        """The index of component `comp` at every state (int64, along its axis)."""
        return self.along(comp, np.arange(self.game.components[comp].size, dtype=np.int64))

    def component_value(self, comp: int) -> Val:
        """The value of component `comp` at every state (along its axis)."""
        return self._component_value(comp, None)

    def _label_values(self, comp: int) -> Val:
        """Component `comp`'s labels as a 1-D value array (index i -> the value of index i)."""
        labels = self.game.components[comp].labels
        first = labels[0]
        if isinstance(first, bool):
            return Val(np.array(labels, dtype=bool), "bool")
        if isinstance(first, (int, float)):
            dtype = np.float64 if isinstance(first, float) else np.int64
            return Val(np.array(labels, dtype=dtype), "num")
        return Val(np.array([self.code_of(str(v)) for v in labels], dtype=np.int64), "cat")

    def _whole_table(self, table: CellTable, comps: tuple[int, int, int]) -> np.ndarray:
        """`table[index(at), index(col), index(row)]` over the whole space, without a
        gather per state (that gather was most of the lowering of the open room): the
        table's rows (a fresh array) with its three axes laid on the components' axes."""
        sizes = [self.game.components[c].size for c in comps]
        if tuple(table.shape) != tuple(sizes):
            return np.asarray(table[tuple(self.index(c) for c in comps)])
        dense = np.asarray(table[np.arange(sizes[0])])  # (places, cols, rows), a copy
        axes = [self.axis_of[c] for c in comps]
        order = sorted(range(3), key=lambda k: axes[k])
        shape = [1] * self.ndim
        for c, n in zip(comps, sizes):
            shape[self.axis_of[c]] = n
        laid: np.ndarray = dense.transpose(order).reshape(shape)
        return laid

    def _component_value(self, comp: int, at: Indices | None) -> Val:
        labels = self._labels[comp]
        return Val(labels.arr[self._index(comp, at)], labels.kind)

    def _index(self, comp: int, at: Indices | None) -> np.ndarray:
        """Component `comp`'s index: along its axis over the whole space (`at` None), else
        the given index (an int becomes a 0-d array)."""
        if at is None:
            return self.index(comp)
        return np.asarray(at[comp])

    def code_of(self, s: str) -> int:
        if s not in self.code:  # a string not seen in the game: append (no order promised)
            self.code[s] = len(self.strings)
            self.strings.append(s)
            self._place_of_code = np.append(self._place_of_code, -1)
        return self.code[s]

    def _comp(self, name: str) -> int:
        try:
            return self.game.component_index[name]
        except KeyError:
            raise EvalError(f"no component {name!r}") from None

    # ------------------------------------------------------------ evaluation

    def boolean(self, expr: model.Expr) -> np.ndarray:
        """A bool array (broadcastable over the state space): where `expr` holds."""
        return self._truth(self.value(expr))

    def boolean_table(self, expr: model.Expr) -> np.ndarray:
        """`boolean(expr)` with one axis per component, of length 1 where `expr` does not
        read that component (so `shape[i] > 1` says which components it reads)."""
        arr = np.asarray(self.boolean(expr))
        return arr.reshape((1,) * (len(self.game.components) - arr.ndim) + arr.shape)

    def value(self, expr: model.Expr) -> Val:
        """`expr` at every state (cached per expression)."""
        # By identity first: an expression's hash walks its whole tree (not cached), and
        # the same node objects come back many times.
        seen = self._by_id.get(id(expr))
        if seen is not None and seen[0] is expr:
            return seen[1]
        try:
            v = self._cache[expr]
        except (KeyError, TypeError):
            v = self._eval(expr, None)
            try:
                self._cache[expr] = v
            except TypeError:
                pass
        self._by_id[id(expr)] = (expr, v)  # holds `expr`: its id is not reused meanwhile
        return v

    def value_at(self, expr: model.Expr, at: Indices) -> Val:
        """`expr` where component c has index `at[c]` (ints or broadcasting integer arrays)."""
        return self._eval(expr, at)

    def boolean_at(self, expr: model.Expr, at: Indices) -> np.ndarray:
        """Where `expr` holds, at the given component indices."""
        return self._truth(self._eval(expr, at))

    def python_value_at(self, expr: model.Expr, at: Indices) -> bool | int | float | str:
        """`expr` at one state (every index it reads an int) as the Python value
        `semantics.eval_expr` gives: a bool, int, float or name."""
        v = self._eval(expr, at)
        item = v.arr.reshape(-1)[0].item()
        if v.kind == "cat":
            return self.strings[int(item)]
        return item  # type: ignore[no-any-return]

    def tabulate(self, expr: model.Expr, base: Indices, comps: Sequence[int]) -> np.ndarray:
        """The truth table of `expr` over `comps` (one axis each, in that order), every other
        component at its index in `base` (a new, writable array)."""
        at: list[int | np.ndarray] = list(base)
        shape = tuple(self.game.components[c].size for c in comps)
        for c, grid in zip(comps, np.indices(shape) if comps else []):
            at[c] = grid
        array: np.ndarray = np.broadcast_to(self.boolean_at(expr, at), shape).copy()
        return array

    def _sub(self, expr: model.Expr, at: Indices | None) -> Val:
        """A subexpression: cached over the whole space, evaluated afresh at indices."""
        return self.value(expr) if at is None else self._eval(expr, at)

    def _eval(self, expr: model.Expr, at: Indices | None) -> Val:
        match expr:
            case model.Const(value=v):
                if isinstance(v, bool):
                    return Val(self._scalar(at, np.bool_(v)), "bool")
                if isinstance(v, int):
                    return Val(self._scalar(at, np.int64(v)), "num")
                if isinstance(v, float):
                    return Val(self._scalar(at, np.float64(v)), "num")
                return Val(self._scalar(at, np.int64(self.code_of(str(v)))), "cat")
            case model.PlaceLit(name=n):
                return Val(self._scalar(at, np.int64(self.code_of(n))), "cat")
            case model.At():
                return self._component_value(self.game.at, at)
            case model.RobotVar(name=n):
                return self._component_value(self._comp(n), at)
            case model.AgentVar(agent=a, index=i, name=n):
                return self._component_value(self._comp(f"{model.member_name(a, i)}.{n}"), at)
            case model.AgentCell(agent=a, index=i, axis=ax):
                return self._component_value(self._comp(f"{model.member_name(a, i)}.{ax}"), at)
            case model.Not(operand=e):
                return Val(np.logical_not(self._truth(self._sub(e, at))), "bool")
            case model.BoolOp(op=op, left=l, right=r):
                lt = self._truth(self._sub(l, at))
                rt = self._truth(self._sub(r, at))
                if op == "and":
                    return Val(lt & rt, "bool")
                if op == "or":
                    return Val(lt | rt, "bool")
                return Val(~lt | rt, "bool")
            case model.Compare(op=op, left=l, right=r):
                if at is None and op in _ORDERINGS:
                    bounded = self._distance_order(op, l, r)
                    if bounded is not None:
                        return Val(bounded, "bool")
                return Val(self._compare(op, self._sub(l, at), self._sub(r, at)), "bool")
            case model.Arith(op=op, left=l, right=r):
                ln = self._num(self._sub(l, at))
                rn = self._num(self._sub(r, at))
                with np.errstate(all="ignore"):
                    if op == "+":
                        out = ln + rn
                    elif op == "-":
                        out = ln - rn
                    elif op == "*":
                        out = ln * rn
                    else:
                        out = np.true_divide(ln, rn)
                return Val(out, "num")
            case model.Neg(operand=e):
                return Val(-self._num(self._sub(e, at)), "num")
            case model.FloorStep(operand=e, lo=lo, step=step, count=count):
                fv = self._num(self.value(e)).astype(np.float64)
                grid = np.array([model.step_value(lo, step, k) for k in range(count)] + [np.inf])
                with np.errstate(all="ignore"):
                    k = np.floor((fv - lo) / step + EPS)
                k = np.where(np.isfinite(k) & (k >= 0) & (k < count), k, count).astype(np.int64)
                return Val(grid[k], "num")
            case model.Floor(operand=e):
                fv = self._num(self._sub(e, at)).astype(np.float64)
                with np.errstate(all="ignore"):
                    out = np.floor(fv + EPS)
                if np.all(np.isfinite(out)):
                    return Val(out.astype(np.int64), "num")
                return Val(out, "num")
            case model.InRegion(subject=s, region=reg):
                x0, y0, _, _ = self._rect(s, at)
                rect = self.game.geometry.regions[reg]
                inside = ((rect.x0 - EPS <= x0) & (x0 <= rect.x1 + EPS)
                          & (rect.y0 - EPS <= y0) & (y0 <= rect.y1 + EPS))
                return Val(inside, "bool")
            case model.Distance():
                return Val(_hypot(*self._offsets(expr, at)), "num")
            case model.Adjacent(place=p):
                target = self._target_place(p, at)
                return Val(self._adj[self._index(self.game.at, at), target], "bool")
            case model.BodyClear(agent=a, index=i, table=name):
                member = model.member_name(a, i)
                table = self.game.geometry.cell_tables[name]
                comps = (self.game.at, self._comp(f"{member}.col"), self._comp(f"{member}.row"))
                if at is None:
                    return Val(self._whole_table(table, comps), "bool")
                return Val(table[tuple(self._index(c, at) for c in comps)], "bool")
            case model.Length(place=p):
                target = self._target_place(p, at)
                return Val(self._length[self._index(self.game.at, at), target], "num")
            case model.SelfVar() | model.SelfCell() | model.ArgRef():
                raise EvalError(f"cannot vectorize {type(expr).__name__} (not grounded?)")
            case _:
                assert_never(expr)

    def _offsets(self, dist: model.Distance, at: Indices | None) -> tuple[np.ndarray, np.ndarray]:
        """The x and y gaps between a distance's two rectangles (0 where they overlap)."""
        ra, rb = self._rect(dist.a, at), self._rect(dist.b, at)
        dx = np.maximum(np.maximum(rb[0] - ra[2], ra[0] - rb[2]), 0.0)
        dy = np.maximum(np.maximum(rb[1] - ra[3], ra[1] - rb[3]), 0.0)
        return dx, dy

    def _distance_order(self, op: str, left: model.Expr, right: model.Expr) -> np.ndarray | None:
        """`distance(..) >= v` (any ordering, either side) over the whole space without the
        exact distance where it is far from the bound (None: not such a comparison, or too
        small to matter). A plain sqrt(dx*dx + dy*dy) is within a few units in the last
        place of `math.hypot`'s value, far less than `slack` (1e-12 of the largest
        distance); an ordering is monotone in each side, so where it gives the same answer
        at both ends of that interval it is the answer at the exact distance, and only the
        rest (cells on the bound) get `hypot_exact`. At kitchen N = 100 the exact distances
        of 910,000 place-cell pairs took 65-105 ms per table, the bounds 17-30 ms."""
        if isinstance(left, model.Distance) and not isinstance(right, model.Distance):
            dist, other, dist_left = left, right, True
        elif isinstance(right, model.Distance) and not isinstance(left, model.Distance):
            dist, other, dist_left = right, left, False
        else:
            return None
        dx, dy = self._offsets(dist, None)
        if math.prod(np.broadcast_shapes(dx.shape, dy.shape)) < _BOUNDED_MIN:
            return None
        bound = self._sub(other, None)
        if bound.kind == "cat" or not (_plain_offsets(dx) and _plain_offsets(dy)):
            return None  # a name (the exact path says why) or offsets a square could lose
        fb = self._num(bound).astype(np.float64)

        def order(d: np.ndarray, b: np.ndarray) -> np.ndarray:
            with np.errstate(invalid="ignore"):
                return compare_reals(op, d, b) if dist_left else compare_reals(op, b, d)

        approx = dx * dx + dy * dy
        np.sqrt(approx, out=approx)
        slack = float(approx.max(initial=0.0)) * 1e-12 + 1e-300  # one bound for all: no array
        low, high = order(approx - slack, fb), order(approx + slack, fb)
        out: np.ndarray = low
        undecided = np.nonzero(low != high)
        if undecided[0].size:
            shape = out.shape
            exact = hypot_exact(np.broadcast_to(dx, shape)[undecided], np.broadcast_to(dy, shape)[undecided])
            out[undecided] = order(exact, np.broadcast_to(fb, shape)[undecided])
        return out

    def _scalar(self, at: Indices | None, v: object) -> np.ndarray:
        """A constant: shaped (1, ..., 1) over the whole space, 0-d at indices."""
        return np.full((1,) * self.ndim if at is None else (), v)

    @staticmethod
    def _truth(v: Val) -> np.ndarray:
        if v.kind == "bool":
            return v.arr
        array: np.ndarray = v.arr != 0
        return array

    @staticmethod
    def _num(v: Val) -> np.ndarray:
        if v.kind == "cat":
            raise EvalError("arithmetic on a place or enum value")
        if v.kind == "bool":
            return v.arr.astype(np.int64)
        return v.arr

    def _compare(self, op: str, a: Val, b: Val) -> np.ndarray:
        if (a.kind == "cat") != (b.kind == "cat"):
            # A name against a number/bool: Python's == is False, != True.
            shape = np.broadcast_shapes(a.arr.shape, b.arr.shape)
            if op in ("==", "!="):
                return np.full(shape, op == "!=")
            raise EvalError("ordering comparison of a name with a number")
        if a.is_float or b.is_float:
            with np.errstate(invalid="ignore"):
                return compare_reals(op, a.arr.astype(np.float64), b.arr.astype(np.float64))
        x, y = a.arr, b.arr
        if op == "==":
            array: np.ndarray = x == y
            return array
        if op == "!=":
            array = x != y
            return array
        if op == "<":
            return x < y
        if op == "<=":
            return x <= y
        if op == ">":
            return x > y
        return x >= y

    def _target_place(self, expr: model.Expr, at: Indices | None) -> int | np.ndarray:
        """`_place_index` of the place an `adjacent`/`length` reads: a place literal (every
        roadmap move's `adjacent(to)` once grounded) as its index itself, without a
        constant array (the result's shape is the robot place's either way)."""
        if isinstance(expr, model.PlaceLit):
            index = int(self._place_of_code[self.code_of(expr.name)])
            if index < 0:
                raise EvalError("a name that is not a place was used as a place")
            return index
        return self._place_index(expr, at)

    def _place_index(self, expr: model.Expr, at: Indices | None) -> np.ndarray:
        v = self._sub(expr, at)
        if v.kind != "cat":
            raise EvalError("a place was expected")
        idx = self._place_of_code[v.arr]
        if np.any(idx < 0):
            raise EvalError("a name that is not a place was used as a place")
        array: np.ndarray = idx
        return array

    def _rect(self, pos: model.Position, at: Indices | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        geo = self.game.geometry
        if isinstance(pos, model.RobotPos):
            place = self._index(self.game.at, at)
            x = self._place_x[place]
            y = self._place_y[place]
            return x, y, x, y
        if isinstance(pos, model.AgentPos):
            member = model.member_name(pos.agent, pos.index)
            if member not in geo.member_region:
                raise EvalError(f"{member} has no position (it does not move on a region grid)")
            region = geo.member_region[member]
            col = self._comp(f"{member}.col")
            row = self._comp(f"{member}.row")
            cols, rows = geo.region_cells[region]
            xs = np.array([geo.cell_xy(region, c, 0)[0] for c in range(cols)])
            ys = np.array([geo.cell_xy(region, 0, r)[1] for r in range(rows)])
            x = xs[self._index(col, at)]
            y = ys[self._index(row, at)]
            return x, y, x, y
        if isinstance(pos, model.PlacePos):
            idx = self._place_index(pos.place, at)
            x = self._place_x[idx]
            y = self._place_y[idx]
            return x, y, x, y
        if isinstance(pos, model.RegionArea):
            r = geo.regions[pos.name]
            return (self._scalar(at, np.float64(r.x0)), self._scalar(at, np.float64(r.y0)),
                    self._scalar(at, np.float64(r.x1)), self._scalar(at, np.float64(r.y1)))
        raise EvalError(f"position {pos!r} is not grounded")

    # ------------------------------------------------------------ effects

    def effect(self, comp: int, expr: model.Expr) -> tuple[np.ndarray, np.ndarray]:
        """(new index, valid) of an effect `component := expr`, both broadcastable; where
        `valid` is False the value is outside the domain (the action is disabled)."""
        return self._effect(comp, self.value(expr))

    def effect_at(self, comp: int, expr: model.Expr, at: Indices) -> tuple[np.ndarray, np.ndarray]:
        """`effect` at the given component indices."""
        return self._effect(comp, self._eval(expr, at))

    def _label_lookup(self, comp: int) -> np.ndarray:
        """String code -> index of that label in a categorical component (-1: not one of
        its labels), built once per component and string table (a move's `at := p` asks for
        it: 63,000 `code_of` calls at room N = 32 when it was rebuilt per effect)."""
        key = (comp, len(self.strings))
        lookup = self._lookups.get(key)
        if lookup is None:
            labels = self.game.components[comp].labels
            codes = [self.code_of(str(lab)) for lab in labels]  # may add strings: size after
            lookup = np.full(len(self.strings), -1, dtype=np.int64)
            for i, code in enumerate(codes):
                lookup[code] = i
            self._lookups[(comp, len(self.strings))] = lookup
        return lookup

    def _effect(self, comp: int, v: Val) -> tuple[np.ndarray, np.ndarray]:
        labels = self.game.components[comp].labels
        first = labels[0]
        size = len(labels)
        if isinstance(first, bool):
            if v.kind != "bool":
                shape = v.arr.shape
                return np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=bool)
            return v.arr.astype(np.int64), np.ones(v.arr.shape, dtype=bool)
        if isinstance(first, str):
            if v.kind != "cat":
                shape = v.arr.shape
                return np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=bool)
            idx = self._label_lookup(comp)[v.arr]
            return np.maximum(idx, 0), idx >= 0
        if isinstance(first, float):  # a stepped variable: exactly one of its grid's floats
            if v.kind != "num":
                shape = v.arr.shape
                return np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=bool)
            grid = np.array(labels, dtype=np.float64)
            arr = v.arr.astype(np.float64)
            pos = np.clip(np.searchsorted(grid, arr), 0, size - 1)
            found = grid[pos] == arr
            return np.where(found, pos, 0).astype(np.int64), found
        # integer labels
        if v.kind != "num":
            shape = v.arr.shape
            return np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=bool)
        arr = v.arr
        if arr.dtype.kind == "f":
            with np.errstate(invalid="ignore"):
                integral = np.isfinite(arr) & (np.floor(arr) == arr)
            ints = np.where(integral, arr, 0).astype(np.int64)
        else:
            integral = np.ones(arr.shape, dtype=bool)
            ints = arr.astype(np.int64)
        lab = np.array(labels, dtype=np.int64)
        order = np.argsort(lab, kind="stable")
        sorted_lab = lab[order]
        pos = np.clip(np.searchsorted(sorted_lab, ints), 0, size - 1)
        found = integral & (sorted_lab[pos] == ints)
        return np.where(found, order[pos], 0).astype(np.int64), found


def compare_reals(op: str, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """`semantics.compare` on float arrays, elementwise: within EPS counts as equal."""
    if op == "==":
        array: np.ndarray = np.abs(fa - fb) <= EPS
        return array
    if op == "!=":
        array = np.abs(fa - fb) > EPS
        return array
    if op == "<":
        return fa < fb - EPS
    if op == "<=":
        return fa <= fb + EPS
    if op == ">":
        return fa > fb + EPS
    return fa >= fb - EPS


_ORDERINGS = frozenset({"<", "<=", ">", ">="})
# Distance orderings over fewer states than this take the exact distances (no gain).
_BOUNDED_MIN = 1 << 14


def _plain_offsets(values: np.ndarray) -> bool:
    """Offsets whose squares and sums neither underflow nor overflow: 0 or in [1e-100,
    1e100] (so sqrt(dx*dx + dy*dy) is within a few units in the last place)."""
    nonzero = values[values != 0.0]
    return bool(np.all((nonzero >= 1e-100) & (nonzero <= 1e100)))


def _hypot(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """`math.hypot` elementwise (broadcasting), bit for bit: on the distinct offsets when
    their pairs are fewer than the elements, else at every element (`hypot_exact`)."""
    shape = np.broadcast_shapes(dx.shape, dy.shape)
    ux, ix = np.unique(dx, return_inverse=True)
    uy, iy = np.unique(dy, return_inverse=True)
    if ux.size * uy.size <= max(math.prod(shape), 1):
        table = hypot_exact(ux[:, None], uy[None, :])
        array: np.ndarray = table[ix.reshape(dx.shape), iy.reshape(dy.shape)]
        return array
    return hypot_exact(dx, dy)


# Veltkamp's splitting constant 2**27 + 1: x*SPLIT splits a double into two 26-bit halves.
_SPLIT = 134217729.0
# Elements are taken this many at a time, so the temporaries stay in the cache (8k: 56 ms
# for 910,000 distances here, 32k: 70 ms, 256k: 180 ms).
_HYPOT_CHUNK = 1 << 13
# Offsets whose magnitude lies in [2**-500, 2**500] (or 0) scale and square without
# underflow or overflow, as CPython's algorithm needs for its steps to be exact.
_HYPOT_TINY = 2.0 ** -500
_HYPOT_HUGE = 2.0 ** 500


def hypot_exact(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """`math.hypot(x, y)` elementwise (broadcasting), the same float64 bits, without a
    Python call per element (which was half of the ranked engine's safety tables at
    kitchen N = 100: 910,000 distances between the robot's places and a chef's cells).

    CPython (3.10 and later) computes a 2-argument hypot as `vector_norm`: scale both by
    the power of two below their maximum, square each exactly (Dekker's product), add the
    squares to 1.0 with compensated summation, take the square root and correct it by one
    Newton step against the exact sum. Every step is an IEEE double operation, so the same
    steps on arrays give the same bits (tests/game/test_hypot_exact.py checks that against
    `math.hypot` on millions of offsets). Outside the range where the steps are exact
    (non-finite, subnormal-scale or huge offsets) `math.hypot` itself is called."""
    small_a = np.abs(np.asarray(dx, dtype=np.float64))
    small_b = np.abs(np.asarray(dy, dtype=np.float64))
    a, b = np.broadcast_arrays(small_a, small_b)
    shape = a.shape
    if (not _python_hypot_is_vector_norm() or not _hypot_steps_exact(small_a)
            or not _hypot_steps_exact(small_b)):
        with np.errstate(invalid="ignore"):
            python: np.ndarray = np.frompyfunc(math.hypot, 2, 1)(a, b).astype(np.float64)
        return python.reshape(shape)
    flat_a = np.ascontiguousarray(a).reshape(-1)
    flat_b = np.ascontiguousarray(b).reshape(-1)
    out = np.empty(flat_a.size, dtype=np.float64)
    with np.errstate(all="ignore"):
        for start in range(0, flat_a.size, _HYPOT_CHUNK):
            stop = start + _HYPOT_CHUNK
            out[start:stop] = _vector_norm2(flat_a[start:stop], flat_b[start:stop])
    return out.reshape(shape)


@functools.cache
def _python_hypot_is_vector_norm() -> bool:
    """Whether this interpreter's `math.hypot` is the algorithm `hypot_exact` follows (it
    is from CPython 3.10 on): checked once per process on offsets whose results differ in
    the last bit from a plain sqrt(x*x + y*y) and from np.hypot."""
    k = np.arange(1, 1501, dtype=np.float64)
    a = np.concatenate([(k * 0.7853981633974483) % 20.0, np.round((k * 7.0) % 200.0) / 10.0])
    b = np.concatenate([(k * 1.4142135623730951) % 20.0, np.round((k * 13.0) % 190.0) / 10.0])
    with np.errstate(all="ignore"):
        ours = _vector_norm2(a, b)
    python = np.array([math.hypot(x, y) for x, y in zip(a.tolist(), b.tolist())])
    return bool(np.array_equal(ours.view(np.int64), python.view(np.int64)))


def _hypot_steps_exact(values: np.ndarray) -> bool:
    """Whether every value is 0 or within the range where `hypot_exact`'s steps are exact."""
    nonzero = values[values != 0.0]
    return bool(np.all((nonzero >= _HYPOT_TINY) & (nonzero <= _HYPOT_HUGE)))


def _exact_square(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hi, lo) with hi + lo == x * x exactly: CPython's `dl_mul(x, x)` (Veltkamp split of x
    into halves, Dekker's product; hi*lo + lo*hi is one product doubled, exactly)."""
    t = x * _SPLIT
    hi = t - (t - x)
    lo = x - hi
    p = hi * hi
    q = hi * lo
    q = q + q
    z = p + q
    zz = ((p - z) + q) + lo * lo
    return z, zz


def _vector_norm2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """CPython's `vector_norm` of the two non-negative coordinates (a[i], b[i]), in its
    order of operations (the summation order decides the last bit)."""
    largest = np.maximum(a, b)
    _, exponent = np.frexp(largest)
    scale = np.ldexp(1.0, -exponent)
    hi_a, lo_a = _exact_square(a * scale)  # lossless scaling, lossless squaring
    hi_b, lo_b = _exact_square(b * scale)
    csum_a = 1.0 + hi_a  # csum starts at 1.0; dl_fast_sum(csum, hi)
    frac2 = (1.0 - csum_a) + hi_a
    csum = csum_a + hi_b
    frac2 = frac2 + ((csum_a - csum) + hi_b)
    frac1 = lo_a + lo_b
    h = np.sqrt((csum - 1.0) + (frac1 + frac2))
    hi_h, lo_h = _exact_square(h)  # dl_mul(-h, h) is (-hi_h, -lo_h)
    csum_h = csum - hi_h
    frac2 = frac2 + ((csum - csum_h) - hi_h)
    frac1 = frac1 - lo_h
    x = (csum_h - 1.0) + (frac1 + frac2)
    h = h + x / (2.0 * h)  # the differential correction
    out: np.ndarray = h / scale
    out[largest == 0.0] = 0.0  # vector_norm returns max itself when it is 0
    return out


__all__ = ["Val", "Vectorizer", "game_expressions", "hypot_exact"]
