"""Policy + game + placement graph + spec -> the controller's view model: everything the
module contains, decided and sorted, for `codegen/controller.py.j2` to format."""

from __future__ import annotations

from collections.abc import Sequence

from tmpdsl import __version__, model
from tmpdsl.emit.expressions import ExprCompiler, Lines, expr_text
from tmpdsl.emit.filters import Code, mangle
from tmpdsl.emit.geometry import LITERAL_EDGES, encode_edges
from tmpdsl.emit.policy import READABLE_TREE_SIZE, TreeView, tree_view
from tmpdsl.emit.tables import CellRuns, chunk
from tmpdsl.game.game import Game
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.synth import policy as pol
from tmpdsl.tree import Record, record


@record
class ComponentView(Record):
    index: int
    name: str
    const: str  # the module's index constant, e.g. I_ENERGY
    kind: str  # "place" | "bool" | "range" | "labels"
    domain: object  # the domain as a literal (Code for ranges and places)
    owner: str


@record
class MoveView(Record):
    index: int
    label: str
    action: str
    args: tuple[tuple[str, object], ...]
    target: int  # place index moved to, -1 when the robot stays
    effect_lines: tuple[str, ...]  # statements writing the robot half into `n`


@record
class PredicateView(Record):
    """A spec condition the controller checks at run time, as a function over `s`."""

    name: str  # the spec's name for it (an assumption), or a description
    function: str  # the generated function's (mangled) name
    lines: tuple[str, ...]  # statements assigning `holds`


@record
class AgentActionView(Record):
    label: str
    guard_lines: tuple[str, ...]  # statements assigning `enabled`
    effect_lines: tuple[str, ...]  # statements writing its effects into `n`


@record
class AgentMovesView(Record):
    """What one agent member's variables may become in a round: `step` checks it."""

    name: str  # the member, e.g. "door"
    function: str
    variables: tuple[int, ...]  # its variables' components
    actions: tuple[AgentActionView, ...]


@record
class ModeView(Record):
    """One memory mode of a GR(1) policy: its memory key, trees and update."""

    index: int
    flags: int
    pursued: int
    decide: TreeView
    region: TreeView
    advance: bool


@record
class MemoryView(Record):
    """What a controller with memory adds (docs/controller.md): the goals' tests, the modes,
    and the memory as the user sees it: (met reach goals' names, pursued goal's name)."""

    reach: tuple[PredicateView, ...]  # `eventually` goals, flag bit order
    recurrence: tuple[PredicateView, ...]  # `always eventually` goals, pursued order
    reach_names: tuple[str, ...]
    recurrence_names: tuple[str, ...]
    modes: tuple[ModeView, ...]
    infinite: bool
    full_flags: int
    initial: tuple[tuple[str, ...], str | None]  # INITIAL_MEMORY
    mode_table: dict[tuple[int, int], Code]  # (flags, pursued) -> its mode
    reach_table: tuple[tuple[str, Code], ...]  # (name, test) of each reach goal
    recurrence_table: tuple[tuple[str, Code], ...]


@record
class ControllerView(Record):
    """Everything the template prints, decided and sorted."""

    generator: str
    spec_name: str
    spec_path: str
    spec_sha256: str
    goal: str
    requirements: tuple[str, ...]
    assumptions: tuple[str, ...]
    agents: tuple[str, ...]
    engine: str
    region_size: int
    state_count: int
    places: tuple[tuple[str, tuple[float, ...]], ...]
    edges: tuple[tuple[str, str, float, tuple[tuple[float, ...], ...]], ...]  # if few
    edge_data: tuple[str, ...]  # the edges encoded (when there are many)
    regions: tuple[tuple[str, tuple[float, float, float, float], tuple[int, int]], ...]
    components: tuple[ComponentView, ...]
    robot_components: tuple[int, ...]
    cells: tuple[tuple[str, int, int], ...]  # (member, col component, row component)
    moves: tuple[MoveView, ...]
    outline: tuple[tuple[tuple[int, int], int], ...]
    has_outline: bool
    outline_component: int
    goal_lines: tuple[str, ...]
    spec_params: dict[str, int | float]  # the folded parameters, -D overrides included
    always: tuple[PredicateView, ...]  # `assume always`, checked on every observation
    initially: tuple[PredicateView, ...]  # `assume initially`, on the first one
    always_table: tuple[tuple[str, Code], ...]  # (name, function) of each
    initially_table: tuple[tuple[str, Code], ...]
    cell_steps: tuple[int, ...]  # each grid member's step, aligned with `cells`
    agent_moves: tuple[AgentMovesView, ...]  # members with variables
    agent_moves_table: tuple[tuple[str, tuple[int, ...], Code], ...]
    # (component, allowed index intervals (lo, hi) inclusive) of the agents' start
    starts: tuple[tuple[int, tuple[tuple[int, int], ...]], ...]
    decide: TreeView | None  # None with memory: one pair per mode, in `memory`
    region: TreeView | None
    uses_runs: bool
    uses_trees: bool
    at_const: str
    component_table: tuple[tuple[str, object], ...]
    move_table: tuple[tuple[str, tuple[tuple[str, object], ...], int], ...]
    initial: tuple[int, ...]  # the robot's start (agent components 0)
    memory: MemoryView | None = None  # a GR(1) policy's memory; None: memoryless


def _domain(game: Game, comp: int) -> tuple[str, object]:
    c = game.components[comp]
    if comp == game.at:
        return "place", Code("_PLACE_NAMES")
    first = c.labels[0]
    if isinstance(first, bool):
        return "bool", Code("(False, True)")
    if isinstance(first, int) and all(
        isinstance(v, int) and v == first + i for i, v in enumerate(c.labels)
    ):
        if first == 0:
            return "range", Code(f"range({c.size})")
        return "range", Code(f"range({first}, {first + c.size})")
    return "labels", tuple(c.labels)


def _effect_lines(
    game: Game,
    effects: Sequence[tuple[int, model.Expr]],
    compiler: ExprCompiler,
    const: Sequence[str],
) -> tuple[str, ...]:
    """Statements writing effects (read from `s`) into `n`, indented for a `case` or a
    `try` body; a value outside its domain raises InvalidState."""
    out = Lines(indent=12)
    for comp, value in effects:
        target = f"n[{const[comp]}]"
        if comp == game.at:
            if isinstance(value, model.PlaceLit):
                out.lines.append(" " * 12 + f"{target} = {compiler.place_index[value.name]}")
            continue
        kind, _ = _domain(game, comp)
        if kind == "bool" and isinstance(value, model.Const):
            out.lines.append(" " * 12 + f"{target} = {1 if value.value else 0}")
        elif kind == "bool":
            compiler.assign(target, value, out, wrap="1 if {} else 0")
        elif (
            kind == "labels"
            and isinstance(value, model.Const)
            and value.value in game.components[comp].labels
        ):
            index = game.components[comp].labels.index(value.value)
            out.lines.append(" " * 12 + f"{target} = {index}")
        elif kind == "range":
            compiler.assign(target, value, out, wrap=f"_range_index({const[comp]}, {{}})")
        else:
            compiler.assign(target, value, out, wrap=f"_label_index({const[comp]}, {{}})")
    return tuple(out.lines)


def build_view(
    game: Game,
    policy: pol.Policy | pol.MemoryPolicy,
    graph: PlacementGraph,
    spec: model.Spec,
    *,
    readable_size: int = READABLE_TREE_SIZE,
) -> ControllerView:
    """Decide everything the controller module contains."""
    const = mangle([c.name for c in game.components], "I_")
    compiler = ExprCompiler(game, const)
    robot = spec.robot.name

    components = []
    for i, c in enumerate(game.components):
        kind, domain = _domain(game, i)
        components.append(ComponentView(i, c.name, const[i], kind, domain, c.owner))

    moves = tuple(
        MoveView(
            i,
            m.label,
            m.action,
            m.args,
            -1 if m.target_place is None else m.target_place,
            _effect_lines(game, m.effects, compiler, const),
        )
        for i, m in enumerate(game.robot_moves)
    )

    edges = tuple(
        (
            graph.nodes[e.a].name,
            graph.nodes[e.b].name,
            float(e.length),
            tuple(tuple(float(v) for v in c) for c in e.path),
        )
        for e in sorted(graph.edges, key=lambda e: (e.a, e.b))
    )
    goal_lines = _predicate_lines(compiler, game.goal, "goal")
    always = tuple(
        PredicateView(a.name, f"_assume_{k}", _predicate_lines(compiler, a.body, "holds"))
        for k, a in enumerate(game.assumes)
        if a.kind == "always"
    )
    initially = tuple(
        PredicateView(a.name, f"_assume_{k}", _predicate_lines(compiler, a.body, "holds"))
        for k, a in enumerate(game.assumes)
        if a.kind == "initially"
    )
    agent_moves = tuple(
        AgentMovesView(
            m.name,
            f"_agent_values_{k}",
            m.vars,
            tuple(
                AgentActionView(
                    act.label,
                    _predicate_lines(compiler, act.guard, "enabled"),
                    _effect_lines(game, act.effects, compiler, const),
                )
                for act in m.actions
            ),
        )
        for k, m in enumerate(game.members)
        if m.vars
    )

    cells = tuple(
        (m.name, m.col, m.row) for m in game.members if m.col is not None and m.row is not None
    )
    agents = []
    for a in spec.agents:
        what = f"{a.name}[{a.count}]" if a.count is not None else a.name
        if a.moves is not None:
            what += f" moves in {a.moves.region} step {a.moves.step}"
        if a.actions:
            what += " actions " + ", ".join(act.name for act in a.actions)
        agents.append(what)

    memory: MemoryView | None = None
    decide: TreeView | None = None
    region: TreeView | None = None
    if isinstance(policy, pol.MemoryPolicy):
        memory = _memory_view(game, policy, compiler, const, readable_size)
        trees = [t for m in memory.modes for t in (m.decide, m.region)]
    else:
        runs = CellRuns()  # the decide and region trees test the same cell sets
        decide = tree_view(policy.decide, game, const, region=False, readable_size=readable_size,
                           cell_runs=runs)
        region = tree_view(policy.region, game, const, region=True, readable_size=readable_size,
                           cell_runs=runs)
        trees = [decide, region]
    uses_runs = any(t.runs for tree in trees for t in tree.tables)

    outline: tuple[tuple[tuple[int, int], int], ...] = ()
    if game.outline is not None:
        outline = tuple(sorted(game.outline.delta.items()))

    return ControllerView(
        generator=f"tmpc {__version__}",
        spec_name=spec.name,
        spec_path=spec.source_path,
        spec_sha256=spec.source_sha256,
        goal=(
            f"{game.goal_name}: eventually {expr_text(game.goal, robot)}"
            if memory is None
            else "; ".join(f"{g.name}: {g.kind} {expr_text(g.body, robot)}" for g in game.goals)
        ),
        requirements=tuple(f"{r.name}: always {expr_text(r.body, robot)}" for r in spec.requires)
        + _built_in_requirements(game, spec, robot),
        assumptions=tuple(f"{a.name}: {a.kind} {expr_text(a.body, robot)}" for a in spec.assumes),
        agents=tuple(agents),
        engine=policy.engine,
        region_size=policy.region_size,
        state_count=game.state_count,
        places=tuple((n.name, tuple(float(v) for v in n.pose)) for n in graph.nodes),
        edges=edges if len(edges) <= LITERAL_EDGES else (),
        edge_data=chunk(encode_edges(graph)) if len(edges) > LITERAL_EDGES else (),
        regions=tuple(
            (name, (r.x0, r.y0, r.x1, r.y1), game.geometry.region_cells.get(name, (1, 1)))
            for name, r in sorted(game.geometry.regions.items())
        ),
        components=tuple(components),
        robot_components=tuple(
            i for i, c in enumerate(game.components) if c.owner in ("robot", "outline")
        ),
        cells=cells,
        moves=moves,
        outline=outline,
        has_outline=game.outline is not None,
        outline_component=game.outline.component if game.outline is not None else -1,
        goal_lines=goal_lines,
        spec_params=dict(spec.params),
        always=always,
        initially=initially,
        always_table=tuple((p.name, Code(p.function)) for p in always),
        initially_table=tuple((p.name, Code(p.function)) for p in initially),
        cell_steps=tuple(m.step for m in game.members if m.col is not None and m.row is not None),
        agent_moves=agent_moves,
        agent_moves_table=tuple((a.name, a.variables, Code(a.function)) for a in agent_moves),
        starts=tuple((comp, _intervals(allowed)) for comp, allowed in game.init_members),
        decide=decide,
        region=region,
        uses_runs=uses_runs,
        uses_trees=not all(t.readable for t in trees),
        at_const=const[game.at],
        component_table=tuple((c.name, c.domain) for c in components),
        move_table=tuple((m.action, m.args, m.target) for m in moves),
        initial=_initial_robot(game),
        memory=memory,
    )


def _memory_view(
    game: Game,
    policy: pol.MemoryPolicy,
    compiler: ExprCompiler,
    const: Sequence[str],
    readable_size: int,
) -> MemoryView:
    objective = game.objective()
    reach = tuple(
        PredicateView(g.name, f"_reach_{k}", _predicate_lines(compiler, g.body, "holds"))
        for k, g in enumerate(objective.reach)
    )
    recurrence = tuple(
        PredicateView(g.name, f"_recurrence_{k}", _predicate_lines(compiler, g.body, "holds"))
        for k, g in enumerate(objective.recurrence)
    )
    runs = CellRuns()  # the modes' trees test many of the same cell sets
    modes = tuple(
        ModeView(
            k,
            m.memory[0],
            m.memory[1],
            tree_view(m.decide, game, const, region=False, readable_size=readable_size, mode=k,
                      cell_runs=runs),
            tree_view(m.region, game, const, region=True, readable_size=readable_size, mode=k,
                      cell_runs=runs),
            m.advance,
        )
        for k, m in enumerate(policy.modes)
    )
    flags, pursued = policy.initial_memory
    names = policy.recurrence_goals
    initial = (
        tuple(n for i, n in enumerate(policy.reach_goals) if flags >> i & 1),
        names[pursued] if names else None,
    )
    return MemoryView(
        reach,
        recurrence,
        policy.reach_goals,
        names,
        modes,
        policy.infinite,
        policy.full_flags,
        initial,
        {(m.flags, m.pursued): Code(f"_MODE_{m.index}") for m in modes},
        tuple((p.name, Code(p.function)) for p in reach),
        tuple((p.name, Code(p.function)) for p in recurrence),
    )


def _predicate_lines(compiler: ExprCompiler, expr: model.Expr, target: str) -> tuple[str, ...]:
    """Statements (in a function body) assigning the condition's truth to `target`: the
    same expression compiler as guards and effects, so a check means what the proof
    assumed."""
    out = Lines(indent=4)
    wrap = "{}" if compiler.kind(expr) == "bool" else "bool({})"
    compiler.assign(target, expr, out, wrap=wrap)
    return tuple(out.lines)


def _intervals(values: Sequence[int]) -> tuple[tuple[int, int], ...]:
    """Sorted values as maximal runs of consecutive integers, (first, last) each."""
    runs: list[tuple[int, int]] = []
    for v in sorted(set(values)):
        if runs and runs[-1][1] == v - 1:
            runs[-1] = (runs[-1][0], v)
        else:
            runs.append((v, v))
    return tuple(runs)


def _initial_robot(game: Game) -> tuple[int, ...]:
    state = [0] * len(game.components)
    for comp, value in game.init_robot:
        state[comp] = value
    return tuple(state)


def _built_in_requirements(game: Game, spec: model.Spec, robot: str) -> tuple[str, ...]:
    """The requirements the proof covered that the spec does not write: each solid agent's
    body (tmpdsl.game.bodies adds them to `game.requires`, and its sweeps to the moves)."""
    written = {id(r) for r in spec.requires}  # the lowering passes the spec's own objects on
    return tuple(f"{r.name}'s body (built in): always {expr_text(r.body, robot)}, "
                 "and along every move"
                 for r in game.requires if id(r) not in written)
