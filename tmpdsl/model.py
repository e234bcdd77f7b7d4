"""The checked model: what `tmpdsl.check.check` makes of an AST, and what every later stage reads.

Everything here is resolved and evaluated: parameters are folded to numbers, names point at
their declarations by kind (robot var, agent var, place, region, action argument), agent
arrays written without an index are expanded into one conjunct per member, `x += e` is
normalised to `x := x + e`, and reals assigned to integers are wrapped in `Floor`. Each node
keeps the Span of the text it came from, so a late verdict still points at the spec line.

Agents are *templates*: inside an agent's own actions, `SelfVar`/`SelfCell` refer to the
member performing the action; elsewhere `AgentVar`/`AgentCell` name a member by index
(`index is None` for a lone agent).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from tmpdsl.source import NO_SPAN, Span


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, repr=False)  # type: ignore[return-value]


def member_name(agent: str, index: int | None) -> str:
    """The display name of an agent member: `chef[0]`, or `door` for a lone agent."""
    return agent if index is None else f"{agent}[{index}]"


# ---------------------------------------------------------------- types and domains


@dataclass(frozen=True, slots=True)
class BoolT:
    pass


@dataclass(frozen=True, slots=True)
class IntT:
    """An integer; `lo`/`hi` bound a variable's range (None in intermediate arithmetic)."""

    lo: int | None = None
    hi: int | None = None


@dataclass(frozen=True, slots=True)
class RealT:
    pass


@dataclass(frozen=True, slots=True)
class EnumT:
    name: str | None  # None for an anonymous `{a, b}`
    values: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class PlaceT:
    pass


Type = BoolT | IntT | RealT | EnumT | PlaceT
BOOL = BoolT()
INT = IntT()
REAL = RealT()
PLACE = PlaceT()


# ---------------------------------------------------------------- expressions


@dataclass(frozen=True, slots=True)
class Const:
    """A literal or folded parameter: bool, int, float, or an enum value (str)."""

    value: bool | int | float | str
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class PlaceLit:
    name: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class At:
    """The robot's current place."""

    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RobotVar:
    name: str
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class AgentVar:
    agent: str
    index: int | None
    name: str
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class AgentCell:
    """`chef[0].col` / `.row`: the member's cell coordinate in its region's grid."""

    agent: str
    index: int | None
    axis: Literal["col", "row"]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class SelfVar:
    """Inside an agent's action: a variable of the member performing it."""

    name: str
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class SelfCell:
    axis: Literal["col", "row"]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ArgRef:
    """An action's parameter inside its pre/eff."""

    name: str
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Not:
    operand: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class BoolOp:
    op: Literal["and", "or", "implies"]
    left: Expr
    right: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Compare:
    op: Literal["==", "!=", "<", "<=", ">", ">="]
    left: Expr
    right: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Arith:
    """`+ - *` and `/` by a nonzero constant; `type` is IntT() or RealT()."""

    op: Literal["+", "-", "*", "/"]
    left: Expr
    right: Expr
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Neg:
    operand: Expr
    type: Type
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Floor:
    """A real assigned to an integer variable is rounded down (LANGUAGE.md: a cost is never
    free): `floor(v + EPS)`, so a value a rounding error below an integer still counts as it."""

    operand: Expr
    span: Span = _span()


# Positions that `distance` and `in` take.
@dataclass(frozen=True, slots=True)
class RobotPos:
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class AgentPos:
    agent: str
    index: int | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class SelfPos:
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class PlacePos:
    """A place given by a place expression (a literal, an action argument, or `at`)."""

    place: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RegionArea:
    """A region: `distance` measures to its nearest point."""

    name: str
    span: Span = _span()


Position = RobotPos | AgentPos | SelfPos | PlacePos | RegionArea


@dataclass(frozen=True, slots=True)
class InRegion:
    subject: Position
    region: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Distance:
    a: Position
    b: Position
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Adjacent:
    """A roadmap edge joins `at` and `place`."""

    place: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Length:
    """The length of the roadmap edge from `at` to `place`."""

    place: Expr
    span: Span = _span()


Expr = (
    Const | PlaceLit | At | RobotVar | AgentVar | AgentCell | SelfVar | SelfCell | ArgRef |
    Not | BoolOp | Compare | Arith | Neg | Floor | InRegion | Distance | Adjacent | Length
)

TRUE = Const(True, BOOL)


# ---------------------------------------------------------------- declarations


@dataclass(frozen=True, slots=True)
class Rect:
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

    def contains(self, x: float, y: float, eps: float = 1e-9) -> bool:
        return self.x0 - eps <= x <= self.x1 + eps and self.y0 - eps <= y <= self.y1 + eps


@dataclass(frozen=True, slots=True)
class Region:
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


@dataclass(frozen=True, slots=True)
class Obstacle:
    name: str
    rect: Rect
    height: float | None  # None: an infinitely tall 2-D obstacle
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Workspace:
    bounds: Rect
    regions: tuple[Region, ...]
    obstacles: tuple[Obstacle, ...]
    span: Span = _span()

    def region(self, name: str) -> Region:
        return next(r for r in self.regions if r.name == name)


Domain = BoolT | IntT | EnumT  # IntT with both bounds set


@dataclass(frozen=True, slots=True)
class Var:
    name: str
    domain: Domain
    init: bool | int | str
    span: Span = _span()

    def values(self) -> tuple[bool | int | str, ...]:
        """Every value of the domain in a fixed order (False before True)."""
        d = self.domain
        if isinstance(d, BoolT):
            return (False, True)
        if isinstance(d, EnumT):
            return d.values
        assert d.lo is not None and d.hi is not None
        return tuple(range(d.lo, d.hi + 1))


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """An action parameter: `to: place`, `m: Mode`, `k: 0..3`."""

    name: str
    type: PlaceT | EnumT | IntT
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class AtTarget:
    """`at := p`: move along the roadmap edge to `p`."""

    span: Span = _span()


Target = AtTarget | RobotVar | AgentVar | SelfVar


@dataclass(frozen=True, slots=True)
class Effect:
    """`target := value` (`+=`/`-=` already normalised), reading the old state."""

    target: Target
    value: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Action:
    name: str
    params: tuple[ParamSpec, ...]
    pre: Expr  # TRUE when omitted; several `pre` clauses are conjoined
    effects: tuple[Effect, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class DiscBody:
    radius: float
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class UrdfBody:
    path: str  # absolute, resolved against the spec's directory
    span: Span = _span()


Body = DiscBody | UrdfBody


@dataclass(frozen=True, slots=True)
class PrmRoadmap:
    count: int
    seed: int
    connect: int  # default 8
    span: Span = _span()
    max_length: float | None = None  # `range R`: no edge longer than R metres (None: any)


@dataclass(frozen=True, slots=True)
class GridRoadmap:
    size: float
    connect: Literal[4, 8]  # default 8
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class NoRoadmap:
    span: Span = _span()


Roadmap = PrmRoadmap | GridRoadmap | NoRoadmap


@dataclass(frozen=True, slots=True)
class Place:
    name: str
    x: float
    y: float
    facing: float | None  # degrees; None: any heading
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Link:
    a: str
    b: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Robot:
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


@dataclass(frozen=True, slots=True)
class Moves:
    region: str
    step: int  # cells per round along each axis
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class StartIn:
    region: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class StartAt:
    col: int
    row: int
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Agent:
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


@dataclass(frozen=True, slots=True)
class UnknownArg:
    """`?x`: chosen by the policy on first use, then fixed."""

    name: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class OAction:
    """An outline letter: action `name` with each argument a constant, an unknown, or
    None (any value); `args is None` when written without parentheses."""

    name: str
    args: tuple[Const | PlaceLit | UnknownArg | None, ...] | None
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
    body: Regex
    op: Literal["*", "+", "?"]
    span: Span = _span()


Regex = OAction | OSeq | OAlt | ORepeat


@dataclass(frozen=True, slots=True)
class Outline:
    name: str
    regex: Regex
    unknowns: tuple[tuple[str, ParamSpec], ...]  # each ?x with the type it takes
    span: Span = _span()


# ---------------------------------------------------------------- task


@dataclass(frozen=True, slots=True)
class Goal:
    name: str
    kind: Literal["eventually", "always eventually"]
    body: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Require:
    name: str
    body: Expr  # must hold in every state (`always`)
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Assume:
    name: str
    kind: Literal["initially", "always"]
    body: Expr
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Spec:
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
