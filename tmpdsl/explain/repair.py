"""Checked repairs: for each number in the core (a literal in a core statement, or a param a
core statement names, directly or through the robot's declarations), the nearest value that
makes the spec realizable, found by bisection with the engine between the current value and
a realizable probe. Only values the engine decided realizable are ever reported.

Probes, in order: 0, double, four times the value (an integer stays an integer); a probe
that is not a valid spec (0 in a divisor, no initial state left) is followed by the point
halfway to the current value. The first realizable one brackets the search. Bisection stops at the literal's own precision (one
unit for integers, 1/100 of the value's magnitude otherwise, at least 0.01).
"""

from __future__ import annotations

import math

from tmpdsl.explain.variants import Oracle, Statement, names_in, span_key, tree_nodes
from tmpdsl.source import Span
from tmpdsl.syntax import ast
from tmpdsl.tree import Record, record

MAX_STEPS = 6  # bisection steps per number (each one engine call)


@record
class Knob(Record):
    """A number that a repair may change."""

    label: str  # "param `E`", "the literal in require `clear`"
    statement: str  # the statement it sits in
    span: Span
    value: float
    integer: bool


@record
class Repair(Record):
    knob: Knob
    value: float  # verified realizable

    @property
    def text(self) -> str:
        return (f"realizable with {self.knob.label} = {_fmt(self.value, self.knob.integer)} "
                f"(now {_fmt(self.knob.value, self.knob.integer)})")


def _fmt(v: float, integer: bool) -> str:
    return str(round(v)) if integer else f"{v:g}"


def _numbers(node: object) -> list[ast.Number]:
    found = [n for n in tree_nodes(node) if isinstance(n, ast.Number)]
    return sorted(found, key=lambda n: (n.span.line, n.span.col))


def knobs(tree: ast.Spec, core: tuple[Statement, ...], params: dict[str, float]) -> list[Knob]:
    """The numbers of the core's statements and the params they name (through the robot's
    declarations when they name a robot variable)."""
    out: list[Knob] = []
    decls = {i: d for i, d in enumerate(tree.decls)}
    named: set[str] = set()
    robot = next((d for d in tree.decls if isinstance(d, ast.RobotDecl)), None)
    robot_vars = ({v.name.ident for v in robot.items if isinstance(v, ast.VarDecl)}
                  if robot is not None else set())
    for member in core:
        d: object = decls[member.decl_index]
        literals: object = d
        if isinstance(d, ast.RobotDecl):  # its actions' numbers (costs), its variables' params
            literals = tuple(i for i in d.items if isinstance(i, ast.ActionDecl))
            d = tuple(i for i in d.items if isinstance(i, (ast.VarDecl, ast.ActionDecl)))
        for num in _numbers(literals):
            out.append(Knob(f"the number {num.text or num.value} in {member.label}", member.label,
                            num.span, float(num.value), isinstance(num.value, int)))
        names = names_in(d)
        named |= names
        if names & robot_vars and robot is not None:
            named |= names_in(robot)
    for d in tree.decls:
        if isinstance(d, ast.ParamDecl) and d.name.ident in named and d.name.ident in params:
            v = params[d.name.ident]
            out.append(Knob(f"param `{d.name.ident}`", f"param `{d.name.ident}`", d.value.span,
                            float(v), isinstance(v, int)))
    return out


def nearest_repair(oracle: Oracle, kept: frozenset[int], knob: Knob) -> Repair | None:
    def realizable(v: float) -> bool:
        return oracle.verdict(kept, {span_key(knob.span): v}) == "realizable"

    v0 = knob.value
    # 0 first; half only where 0 is not a valid spec (a monotone knob realizable at half is
    # realizable at 0 too, so half would only cost an engine call)
    probes = [0.0, v0 * 2, v0 * 4] if v0 else [1.0, -1.0]
    bound = None
    k = 0
    while k < len(probes):
        p = float(round(probes[k])) if knob.integer else probes[k]
        k += 1
        if p == v0 or oracle.out_of_time():
            continue
        if realizable(p):
            bound = p
            break
        if oracle.verdict(kept, {span_key(knob.span): p}) == "spec_error":
            # not a valid spec there (0 in a divisor, no initial state left): halfway
            middle = v0 / 2 if p == 0.0 else (v0 + p) / 2
            if middle not in probes and len(probes) < 6:
                probes.insert(k, middle)
    if bound is None:
        return None
    bad, good = v0, bound
    precision = 1.0 if knob.integer else max(0.01, abs(v0) / 100)
    for _ in range(MAX_STEPS):
        if abs(good - bad) <= precision or oracle.out_of_time():
            break
        mid = (bad + good) / 2
        if knob.integer:
            mid = float(math.floor(mid) if good < bad else math.ceil(mid))
            if mid in (bad, good):
                break
        else:
            mid = _round_to(mid, precision)
            if mid in (bad, good):
                break
        if realizable(mid):
            good = mid
        else:
            bad = mid
    return Repair(knob, good)


def _round_to(v: float, precision: float) -> float:
    digits = max(0, -math.floor(math.log10(precision)))
    return round(v, digits)


def repairs(oracle: Oracle, tree: ast.Spec, core: tuple[Statement, ...], kept: frozenset[int],
            params: dict[str, float]) -> list[Repair]:
    out = []
    for knob in knobs(tree, core, params):
        if oracle.out_of_time():
            break
        found = nearest_repair(oracle, kept, knob)
        if found is not None:
            out.append(found)
    return out
