"""Z3 terms for a game's grounded expressions (model.Expr over `StateVars` -> Z3 formulas).

CEGIS's encoding of states and expressions. `StateVars` is one copy of the state: the
robot's place one-hot, other components bounded Ints or Bools, the agents' small components
one-hot with order literals. `Encoder` turns expressions into Z3 terms over it: everything
that reads the robot's place is split by place (`at_q and E[at := q]`), so geometry becomes
constants; an atom that then reads a single agent member (or any small set of components)
is tabulated exactly with `tmpdsl.game.vectorize` and encoded as a union of per-row column
intervals. Remaining arithmetic is linear over Ints (a real constant added to an Int, such
as `energy - length(to)`, is folded exactly with the semantics' EPS rule), so no nonlinear
or real arithmetic reaches the solver.

Unsupported shapes (a product of two variables, a distance between two agents on a huge
grid) raise `Unsupported`, which the engine reports instead of guessing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import z3

from tmpdsl import model
from tmpdsl.game.game import AgentMember, Game, State
from tmpdsl.game.support import Supports
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.model import EPS

TABLE_CAP = 400_000  # largest product of component sizes an atom may be tabulated over


class Unsupported(Exception):
    """A construct the symbolic encoding cannot express exactly."""


# ---------------------------------------------------------------- members' local spaces


def member_components(member: AgentMember) -> tuple[int, ...]:
    """The components of one member, in the axis order of its local tables:
    variables first, then row, then column (so a table row is a column interval)."""
    comps = list(member.vars)
    if member.col is not None and member.row is not None:
        comps += [member.row, member.col]
    return tuple(comps)


# ---------------------------------------------------------------- Z3 state variables


def fast_or(items: Sequence[z3.BoolRef]) -> z3.BoolRef:
    """`z3.Or` without the Python API's per-argument coercion (all items are Booleans)."""
    if len(items) == 1:
        return items[0]
    ctx = items[0].ctx
    arr = (z3.Ast * len(items))(*[x.as_ast() for x in items])
    return z3.BoolRef(z3.Z3_mk_or(ctx.ref(), len(items), arr), ctx)


def fast_and(items: Sequence[z3.BoolRef]) -> z3.BoolRef:
    if len(items) == 1:
        return items[0]
    ctx = items[0].ctx
    arr = (z3.Ast * len(items))(*[x.as_ast() for x in items])
    return z3.BoolRef(z3.Z3_mk_and(ctx.ref(), len(items), arr), ctx)


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D bool array, as (first, last) index pairs."""
    padded = np.concatenate(([0], mask.astype(np.int8), [0]))
    edges = np.diff(padded)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


@dataclass
class Lin:
    """An integer Z3 term plus a real constant (`energy - length(to)` with the place fixed)."""

    term: z3.ArithRef
    const: float


@dataclass
class EnumRef:
    comp: int
    term: z3.ArithRef  # the value index


ONE_HOT_MAX = 256  # agents' components with at most this many values are one-hot


class StateVars:
    """One copy of the state: `at` one-hot, Bools for boolean components, the agents' other
    components (cells, enums, small ranges) one-hot too, so that the agents' part of every
    query is propositional; the robot's other components bounded Ints (spec-level values for
    integer ranges, indices for enums and the outline)."""

    def __init__(self, game: Game, tag: str):
        self.game = game
        self.tag = tag
        self.at = [z3.Bool(f"{tag}.at.{n}") for n in game.geometry.place_names]
        self.at_index = z3.Sum([z3.If(a, k, 0) for k, a in enumerate(self.at)])
        self.var: dict[int, z3.ExprRef] = {}
        self.kind: dict[int, str] = {}
        self.oh: dict[int, list[z3.BoolRef]] = {}
        self.ge: dict[int, list[z3.BoolRef]] = {}
        self.base_kind: dict[int, str] = {}
        for i, comp in enumerate(game.components):
            if i == game.at:
                continue
            labels = comp.labels
            if labels and isinstance(labels[0], float):
                # a stepped real (`0..10 step 0.1`): its arithmetic is real, not encoded here
                raise Unsupported(f"{comp.name} is a real variable with a `step`")
            if (comp.owner == "agent" and labels and not isinstance(labels[0], bool)
                    and len(labels) <= ONE_HOT_MAX):
                self.oh[i] = [z3.Bool(f"{tag}.{comp.name}={v}") for v in labels]
                # Order literals ge[k] <=> value index >= k (a ladder over the one-hot ones),
                # so that an interval of values is two literals.
                self.ge[i] = [z3.Bool(f"{tag}.{comp.name}>={k}") for k in range(len(labels))]
                self.base_kind[i] = "int" if isinstance(labels[0], int) else "enum"
                self.kind[i] = self.base_kind[i]
                vals = [int(v) if isinstance(v, int) else k for k, v in enumerate(labels)]
                if self.kind[i] == "enum":
                    vals = list(range(len(labels)))
                self.var[i] = z3.Sum([z3.If(b, v, 0) for b, v in zip(self.oh[i], vals)])
                continue
            if labels and isinstance(labels[0], bool):
                self.var[i] = z3.Bool(f"{tag}.{comp.name}")
                self.kind[i] = "bool"
            elif labels and isinstance(labels[0], int):
                self.var[i] = z3.Int(f"{tag}.{comp.name}")
                self.kind[i] = "int"
            else:
                self.var[i] = z3.Int(f"{tag}.{comp.name}")
                self.kind[i] = "enum"
        self._lits: dict[tuple[int, int], z3.BoolRef] = {}
        self._in_cache: dict[tuple[int, bytes], z3.BoolRef | bool] = {}

    def domain(self) -> list[z3.BoolRef]:
        out: list[z3.BoolRef] = [z3.PbEq([(a, 1) for a in self.at], 1)]
        for i, lits in self.oh.items():
            out.append(z3.PbEq([(a, 1) for a in lits], 1))
            ge = self.ge[i]
            out.append(ge[0])
            for k in range(len(lits)):
                nxt = ge[k + 1] if k + 1 < len(lits) else z3.BoolVal(False)
                out.append(ge[k] == z3.Or(lits[k], nxt))
        for i, kind in self.kind.items():
            if kind == "bool" or i in self.oh:
                continue
            lo, hi = self.value_bounds(i)
            out.append(self.var[i] >= lo)  # separate bounds: Z3's finite-domain solver reads them
            out.append(self.var[i] <= hi)
        return out

    def value_bounds(self, comp: int) -> tuple[int, int]:
        labels = self.game.components[comp].labels
        if self.kind[comp] == "int":
            return int(cast(int, labels[0])), int(cast(int, labels[-1]))  # int labels
        return 0, len(labels) - 1

    def value_of(self, comp: int, idx: int) -> int:
        """The Z3-level value of index idx."""
        if self.kind[comp] == "int":
            return int(cast(int, self.game.components[comp].labels[idx]))  # an int label
        return idx

    def lit(self, comp: int, idx: int) -> z3.BoolRef:
        """`state[comp] == idx` as a Boolean."""
        if comp == self.game.at:
            return self.at[idx]
        if comp in self.oh:
            return self.oh[comp][idx]
        key = (comp, idx)
        hit = self._lits.get(key)
        if hit is None:
            v = self.var[comp]
            if self.kind[comp] == "bool":
                hit = v if idx == 1 else z3.Not(v)
            else:
                hit = v == self.value_of(comp, idx)
            self._lits[key] = hit
        return hit

    def in_values(self, comp: int, idxs: Iterable[int]) -> z3.BoolRef | bool:
        """`state[comp]` is one of the indices `idxs` (as intervals of values)."""
        size = self.game.components[comp].size
        mask = np.zeros(size, dtype=bool)
        mask[list(idxs)] = True
        key = (comp, mask.tobytes())
        hit = self._in_cache.get(key)
        if hit is None:
            hit = self._in_cache[key] = self._in_values(comp, mask, size)
        return hit

    def _in_values(self, comp: int, mask: np.ndarray, size: int) -> z3.BoolRef | bool:
        if mask.all():
            return True
        if not mask.any():
            return False
        if comp == self.game.at:
            return z3.Or([self.at[i] for i in np.flatnonzero(mask)])
        if comp in self.oh:
            lits = self.oh[comp]
            ge = self.ge[comp]
            terms: list[z3.BoolRef] = []
            for a, b in _intervals(mask):
                if a == b:
                    terms.append(lits[a])
                elif b == size - 1:
                    terms.append(ge[a])
                elif a == 0:
                    terms.append(z3.Not(ge[b + 1]))
                else:
                    terms.append(fast_and([ge[a], z3.Not(ge[b + 1])]))
            return fast_or(terms)
        if self.kind[comp] == "bool":
            return self.lit(comp, int(np.flatnonzero(mask)[0]))
        v = self.var[comp]
        terms = []
        for a, b in _intervals(mask):
            lo, hi = self.value_of(comp, a), self.value_of(comp, b)
            terms.append(v == lo if lo == hi else z3.And(v >= lo, v <= hi))
        return z3.Or(terms) if len(terms) > 1 else terms[0]

    def same(self, other: StateVars, comp: int) -> z3.BoolRef:
        """This copy's component equals the other's."""
        if comp in self.oh:
            return z3.And([a == b for a, b in zip(self.oh[comp], other.oh[comp])])
        return self.var[comp] == other.var[comp]

    def equals(self, state: State, comps: Iterable[int]) -> list[z3.BoolRef]:
        return [self.lit(c, state[c]) for c in comps]

    def decode(self, m: z3.ModelRef) -> State:
        out = []
        for i, comp in enumerate(self.game.components):
            if i == self.game.at:
                out.append(m.eval(self.at_index, model_completion=True).as_long())
            elif i in self.oh:
                val = m.eval(self.var[i], model_completion=True).as_long()
                out.append(comp.index_of[val] if self.kind[i] == "int" else val)
            elif self.kind[i] == "bool":
                out.append(1 if z3.is_true(m.eval(self.var[i], model_completion=True)) else 0)
            else:
                val = m.eval(self.var[i], model_completion=True).as_long()
                if self.kind[i] == "int":
                    out.append(comp.index_of[val])
                else:
                    out.append(val)
        return tuple(out)


# ---------------------------------------------------------------- the encoder


def as_bool(x: object) -> z3.BoolRef:
    """A Python/numpy bool as a Z3 constant; a Z3 Boolean as itself."""
    if isinstance(x, (bool, np.bool_)):
        return z3.BoolVal(bool(x))
    return x


def And(items: Sequence[object]) -> object:
    out = []
    for x in items:
        if isinstance(x, (bool, np.bool_)):
            if not x:
                return False
            continue
        out.append(x)
    if not out:
        return True
    return out[0] if len(out) == 1 else fast_and(out)


def Or(items: Sequence[object]) -> object:
    out = []
    for x in items:
        if isinstance(x, (bool, np.bool_)):
            if x:
                return True
            continue
        out.append(x)
    if not out:
        return False
    return out[0] if len(out) == 1 else fast_or(out)


def Not(x: object) -> object:
    if isinstance(x, (bool, np.bool_)):
        return not x
    return z3.Not(x)


class Encoder:
    """Z3 terms for a game's expressions over `StateVars`, place-split and tabulated.

    Tables become fresh Boolean literals defined once in `solver` (`d == formula`) and reused
    wherever the same table appears again on the same state copy."""

    def __init__(self, game: Game, solver: z3.Solver):
        self.game = game
        self.solver = solver
        self.vz = Vectorizer(game)
        self.support = Supports(game)
        self.robot_comps = tuple(i for i, c in enumerate(game.components) if c.owner != "agent")
        self._tables: dict[tuple[object, ...], object] = {}
        self._tabulated: dict[tuple[object, ...], tuple[object, np.ndarray]] = {}
        self.table_count = 0
        self.member_of: dict[int, int] = {}
        for k, mem in enumerate(game.members):
            for c in member_components(mem):
                self.member_of[c] = k

    # -- tables

    def table(self, sv: StateVars, comps: Sequence[int], arr: np.ndarray) -> object:
        """`arr[state[comps]]` as a formula over sv (a cached, defined literal)."""
        arr = np.asarray(arr, dtype=bool)
        if arr.all():
            return True
        if not arr.any():
            return False
        key = (sv.tag, tuple(comps), arr.shape, arr.tobytes())
        hit = self._tables.get(key)
        if hit is not None:
            return hit
        negate = arr.sum() * 2 > arr.size
        body = self._table(sv, list(comps), ~arr if negate else arr)
        if negate:
            body = Not(body)
        if isinstance(body, (bool, np.bool_)):
            out: object = bool(body)
        else:
            lit = z3.Bool(f"{sv.tag}.tab{self.table_count}")
            self.table_count += 1
            self.solver.add(lit == body)
            out = lit
        self._tables[key] = out
        return out

    def _table(self, sv: StateVars, comps: list[int], arr: np.ndarray) -> object:
        if arr.all():
            return True
        if not arr.any():
            return False
        if len(comps) == 1:
            return sv.in_values(comps[0], np.flatnonzero(arr).tolist())
        groups: dict[bytes, tuple[np.ndarray, list[int]]] = {}
        for v in range(arr.shape[0]):
            sl = arr[v]
            if not sl.any():
                continue
            key = sl.tobytes()
            if key in groups:
                groups[key][1].append(v)
            else:
                groups[key] = (sl, [v])
        terms = []
        for sl, vs in groups.values():
            cond = sv.in_values(comps[0], vs)
            sub = self._table(sv, comps[1:], sl)
            terms.append(And([cond, sub]))
        return Or(terms)

    # -- expressions

    def bool_expr(self, e: model.Expr, sv: StateVars, place: int | None, places: Sequence[int]) -> object:
        """A Boolean expression; when it reads `at` and `place` is None it is split over
        `places` (the robot's place is outside `places` in no state this is used on)."""
        sup = self.support(e)
        if place is None and self.game.at in sup:
            return Or([And([sv.at[q], self.bool_expr(e, sv, q, places)]) for q in places])
        return self._bool(e, sv, place)

    def num_expr(self, e: model.Expr, sv: StateVars, place: int | None, places: Sequence[int],
                 default: object = 0) -> object:
        """A numeric/Boolean value; split over `places` into an if-chain when it reads `at`."""
        sup = self.support(e)
        if place is None and self.game.at in sup:
            out: object = default
            for q in reversed(list(places)):
                v = self._val(e, sv, q)
                out = z3.If(sv.at[q], self.to_z3(v), self.to_z3(out))
            return out
        return self._val(e, sv, place)

    def to_z3(self, v: object) -> z3.ExprRef:
        if isinstance(v, (bool, np.bool_)):
            return z3.BoolVal(bool(v))
        if isinstance(v, (int, np.integer)):
            return z3.IntVal(int(v))
        if isinstance(v, Lin):
            if float(v.const).is_integer():
                return v.term + int(v.const)
            raise Unsupported("a non-integral real value where a state value is expected")
        if isinstance(v, EnumRef):
            return v.term
        if isinstance(v, z3.ExprRef):
            return v
        raise Unsupported(f"value {v!r} in an if-chain")

    def _base(self, place: int | None) -> list[int]:
        base = [0] * len(self.game.components)
        if place is not None:
            base[self.game.at] = place
        return base

    def _bool(self, e: model.Expr, sv: StateVars, place: int | None) -> object:
        sup = self.support(e) - {self.game.at}
        if self.game.at in self.support(e) and place is None:
            raise Unsupported("place-dependent expression without a place")
        if not sup:
            return bool(self.vz.boolean_at(e, self._base(place)))
        match e:
            case model.Not(operand=x):
                return Not(self._bool(x, sv, place))
            case model.BoolOp(op=op, left=l, right=r):
                a = self._bool(l, sv, place)
                b = self._bool(r, sv, place)
                if op == "and":
                    return And([a, b])
                if op == "or":
                    return Or([a, b])
                return Or([Not(a), b])
            case model.RobotVar() | model.AgentVar():
                v = self._val(e, sv, place)
                if isinstance(v, z3.BoolRef):
                    return v
        # An atom: tabulate it over its components when they belong to one member or
        # when geometry is involved; otherwise encode its arithmetic.
        comps = sorted(sup)
        members = {self.member_of.get(c, -1) for c in comps}
        geometric = self._geometric(e)
        if (len(members) == 1 and -1 not in members) or geometric:
            size = math.prod(self.game.components[c].size for c in comps)
            if size > TABLE_CAP:
                raise Unsupported(f"an atom over {size} value combinations")
            comps = self._axis_order(comps)
            key = (id(e), place, tuple(comps))
            hit = self._tabulated.get(key)
            if hit is None or hit[0] is not e:
                hit = self._tabulated[key] = (e, self.vz.tabulate(e, self._base(place), comps))
            return self.table(sv, comps, hit[1])
        if isinstance(e, model.Compare):
            return self._compare(e.op, self._val(e.left, sv, place), self._val(e.right, sv, place))
        raise Unsupported(f"cannot encode {type(e).__name__}")

    def _axis_order(self, comps: list[int]) -> list[int]:
        """Robot components first, then each member's in its local order (vars, row, col)."""
        out = [c for c in comps if c not in self.member_of]
        for mem in self.game.members:
            out += [c for c in member_components(mem) if c in comps]
        return out

    def _geometric(self, e: object) -> bool:
        match e:
            case model.Distance() | model.InRegion() | model.Length() | model.Adjacent() | model.BodyClear():
                return True
            case model.Not(operand=x) | model.Neg(operand=x) | model.Floor(operand=x) | model.FloorStep(operand=x):
                return self._geometric(x)
            case model.BoolOp(left=l, right=r) | model.Compare(left=l, right=r) | model.Arith(left=l, right=r):
                return self._geometric(l) or self._geometric(r)
        return False

    def _val(self, e: model.Expr, sv: StateVars, place: int | None) -> object:
        """Python constant, Z3 Bool, Z3 Int, Lin or EnumRef."""
        sup = self.support(e) - {self.game.at}
        if not sup:
            return self.vz.python_value_at(e, self._base(place))
        ci = self.game.component_index
        match e:
            case model.RobotVar(name=n):
                return self._var(ci[n], sv)
            case model.AgentVar(agent=a, index=i, name=n):
                return self._var(ci[f"{model.member_name(a, i)}.{n}"], sv)
            case model.AgentCell(agent=a, index=i, axis=ax):
                return self._var(ci[f"{model.member_name(a, i)}.{ax}"], sv)
            case model.Arith(op=op, left=l, right=r):
                return self._arith(op, self._val(l, sv, place), self._val(r, sv, place))
            case model.Neg(operand=x):
                return self._arith("-", 0, self._val(x, sv, place))
            case model.Floor(operand=x):
                v = self._val(x, sv, place)
                if isinstance(v, Lin):
                    if math.isinf(v.const):
                        raise Unsupported("an infinite value added to a variable")
                    return v.term + math.floor(v.const + EPS)
                return v
            case model.Not() | model.BoolOp() | model.Compare() | model.InRegion():
                return self._bool(e, sv, place)
        raise Unsupported(f"cannot encode the value of {type(e).__name__} symbolically")

    def _var(self, comp: int, sv: StateVars) -> object:
        kind = sv.kind[comp]
        if kind == "enum":
            return EnumRef(comp, sv.var[comp])
        return sv.var[comp]

    @staticmethod
    def _lin(v: object) -> Lin | None:
        if isinstance(v, Lin):
            return v
        if isinstance(v, z3.ArithRef):
            return Lin(v, 0)
        return None

    @staticmethod
    def _mk(term: z3.ArithRef, const: object) -> object:
        if isinstance(const, float):
            return Lin(term, const)
        return term + const if const else term

    def _arith(self, op: str, a: object, b: object) -> object:
        def is_num(x: object) -> bool:
            return isinstance(x, (int, float)) and not isinstance(x, bool)

        la, lb = self._lin(a), self._lin(b)
        if op in "+-":
            sign = 1 if op == "+" else -1
            if la is not None and lb is not None:
                return self._mk(la.term + sign * lb.term, la.const + sign * lb.const)
            if la is not None and is_num(b):
                return self._mk(la.term, la.const + sign * b)  # type: ignore[operator]
            if lb is not None and is_num(a):
                return self._mk(sign * lb.term, a + sign * lb.const)  # type: ignore[operator]
        if op == "*":
            if la is not None and isinstance(b, int) and not isinstance(b, bool):
                return self._mk(la.term * b, la.const * b)
            if lb is not None and isinstance(a, int) and not isinstance(a, bool):
                return self._mk(lb.term * a, lb.const * a)
        raise Unsupported(f"nonlinear or real arithmetic `{op}` on state variables")

    def _compare(self, op: str, a: object, b: object) -> object:
        if isinstance(a, EnumRef) or isinstance(b, EnumRef):
            if isinstance(a, EnumRef) and isinstance(b, EnumRef):
                eq = a.term == b.term
            else:
                ref, const = (a, b) if isinstance(a, EnumRef) else (b, a)
                assert isinstance(ref, EnumRef)
                labels = self.game.components[ref.comp].labels
                eq = ref.term == labels.index(const) if const in labels else z3.BoolVal(False)
            if op == "==":
                return eq
            if op == "!=":
                return z3.Not(eq)
            raise Unsupported("ordering comparison of enum values")
        if isinstance(a, (z3.BoolRef, bool)) and isinstance(b, (z3.BoolRef, bool)):
            if op == "==":
                return as_bool(a) == as_bool(b)
            if op == "!=":
                return as_bool(a) != as_bool(b)
            raise Unsupported("ordering comparison of Booleans")
        la, lb = self._lin(a), self._lin(b)
        if la is None and lb is None:
            raise Unsupported("comparison of non-numeric values")
        # t op k with t an integer term and k a real constant, under the EPS rule for reals.
        if la is not None and lb is not None:
            t = la.term - lb.term
            k = lb.const - la.const
            real = isinstance(la.const, float) or isinstance(lb.const, float)
        elif la is not None:
            t, k = la.term, (b - la.const)  # type: ignore[operator]
            real = isinstance(b, float) or isinstance(la.const, float)
        else:
            assert lb is not None
            t, k = lb.term, (a - lb.const)  # type: ignore[operator]
            real = isinstance(a, float) or isinstance(lb.const, float)
            op = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}[op]
        if not real:
            k = int(k)
            return {"==": t == k, "!=": t != k, "<": t < k, "<=": t <= k, ">": t > k, ">=": t >= k}[op]
        if math.isinf(k):
            big = k > 0
            return {"==": False, "!=": True, "<": big, "<=": big, ">": not big, ">=": not big}[op]
        lo = math.ceil(k - EPS)   # t >= k - EPS
        hi = math.floor(k + EPS)  # t <= k + EPS
        if op == ">=":
            return t >= lo
        if op == "<=":
            return t <= hi
        if op == ">":
            return t >= math.floor(k + EPS) + 1
        if op == "<":
            return t <= math.ceil(k - EPS) - 1
        inside = z3.And(t >= lo, t <= hi) if lo <= hi else z3.BoolVal(False)
        return inside if op == "==" else z3.Not(inside)

    # -- tables of member sets

    def member_set(self, sv: StateVars, member: int, arr: np.ndarray) -> object:
        """The member's local state lies in `arr` (axes `member_components`)."""
        return self.table(sv, member_components(self.game.members[member]), arr)


__all__ = [
    "ONE_HOT_MAX",
    "TABLE_CAP",
    "And",
    "Encoder",
    "EnumRef",
    "Lin",
    "Not",
    "Or",
    "StateVars",
    "Unsupported",
    "as_bool",
    "fast_and",
    "fast_or",
    "member_components",
]
