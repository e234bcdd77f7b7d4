"""Lower a checked model and its placement graph to a `Game` (model.Spec, PlacementGraph -> Game).

Grounds every robot and agent action over its parameters' finite domains, instantiates agent
templates per member, compiles the outline into a deterministic automaton over robot moves,
and conjoins requirements and assumptions. Several goals, recurrence goals and fairness
assumptions are lowered into `Game.goals`/`Game.fairness` (a GR(1) objective); what the
compile pipeline cannot take yet the checker refuses (check/restrictions.py).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Iterator

from tmpdsl import errors, limits, model
from tmpdsl.exhaustive import assert_never
from tmpdsl.game.bodies import add_agent_bodies
from tmpdsl.game.game import (
    AgentAction,
    AgentMember,
    Component,
    Game,
    Geometry,
    Outline,
    RobotMove,
)
from tmpdsl.game.outline import compile_outline
from tmpdsl.model import conjoin
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.source import NO_SPAN, CompileError, Diagnostic, Span
from tmpdsl.tree import Node, rebuild


LOWERING = "lowering the spec to a game"  # the stage, in limit messages (tmpdsl.limits)


def _error(code: str, message: str, span: Span) -> CompileError:
    return CompileError([Diagnostic("error", code, message, span)])


# ---------------------------------------------------------------- substitution


def substitute(expr: model.Expr, rewrite: Callable[[Node], Node | None]) -> model.Expr:
    """Rebuild `expr` bottom-up, replacing any node (expression or position) for which
    `rewrite` returns a value."""
    return rebuild(expr, rewrite)


def _bind_args(expr: model.Expr, binding: dict[str, object]) -> model.Expr:
    def rewrite(node: Node) -> Node | None:
        if isinstance(node, model.ArgRef) and node.name in binding:
            value = binding[node.name]
            if isinstance(node.type, model.PlaceT):
                return model.PlaceLit(str(value), span=node.span)
            return model.Const(value, node.type, span=node.span)  # type: ignore[arg-type]
        return None

    return substitute(expr, rewrite)


def _instantiate_self(expr: model.Expr, agent: str, index: int | None) -> model.Expr:
    def rewrite(node: Node) -> Node | None:
        if isinstance(node, model.SelfVar):
            return model.AgentVar(agent, index, node.name, node.type, span=node.span)
        if isinstance(node, model.SelfCell):
            return model.AgentCell(agent, index, node.axis, span=node.span)
        if isinstance(node, model.SelfPos):
            return model.AgentPos(agent, index, span=node.span)
        return None

    return substitute(expr, rewrite)


def _param_values(param: model.ParamSpec, place_names: tuple[str, ...]) -> tuple[object, ...]:
    t = param.type
    if isinstance(t, model.PlaceT):
        return place_names
    if isinstance(t, model.EnumT):
        return t.values
    assert t.lo is not None and t.hi is not None
    return tuple(range(t.lo, t.hi + 1))


def _groundings(action: model.Action, place_names: tuple[str, ...]
                ) -> Iterator[tuple[tuple[str, object], ...]]:
    domains = [_param_values(p, place_names) for p in action.params]
    for values in itertools.product(*domains):
        yield tuple((p.name, v) for p, v in zip(action.params, values))


# ---------------------------------------------------------------- the lowering


@dataclasses.dataclass(frozen=True, slots=True)
class _MemberLayout:
    """Where one agent member's state lives among the game's components."""

    agent: model.Agent
    member: str
    index: int | None
    col: int | None
    row: int | None
    var_comps: tuple[int, ...]


@dataclasses.dataclass(frozen=True, slots=True)
class _StateLayout:
    """The game's state components, in the order the state vector stores them."""

    components: tuple[Component, ...]
    members: tuple[_MemberLayout, ...]
    member_region: dict[str, str]


def lower(spec: model.Spec, graph: PlacementGraph) -> Game:
    place_names = tuple(n.name for n in graph.nodes)
    layout = lay_out_state(spec, place_names)
    components = list(layout.components)
    comp_index = {c.name: i for i, c in enumerate(components)}
    robot_moves = ground_robot_moves(spec, place_names, comp_index)
    members = ground_agent_members(layout, place_names, comp_index)
    outline = lower_outline(spec, robot_moves, components)
    goal = the_goal(spec)
    game = Game(
        spec_name=spec.name,
        components=tuple(components),
        robot_moves=tuple(robot_moves),
        members=tuple(members),
        outline=outline,
        init_robot=initial_robot(spec, place_names, components, comp_index, outline),
        init_members=initial_members(spec, layout, components),
        initially=conjoin([a.body for a in spec.assumes if a.kind == "initially"]),
        env_invariant=conjoin([a.body for a in spec.assumes if a.kind == "always"]),
        safety=conjoin([r.body for r in spec.requires]),
        goal=goal.body,
        goal_name=goal.name,
        geometry=geometry_of(spec, graph, place_names, layout.member_region),
        requires=spec.requires,
        assumes=spec.assumes,
        goal_span=goal.span,
        # Single-goal games keep today's Game (equal, hashed and emitted as before).
        goals=spec.goals if _is_gr1(spec) else (),
        fairness=tuple(a for a in spec.assumes if a.kind == "always eventually"),
    )
    _check_positions(game)
    return add_agent_bodies(game, spec, graph)


def lay_out_state(spec: model.Spec, place_names: tuple[str, ...]) -> _StateLayout:
    """The robot's place and variables, then per agent member its cell and variables."""
    components: list[Component] = [Component("at", place_names, "robot")]
    for v in spec.robot.vars:
        components.append(Component(v.name, v.values(), "robot"))

    member_region: dict[str, str] = {}
    members_layout: list[_MemberLayout] = []
    for agent in spec.agents:
        for member, index in agent.members:
            col = row = None
            if agent.moves is not None:
                region = spec.workspace.region(agent.moves.region)
                assert region.cells is not None
                cols, rows = region.cells
                col = len(components)
                components.append(Component(f"{member}.col", tuple(range(cols)), "agent", member))
                row = len(components)
                components.append(Component(f"{member}.row", tuple(range(rows)), "agent", member))
                member_region[member] = region.name
            var_comps = []
            for v in agent.vars:
                var_comps.append(len(components))
                components.append(Component(f"{member}.{v.name}", v.values(), "agent", member))
            members_layout.append(_MemberLayout(agent, member, index, col, row, tuple(var_comps)))
    return _StateLayout(tuple(components), tuple(members_layout), member_region)


def _target_component(target: model.Target, member: str | None, comp_index: dict[str, int]) -> int:
    match target:
        case model.AtTarget():
            return comp_index["at"]
        case model.RobotVar():
            return comp_index[target.name]
        case model.AgentVar():
            return comp_index[f"{model.member_name(target.agent, target.index)}.{target.name}"]
        case model.SelfVar():
            assert member is not None
            return comp_index[f"{member}.{target.name}"]
        case _:
            assert_never(target)


def ground_robot_moves(spec: model.Spec, place_names: tuple[str, ...],
                       comp_index: dict[str, int]) -> list[RobotMove]:
    """One RobotMove per robot action and grounding of its parameters."""
    robot_moves: list[RobotMove] = []
    for action in spec.robot.actions:
        for binding in _groundings(action, place_names):
            limits.checkpoint(LOWERING)  # a parameter of 0..10^7 is 10^7 groundings
            b = dict(binding)
            guard = _bind_args(action.pre, b)
            effects = []
            target_place = None
            for eff in action.effects:
                value = _bind_args(eff.value, b)
                comp = _target_component(eff.target, None, comp_index)
                if isinstance(eff.target, model.AtTarget):
                    if isinstance(value, model.PlaceLit):
                        target_place = place_names.index(value.name)
                    elif not isinstance(value, model.At):
                        raise _error(errors.TYPE_MISMATCH,
                                     "`at :=` takes a place name or a place parameter", eff.span)
                effects.append((comp, value))
            robot_moves.append(RobotMove(action.name, binding, guard, tuple(effects),
                                         target_place, span=action.span))
    return robot_moves


def ground_agent_members(layout: _StateLayout, place_names: tuple[str, ...],
                         comp_index: dict[str, int]) -> list[AgentMember]:
    """Each agent template instantiated per member, its actions grounded."""
    members: list[AgentMember] = []
    for m in layout.members:
        agent = m.agent
        actions = []
        for action in agent.actions:
            for binding in _groundings(action, place_names):
                limits.checkpoint(LOWERING)
                b = dict(binding)
                guard = _instantiate_self(_bind_args(action.pre, b), agent.name, m.index)
                effects = tuple(
                    (_target_component(e.target, m.member, comp_index),
                     _instantiate_self(_bind_args(e.value, b), agent.name, m.index))
                    for e in action.effects
                )
                actions.append(AgentAction(action.name, binding, guard, effects))
        members.append(AgentMember(
            name=m.member, agent=agent.name, index=m.index, col=m.col, row=m.row,
            step=agent.moves.step if agent.moves else 0,
            region=agent.moves.region if agent.moves else None,
            vars=m.var_comps, actions=tuple(actions),
        ))
    return members


def lower_outline(spec: model.Spec, robot_moves: list[RobotMove],
                  components: list[Component]) -> Outline | None:
    """The outline's automaton over robot moves; its state becomes one more component."""
    assert len(spec.outlines) <= 1, "check/restrictions.py refuses a second outline"
    if not spec.outlines:
        return None
    decl = spec.outlines[0]
    delta, count = compile_outline(decl, robot_moves)
    comp = len(components)
    components.append(Component("outline", tuple(range(count)), "outline"))
    return Outline(decl.name, comp, delta, span=decl.span)


def the_goal(spec: model.Spec) -> model.Goal:
    """The game's `goal`: the spec's one reachability goal, or for a GR(1) objective the
    conjunction of its reach goals (named after the first goal; engines that decide GR(1)
    read `Game.objective()` instead)."""
    # check/names.py refuses a spec without a goal, so `tmpc check` agrees with the compile.
    assert spec.goals, "the checker refuses a spec without a goal"
    first = spec.goals[0]
    if not _is_gr1(spec):
        return first
    reach = [g.body for g in spec.goals if g.kind == "eventually"]
    return model.Goal(first.name, "eventually", conjoin(reach), first.span)


def _is_gr1(spec: model.Spec) -> bool:
    return (len(spec.goals) != 1 or spec.goals[0].kind != "eventually"
            or any(a.kind == "always eventually" for a in spec.assumes))


def initial_robot(spec: model.Spec, place_names: tuple[str, ...], components: list[Component],
                  comp_index: dict[str, int], outline: Outline | None) -> tuple[tuple[int, int], ...]:
    """(component, value index) of the robot's start: its place, variables, outline state."""
    init_robot = [(0, place_names.index(spec.robot.start))]
    for v in spec.robot.vars:
        comp = comp_index[v.name]
        init_robot.append((comp, components[comp].index_of[v.init]))
    if outline is not None:
        init_robot.append((outline.component, 0))
    return tuple(init_robot)


def initial_members(spec: model.Spec, layout: _StateLayout,
                    components: list[Component]) -> tuple[tuple[int, tuple[int, ...]], ...]:
    """(component, allowed value indices) of every member's start: cells, then variables."""
    init_members: list[tuple[int, tuple[int, ...]]] = []
    for m in layout.members:
        agent, col, row = m.agent, m.col, m.row
        if col is not None and row is not None:
            assert agent.moves is not None
            region = spec.workspace.region(agent.moves.region)
            assert region.cells is not None
            cols, rows = region.cells
            start = agent.start
            if isinstance(start, model.StartAt):
                init_members.append((col, (start.col,)))
                init_members.append((row, (start.row,)))
            elif isinstance(start, model.StartIn) and start.region != region.name:
                inner = spec.workspace.region(start.region).rect
                ok_cols = tuple(c for c in range(cols)
                                if inner.contains(region.cell_centre(c, 0)[0], inner.y0))
                ok_rows = tuple(r for r in range(rows)
                                if inner.contains(inner.x0, region.cell_centre(0, r)[1]))
                init_members.append((col, ok_cols))
                init_members.append((row, ok_rows))
            else:
                init_members.append((col, tuple(range(cols))))
                init_members.append((row, tuple(range(rows))))
        for v, comp in zip(agent.vars, m.var_comps):
            init_members.append((comp, (components[comp].index_of[v.init],)))
    return tuple(init_members)


def geometry_of(spec: model.Spec, graph: PlacementGraph, place_names: tuple[str, ...],
                member_region: dict[str, str]) -> Geometry:
    """What `distance`, `in`, `adjacent` and `length` read: poses, edges, regions."""
    adjacency = set()
    lengths: dict[tuple[int, int], float] = {}
    for e in graph.edges:
        adjacency.add((e.a, e.b))
        adjacency.add((e.b, e.a))
        lengths[(e.a, e.b)] = lengths[(e.b, e.a)] = e.length
    return Geometry(
        place_xy=tuple((n.pose[0], n.pose[1]) for n in graph.nodes),
        place_names=place_names,
        adjacency=frozenset(adjacency),
        edge_length=lengths,
        regions={r.name: r.rect for r in spec.workspace.regions},
        region_cells={r.name: r.cells for r in spec.workspace.regions if r.cells is not None},
        member_region=member_region,
    )


def _check_positions(game: Game) -> None:
    """Every agent position used in an expression must belong to a member that moves."""
    problems: list[Diagnostic] = []

    def visit(expr: model.Expr) -> None:
        for node in expr.walk():
            if isinstance(node, model.AgentPos):
                name = model.member_name(node.agent, node.index)
                if name not in game.geometry.member_region:
                    problems.append(Diagnostic(
                        "error", errors.WRONG_KIND,
                        f"{name} has no position: give agent '{node.agent}' a `moves in REGION`",
                        node.span))

    for expr in (game.initially, game.env_invariant, game.safety, game.goal,
                 *(g.body for g in game.goals), *(a.body for a in game.fairness)):
        visit(expr)
    for m in game.robot_moves:
        visit(m.guard)
        for _, e in m.effects:
            visit(e)
    if problems:
        unique = list(dict.fromkeys(problems))
        raise CompileError(unique)


__all__ = ["NO_SPAN", "conjoin", "lower", "substitute"]
