"""Typing and lowering of expressions: AST expressions -> `model.Expr` with a `model.Type`.

Names resolve in this order: `at`; the enclosing action's parameters; inside an agent's own
action, that agent's variables; then the spec-wide names (params fold to constants, places,
robot variables, enum values). Arithmetic on constants is folded.

Agent arrays: an array written without an index (`distance(pr2, chef) >= 1`) stands for
every member. The expansion happens at the innermost enclosing *atom* — a comparison, an
`in`, or any other non-logical expression in a boolean position — into a conjunction over
the members (a product over several arrays; one name is one member throughout an atom).
Inside an agent's own action, the agent's own name means the member performing it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import field, replace

from tmpdsl import errors, model
from tmpdsl.check.constants import CONST_FUNCS, const
from tmpdsl.check.state import AgentInfo, CheckState, a_kind, did_you_mean
from tmpdsl.exhaustive import assert_never
from tmpdsl.source import Span
from tmpdsl.syntax import ast
from tmpdsl.tree import Record, record

Typed = tuple[model.Expr, model.Type | None]  # None: an error already reported
LOGIC_OPS = frozenset({"and", "or", "implies"})
COMPARE_OPS = frozenset({"==", "!=", "<", "<=", ">", ">="})
ARITH_OPS = frozenset({"+", "-", "*", "/"})
FUNCTIONS = ("distance", "adjacent", "length", *CONST_FUNCS)
MAX_EXPANSION = 100_000  # conjuncts one unindexed-array condition may expand to
BAD = model.Const(False, model.BOOL)  # stands in for an expression that did not check


def type_name(t: model.Type | None) -> str:
    match t:
        case model.BoolT():
            return "bool"
        case model.IntT(lo=None):
            return "int"
        case model.IntT():
            return f"int {t.lo}..{t.hi}"
        case model.StepT():
            return f"a real {t.lo:g}..{t.hi:g} step {t.step:g}"
        case model.RealT():
            return "real"
        case model.PlaceT():
            return "place"
        case model.EnumT(name=None):
            return "enum {" + ", ".join(t.values) + "}"
        case model.EnumT():
            return f"enum {t.name}"
        case None:
            return "an erroneous expression"
        case _:
            assert_never(t)


def is_number(t: model.Type | None) -> bool:
    return isinstance(t, (model.IntT, model.RealT))


def same_kind(a: model.Type, b: model.Type) -> bool:
    """`==`/`!=` operands: numbers with numbers, otherwise the same type."""
    if is_number(a) and is_number(b):
        return True
    return type(a) is type(b) and (not isinstance(a, model.EnumT) or a == b)


@record
class Scope(Record):
    """Where an expression sits: for name resolution and messages."""

    where: str                                   # "goal 'served'", "action 'move'"
    args: dict[str, model.ParamSpec] = field(default_factory=dict)
    self_agent: AgentInfo | None = None          # inside this agent's own action
    binding: dict[str, int] = field(default_factory=dict)  # array name -> member index

    def bind(self, names: list[str], combo: tuple[int, ...]) -> Scope:
        binding = dict(self.binding)
        binding.update(zip(names, combo))
        return replace(self, binding=binding)


class Lowerer:
    def __init__(self, state: CheckState) -> None:
        self.state = state
        self.diags = state.diags

    # ---------------------------------------------------------------- entry points

    def condition(self, expr: ast.Expr, scope: Scope, what: str) -> model.Expr:
        """A boolean body (goal, requirement, assumption, pre): reports a non-boolean."""
        e, t = self.cond(expr, scope)
        if t is not None and not isinstance(t, model.BoolT):
            self.diags.error(errors.NOT_BOOLEAN,
                             f"{what} must be a boolean condition, but this is {type_name(t)}",
                             expr.span)
        return e

    def cond(self, expr: ast.Expr, scope: Scope) -> Typed:
        """An expression in a boolean position: logic recurses, anything else is an atom."""
        if isinstance(expr, ast.Binary) and expr.op in LOGIC_OPS:
            return self._logic(expr, scope)
        if isinstance(expr, ast.Unary) and expr.op == "not":
            return self._not(expr, scope)
        return self.atom(expr, scope)

    def expr(self, expr: ast.Expr, scope: Scope) -> Typed:
        match expr:
            case ast.Binary(op=op) if op in LOGIC_OPS:
                return self._logic(expr, scope)
            case ast.Unary(op="not"):
                return self._not(expr, scope)
            case ast.Binary(op=op) if op in COMPARE_OPS:
                return self.atom(expr, scope)
            case ast.InRegion():
                return self.atom(expr, scope)
            case ast.Binary():
                return self._arith(expr, scope)
            case ast.Unary():
                return self._neg(expr, scope)
            case ast.Number():
                t = model.INT if isinstance(expr.value, int) else model.REAL
                return model.Const(expr.value, t, expr.span), t
            case ast.Bool():
                return model.Const(expr.value, model.BOOL, expr.span), model.BOOL
            case ast.Name():
                return self._name(expr, scope)
            case ast.Index():
                member = self.member(expr, scope)
                if member is not None:
                    text = f"{expr.base.ident}[{member[1]}]"
                    self.diags.error(
                        errors.WRONG_KIND,
                        f"'{text}' is an agent, not a value; use it in distance(...) or "
                        f"`in`, or name a field: {text}.VAR", expr.span)
                return BAD, None
            case ast.Attr():
                return self._attr(expr, scope)
            case ast.Call():
                return self._call(expr, scope)
            case _:
                assert_never(expr)

    # ---------------------------------------------------------------- atoms and arrays

    def atom(self, expr: ast.Expr, scope: Scope) -> Typed:
        arrays = [a for a in self.free_arrays(expr, scope, top=True) if a not in scope.binding]
        if not arrays:
            return self._atom_inner(expr, scope)
        counts = [self.state.agents[a].count or 0 for a in arrays]
        if math.prod(counts) > MAX_EXPANSION:
            self.diags.error(errors.LIMIT,
                             f"this condition stands for {math.prod(counts)} combinations of "
                             f"agents ({', '.join(arrays)}); at most {MAX_EXPANSION} are "
                             "expanded", expr.span)
            return BAD, None
        parts = [self._atom_inner(expr, scope.bind(arrays, combo))
                 for combo in itertools.product(*(range(c) for c in counts))]
        if not parts:
            return BAD, None
        if any(t is None for _, t in parts):
            return parts[0][0], None
        t = parts[0][1]
        if not isinstance(t, model.BoolT):
            return parts[0]  # the caller reports the non-boolean
        result = parts[0][0]
        for e, _ in parts[1:]:
            result = model.BoolOp("and", result, e, expr.span)
        return result, model.BOOL

    def _atom_inner(self, expr: ast.Expr, scope: Scope) -> Typed:
        if isinstance(expr, ast.Binary) and expr.op in COMPARE_OPS:
            return self._compare(expr, scope)
        if isinstance(expr, ast.InRegion):
            return self._in_region(expr, scope)
        return self.expr(expr, scope)

    def free_arrays(self, expr: ast.Expr, scope: Scope, top: bool = False) -> list[str]:
        """Agent arrays named without an index in `expr`, not counting nested atoms."""
        found: list[str] = []

        def walk(e: ast.Expr, is_top: bool) -> None:
            match e:
                case ast.Name():
                    if self._names_array(e.ident, scope) and e.ident not in found:
                        found.append(e.ident)
                case ast.Index():
                    walk(e.index, False)
                case ast.Attr():
                    walk(e.base, False)
                case ast.Unary():
                    if e.op != "not":
                        walk(e.operand, False)
                case ast.Binary():
                    nested_atom = e.op in COMPARE_OPS or e.op in LOGIC_OPS
                    if is_top or not nested_atom:
                        walk(e.left, False)
                        walk(e.right, False)
                case ast.Call():
                    for a in e.args:
                        walk(a, False)
                case ast.InRegion():
                    if is_top:
                        walk(e.subject, False)
                case ast.Number() | ast.Bool():
                    pass

        walk(expr, top)
        return found

    def _names_array(self, ident: str, scope: Scope) -> bool:
        if ident in scope.args:
            return False
        agent = scope.self_agent
        if agent is not None and (ident in agent.vars or ident == agent.name):
            return False
        info = self.state.agents.get(ident)
        return info is not None and info.is_array and info.count_ok and info.count is not None

    # ---------------------------------------------------------------- logic

    def _logic(self, expr: ast.Binary, scope: Scope) -> Typed:
        left, lt = self.cond(expr.left, scope)
        right, rt = self.cond(expr.right, scope)
        ok = self._want_bool(expr.op, expr.left, lt) & self._want_bool(expr.op, expr.right, rt)
        e = model.BoolOp(expr.op, left, right, expr.span)  # type: ignore[arg-type]
        return e, (model.BOOL if ok else None)

    def _not(self, expr: ast.Unary, scope: Scope) -> Typed:
        e, t = self.cond(expr.operand, scope)
        ok = self._want_bool("not", expr.operand, t)
        return model.Not(e, expr.span), (model.BOOL if ok else None)

    def _want_bool(self, op: str, operand: ast.Expr, t: model.Type | None) -> bool:
        if t is None:
            return False
        if not isinstance(t, model.BoolT):
            self.diags.error(errors.TYPE_MISMATCH,
                             f"'{op}' needs a boolean operand, but this is {type_name(t)}",
                             operand.span)
            return False
        return True

    # ---------------------------------------------------------------- comparisons

    def _compare(self, expr: ast.Binary, scope: Scope) -> Typed:
        left, lt = self.expr(expr.left, scope)
        right, rt = self.expr(expr.right, scope)
        e = model.Compare(expr.op, left, right, expr.span)  # type: ignore[arg-type]
        if lt is None or rt is None:
            return e, model.BOOL
        if expr.op in ("==", "!="):
            if not same_kind(lt, rt):
                self.diags.error(errors.TYPE_MISMATCH,
                                 f"cannot compare {type_name(lt)} with {type_name(rt)}",
                                 expr.span)
        else:
            for side, t in ((expr.left, lt), (expr.right, rt)):
                if not is_number(t):
                    self.diags.error(errors.TYPE_MISMATCH,
                                     f"'{expr.op}' compares numbers, but this is "
                                     f"{type_name(t)}", side.span)
        return e, model.BOOL

    # ---------------------------------------------------------------- arithmetic

    def _arith(self, expr: ast.Binary, scope: Scope) -> Typed:
        left, lt = self.expr(expr.left, scope)
        right, rt = self.expr(expr.right, scope)
        ok = True
        for side, t in ((expr.left, lt), (expr.right, rt)):
            if t is None:
                ok = False
            elif not is_number(t):
                self.diags.error(errors.TYPE_MISMATCH,
                                 f"'{expr.op}' needs numbers, but this is {type_name(t)}",
                                 side.span)
                ok = False
        if expr.op == "/" and rt is not None:
            if not isinstance(right, model.Const):
                self.diags.error(errors.DIVISION,
                                 "'/' divides only by a constant (a literal or a param)",
                                 expr.right.span)
                ok = False
            elif is_number(rt) and right.value == 0:
                self.diags.error(errors.DIVISION, "division by zero", expr.right.span)
                ok = False
        if not ok:
            return BAD, None
        result: model.Type = (model.INT if isinstance(lt, model.IntT)
                              and isinstance(rt, model.IntT) and expr.op != "/" else model.REAL)
        if isinstance(left, model.Const) and isinstance(right, model.Const):
            value = const(self.state).arith(expr.op, left.value, right.value,  # type: ignore[arg-type]
                                            expr.right.span)
            if value is not None:
                return model.Const(value, result, expr.span), result
        return model.Arith(expr.op, left, right, result, expr.span), result  # type: ignore[arg-type]

    def _neg(self, expr: ast.Unary, scope: Scope) -> Typed:
        e, t = self.expr(expr.operand, scope)
        if t is None:
            return BAD, None
        if not is_number(t):
            self.diags.error(errors.TYPE_MISMATCH,
                             f"'-' needs a number, but this is {type_name(t)}", expr.operand.span)
            return BAD, None
        t = model.INT if isinstance(t, model.IntT) else model.REAL
        if isinstance(e, model.Const):
            return model.Const(-e.value, t, expr.span), t  # type: ignore[operator]
        return model.Neg(e, t, expr.span), t

    # ---------------------------------------------------------------- names

    def value_names(self, scope: Scope) -> list[str]:
        names = [s.name for s in self.state.symbols.values()
                 if s.kind in ("param", "place", "var", "enum value")]
        names += list(scope.args) + ["at"]
        if scope.self_agent is not None:
            names += list(scope.self_agent.vars)
        return names

    def _unknown(self, ident: str, span: Span, scope: Scope) -> None:
        hint = did_you_mean(ident, self.value_names(scope))
        if not hint:
            owners = [a for a, info in self.state.agents.items() if ident in info.var_decls]
            if owners:
                hint = f"; did you mean '{owners[0]}.{ident}'?"
        self.diags.error(errors.UNKNOWN_NAME, f"unknown name '{ident}'{hint}", span)

    def _name(self, name: ast.Name, scope: Scope) -> Typed:
        ident, span = name.ident, name.span
        if ident == "at":
            return model.At(span), model.PLACE
        if ident in scope.args:
            spec = scope.args[ident]
            return model.ArgRef(ident, spec.type, span), spec.type
        agent = scope.self_agent
        if agent is not None and ident in agent.var_decls:
            var = agent.vars.get(ident)
            t = var.domain if var is not None else None
            return model.SelfVar(ident, t or model.BOOL, span), t
        sym = self.state.symbols.get(ident)
        if sym is None:
            self._unknown(ident, span, scope)
            return BAD, None
        match sym.kind:
            case "param":
                value = self.state.params.get(ident)
                if value is None:
                    return BAD, None
                number: model.Type = model.INT if isinstance(value, int) else model.REAL
                return model.Const(value, number, span), number
            case "place":
                return model.PlaceLit(ident, span), model.PLACE
            case "var":
                var = self.state.robot_vars.get(ident)
                if var is None:
                    return BAD, None
                return model.RobotVar(ident, var.domain, span), var.domain
            case "enum value":
                enum = self.state.enum_of_value[ident]
                return model.Const(ident, enum, span), enum
            case "agent":
                msg = (f"'{ident}' is an agent, not a value; use it in distance(...) or `in`, "
                       f"or name a field: {ident}.VAR")
            case "robot":
                msg = f"'{ident}' is the robot, not a value; use it in distance(...) or `in`"
            case "region":
                msg = (f"'{ident}' is a region, not a value; use it in distance(...) or "
                       "after `in`")
            case _:
                msg = f"'{ident}' is {a_kind(sym.kind)}, not a value"
        self.diags.error(errors.WRONG_KIND, msg, span)
        return BAD, None

    # ---------------------------------------------------------------- agents

    def member(self, expr: ast.Expr, scope: Scope, quiet: bool = False
               ) -> tuple[AgentInfo, int | None, bool] | None:
        """(agent, index, is_self) for `door`, `chef[1]`, a bound `chef`, or one's own name.
        None (after a report, unless `quiet` and `expr` names no agent) otherwise."""
        if isinstance(expr, ast.Name):
            agent = scope.self_agent
            if agent is not None and expr.ident == agent.name:
                return agent, None, True
            info = self.state.agents.get(expr.ident)
            if info is None:
                return None
            if not info.is_array:
                return info, None, False
            if expr.ident in scope.binding:
                return info, scope.binding[expr.ident], False
            if info.count_ok:
                last = (info.count or 1) - 1
                self.diags.error(
                    errors.BAD_INDEX,
                    f"agent array '{expr.ident}' needs an index here ({expr.ident}[0] .. "
                    f"{expr.ident}[{last}]); without one it stands for every member only "
                    "inside a comparison or `in`", expr.span)
            return None
        if isinstance(expr, ast.Index):
            info = self.state.agents.get(expr.base.ident)
            if info is None:
                sym = self.state.symbols.get(expr.base.ident)
                if sym is None:
                    agents = list(self.state.agents)
                    self.diags.error(errors.UNKNOWN_NAME,
                                     f"unknown agent '{expr.base.ident}'"
                                     f"{did_you_mean(expr.base.ident, agents)}", expr.base.span)
                else:
                    self.diags.error(errors.WRONG_KIND,
                                     f"'{expr.base.ident}' is {a_kind(sym.kind)}; only agent "
                                     "arrays take an index", expr.base.span)
                return None
            if not info.is_array:
                self.diags.error(errors.BAD_INDEX,
                                 f"'{info.name}' is a single agent, not an array; write "
                                 f"'{info.name}' without an index", expr.span)
                return None
            index = const(self.state).integer(expr.index, "an agent index")
            if index is None or not info.count_ok or info.count is None:
                return None
            if not 0 <= index < info.count:
                self.diags.error(errors.BAD_INDEX,
                                 f"index {index} is out of range: '{info.name}' has members "
                                 f"0 .. {info.count - 1}", expr.index.span)
                return None
            return info, index, False
        if not quiet:
            self.diags.error(errors.WRONG_KIND, "an agent is needed here", expr.span)
        return None

    def _attr(self, expr: ast.Attr, scope: Scope) -> Typed:
        base = expr.base
        if isinstance(base, ast.Name) and self.state.symbol(base.ident, "robot"):
            var = self.state.robot_vars.get(expr.attr)
            if var is None:
                if not self.state.symbol(expr.attr, "var"):
                    self.diags.error(errors.UNKNOWN_FIELD,
                                     f"the robot has no variable '{expr.attr}'"
                                     f"{did_you_mean(expr.attr, self.state.robot_vars)}",
                                     expr.attr_span)
                return BAD, None
            return model.RobotVar(expr.attr, var.domain, expr.span), var.domain
        if isinstance(base, ast.Name) and base.ident not in self.state.agents and not (
                scope.self_agent is not None and base.ident == scope.self_agent.name):
            if base.ident in self.state.symbols:
                kind = a_kind(self.state.symbols[base.ident].kind)
                self.diags.error(errors.WRONG_KIND,
                                 f"'{base.ident}' is {kind}; only agents and the robot have "
                                 "fields", base.span)
            else:
                self.diags.error(errors.UNKNOWN_NAME,
                                 f"unknown agent '{base.ident}'"
                                 f"{did_you_mean(base.ident, self.state.agents)}", base.span)
            return BAD, None
        member = self.member(base, scope)
        if member is None:
            return BAD, None
        info, index, is_self = member
        if expr.attr in ("col", "row"):
            if not info.has_cell:
                self.diags.error(errors.UNKNOWN_FIELD,
                                 f"agent '{info.name}' has no `moves`, so it has no cell "
                                 f"('{expr.attr}')", expr.attr_span)
                return BAD, None
            axis = expr.attr
            if is_self:
                return model.SelfCell(axis, expr.span), model.INT  # type: ignore[arg-type]
            return model.AgentCell(info.name, index, axis, expr.span), model.INT  # type: ignore[arg-type]
        if expr.attr not in info.var_decls:
            fields = list(info.var_decls) + (["col", "row"] if info.has_cell else [])
            self.diags.error(errors.UNKNOWN_FIELD,
                             f"agent '{info.name}' has no variable '{expr.attr}'"
                             f"{did_you_mean(expr.attr, fields)}", expr.attr_span)
            return BAD, None
        var = info.vars.get(expr.attr)
        if var is None:
            return BAD, None
        if is_self:
            return model.SelfVar(expr.attr, var.domain, expr.span), var.domain
        return model.AgentVar(info.name, index, expr.attr, var.domain, expr.span), var.domain

    # ---------------------------------------------------------------- positions

    def position(self, expr: ast.Expr, scope: Scope, allow_region: bool
                 ) -> model.Position | None:
        if isinstance(expr, ast.Name):
            sym = self.state.symbols.get(expr.ident)
            shadowed = expr.ident in scope.args or (
                scope.self_agent is not None and expr.ident in scope.self_agent.var_decls)
            if not shadowed and sym is not None:
                if sym.kind == "robot":
                    return model.RobotPos(expr.span)
                if sym.kind == "obstacle":
                    self.diags.error(errors.WRONG_KIND,
                                     f"'{expr.ident}' is an obstacle; declare a region to "
                                     "measure or test positions against", expr.span)
                    return None
                if sym.kind == "region":
                    if allow_region:
                        return model.RegionArea(expr.ident, expr.span)
                    self.diags.error(errors.WRONG_KIND,
                                     f"'{expr.ident}' is a region; `in` tests the robot, an "
                                     "agent or a place", expr.span)
                    return None
        if isinstance(expr, (ast.Name, ast.Index)):
            is_agent = isinstance(expr, ast.Index) or expr.ident in self.state.agents or (
                scope.self_agent is not None and expr.ident == scope.self_agent.name)
            if is_agent and not (isinstance(expr, ast.Name) and expr.ident in scope.args):
                member = self.member(expr, scope)
                if member is None:
                    return None
                info, index, is_self = member
                if not info.has_cell:
                    self.diags.error(errors.WRONG_KIND,
                                     f"agent '{info.name}' has no `moves`, so it has no "
                                     "position", expr.span)
                    return None
                return model.SelfPos(expr.span) if is_self else model.AgentPos(
                    info.name, index, expr.span)
        e, t = self.expr(expr, scope)
        if t is None:
            return None
        if not isinstance(t, model.PlaceT):
            wanted = ("the robot, an agent, a place or a region" if allow_region
                      else "the robot, an agent or a place")
            self.diags.error(errors.TYPE_MISMATCH,
                             f"a position is needed here ({wanted}), but this is "
                             f"{type_name(t)}", expr.span)
            return None
        return model.PlacePos(e, expr.span)

    def _in_region(self, expr: ast.InRegion, scope: Scope) -> Typed:
        subject = self.position(expr.subject, scope, allow_region=False)
        region = expr.region
        sym = self.state.symbols.get(region.ident)
        ok = subject is not None
        if sym is None:
            regions = [s.name for s in self.state.symbols.values() if s.kind == "region"]
            self.diags.error(errors.UNKNOWN_NAME,
                             f"unknown region '{region.ident}'{did_you_mean(region.ident, regions)}",
                             region.span)
            ok = False
        elif sym.kind != "region":
            self.diags.error(errors.WRONG_KIND,
                             f"'{region.ident}' is {a_kind(sym.kind)}, not a region",
                             region.span)
            ok = False
        if not ok:
            return BAD, model.BOOL
        return model.InRegion(subject, region.ident, expr.span), model.BOOL  # type: ignore[arg-type]

    # ---------------------------------------------------------------- calls

    def _call(self, expr: ast.Call, scope: Scope) -> Typed:
        arity = {"distance": 2, "adjacent": 1, "length": 1}.get(expr.func, 1)
        if expr.func not in FUNCTIONS:
            self.diags.error(errors.UNKNOWN_NAME,
                             f"unknown function '{expr.func}'{did_you_mean(expr.func, FUNCTIONS)}",
                             expr.func_span)
            return BAD, None
        if len(expr.args) != arity:
            plural = "s" if arity > 1 else ""
            self.diags.error(errors.BAD_ARGUMENT,
                             f"{expr.func}(...) takes {arity} argument{plural}, not "
                             f"{len(expr.args)}", expr.span)
            return BAD, None
        if expr.func == "distance":
            a = self.position(expr.args[0], scope, allow_region=True)
            b = self.position(expr.args[1], scope, allow_region=True)
            if a is None or b is None:
                return BAD, None
            return model.Distance(a, b, expr.span), model.REAL
        if expr.func in ("adjacent", "length"):
            p, t = self.expr(expr.args[0], scope)
            if t is None:
                return BAD, None
            if not isinstance(t, model.PlaceT):
                self.diags.error(errors.TYPE_MISMATCH,
                                 f"{expr.func}(...) takes a place, but this is {type_name(t)}",
                                 expr.args[0].span)
                return BAD, None
            if expr.func == "adjacent":
                return model.Adjacent(p, expr.span), model.BOOL
            return model.Length(p, expr.span), model.REAL
        v, t = self.expr(expr.args[0], scope)
        if t is None:
            return BAD, None
        if not (isinstance(v, model.Const) and is_number(t)):
            self.diags.error(errors.NOT_CONSTANT,
                             f"{expr.func}(...) takes a constant number (a real assigned to "
                             "an integer variable is rounded down by itself)", expr.args[0].span)
            return BAD, None
        value = int(CONST_FUNCS[expr.func](v.value))  # type: ignore[arg-type]
        if not math.isfinite(value):
            return BAD, None
        return model.Const(value, model.INT, expr.span), model.INT


def robot_state_in(e: model.Expr) -> model.Expr | model.Position | None:
    """The first part of `e` that reads the robot's state (its place or variables)."""
    match e:
        case (model.At() | model.RobotVar() | model.Adjacent() | model.Length()
              | model.BodyClear()):
            return e
        case model.Not() | model.Neg() | model.Floor() | model.FloorStep():
            return robot_state_in(e.operand)
        case model.BoolOp() | model.Compare() | model.Arith():
            return robot_state_in(e.left) or robot_state_in(e.right)
        case model.InRegion():
            return _robot_position(e.subject)
        case model.Distance():
            return _robot_position(e.a) or _robot_position(e.b)
        case (model.Const() | model.PlaceLit() | model.AgentVar() | model.AgentCell()
              | model.SelfVar() | model.SelfCell() | model.ArgRef()):
            return None
        case _:
            assert_never(e)


def _robot_position(p: model.Position) -> model.Expr | model.Position | None:
    if isinstance(p, model.RobotPos):
        return p
    if isinstance(p, model.PlacePos):
        return robot_state_in(p.place)
    return None
