"""The abstract syntax tree of a .tmp spec: frozen dataclasses, each with its Span.

Produced by `tmpdsl.syntax.parse.parse`, printed by `tmpdsl.syntax.printer.format_spec`,
consumed by `tmpdsl.check`. Nothing here is resolved: names are strings, numbers are
unevaluated expressions (parameters may appear wherever a number may stand).
The `span` field never takes part in equality, so trees parsed from differently
formatted texts compare equal when they mean the same.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from tmpdsl.source import NO_SPAN, Span


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, repr=False)  # type: ignore[return-value]


# ---------------------------------------------------------------- expressions


@dataclass(frozen=True, slots=True)
class Name:
    """A bare identifier: a param, var, place, region, agent, enum value, action param, `at`."""

    ident: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Index:
    """`chef[i]`: one member of an agent array."""

    base: Name
    index: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Attr:
    """`door.open`, `chef[0].col`: a field of an agent (var, `col`, `row`)."""

    base: Expr
    attr: str
    span: Span = _span()
    attr_span: Span = _span()


@dataclass(frozen=True, slots=True)
class Number:
    """A numeric literal; `text` keeps its spelling for the printer."""

    value: int | float
    text: str = field(default="", compare=False)
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Bool:
    value: bool
    span: Span = _span()


UnaryOp = Literal["not", "-"]
BinaryOp = Literal[
    "and", "or", "implies", "==", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/"
]


@dataclass(frozen=True, slots=True)
class Unary:
    op: UnaryOp
    operand: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Binary:
    op: BinaryOp
    left: Expr
    right: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Call:
    """`distance(a, b)`, `adjacent(p)`, `length(p)`."""

    func: str
    args: tuple[Expr, ...]
    span: Span = _span()
    func_span: Span = _span()


@dataclass(frozen=True, slots=True)
class InRegion:
    """`A in REGION`."""

    subject: Expr
    region: Name
    span: Span = _span()


Expr = Name | Index | Attr | Number | Bool | Unary | Binary | Call | InRegion


# ---------------------------------------------------------------- shared pieces


@dataclass(frozen=True, slots=True)
class Point:
    x: Expr
    y: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Rect:
    lo: Point
    hi: Point
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class BoolType:
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RangeType:
    lo: Expr
    hi: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class EnumType:
    values: tuple[Name, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class NamedType:
    """`place`, or the name of a `type NAME = {...}` declaration."""

    name: Name
    span: Span = _span()


TypeExpr = BoolType | RangeType | EnumType | NamedType


@dataclass(frozen=True, slots=True)
class VarDecl:
    name: Name
    type: TypeExpr
    init: Expr | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ActionParam:
    name: Name
    type: TypeExpr
    span: Span = _span()


AssignOp = Literal[":=", "+=", "-="]


@dataclass(frozen=True, slots=True)
class Assign:
    """`x := e`, `x += e`, `x -= e`; target is `at`, a var, or `agent.var`."""

    target: Expr
    op: AssignOp
    value: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Pre:
    condition: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Eff:
    """One `eff a; b; c` clause: every assignment after `eff` in the body is an effect."""

    assigns: tuple[Assign, ...]
    span: Span = _span()


ActionItem = Pre | Eff


@dataclass(frozen=True, slots=True)
class ActionDecl:
    name: Name
    params: tuple[ActionParam, ...]
    body: tuple[ActionItem, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class BodyDisc:
    radius: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class BodyUrdf:
    path: str
    span: Span = _span()


Body = BodyDisc | BodyUrdf


# ---------------------------------------------------------------- workspace


@dataclass(frozen=True, slots=True)
class Bounds:
    rect: Rect
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RegionDecl:
    name: Name
    rect: Rect
    cells: tuple[Expr, Expr] | None  # columns x rows
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ObstacleDecl:
    name: Name
    rect: Rect
    height: Expr | None
    span: Span = _span()


WorkspaceItem = Bounds | RegionDecl | ObstacleDecl


@dataclass(frozen=True, slots=True)
class Workspace:
    items: tuple[WorkspaceItem, ...]
    span: Span = _span()


# ---------------------------------------------------------------- robot


@dataclass(frozen=True, slots=True)
class RoadmapPrm:
    count: Expr
    seed: Expr
    connect: Expr | None
    span: Span = _span()
    range: Expr | None = None  # extension: `range R`, no edge longer than R metres


@dataclass(frozen=True, slots=True)
class RoadmapGrid:
    size: Expr
    connect: Expr | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RoadmapNone:
    span: Span = _span()


Roadmap = RoadmapPrm | RoadmapGrid | RoadmapNone


@dataclass(frozen=True, slots=True)
class PlaceDecl:
    name: Name
    point: Point
    facing: Expr | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class LinkDecl:
    a: Name
    b: Name
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class StartPlace:
    """Robot `start PLACE`."""

    place: Name
    span: Span = _span()


RobotItem = Body | Roadmap | PlaceDecl | LinkDecl | StartPlace | VarDecl | ActionDecl


@dataclass(frozen=True, slots=True)
class RobotDecl:
    name: Name
    items: tuple[RobotItem, ...]
    span: Span = _span()


# ---------------------------------------------------------------- agents


@dataclass(frozen=True, slots=True)
class Moves:
    region: Name
    step: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class StartIn:
    region: Name
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class StartAt:
    col: Expr
    row: Expr
    span: Span = _span()


AgentItem = BodyDisc | BodyUrdf | Moves | StartIn | StartAt | VarDecl | ActionDecl


@dataclass(frozen=True, slots=True)
class AgentDecl:
    name: Name
    count: Expr | None  # `agent chef[2]`; None for a lone agent
    items: tuple[AgentItem, ...]
    span: Span = _span()


# ---------------------------------------------------------------- task


@dataclass(frozen=True, slots=True)
class Unknown:
    """`?x` in an outline: a parameter the policy chooses, the same at every use."""

    name: str
    span: Span = _span()


OutlineArg = Expr | Unknown


@dataclass(frozen=True, slots=True)
class OAction:
    """An action in an outline, with optional arguments: `move`, `pick(sink)`, `a(?x)`."""

    name: Name
    args: tuple[OutlineArg, ...] | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class OSeq:
    items: tuple[Regex, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class OAlt:
    items: tuple[Regex, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ORepeat:
    """`r*`, `r+`, `r?`."""

    body: Regex
    op: Literal["*", "+", "?"]
    span: Span = _span()


Regex = OAction | OSeq | OAlt | ORepeat


@dataclass(frozen=True, slots=True)
class OutlineDecl:
    name: Name
    regex: Regex
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ParamDecl:
    name: Name
    value: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class TypeDecl:
    """Extension: `type Mode = {idle, busy}`, a named enum for vars and action params."""

    name: Name
    values: EnumType
    span: Span = _span()


GoalKind = Literal["eventually", "always eventually"]
AssumeKind = Literal["initially", "always"]


@dataclass(frozen=True, slots=True)
class GoalDecl:
    name: Name
    kind: GoalKind
    body: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RequireDecl:
    name: Name
    body: Expr  # `always E`
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class AssumeDecl:
    name: Name
    kind: AssumeKind
    body: Expr
    span: Span = _span()


Decl = (
    ParamDecl | TypeDecl | Workspace | RobotDecl | AgentDecl | OutlineDecl | GoalDecl |
    RequireDecl | AssumeDecl
)


@dataclass(frozen=True, slots=True)
class Comment:
    """A `# ...` comment (text from `#` to the end of the line, without the newline).

    Not part of the meaning: kept on `Spec.comments` only so `tmpc fmt` can print it back.
    """

    text: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Spec:
    decls: tuple[Decl, ...]
    span: Span = _span()
    # Every comment of the source, in order; never compared (a comment changes no meaning).
    comments: tuple[Comment, ...] = field(default=(), compare=False, repr=False)
