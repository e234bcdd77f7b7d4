"""Grounded expressions as numpy arrays over a game's state space (Expr -> broadcastable array).

A `Vectorizer` evaluates a grounded `tmpdsl.model.Expr` of a `Game` at every state at once.
The result has one axis per component (in the axis order the caller picks: `axis_of[c]` is
the axis of component c); an axis the expression does not read has length 1, so results
stay as small as the atoms they touch and broadcast against each other. For example
`distance(robot, chef[0]) >= 1.0` becomes a bool table over (at, chef[0].col, chef[0].row).

The meaning is exactly `tmpdsl.game.semantics.eval_expr`, state by state:
- values are bools, numbers (int64 or float64, as Python would have int or float) or
  *categorical* values (place names and enum values), kept as codes into one sorted table
  of every string of the game, so `==` and the order of strings are those of Python;
- real comparisons use `semantics.compare`'s EPS tolerance (the same float operations);
- distances use `math.hypot` itself (on the distinct offsets), not `np.hypot`, whose last
  bit can differ;
- `Floor` is `floor(v + EPS)`; an effect whose value lies outside its component's domain, or
  has the wrong kind, is reported invalid (`Vectorizer.effect`), as `semantics._value_index`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tmpdsl import model
from tmpdsl.game.game import Game
from tmpdsl.game.semantics import EPS, EvalError


@dataclass(frozen=True)
class Val:
    """A vectorized value: `kind` is "bool", "num" (int64/float64) or "cat" (string codes)."""

    arr: np.ndarray
    kind: str

    @property
    def is_float(self) -> bool:
        return self.kind == "num" and self.arr.dtype.kind == "f"


def _member_name(agent: str, index: int | None) -> str:
    return agent if index is None else f"{agent}[{index}]"


def _strings_of(node: object, out: set[str]) -> None:
    if isinstance(node, model.Const) and isinstance(node.value, str):
        out.add(node.value)
    elif isinstance(node, model.PlaceLit):
        out.add(node.name)
    if hasattr(node, "__dataclass_fields__") and not isinstance(node, type):
        for name in node.__dataclass_fields__:  # type: ignore[attr-defined]
            if name not in ("span", "type"):
                _strings_of(getattr(node, name), out)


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

    def __init__(self, game: Game, axis_of: Sequence[int] | None = None):
        self.game = game
        n = len(game.components)
        self.ndim = n
        self.axis_of = list(axis_of) if axis_of is not None else list(range(n))
        if sorted(self.axis_of) != list(range(n)):
            raise ValueError("axis_of must be a permutation of the components")
        strings: set[str] = set(game.geometry.place_names)
        for comp in game.components:
            strings.update(v for v in comp.labels if isinstance(v, str))
        for e in game_expressions(game):
            _strings_of(e, strings)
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
        labels = self.game.components[comp].labels
        first = labels[0]
        if isinstance(first, bool):
            return Val(self.along(comp, np.array(labels, dtype=bool)), "bool")
        if isinstance(first, (int, float)):
            dtype = np.float64 if isinstance(first, float) else np.int64
            return Val(self.along(comp, np.array(labels, dtype=dtype)), "num")
        return Val(self.along(comp, np.array([self.code_of(str(v)) for v in labels], dtype=np.int64)),
                   "cat")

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
        v = self.value(expr)
        if v.kind == "bool":
            return v.arr
        return v.arr != 0

    def value(self, expr: model.Expr) -> Val:
        try:
            return self._cache[expr]
        except (KeyError, TypeError):
            pass
        v = self._eval(expr)
        try:
            self._cache[expr] = v
        except TypeError:
            pass
        return v

    def _eval(self, expr: model.Expr) -> Val:
        match expr:
            case model.Const(value=v):
                if isinstance(v, bool):
                    return Val(self._scalar(np.bool_(v)), "bool")
                if isinstance(v, int):
                    return Val(self._scalar(np.int64(v)), "num")
                if isinstance(v, float):
                    return Val(self._scalar(np.float64(v)), "num")
                return Val(self._scalar(np.int64(self.code_of(str(v)))), "cat")
            case model.PlaceLit(name=n):
                return Val(self._scalar(np.int64(self.code_of(n))), "cat")
            case model.At():
                return self.component_value(self.game.at)
            case model.RobotVar(name=n):
                return self.component_value(self._comp(n))
            case model.AgentVar(agent=a, index=i, name=n):
                return self.component_value(self._comp(f"{_member_name(a, i)}.{n}"))
            case model.AgentCell(agent=a, index=i, axis=ax):
                return self.component_value(self._comp(f"{_member_name(a, i)}.{ax}"))
            case model.Not(operand=e):
                return Val(np.logical_not(self._truth(self.value(e))), "bool")
            case model.BoolOp(op=op, left=l, right=r):
                lt = self._truth(self.value(l))
                rt = self._truth(self.value(r))
                if op == "and":
                    return Val(lt & rt, "bool")
                if op == "or":
                    return Val(lt | rt, "bool")
                return Val(~lt | rt, "bool")
            case model.Compare(op=op, left=l, right=r):
                return Val(self._compare(op, self.value(l), self.value(r)), "bool")
            case model.Arith(op=op, left=l, right=r):
                ln = self._num(self.value(l))
                rn = self._num(self.value(r))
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
                return Val(-self._num(self.value(e)), "num")
            case model.Floor(operand=e):
                fv = self._num(self.value(e)).astype(np.float64)
                with np.errstate(all="ignore"):
                    out = np.floor(fv + EPS)
                if np.all(np.isfinite(out)):
                    return Val(out.astype(np.int64), "num")
                return Val(out, "num")
            case model.InRegion(subject=s, region=reg):
                x0, y0, _, _ = self._rect(s)
                rect = self.game.geometry.regions[reg]
                eps = 1e-9
                inside = ((rect.x0 - eps <= x0) & (x0 <= rect.x1 + eps)
                          & (rect.y0 - eps <= y0) & (y0 <= rect.y1 + eps))
                return Val(inside, "bool")
            case model.Distance(a=a, b=b):
                ra, rb = self._rect(a), self._rect(b)
                dx = np.maximum(np.maximum(rb[0] - ra[2], ra[0] - rb[2]), 0.0)
                dy = np.maximum(np.maximum(rb[1] - ra[3], ra[1] - rb[3]), 0.0)
                return Val(_hypot(dx, dy), "num")
            case model.Adjacent(place=p):
                target = self._place_index(p)
                at = self.index(self.game.at)
                return Val(self._adj[at, target], "bool")
            case model.Length(place=p):
                target = self._place_index(p)
                at = self.index(self.game.at)
                return Val(self._length[at, target], "num")
        raise EvalError(f"cannot vectorize {type(expr).__name__} (not grounded?)")

    def _scalar(self, v: object) -> np.ndarray:
        return np.full((1,) * self.ndim, v)

    @staticmethod
    def _truth(v: Val) -> np.ndarray:
        if v.kind == "bool":
            return v.arr
        return v.arr != 0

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
            return x == y
        if op == "!=":
            return x != y
        if op == "<":
            return x < y
        if op == "<=":
            return x <= y
        if op == ">":
            return x > y
        return x >= y

    def _place_index(self, expr: model.Expr) -> np.ndarray:
        v = self.value(expr)
        if v.kind != "cat":
            raise EvalError("a place was expected")
        idx = self._place_of_code[v.arr]
        if np.any(idx < 0):
            raise EvalError("a name that is not a place was used as a place")
        return idx

    def _rect(self, pos: model.Position) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        geo = self.game.geometry
        if isinstance(pos, model.RobotPos):
            at = self.game.at
            x = self.along(at, self._place_x)
            y = self.along(at, self._place_y)
            return x, y, x, y
        if isinstance(pos, model.AgentPos):
            member = _member_name(pos.agent, pos.index)
            if member not in geo.member_region:
                raise EvalError(f"{member} has no position (it does not move on a region grid)")
            region = geo.member_region[member]
            col = self._comp(f"{member}.col")
            row = self._comp(f"{member}.row")
            cols, rows = geo.region_cells[region]
            xs = np.array([geo.cell_xy(region, c, 0)[0] for c in range(cols)])
            ys = np.array([geo.cell_xy(region, 0, r)[1] for r in range(rows)])
            x = self.along(col, xs)
            y = self.along(row, ys)
            return x, y, x, y
        if isinstance(pos, model.PlacePos):
            idx = self._place_index(pos.place)
            x = self._place_x[idx]
            y = self._place_y[idx]
            return x, y, x, y
        if isinstance(pos, model.RegionArea):
            r = geo.regions[pos.name]
            return (self._scalar(np.float64(r.x0)), self._scalar(np.float64(r.y0)),
                    self._scalar(np.float64(r.x1)), self._scalar(np.float64(r.y1)))
        raise EvalError(f"position {pos!r} is not grounded")

    # ------------------------------------------------------------ effects

    def effect(self, comp: int, expr: model.Expr) -> tuple[np.ndarray, np.ndarray]:
        """(new index, valid) of an effect `component := expr`, both broadcastable; where
        `valid` is False the value is outside the domain (the action is disabled)."""
        v = self.value(expr)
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
            lookup = np.full(len(self.strings), -1, dtype=np.int64)
            for i, lab in enumerate(labels):
                lookup[self.code_of(str(lab))] = i
            idx = lookup[v.arr]
            return np.maximum(idx, 0), idx >= 0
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
        return np.abs(fa - fb) <= EPS
    if op == "!=":
        return np.abs(fa - fb) > EPS
    if op == "<":
        return fa < fb - EPS
    if op == "<=":
        return fa <= fb + EPS
    if op == ">":
        return fa > fb + EPS
    return fa >= fb - EPS


def _hypot(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """`math.hypot` elementwise (broadcasting), computed on the distinct offsets."""
    shape = np.broadcast_shapes(dx.shape, dy.shape)
    ux, ix = np.unique(dx, return_inverse=True)
    uy, iy = np.unique(dy, return_inverse=True)
    f = np.frompyfunc(math.hypot, 2, 1)
    if ux.size * uy.size <= max(math.prod(shape), 1):
        table = f(ux[:, None], uy[None, :]).astype(np.float64)
        return table[ix.reshape(dx.shape), iy.reshape(dy.shape)]
    return f(dx, dy).astype(np.float64).reshape(shape)


__all__ = ["Val", "Vectorizer", "game_expressions"]
