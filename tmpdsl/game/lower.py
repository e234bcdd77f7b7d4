"""Lower a checked model and its placement graph to a `Game` (model.Spec, PlacementGraph -> Game).

Grounds every robot and agent action over its parameters' finite domains, instantiates agent
templates per member, compiles the outline into a deterministic automaton over robot moves,
and conjoins requirements and assumptions. Raises CompileError with spec-positioned
diagnostics for what the game cannot express (several goals, recurrence goals, an agent
without a position used in `distance`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable

from tmpdsl import errors, model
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
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.source import NO_SPAN, CompileError, Diagnostic, Span


def _error(code: str, message: str, span: Span) -> CompileError:
    return CompileError([Diagnostic("error", code, message, span)])


def conjoin(exprs: list[model.Expr]) -> model.Expr:
    if not exprs:
        return model.TRUE
    out = exprs[0]
    for e in exprs[1:]:
        out = model.BoolOp("and", out, e, span=e.span)
    return out


# ---------------------------------------------------------------- substitution


def substitute(expr: model.Expr, rewrite: Callable[[object], object | None]) -> model.Expr:
    """Rebuild `expr` bottom-up, replacing any node (expression or position) for which
    `rewrite` returns a value."""

    def go(node: object) -> object:
        replaced = rewrite(node)
        if replaced is not None:
            return replaced
        if not dataclasses.is_dataclass(node) or isinstance(node, type):
            return node
        changes = {}
        for f in dataclasses.fields(node):
            if f.name in ("span", "type"):
                continue
            value = getattr(node, f.name)
            if dataclasses.is_dataclass(value) and not isinstance(value, type):
                new = go(value)
                if new is not value:
                    changes[f.name] = new
        return dataclasses.replace(node, **changes) if changes else node  # type: ignore[type-var]

    return go(expr)  # type: ignore[return-value]


def _bind_args(expr: model.Expr, binding: dict[str, object]) -> model.Expr:
    def rewrite(node: object) -> object | None:
        if isinstance(node, model.ArgRef) and node.name in binding:
            value = binding[node.name]
            if isinstance(node.type, model.PlaceT):
                return model.PlaceLit(str(value), span=node.span)
            return model.Const(value, node.type, span=node.span)  # type: ignore[arg-type]
        return None

    return substitute(expr, rewrite)


def _instantiate_self(expr: model.Expr, agent: str, index: int | None) -> model.Expr:
    def rewrite(node: object) -> object | None:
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


def _groundings(action: model.Action, place_names: tuple[str, ...]):
    domains = [_param_values(p, place_names) for p in action.params]
    for values in itertools.product(*domains):
        yield tuple((p.name, v) for p, v in zip(action.params, values))


# ---------------------------------------------------------------- the lowering


def lower(spec: model.Spec, graph: PlacementGraph) -> Game:
    place_names = tuple(n.name for n in graph.nodes)
    components: list[Component] = [Component("at", place_names, "robot")]
    for v in spec.robot.vars:
        components.append(Component(v.name, v.values(), "robot"))

    member_region: dict[str, str] = {}
    members_layout: list[tuple[model.Agent, str, int | None, int | None, int | None, list[int]]] = []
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
            members_layout.append((agent, member, index, col, row, var_comps))

    comp_index = {c.name: i for i, c in enumerate(components)}

    def target_component(target: model.Target, member: str | None) -> int:
        if isinstance(target, model.AtTarget):
            return comp_index["at"]
        if isinstance(target, model.RobotVar):
            return comp_index[target.name]
        if isinstance(target, model.AgentVar):
            name = target.agent if target.index is None else f"{target.agent}[{target.index}]"
            return comp_index[f"{name}.{target.name}"]
        assert isinstance(target, model.SelfVar) and member is not None
        return comp_index[f"{member}.{target.name}"]

    # Robot moves.
    robot_moves: list[RobotMove] = []
    for action in spec.robot.actions:
        for binding in _groundings(action, place_names):
            b = dict(binding)
            guard = _bind_args(action.pre, b)
            effects = []
            target_place = None
            for eff in action.effects:
                value = _bind_args(eff.value, b)
                comp = target_component(eff.target, None)
                if isinstance(eff.target, model.AtTarget):
                    if isinstance(value, model.PlaceLit):
                        target_place = place_names.index(value.name)
                    elif not isinstance(value, model.At):
                        raise _error(errors.TYPE_MISMATCH,
                                     "`at :=` takes a place name or a place parameter", eff.span)
                effects.append((comp, value))
            robot_moves.append(RobotMove(action.name, binding, guard, tuple(effects),
                                         target_place, span=action.span))

    # Agent members.
    members: list[AgentMember] = []
    for agent, member, index, col, row, var_comps in members_layout:
        actions = []
        for action in agent.actions:
            for binding in _groundings(action, place_names):
                b = dict(binding)
                guard = _instantiate_self(_bind_args(action.pre, b), agent.name, index)
                effects = tuple(
                    (target_component(e.target, member),
                     _instantiate_self(_bind_args(e.value, b), agent.name, index))
                    for e in action.effects
                )
                actions.append(AgentAction(action.name, binding, guard, effects))
        members.append(AgentMember(
            name=member, agent=agent.name, index=index, col=col, row=row,
            step=agent.moves.step if agent.moves else 0,
            region=agent.moves.region if agent.moves else None,
            vars=tuple(var_comps), actions=tuple(actions),
        ))

    # Outline.
    outline = None
    if len(spec.outlines) > 1:
        raise _error(errors.OUTLINE_ERROR,
                     "only one outline per spec is supported; combine them into one",
                     spec.outlines[1].span)
    if spec.outlines:
        decl = spec.outlines[0]
        delta, count = compile_outline(decl, robot_moves)
        comp = len(components)
        components.append(Component("outline", tuple(range(count)), "outline"))
        outline = Outline(decl.name, comp, delta, span=decl.span)

    # Goal.
    if not spec.goals:
        raise _error(errors.MISSING_MEMBER, "the spec has no goal (`goal NAME: eventually E`)",
                     spec.span)
    if len(spec.goals) > 1:
        raise _error(errors.UNSUPPORTED,
                     "several goals are not supported yet: conjoin them, or order them with "
                     "robot variables", spec.goals[1].span)
    goal = spec.goals[0]
    if goal.kind != "eventually":
        raise _error(errors.UNSUPPORTED, "`always eventually` (recurrence) goals are not supported yet",
                     goal.span)

    # Initial states.
    init_robot = [(0, place_names.index(spec.robot.start))]
    for v in spec.robot.vars:
        comp = comp_index[v.name]
        init_robot.append((comp, components[comp].index_of[v.init]))
    if outline is not None:
        init_robot.append((outline.component, 0))
    init_members: list[tuple[int, tuple[int, ...]]] = []
    for agent, member, index, col, row, var_comps in members_layout:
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
        for v, comp in zip(agent.vars, var_comps):
            init_members.append((comp, (components[comp].index_of[v.init],)))

    adjacency = set()
    lengths: dict[tuple[int, int], float] = {}
    for e in graph.edges:
        adjacency.add((e.a, e.b))
        adjacency.add((e.b, e.a))
        lengths[(e.a, e.b)] = lengths[(e.b, e.a)] = e.length
    geometry = Geometry(
        place_xy=tuple((n.pose[0], n.pose[1]) for n in graph.nodes),
        place_names=place_names,
        adjacency=frozenset(adjacency),
        edge_length=lengths,
        regions={r.name: r.rect for r in spec.workspace.regions},
        region_cells={r.name: r.cells for r in spec.workspace.regions if r.cells is not None},
        member_region=member_region,
    )

    game = Game(
        spec_name=spec.name,
        components=tuple(components),
        robot_moves=tuple(robot_moves),
        members=tuple(members),
        outline=outline,
        init_robot=tuple(init_robot),
        init_members=tuple(init_members),
        initially=conjoin([a.body for a in spec.assumes if a.kind == "initially"]),
        env_invariant=conjoin([a.body for a in spec.assumes if a.kind == "always"]),
        safety=conjoin([r.body for r in spec.requires]),
        goal=goal.body,
        goal_name=goal.name,
        geometry=geometry,
        requires=spec.requires,
        assumes=spec.assumes,
        goal_span=goal.span,
    )
    _check_positions(game)
    return game


def _check_positions(game: Game) -> None:
    """Every agent position used in an expression must belong to a member that moves."""
    problems: list[Diagnostic] = []

    def visit(node: object) -> None:
        if isinstance(node, model.AgentPos):
            name = node.agent if node.index is None else f"{node.agent}[{node.index}]"
            if name not in game.geometry.member_region:
                problems.append(Diagnostic(
                    "error", errors.WRONG_KIND,
                    f"{name} has no position: give agent '{node.agent}' a `moves in REGION`",
                    node.span))
        if dataclasses.is_dataclass(node) and not isinstance(node, type):
            for f in dataclasses.fields(node):
                if f.name not in ("span", "type"):
                    visit(getattr(node, f.name))

    for expr in (game.initially, game.env_invariant, game.safety, game.goal):
        visit(expr)
    for m in game.robot_moves:
        visit(m.guard)
        for _, e in m.effects:
            visit(e)
    if problems:
        unique = list(dict.fromkeys(problems))
        raise CompileError(unique)


__all__ = ["NO_SPAN", "conjoin", "lower", "substitute"]
