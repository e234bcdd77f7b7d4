"""The abstract syntax tree of a .tmp spec: frozen dataclasses, each with its Span.

Produced by `tmpdsl.syntax.parse.parse`, printed by `tmpdsl.syntax.printer.format_spec`,
consumed by `tmpdsl.check`. Nothing here is resolved: names are strings, numbers are
unevaluated expressions (parameters may appear wherever a number may stand).
The `span` field never takes part in equality, so trees parsed from differently
formatted texts compare equal when they mean the same.
"""

from __future__ import annotations

from dataclasses import field
from typing import Literal

from tmpdsl.source import NO_SPAN, Span
from tmpdsl.tree import Node, record


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, repr=False)


# ---------------------------------------------------------------- expressions


@record
class Name(Node):
    """A bare identifier: a param, var, place, region, agent, enum value, action param, `at`."""

    ident: str
    span: Span = _span()


@record
class Index(Node):
    """`chef[i]`: one member of an agent array."""

    base: Name
    index: Expr
    span: Span = _span()


@record
class Attr(Node):
    """`door.open`, `chef[0].col`: a field of an agent (var, `col`, `row`)."""

    base: Expr
    attr: str
    span: Span = _span()
    attr_span: Span = _span()


@record
class Number(Node):
    """A numeric literal; `text` keeps its spelling for the printer."""

    value: int | float
    text: str = field(default="", compare=False)
    span: Span = _span()


@record
class Bool(Node):
    value: bool
    span: Span = _span()


UnaryOp = Literal["not", "-"]
BinaryOp = Literal[
    "and", "or", "implies", "==", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/"
]


@record
class Unary(Node):
    op: UnaryOp
    operand: Expr
    span: Span = _span()


@record
class Binary(Node):
    op: BinaryOp
    left: Expr
    right: Expr
    span: Span = _span()
    # Written in parentheses in the source: `tmpc fmt` keeps those that aid reading (mixed
    # `and`/`or`). Not part of equality: `(a or b)` and `a or b` are the same tree.
    parenthesized: bool = field(default=False, compare=False)


@record
class Call(Node):
    """`distance(a, b)`, `adjacent(p)`, `length(p)`."""

    func: str
    args: tuple[Expr, ...]
    span: Span = _span()
    func_span: Span = _span()


@record
class InRegion(Node):
    """`A in REGION`."""

    subject: Expr
    region: Name
    span: Span = _span()
    # As on Binary: `not (chef in pass)` keeps its parentheses in `tmpc fmt`.
    parenthesized: bool = field(default=False, compare=False)


Expr = Name | Index | Attr | Number | Bool | Unary | Binary | Call | InRegion


# ---------------------------------------------------------------- shared pieces


@record
class Point(Node):
    x: Expr
    y: Expr
    span: Span = _span()


@record
class Rect(Node):
    lo: Point
    hi: Point
    span: Span = _span()


@record
class BoolType(Node):
    span: Span = _span()


@record
class RangeType(Node):
    lo: Expr
    hi: Expr
    span: Span = _span()
    step: Expr | None = None  # `LO..HI step S`: a real variable on a grid (variables only)


@record
class EnumType(Node):
    values: tuple[Name, ...]
    span: Span = _span()


@record
class NamedType(Node):
    """`place`, or the name of a `type NAME = {...}` declaration."""

    name: Name
    span: Span = _span()


TypeExpr = BoolType | RangeType | EnumType | NamedType


@record
class VarDecl(Node):
    name: Name
    type: TypeExpr
    init: Expr | None
    span: Span = _span()


@record
class ActionParam(Node):
    name: Name
    type: TypeExpr
    span: Span = _span()


AssignOp = Literal[":=", "+=", "-="]


@record
class Assign(Node):
    """`x := e`, `x += e`, `x -= e`; target is `at`, a var, or `agent.var`."""

    target: Expr
    op: AssignOp
    value: Expr
    span: Span = _span()


@record
class Pre(Node):
    condition: Expr
    span: Span = _span()


@record
class Eff(Node):
    """One `eff a; b; c` clause: every assignment after `eff` in the body is an effect."""

    assigns: tuple[Assign, ...]
    span: Span = _span()


ActionItem = Pre | Eff


@record
class ActionDecl(Node):
    name: Name
    params: tuple[ActionParam, ...]
    body: tuple[ActionItem, ...]
    span: Span = _span()


@record
class BodyDisc(Node):
    radius: Expr
    span: Span = _span()


@record
class BodyUrdf(Node):
    path: str
    span: Span = _span()


Body = BodyDisc | BodyUrdf


# ---------------------------------------------------------------- workspace


@record
class Bounds(Node):
    rect: Rect
    span: Span = _span()


@record
class RegionDecl(Node):
    name: Name
    rect: Rect
    cells: tuple[Expr, Expr] | None  # columns x rows
    span: Span = _span()


@record
class ObstacleDecl(Node):
    name: Name
    rect: Rect
    height: Expr | None
    span: Span = _span()


WorkspaceItem = Bounds | RegionDecl | ObstacleDecl


@record
class Workspace(Node):
    items: tuple[WorkspaceItem, ...]
    span: Span = _span()


# ---------------------------------------------------------------- robot


@record
class RoadmapPrm(Node):
    count: Expr
    seed: Expr
    connect: Expr | None
    span: Span = _span()
    range: Expr | None = None  # extension: `range R`, no edge longer than R metres


@record
class RoadmapGrid(Node):
    size: Expr
    connect: Expr | None
    span: Span = _span()


@record
class RoadmapNone(Node):
    span: Span = _span()


Roadmap = RoadmapPrm | RoadmapGrid | RoadmapNone


@record
class PlaceDecl(Node):
    name: Name
    point: Point
    facing: Expr | None
    span: Span = _span()


@record
class LinkDecl(Node):
    a: Name
    b: Name
    span: Span = _span()


@record
class StartPlace(Node):
    """Robot `start PLACE`."""

    place: Name
    span: Span = _span()


RobotItem = Body | Roadmap | PlaceDecl | LinkDecl | StartPlace | VarDecl | ActionDecl


@record
class RobotDecl(Node):
    name: Name
    items: tuple[RobotItem, ...]
    span: Span = _span()


# ---------------------------------------------------------------- agents


@record
class Moves(Node):
    region: Name
    step: Expr
    span: Span = _span()


@record
class StartIn(Node):
    region: Name
    span: Span = _span()


@record
class StartAt(Node):
    col: Expr
    row: Expr
    span: Span = _span()


AgentItem = BodyDisc | BodyUrdf | Moves | StartIn | StartAt | VarDecl | ActionDecl


@record
class AgentDecl(Node):
    name: Name
    count: Expr | None  # `agent chef[2]`; None for a lone agent
    items: tuple[AgentItem, ...]
    span: Span = _span()


# ---------------------------------------------------------------- task


@record
class Unknown(Node):
    """`?x` in an outline: a parameter the policy chooses, the same at every use."""

    name: str
    span: Span = _span()


OutlineArg = Expr | Unknown


@record
class OAction(Node):
    """An action in an outline, with optional arguments: `move`, `pick(sink)`, `a(?x)`."""

    name: Name
    args: tuple[OutlineArg, ...] | None
    span: Span = _span()


@record
class OSeq(Node):
    items: tuple[Regex, ...]
    span: Span = _span()


@record
class OAlt(Node):
    items: tuple[Regex, ...]
    span: Span = _span()


@record
class ORepeat(Node):
    """`r*`, `r+`, `r?`."""

    body: Regex
    op: Literal["*", "+", "?"]
    span: Span = _span()


Regex = OAction | OSeq | OAlt | ORepeat


@record
class OutlineDecl(Node):
    name: Name
    regex: Regex
    span: Span = _span()


@record
class ParamDecl(Node):
    name: Name
    value: Expr
    span: Span = _span()


@record
class TypeDecl(Node):
    """Extension: `type Mode = {idle, busy}`, a named enum for vars and action params."""

    name: Name
    values: EnumType
    span: Span = _span()


GoalKind = Literal["eventually", "always eventually"]
AssumeKind = Literal["initially", "always", "always eventually"]


@record
class GoalDecl(Node):
    name: Name
    kind: GoalKind
    body: Expr
    span: Span = _span()


@record
class RequireDecl(Node):
    name: Name
    body: Expr  # `always E`
    span: Span = _span()


@record
class AssumeDecl(Node):
    name: Name
    kind: AssumeKind
    body: Expr
    span: Span = _span()


Decl = (
    ParamDecl | TypeDecl | Workspace | RobotDecl | AgentDecl | OutlineDecl | GoalDecl |
    RequireDecl | AssumeDecl
)


@record
class Comment(Node):
    """A `# ...` comment (text from `#` to the end of the line, without the newline).

    Not part of the meaning: kept on `Spec.comments` only so `tmpc fmt` can print it back.
    """

    text: str
    span: Span = _span()


@record
class Spec(Node):
    decls: tuple[Decl, ...]
    span: Span = _span()
    # Every comment of the source, in order; never compared (a comment changes no meaning).
    comments: tuple[Comment, ...] = field(default=(), compare=False, repr=False)
