"""The checked model: what `tmpdsl.check.check` makes of an AST, and what every later stage reads.

Everything here is resolved and evaluated: parameters are folded to numbers, names point at
their declarations by kind (robot var, agent var, place, region, action argument), agent
arrays written without an index are expanded into one conjunct per member, `x += e` is
normalised to `x := x + e`, and reals assigned to integers are wrapped in `Floor`. Each node
keeps the Span of the text it came from, so a late verdict still points at the spec line.
Every node is a `tmpdsl.tree.Node`: passes walk and rebuild trees with `children()`, `walk()`
and `tree.rebuild`, never by reflecting over fields themselves.

Agents are *templates*: inside an agent's own actions, `SelfVar`/`SelfCell` refer to the
member performing the action; elsewhere `AgentVar`/`AgentCell` name a member by index
(`index is None` for a lone agent).
"""

from __future__ import annotations

import math
from dataclasses import field
from typing import Literal

from tmpdsl.source import NO_SPAN, Span
from tmpdsl.tree import Node, Record, record


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, repr=False)


# The language's tolerance for reals (LANGUAGE.md): comparisons of distances and lengths
# within EPS count as equal, `floor(v + EPS)` rounds a value a rounding error below an
# integer up to it, and a point within EPS of a region's edge is inside. Every evaluator
# (the reference semantics, the vectorized one, the Z3 encoding) reads this one constant.
EPS = 1e-9


def member_name(agent: str, index: int | None) -> str:
    """The display name of an agent member: `chef[0]`, or `door` for a lone agent."""
    return agent if index is None else f"{agent}[{index}]"


# ---------------------------------------------------------------- types and domains
# Types annotate nodes; they are not `Node`s themselves, so a walk never enters them.


@record
class BoolT(Record):
    pass


@record
class IntT(Record):
    """An integer; `lo`/`hi` bound a variable's range (None in intermediate arithmetic)."""

    lo: int | None = None
    hi: int | None = None


@record
class RealT(Record):
    pass


@record
class StepT(RealT):
    """A real variable on a grid: `var battery: 0..10 step 0.1` takes lo, lo + step, ..., hi
    (`count` values). Reading it is a real; assigning it rounds down to the grid
    (`FloorStep`)."""

    lo: float
    hi: float
    step: float
    count: int

    def values(self) -> tuple[float, ...]:
        return tuple(step_value(self.lo, self.step, k) for k in range(self.count))


def step_value(lo: float, step: float, k: int) -> float:
    """The k-th value of a stepped range: the one formula every consumer uses, so equal grid
    values are equal floats everywhere (rounded to 9 decimals: 0.1 * 3 is 0.3)."""
    return round(lo + k * step, 9)


@record
class EnumT(Record):
    name: str | None  # None for an anonymous `{a, b}`
    values: tuple[str, ...]


@record
class PlaceT(Record):
    pass


Type = BoolT | IntT | RealT | EnumT | PlaceT
BOOL = BoolT()
INT = IntT()
REAL = RealT()
PLACE = PlaceT()


# ---------------------------------------------------------------- expressions


@record
class Const(Node):
    """A literal or folded parameter: bool, int, float, or an enum value (str)."""

    value: bool | int | float | str
    type: Type
    span: Span = _span()


@record
class PlaceLit(Node):
    name: str
    span: Span = _span()


@record
class At(Node):
    """The robot's current place."""

    span: Span = _span()


@record
class RobotVar(Node):
    name: str
    type: Type
    span: Span = _span()


@record
class AgentVar(Node):
    agent: str
    index: int | None
    name: str
    type: Type
    span: Span = _span()


@record
class AgentCell(Node):
    """`chef[0].col` / `.row`: the member's cell coordinate in its region's grid."""

    agent: str
    index: int | None
    axis: Literal["col", "row"]
    span: Span = _span()


@record
class SelfVar(Node):
    """Inside an agent's action: a variable of the member performing it."""

    name: str
    type: Type
    span: Span = _span()


@record
class SelfCell(Node):
    axis: Literal["col", "row"]
    span: Span = _span()


@record
class ArgRef(Node):
    """An action's parameter inside its pre/eff."""

    name: str
    type: Type
    span: Span = _span()


@record
class Not(Node):
    operand: Expr
    span: Span = _span()


@record
class BoolOp(Node):
    op: Literal["and", "or", "implies"]
    left: Expr
    right: Expr
    span: Span = _span()


@record
class Compare(Node):
    op: Literal["==", "!=", "<", "<=", ">", ">="]
    left: Expr
    right: Expr
    span: Span = _span()


@record
class Arith(Node):
    """`+ - *` and `/` by a nonzero constant; `type` is IntT() or RealT()."""

    op: Literal["+", "-", "*", "/"]
    left: Expr
    right: Expr
    type: Type
    span: Span = _span()


@record
class Neg(Node):
    operand: Expr
    type: Type
    span: Span = _span()


@record
class Floor(Node):
    """A real assigned to an integer variable is rounded down (LANGUAGE.md: a cost is never
    free): `floor(v + EPS)`, so a value a rounding error below an integer still counts as it."""

    operand: Expr
    span: Span = _span()


@record
class FloorStep(Node):
    """A value assigned to a stepped variable, rounded down to its grid: the value of index
    `floor((v - lo) / step + EPS)` (outside 0..count-1: outside the domain)."""

    operand: Expr
    lo: float
    step: float
    count: int
    span: Span = _span()

    def index(self, v: float) -> int:
        return math.floor((v - self.lo) / self.step + 1e-9)


# Positions that `distance` and `in` take.
@record
class RobotPos(Node):
    span: Span = _span()


@record
class AgentPos(Node):
    agent: str
    index: int | None
    span: Span = _span()


@record
class SelfPos(Node):
    span: Span = _span()


@record
class PlacePos(Node):
    """A place given by a place expression (a literal, an action argument, or `at`)."""

    place: Expr
    span: Span = _span()


@record
class RegionArea(Node):
    """A region: `distance` measures to its nearest point."""

    name: str
    span: Span = _span()


Position = RobotPos | AgentPos | SelfPos | PlacePos | RegionArea


@record
class InRegion(Node):
    subject: Position
    region: str
    span: Span = _span()


@record
class Distance(Node):
    a: Position
    b: Position
    span: Span = _span()


@record
class Adjacent(Node):
    """A roadmap edge joins `at` and `place`."""

    place: Expr
    span: Span = _span()


@record
class Length(Node):
    """The length of the roadmap edge from `at` to `place`."""

    place: Expr
    span: Span = _span()


@record
class BodyClear(Node):
    """Built in, never written: the robot's body is clear of agent member `agent[index]`'s
    body (LANGUAGE.md, *Agents*). Made by `tmpdsl.game.bodies` for agents with a `body`;
    true where `Geometry.cell_tables[table][at, col, row]` is (the robot at its place, or
    sweeping an edge, against the member's disc at that cell)."""

    agent: str
    index: int | None
    table: str
    span: Span = _span()


Expr = (
    Const | PlaceLit | At | RobotVar | AgentVar | AgentCell | SelfVar | SelfCell | ArgRef |
    Not | BoolOp | Compare | Arith | Neg | Floor | FloorStep | InRegion | Distance | Adjacent |
    Length | BodyClear
)

TRUE = Const(True, BOOL)


def conjoin(exprs: list[Expr]) -> Expr:
    """`e1 and e2 and ...` (left-nested, each `and` at its right operand's span); TRUE if none."""
    if not exprs:
        return TRUE
    out = exprs[0]
    for e in exprs[1:]:
        out = BoolOp("and", out, e, span=e.span)
    return out


# ---------------------------------------------------------------- declarations


@record
class Rect(Node):
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    def contains(self, x: float, y: float, eps: float = EPS) -> bool:
        return self.x0 - eps <= x <= self.x1 + eps and self.y0 - eps <= y <= self.y1 + eps


@record
class Region(Node):
    name: str
    rect: Rect
    cells: tuple[int, int] | None  # (columns, rows)
    span: Span = _span()

    def cell_centre(self, col: int, row: int) -> tuple[float, float]:
        assert self.cells is not None
        cols, rows = self.cells
        w = self.rect.width / cols
        h = self.rect.height / rows
        return (self.rect.x0 + (col + 0.5) * w, self.rect.y0 + (row + 0.5) * h)


@record
class Obstacle(Node):
    name: str
    rect: Rect
    height: float | None  # None: an infinitely tall 2-D obstacle
    span: Span = _span()


@record
class Workspace(Node):
    bounds: Rect
    regions: tuple[Region, ...]
    obstacles: tuple[Obstacle, ...]
    span: Span = _span()

    def region(self, name: str) -> Region:
        return next(r for r in self.regions if r.name == name)


Domain = BoolT | IntT | EnumT | StepT  # IntT with both bounds set


@record
class Var(Node):
    name: str
    domain: Domain
    init: bool | int | float | str
    span: Span = _span()

    def values(self) -> tuple[bool | int | float | str, ...]:
        """Every value of the domain in a fixed order (False before True)."""
        d = self.domain
        if isinstance(d, BoolT):
            return (False, True)
        if isinstance(d, EnumT):
            return d.values
        if isinstance(d, StepT):
            return d.values()
        assert d.lo is not None and d.hi is not None
        return tuple(range(d.lo, d.hi + 1))


@record
class ParamSpec(Node):
    """An action parameter: `to: place`, `m: Mode`, `k: 0..3`."""

    name: str
    type: PlaceT | EnumT | IntT
    span: Span = _span()


@record
class AtTarget(Node):
    """`at := p`: move along the roadmap edge to `p`."""

    span: Span = _span()


Target = AtTarget | RobotVar | AgentVar | SelfVar


@record
class Effect(Node):
    """`target := value` (`+=`/`-=` already normalised), reading the old state."""

    target: Target
    value: Expr
    span: Span = _span()


@record
class Action(Node):
    name: str
    params: tuple[ParamSpec, ...]
    pre: Expr  # TRUE when omitted; several `pre` clauses are conjoined
    effects: tuple[Effect, ...]
    span: Span = _span()


@record
class DiscBody(Node):
    radius: float
    span: Span = _span()


@record
class UrdfBody(Node):
    path: str  # absolute, resolved against the spec's directory
    span: Span = _span()


Body = DiscBody | UrdfBody


@record
class PrmRoadmap(Node):
    count: int
    seed: int
    connect: int  # default 8
    span: Span = _span()
    max_length: float | None = None  # `range R`: no edge longer than R metres (None: any)


@record
class GridRoadmap(Node):
    size: float
    connect: Literal[4, 8]  # default 8
    span: Span = _span()


@record
class NoRoadmap(Node):
    span: Span = _span()


Roadmap = PrmRoadmap | GridRoadmap | NoRoadmap


@record
class Place(Node):
    name: str
    x: float
    y: float
    facing: float | None  # degrees; None: any heading
    span: Span = _span()


@record
class Link(Node):
    a: str
    b: str
    span: Span = _span()


@record
class Robot(Node):
    name: str
    body: Body
    roadmap: Roadmap
    places: tuple[Place, ...]
    links: tuple[Link, ...]
    start: str
    vars: tuple[Var, ...]
    actions: tuple[Action, ...]
    span: Span = _span()
    start_span: Span = _span()

    def var(self, name: str) -> Var:
        return next(v for v in self.vars if v.name == name)

    def place(self, name: str) -> Place:
        return next(p for p in self.places if p.name == name)


@record
class Moves(Node):
    region: str
    step: int  # cells per round along each axis
    span: Span = _span()


@record
class StartIn(Node):
    region: str
    span: Span = _span()


@record
class StartAt(Node):
    col: int
    row: int
    span: Span = _span()


@record
class Agent(Node):
    name: str
    count: int | None  # members of an array; None for a lone agent
    body_radius: float | None
    moves: Moves | None
    start: StartIn | StartAt | None  # None with `moves`: any cell of the region
    vars: tuple[Var, ...]
    actions: tuple[Action, ...]
    span: Span = _span()

    @property
    def members(self) -> tuple[tuple[str, int | None], ...]:
        """(display name, index) of each member: ("chef[0]", 0) … or ("door", None)."""
        if self.count is None:
            return ((self.name, None),)
        return tuple((member_name(self.name, i), i) for i in range(self.count))

    def var(self, name: str) -> Var:
        return next(v for v in self.vars if v.name == name)


# ---------------------------------------------------------------- outlines


@record
class UnknownArg(Node):
    """`?x`: chosen by the policy on first use, then fixed."""

    name: str
    span: Span = _span()


@record
class OAction(Node):
    """An outline letter: action `name` with each argument a constant, an unknown, or
    None (any value); `args is None` when written without parentheses."""

    name: str
    args: tuple[Const | PlaceLit | UnknownArg | None, ...] | None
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
    body: Regex
    op: Literal["*", "+", "?"]
    span: Span = _span()


Regex = OAction | OSeq | OAlt | ORepeat


@record
class Outline(Node):
    name: str
    regex: Regex
    unknowns: tuple[tuple[str, ParamSpec], ...]  # each ?x with the type it takes
    span: Span = _span()


# ---------------------------------------------------------------- task


@record
class Goal(Node):
    name: str
    kind: Literal["eventually", "always eventually"]
    body: Expr
    span: Span = _span()


@record
class Require(Node):
    name: str
    body: Expr  # must hold in every state (`always`)
    span: Span = _span()


@record
class Assume(Node):
    name: str
    kind: Literal["initially", "always", "always eventually"]  # the last: fairness
    body: Expr
    span: Span = _span()


@record
class Spec(Node):
    name: str  # the spec file's stem
    source_path: str
    source_sha256: str
    params: tuple[tuple[str, int | float], ...]  # after -D overrides, in declaration order
    enums: tuple[EnumT, ...]
    workspace: Workspace
    robot: Robot
    agents: tuple[Agent, ...]
    outlines: tuple[Outline, ...]
    goals: tuple[Goal, ...]
    requires: tuple[Require, ...]
    assumes: tuple[Assume, ...]
    span: Span = _span()

    def agent(self, name: str) -> Agent:
        return next(a for a in self.agents if a.name == name)

    def param(self, name: str) -> int | float:
        return dict(self.params)[name]
