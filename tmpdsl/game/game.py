"""The lowered game G = (Σ, θ, Γe, Γr, δ, ϕ) of a spec: finite, structured, engine-neutral.

Made by `tmpdsl.game.lower.lower(spec, graph)`; read by both synthesis engines, the code
generator, `verify`, `simulate` and `export`. The reference meaning of every piece is
`tmpdsl.game.semantics` (a slow, obviously-correct interpreter); engines must agree with it.

A state Σ is a tuple of small ints, one per `Component`: the robot's place, its variables,
each agent member's cell column/row and variables, and the outline automaton's state.
`Component.labels[i]` is the spec-level value of index `i` (a place name, False/True, an
int, an enum value), so a state converts to the flat mapping of LANGUAGE.md.

Expressions are `tmpdsl.model.Expr` trees *grounded* for the game: action parameters are
substituted, agent templates instantiated (`SelfVar`/`SelfCell` replaced by
`AgentVar`/`AgentCell` with the member's index), so every reference names a component.
Geometric atoms (`Distance`, `InRegion`, `Adjacent`, `Length`) are interpreted through the
`Geometry` tables.
"""

from __future__ import annotations

import math
from dataclasses import field
from functools import cached_property
from typing import Any, Literal, Protocol, cast

import numpy as np

from tmpdsl import model
from tmpdsl.source import NO_SPAN, Span
from tmpdsl.tree import Record, record


class CellTable(Protocol):
    """A bool table over (place, col, row), indexed like a numpy array: the dense array or
    `tmpdsl.game.bodies.PlaceCellTable`."""

    @property
    def shape(self) -> tuple[int, ...]: ...

    def __getitem__(self, index: Any) -> Any: ...

Owner = Literal["robot", "agent", "outline"]
State = tuple[int, ...]


@record
class Component(Record):
    """One state variable: values are the indices 0..size-1."""

    name: str  # "at", "holding", "chef[0].col", "chef[0].row", "door.open", "outline"
    labels: tuple[object, ...]
    owner: Owner
    member: str | None = None  # the agent member owning it ("chef[0]"), for agent components

    @property
    def size(self) -> int:
        return len(self.labels)

    @cached_property
    def index_of(self) -> dict[object, int]:
        return {v: i for i, v in enumerate(self.labels)}


@record
class RobotMove(Record):
    """One grounded robot action instance, an element of Γr(s) where its guard holds."""

    action: str
    args: tuple[tuple[str, object], ...]  # (parameter, spec-level value)
    guard: model.Expr
    effects: tuple[tuple[int, model.Expr], ...]  # (component index, new spec-level value)
    target_place: int | None  # `at := p`: the node moved to (None: the robot stays)
    span: Span = field(default=NO_SPAN, compare=False)

    @property
    def label(self) -> str:
        if not self.args:
            return self.action
        return f"{self.action}({', '.join(str(v) for _, v in self.args)})"


@record
class AgentAction(Record):
    """One grounded action of one agent member."""

    action: str
    args: tuple[tuple[str, object], ...]
    guard: model.Expr
    effects: tuple[tuple[int, model.Expr], ...]

    @property
    def label(self) -> str:
        if not self.args:
            return self.action
        return f"{self.action}({', '.join(str(v) for _, v in self.args)})"


@record
class AgentMember(Record):
    """An environment player: moves on a region grid and/or picks one enabled action."""

    name: str  # "chef[0]" or "door"
    agent: str
    index: int | None
    col: int | None  # component indices of its cell (None if it does not move)
    row: int | None
    step: int  # cells per round along each axis
    region: str | None
    vars: tuple[int, ...]  # component indices of its variables
    actions: tuple[AgentAction, ...]


@record
class Outline(Record):
    """A deterministic automaton over robot moves: `delta[(q, move index)] = q'`.

    A move absent from `delta` at q is not allowed by the outline there. Every state
    kept can still reach a word of the outline's language (prefix closure)."""

    name: str
    component: int
    delta: dict[tuple[int, int], int]
    span: Span = field(default=NO_SPAN, compare=False)


@record
class Geometry(Record):
    """Positions the geometric atoms read: places (graph nodes) and agents' cells."""

    place_xy: tuple[tuple[float, float], ...]
    place_names: tuple[str, ...]
    adjacency: frozenset[tuple[int, int]]  # both directions
    edge_length: dict[tuple[int, int], float]  # both directions
    regions: dict[str, model.Rect]
    region_cells: dict[str, tuple[int, int]]  # region -> (columns, rows)
    member_region: dict[str, str]  # agent member -> region it moves in
    # Built-in body tests (`model.BodyClear`): name -> bool array (place, col, row), or a
    # `tmpdsl.game.bodies.PlaceCellTable` indexed alike, made by tmpdsl.game.bodies; True
    # where the robot's body is clear of the member's disc.
    cell_tables: dict[str, CellTable] = field(default_factory=dict, compare=False)

    def cell_xy(self, region: str, col: int, row: int) -> tuple[float, float]:
        rect = self.regions[region]
        cols, rows = self.region_cells[region]
        return (rect.x0 + (col + 0.5) * rect.width / cols, rect.y0 + (row + 0.5) * rect.height / rows)


@record
class Objective(Record):
    """What the robot must achieve. Every state satisfies the requirements, and either (a)
    every reach goal holds in some state and every recurrence goal in infinitely many, or
    (b) some fairness assumption holds in only finitely many states. Without recurrence
    goals and fairness the play ends in the first state where every reach goal has held.

    Reach goals are tracked as memory flags (one per goal, set in a state where its body
    holds); "every flag set" is monotone, so on infinite plays it is one more recurrence
    goal."""

    reach: tuple[model.Goal, ...]  # `goal N: eventually E`
    recurrence: tuple[model.Goal, ...]  # `goal N: always eventually E`
    fairness: tuple[model.Assume, ...]  # `assume N: always eventually E`

    @property
    def infinite(self) -> bool:
        """Plays go on forever (recurrence or fairness); else they end once every reach
        goal has held."""
        return bool(self.recurrence or self.fairness)

    @property
    def is_gr1(self) -> bool:
        return len(self.reach) != 1 or self.infinite

    @property
    def flag_count(self) -> int:
        return len(self.reach)


@record
class Game(Record):
    spec_name: str
    components: tuple[Component, ...]
    robot_moves: tuple[RobotMove, ...]
    members: tuple[AgentMember, ...]
    outline: Outline | None
    init_robot: tuple[tuple[int, int], ...]  # (component, index) fixed in every initial state
    init_members: tuple[tuple[int, tuple[int, ...]], ...]  # (component, allowed indices)
    initially: model.Expr  # conjunction of `assume initially` bodies
    env_invariant: model.Expr  # conjunction of `assume always` bodies (env moves keep it)
    safety: model.Expr  # conjunction of `require` bodies
    goal: model.Expr  # the `eventually` body (GR(1) games: the conjunction of the reach goals)
    goal_name: str
    geometry: Geometry
    requires: tuple[model.Require, ...] = ()
    assumes: tuple[model.Assume, ...] = ()
    goal_span: Span = field(default=NO_SPAN, compare=False)
    # The whole objective (LANGUAGE.md "Several goals, recurrence and fairness"): every goal
    # in spec order and the `assume always eventually` fairness assumptions. A game with one
    # `eventually` goal and no fairness is the reach game of `goal` (`is_gr1` False); others
    # are read through `objective()` and only by engines that decide GR(1).
    goals: tuple[model.Goal, ...] = ()
    fairness: tuple[model.Assume, ...] = ()

    @property
    def is_gr1(self) -> bool:
        """Several goals, a recurrence goal or a fairness assumption."""
        return self.objective().is_gr1

    def objective(self) -> Objective:
        goals = self.goals or (model.Goal(self.goal_name, "eventually", self.goal, self.goal_span),)
        return Objective(tuple(g for g in goals if g.kind == "eventually"),
                         tuple(g for g in goals if g.kind == "always eventually"),
                         self.fairness)

    @cached_property
    def component_index(self) -> dict[str, int]:
        return {c.name: i for i, c in enumerate(self.components)}

    @property
    def at(self) -> int:
        return self.component_index["at"]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(c.size for c in self.components)

    @property
    def state_count(self) -> int:
        return math.prod(self.shape)

    def state_mapping(self, state: State) -> dict[str, object]:
        """The flat spec-level mapping of LANGUAGE.md: "at", robot vars, "chef[0]": (col, row),
        "door.open", and "outline" when there is one."""
        out: dict[str, object] = {}
        for comp, value in zip(self.components, state):
            out[comp.name] = comp.labels[value]
        for m in self.members:
            if m.col is not None and m.row is not None:
                out[m.name] = (out.pop(self.components[m.col].name), out.pop(self.components[m.row].name))
        return out

    def state_from_mapping(self, mapping: dict[str, object]) -> State:
        """Inverse of `state_mapping`; raises KeyError/ValueError on a bad mapping."""
        flat = dict(mapping)
        for m in self.members:
            if m.col is not None and m.row is not None:
                col, row = cast("tuple[object, object]", flat.pop(m.name))  # a member's cell
                flat[self.components[m.col].name] = col
                flat[self.components[m.row].name] = row
        values = []
        for comp in self.components:
            if comp.name not in flat:
                if comp.owner == "outline":
                    values.append(0)
                    continue
                raise KeyError(comp.name)
            label = flat[comp.name]
            if label not in comp.index_of:
                raise ValueError(f"{comp.name} = {label!r} is outside its domain")
            values.append(comp.index_of[label])
        return tuple(values)
