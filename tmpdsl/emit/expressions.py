"""Grounded `model.Expr` -> text: the spec's own syntax (for headers and comments) and
Python expressions over the controller's index state `s` (standard library only).

This is the one place where spec expressions become Python: guards, goals, effects and
the run-time assumption checks all go through `ExprCompiler`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import field
from typing import Literal

from tmpdsl import model
from tmpdsl.emit.filters import WIDTH, flat_literal, py_string
from tmpdsl.game.game import Game
from tmpdsl.tree import Struct, struct

# ---------------------------------------------------------------- spec-level text


def _position_text(p: model.Position, robot: str) -> str:
    match p:
        case model.RobotPos():
            return robot
        case model.AgentPos(agent=a, index=i):
            return model.member_name(a, i)
        case model.SelfPos():
            return "self"
        case model.PlacePos(place=e):
            return expr_text(e, robot)
        case model.RegionArea(name=n):
            return n
    raise TypeError(p)


_PREC = {"implies": 1, "or": 2, "and": 3, "not": 4, "cmp": 5, "+": 6, "-": 6, "*": 7, "/": 7}


def expr_text(e: model.Expr, robot: str = "robot", parent: int = 0) -> str:
    """A grounded expression in the spec's own syntax (for headers and explanations)."""

    def wrap(text: str, prec: int) -> str:
        return f"({text})" if prec < parent else text

    match e:
        case model.Const(value=v):
            if isinstance(v, bool):
                return "true" if v else "false"
            return str(v)
        case model.PlaceLit(name=n):
            return n
        case model.At():
            return "at"
        case model.RobotVar(name=n) | model.SelfVar(name=n):
            return n
        case model.AgentVar(agent=a, index=i, name=n):
            return f"{model.member_name(a, i)}.{n}"
        case model.AgentCell(agent=a, index=i, axis=ax):
            return f"{model.member_name(a, i)}.{ax}"
        case model.SelfCell(axis=ax):
            return f"self.{ax}"
        case model.ArgRef(name=n):
            return n
        case model.Not(operand=x):
            return wrap("not " + expr_text(x, robot, _PREC["not"]), _PREC["not"])
        case model.BoolOp(op=op, left=l, right=r):
            p = _PREC[op]
            return wrap(f"{expr_text(l, robot, p)} {op} {expr_text(r, robot, p + 1)}", p)
        case model.Compare(op=op, left=l, right=r):
            p = _PREC["cmp"]
            return wrap(f"{expr_text(l, robot, p + 1)} {op} {expr_text(r, robot, p + 1)}", p)
        case model.Arith(op=op, left=l, right=r):
            p = _PREC[op]
            return wrap(f"{expr_text(l, robot, p)} {op} {expr_text(r, robot, p + 1)}", p)
        case model.Neg(operand=x):
            return "-" + expr_text(x, robot, 9)
        case model.Floor(operand=x) | model.FloorStep(operand=x):
            return expr_text(x, robot, parent)
        case model.InRegion(subject=s, region=reg):
            return wrap(f"{_position_text(s, robot)} in {reg}", _PREC["cmp"])
        case model.Distance(a=a, b=b):
            return f"distance({_position_text(a, robot)}, {_position_text(b, robot)})"
        case model.Adjacent(place=x):
            return f"adjacent({expr_text(x, robot)})"
        case model.Length(place=x):
            return f"length({expr_text(x, robot)})"
        case model.BodyClear(agent=a, index=i, table=t):
            # built in (tmpdsl.game.bodies): the table's name says at what or along which edge
            moving = t.partition(" to ")[2]
            member = model.member_name(a, i)
            return (f"{robot} moving to {moving} clear of {member}'s body" if moving
                    else f"{robot} clear of {member}'s body")
    raise TypeError(e)


# ---------------------------------------------------------------- expressions -> Python


Kind = str  # "bool" | "int" | "real" | "str"


@struct
class Lines(Struct):
    """Statements of a function body being generated (already indented)."""

    indent: int
    lines: list[str] = field(default_factory=list)
    temps: int = 0

    def temp(self) -> str:
        self.temps += 1
        return f"t{self.temps}"


class ExprCompiler:
    """Grounded `model.Expr` -> a Python expression over the index state `s`, standard
    library only; long expressions are split into temporaries so no line exceeds WIDTH."""

    def __init__(self, game: Game, const_names: Sequence[str]):
        self.game = game
        self.const = const_names
        self.place_index = {n: i for i, n in enumerate(game.geometry.place_names)}
        # Regions are referred to by their index in the module's sorted _REGIONS.
        self.region_index = {n: i for i, n in enumerate(sorted(game.geometry.regions))}

    def _slot(self, comp: int) -> str:
        return f"s[{self.const[comp]}]"

    def _component(self, name: str) -> int:
        return self.game.component_index[name]

    def kind(self, e: model.Expr) -> Kind:
        match e:
            case model.Const(value=v):
                if isinstance(v, bool):
                    return "bool"
                if isinstance(v, int):
                    return "int"
                if isinstance(v, float):
                    return "real"
                return "str"
            case model.PlaceLit() | model.At():
                return "str"
            case model.RobotVar(name=n):
                return self._label_kind(self._component(n))
            case model.AgentVar(agent=a, index=i, name=n):
                return self._label_kind(self._component(f"{model.member_name(a, i)}.{n}"))
            case model.AgentCell() | model.Floor():
                return "int"
            case model.FloorStep():
                return "real"
            case (
                model.Not() | model.BoolOp() | model.Compare() | model.InRegion() | model.Adjacent()
            ):
                return "bool"
            case model.Arith(op=op, left=l, right=r):
                if op == "/" or "real" in (self.kind(l), self.kind(r)):
                    return "real"
                return "int"
            case model.Neg(operand=x):
                return self.kind(x)
            case model.Distance() | model.Length():
                return "real"
        raise TypeError(f"cannot compile {type(e).__name__} (not grounded?)")

    def _label_kind(self, comp: int) -> Kind:
        labels = self.game.components[comp].labels
        if isinstance(labels[0], bool):
            return "bool"
        if isinstance(labels[0], int):
            return "int"
        return "str"

    def _var(self, comp: int) -> str:
        kind = self._label_kind(comp)
        slot = self._slot(comp)
        if kind == "bool":
            return f"({slot} == 1)"
        if kind == "int":
            lo = self.game.components[comp].labels[0]
            assert isinstance(lo, int)
            if lo == 0:
                return slot
            return f"({slot} {'+' if lo > 0 else '-'} {abs(lo)})"
        if comp == self.game.at:
            return f"_PLACE_NAMES[{slot}]"
        return f"_LABELS[{self.const[comp]}][{slot}]"

    def _var_component(self, e: model.RobotVar | model.AgentVar) -> int:
        if isinstance(e, model.RobotVar):
            return self._component(e.name)
        return self._component(f"{model.member_name(e.agent, e.index)}.{e.name}")

    def place_index_code(self, e: model.Expr) -> str:
        if isinstance(e, model.PlaceLit):
            return str(self.place_index[e.name])
        if isinstance(e, model.At):
            return self._slot(self.game.at)
        raise TypeError(f"a place expression the controller cannot compute: {e!r}")

    def _position(self, p: model.Position) -> str:
        match p:
            case model.RobotPos():
                return f"_PLACE_RECTS[{self._slot(self.game.at)}]"
            case model.AgentPos(agent=a, index=i):
                member = model.member_name(a, i)
                region = self.game.geometry.member_region[member]
                col = self._slot(self._component(f"{member}.col"))
                row = self._slot(self._component(f"{member}.row"))
                return f"_cell_rect({self.region_index[region]}, {col}, {row})"
            case model.PlacePos(place=e):
                return f"_PLACE_RECTS[{self.place_index_code(e)}]"
            case model.RegionArea(name=n):
                return f"_region_rect({self.region_index[n]})"
        raise TypeError(f"position {p!r} is not grounded")

    def _label_slot(self, e: model.Expr) -> tuple[str, int] | None:
        """(code of the index slot, component) for a place or enum valued reference."""
        if isinstance(e, model.At):
            return self._slot(self.game.at), self.game.at
        if isinstance(e, (model.RobotVar, model.AgentVar)):
            name = (
                e.name
                if isinstance(e, model.RobotVar)
                else f"{model.member_name(e.agent, e.index)}.{e.name}"
            )
            comp = self._component(name)
            if self._label_kind(comp) == "str":
                return self._slot(comp), comp
        return None

    def _label_compare(self, l: model.Expr, r: model.Expr) -> tuple[str, int | None] | None:
        """A place/enum reference compared with a constant: compare indices, so no spec
        string appears in the code. (slot, index of the constant or None if absent)."""
        for ref, const in ((l, r), (r, l)):
            slot = self._label_slot(ref)
            if slot is None:
                continue
            if isinstance(const, model.PlaceLit):
                value: object = const.name
            elif isinstance(const, model.Const) and isinstance(const.value, str):
                value = const.value
            else:
                continue
            labels = self.game.components[slot[1]].labels
            return slot[0], labels.index(value) if value in labels else None
        return None

    def _children(self, e: model.Expr) -> list[model.Expr]:
        match e:
            case model.Not(operand=x) | model.Neg(operand=x) | model.Floor(operand=x) | model.FloorStep(operand=x):
                return [x]
            case (
                model.BoolOp(left=l, right=r)
                | model.Compare(left=l, right=r)
                | model.Arith(left=l, right=r)
            ):
                return [l, r]
        return []

    def code(
        self, e: model.Expr, out: Lines | None = None, hoisted: dict[int, str] | None = None
    ) -> str:
        """Python text for `e`; compound children are parenthesized. With `out`, children
        whose text is too long are assigned to temporaries first."""
        hoisted = hoisted if hoisted is not None else {}
        if id(e) in hoisted:
            return hoisted[id(e)]

        def too_long(text: str) -> bool:
            return out is not None and len(text) > WIDTH - out.indent - 12

        def sub(x: model.Expr) -> str:
            text = self.code(x, out, hoisted)
            if out is None or not too_long(text) or id(x) in hoisted:
                return text
            body = strip_parens(text)
            if out.indent + 8 + len(body) > WIDTH:  # `tN = body` too long: its parts first
                for child in self._children(x):
                    if id(child) not in hoisted:
                        hoisted[id(child)] = self._hoist(self.code(child, out, hoisted), out)
                body = strip_parens(self.code(x, out, hoisted))
            hoisted[id(x)] = self._hoist(body, out)
            return hoisted[id(x)]

        def positions(*ps: model.Position) -> list[str]:
            texts = [self._position(p) for p in ps]
            if out is not None and too_long(", ".join(texts) + " " * 16):
                return [self._hoist(text, out) for text in texts]
            return texts

        match e:
            case model.Const(value=v):
                return flat_literal(v)
            case model.PlaceLit(name=n):
                return py_string(n)
            case model.At():
                return f"_PLACE_NAMES[{self._slot(self.game.at)}]"
            case model.RobotVar(name=n):
                return self._var(self._component(n))
            case model.AgentVar(agent=a, index=i, name=n):
                return self._var(self._component(f"{model.member_name(a, i)}.{n}"))
            case model.AgentCell(agent=a, index=i, axis=ax):
                return self._slot(self._component(f"{model.member_name(a, i)}.{ax}"))
            case model.Not(operand=model.Compare(op=op, left=l, right=r) as x):
                # `not (a == b)` as `a != b` (ruff's SIM201): the negated comparison is
                # exact, for reals too (not _lt(a, b) is _ge(a, b) with the same EPS).
                flipped = model.Compare(_NEGATED_COMPARISON[op], l, r, span=x.span)
                return self.code(flipped, out, hoisted)
            case model.Not(operand=model.RobotVar() | model.AgentVar() as x) if (
                self.kind(x) == "bool"
            ):
                return f"({self._slot(self._var_component(x))} != 1)"
            case model.Not(operand=model.Not(operand=x)):
                return sub(x) if self.kind(x) == "bool" else f"bool({strip_parens(sub(x))})"
            case model.Not(operand=x):
                return f"(not {sub(x)})"
            case model.BoolOp(op="implies", left=l, right=r):
                return f"((not {sub(l)}) or {sub(r)})"
            case model.BoolOp(op=op, left=l, right=r):
                return f"({sub(l)} {op} {sub(r)})"
            case model.Compare(op="==" | "!=" as op, left=l, right=r) if (
                self._label_compare(l, r) is not None
            ):
                slot, index = self._label_compare(l, r)  # type: ignore[misc]
                if index is None:  # a value outside the domain: never equal
                    return "False" if op == "==" else "True"
                return f"({slot} {op} {index})"
            case model.Compare(op=op, left=l, right=r):
                if "real" in (self.kind(l), self.kind(r)):
                    fn = {
                        "==": "_eq",
                        "!=": "_ne",
                        "<": "_lt",
                        "<=": "_le",
                        ">": "_gt",
                        ">=": "_ge",
                    }[op]
                    return f"{fn}({strip_parens(sub(l))}, {strip_parens(sub(r))})"
                return f"({sub(l)} {op} {sub(r)})"
            case model.Arith(op=op, left=l, right=r):
                return f"({sub(l)} {op} {sub(r)})"
            case model.Neg(operand=x):
                return f"(-{sub(x)})"
            case model.Floor(operand=x):
                return f"_floor({strip_parens(sub(x))})"
            case model.FloorStep(operand=x, lo=lo, step=step, count=count):
                return f"_floor_step({strip_parens(sub(x))}, {lo!r}, {step!r}, {count})"
            case model.InRegion(subject=p, region=reg):
                return f"_inside({positions(p)[0]}, {self.region_index[reg]})"
            case model.Distance(a=a, b=b):
                pa, pb = positions(a, b)
                return f"_distance({pa}, {pb})"
            case model.Adjacent(place=x):
                return f"(({self._slot(self.game.at)}, {self.place_index_code(x)}) in _ADJACENT)"
            case model.Length(place=x):
                return f"_length({self._slot(self.game.at)}, {self.place_index_code(x)})"
        raise TypeError(f"cannot compile {type(e).__name__} (not grounded?)")

    @staticmethod
    def _hoist(text: str, out: Lines) -> str:
        """A temporary holding `text` (one statement appended to `out`)."""
        name = out.temp()
        out.lines.append(" " * out.indent + f"{name} = {strip_parens(text)}")
        return name

    def assign(self, target: str, e: model.Expr, out: Lines, wrap: str = "{}") -> None:
        """`target = wrap(e)` as one or more statements."""
        text = wrap.format(strip_parens(self.code(e)))
        if out.indent + len(target) + 3 + len(text) <= WIDTH:
            out.lines.append(" " * out.indent + f"{target} = {text}")
            return
        if wrap != "{}":
            name = out.temp()
            self.assign(name, e, out)
            out.lines.append(" " * out.indent + f"{target} = {wrap.format(name)}")
            return
        hoisted: dict[int, str] = {}
        for child in self._children(e):
            name = out.temp()
            child_text = strip_parens(self.code(child, out, hoisted))
            out.lines.append(" " * out.indent + f"{name} = {child_text}")
            hoisted[id(child)] = name
        text = wrap.format(strip_parens(self.code(e, out, hoisted)))
        out.lines.append(" " * out.indent + f"{target} = {text}")


_NEGATED_COMPARISON: dict[str, Literal["==", "!=", "<", "<=", ">", ">="]] = {
    "==": "!=",
    "!=": "==",
    "<": ">=",
    "<=": ">",
    ">": "<=",
    ">=": "<",
}


def strip_parens(text: str) -> str:
    """Drop one pair of parentheses around a whole expression (ruff removes them on the
    right-hand side of an assignment)."""
    if not (text.startswith("(") and text.endswith(")")):
        return text
    depth = 0
    for i, ch in enumerate(text):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0 and i != len(text) - 1:
                return text
    inner = text[1:-1]
    if inner.endswith(",") or not inner:
        return text
    return inner
