"""Pass 2: fold every `param` to a number, applying `-D NAME=VALUE` overrides; and the
constant evaluator the later passes use wherever the language needs a number.

A param is an integer when its defining expression is (integer literals and `+ - *` of
integers), otherwise real; `/` always gives a real. Where an integer is needed (cells, step,
counts, ranges), a real that is integral (`N / 10` with N = 20) is accepted; any other real
is an error that suggests `ceil(...)`, `floor(...)` or `round(...)` (constant functions).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

from tmpdsl import errors
from tmpdsl.check.state import CheckState, a_kind, did_you_mean
from tmpdsl.source import NO_SPAN, Span
from tmpdsl.syntax import ast

Number = int | float
MAX_MAGNITUDE = 10**15  # of every folded number (E0311): reals still hold integers exactly
CONST_FUNCS: dict[str, Callable[[float], int]] = {"ceil": math.ceil, "floor": math.floor, "round": round}


def _is_int_text(text: str) -> bool:
    try:
        int(text)
    except ValueError:
        return False
    return True


def _describe(value: Number) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


class ConstEval:
    """Evaluates constant expressions over params; reports what is not constant."""

    def __init__(self, state: CheckState) -> None:
        self.state = state
        self.in_progress: list[str] = []
        self.failed: set[str] = set()
        self.overrides: dict[str, Number] = {}
        self.declared_int: dict[str, bool] = {}

    # ---------------------------------------------------------------- params

    def param(self, name: str, use: Span) -> Number | None:
        state = self.state
        if name in state.params:
            return state.params[name]
        if name in self.failed:
            return None
        if name in self.in_progress:
            cycle = " -> ".join(self.in_progress[self.in_progress.index(name):] + [name])
            state.diags.error(errors.NOT_CONSTANT,
                              f"param '{name}' is defined in terms of itself ({cycle})", use)
            self.failed.add(name)
            return None
        decl = state.symbols[name].decl
        assert isinstance(decl, ast.ParamDecl)
        self.in_progress.append(name)
        value = self.value(decl.value)
        self.in_progress.pop()
        if value is None:
            self.failed.add(name)
            return None
        self.declared_int[name] = isinstance(value, int)
        if name in self.overrides:
            given = self.overrides[name]
            if isinstance(value, int) and not isinstance(given, int):
                state.diags.error(
                    errors.BAD_OVERRIDE,
                    f"-D {name}={_describe(given)}: param '{name}' is an integer "
                    f"(declared as {_describe(value)}), so its override must be an integer",
                    NO_SPAN)
                self.failed.add(name)
                return None
            value = float(given) if isinstance(value, float) else given
        state.params[name] = value
        return value

    # ---------------------------------------------------------------- expressions

    def value(self, expr: ast.Expr) -> Number | None:
        """The number `expr` denotes, or None after reporting why it is not one. Every result
        is finite and at most MAX_MAGNITUDE, so no operation on results overflows."""
        v = self._value(expr)
        if v is None or isinstance(v, bool):
            return v
        if not (math.isfinite(v) and abs(v) <= MAX_MAGNITUDE):
            shown = _describe(v) if math.isfinite(v) and abs(v) < 1e300 else "beyond 1e300"
            self.state.diags.error(errors.NUMBER_RANGE,
                                   f"this is {shown}: numbers are at most 10^15 in magnitude",
                                   expr.span)
            return None
        return v

    def _value(self, expr: ast.Expr) -> Number | None:
        d = self.state.diags
        match expr:
            case ast.Number():
                return expr.value
            case ast.Bool():
                d.error(errors.NOT_CONSTANT, "a number is needed here, not a boolean", expr.span)
                return None
            case ast.Name():
                sym = self.state.symbols.get(expr.ident)
                if sym is None:
                    params = [s.name for s in self.state.symbols.values() if s.kind == "param"]
                    d.error(errors.UNKNOWN_NAME,
                            f"unknown param '{expr.ident}'{did_you_mean(expr.ident, params)}",
                            expr.span)
                    return None
                if sym.kind != "param":
                    d.error(errors.NOT_CONSTANT,
                            f"a constant number is needed here, but '{expr.ident}' is "
                            f"{a_kind(sym.kind)}", expr.span)
                    return None
                return self.param(expr.ident, expr.span)
            case ast.Unary(op="-"):
                v = self.value(expr.operand)
                return None if v is None else -v
            case ast.Binary(op="+" | "-" | "*" | "/"):
                left = self.value(expr.left)
                right = self.value(expr.right)
                if left is None or right is None:
                    return None
                return self.arith(expr.op, left, right, expr.right.span)
            case ast.Call() if expr.func in CONST_FUNCS:
                if len(expr.args) != 1:
                    d.error(errors.BAD_ARGUMENT,
                            f"{expr.func}(...) takes one argument, not {len(expr.args)}",
                            expr.span)
                    return None
                v = self.value(expr.args[0])
                return None if v is None else int(CONST_FUNCS[expr.func](v))
            case _:
                d.error(errors.NOT_CONSTANT,
                        "a constant number is needed here (a literal, a param, or arithmetic "
                        "on them)", expr.span)
                return None

    def arith(self, op: str, left: Number, right: Number, right_span: Span) -> Number | None:
        if op == "+":
            return left + right
        if op == "-":
            return left - right
        if op == "*":
            return left * right
        if right == 0:
            self.state.diags.error(errors.DIVISION, "division by zero", right_span)
            return None
        return left / right

    def integer(self, expr: ast.Expr, what: str) -> int | None:
        """An integer; a real is accepted when integral (`N / 10` with N = 20)."""
        v = self.value(expr)
        if v is None:
            return None
        return self.as_integer(v, expr.span, what)

    def as_integer(self, v: Number, span: Span, what: str) -> int | None:
        if isinstance(v, bool):
            return None
        if isinstance(v, int):
            return v
        if math.isfinite(v) and v == math.floor(v):
            return int(v)
        self.state.diags.error(
            errors.TYPE_MISMATCH,
            f"{what} must be an integer, but this is {_describe(v)}; "
            "use ceil(...), floor(...) or round(...) to choose one", span)
        return None

    def real(self, expr: ast.Expr) -> float | None:
        v = self.value(expr)
        return None if v is None else float(v)


# (compiled on first use, by re's cache: most checks have no -D)
_ASCII_NUMBER = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"


def parse_override_value(text: str) -> Number | None:
    """A `-D` value: ASCII digits only (not `1_000`, Arabic-Indic or fullwidth digits, which
    Python's int() and float() accept), finite and at most MAX_MAGNITUDE; else None."""
    if not re.fullmatch(_ASCII_NUMBER, text) or len(text) > 64:
        return None
    value: Number = int(text) if _is_int_text(text) else float(text)
    return value if math.isfinite(value) and abs(value) <= MAX_MAGNITUDE else None


def fold_params(state: CheckState) -> None:
    ev = ConstEval(state)
    state.const = ev
    params = [s.name for s in state.symbols.values() if s.kind == "param"]
    for name, text in state.overrides:
        sym = state.symbols.get(name)
        if sym is None or sym.kind != "param":
            what = (f"the spec has no param '{name}'" if sym is None
                    else f"'{name}' is {a_kind(sym.kind)}, not a param")
            hint = did_you_mean(name, params) if sym is None else ""
            state.diags.error(errors.BAD_OVERRIDE, f"-D {name}={text}: {what}{hint}", NO_SPAN)
            continue
        value = parse_override_value(text)
        if value is None:
            shown = text if text.isascii() and text.isprintable() else ascii(text)[1:-1]
            state.diags.error(errors.BAD_OVERRIDE,
                              f"-D {name}={shown}: '{shown}' is not a number", NO_SPAN)
            continue
        ev.overrides[name] = value  # the last -D for a name wins
    for name in _dependency_order(state, params, ev):
        ev.param(name, state.symbols[name].span)


def _dependency_order(state: CheckState, params: list[str], ev: ConstEval) -> list[str]:
    """The params ordered so that each comes after the params it reads (found with an
    explicit stack, not recursion: a chain of thousands of params is fine). A cycle is
    reported here and its params marked failed, so folding never walks around it."""
    reads: dict[str, list[ast.Name]] = {}
    for name in params:
        decl = state.symbols[name].decl
        assert isinstance(decl, ast.ParamDecl)
        reads[name] = [n for n in decl.value.find_all(ast.Name) if n.ident in state.symbols
                       and state.symbols[n.ident].kind == "param"]
    order: list[str] = []
    done: set[str] = set()
    for root in params:
        if root in done:
            continue
        stack: list[tuple[str, int]] = [(root, 0)]
        on_stack = {root}
        while stack:
            name, i = stack[-1]
            if i < len(reads[name]):
                stack[-1] = (name, i + 1)
                use = reads[name][i]
                dep = use.ident
                if dep in on_stack and dep not in ev.failed:
                    names = [n for n, _ in stack]
                    cycle = [*names[names.index(dep):], dep]
                    shown = " -> ".join(cycle if len(cycle) <= 8 else
                                        [*cycle[:4], f"... ({len(cycle) - 6} more)", *cycle[-2:]])
                    state.diags.error(errors.NOT_CONSTANT,
                                      f"param '{dep}' is defined in terms of itself ({shown})",
                                      use.span)
                    ev.failed.update(cycle)
                elif dep not in done and dep not in on_stack:
                    stack.append((dep, 0))
                    on_stack.add(dep)
                continue
            stack.pop()
            on_stack.discard(name)
            done.add(name)
            order.append(name)
    return order


def const(state: CheckState) -> ConstEval:
    """The evaluator `fold_params` left in the state."""
    if not isinstance(state.const, ConstEval):
        state.const = ConstEval(state)
    return state.const
