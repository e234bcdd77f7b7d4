"""Seeded generator of random SMALL games, for cross-checking engines against the reference
semantics (`tmpdsl.game.semantics.solve_explicit`).

Usage::

    from tests.support.random_games import random_game, random_games, random_spec

    game = random_game(7)                      # one lowered Game, deterministic in the seed
    spec, graph = random_spec(7)               # the model.Spec + PlacementGraph it came from
    for seed, game in random_games(100):       # seeds 0..99 (each a fresh game)
        ...

Every game is built as a `tmpdsl.model.Spec` plus a `PlacementGraph` and lowered with
`tmpdsl.game.lower.lower`, so it exercises the same path as a parsed spec. Features drawn at
random per seed: 3–6 places with random positions and random roadmap edges (possibly
disconnected), 0–2 chefs (a lone agent or an array of two) on a small grid with step 1–2 and
random starts, a random clearance requirement per chef, an optional energy variable with
edge-length costs and a charger, an optional door-like agent (a bool var with open/close/hold
actions, which pick may need), an optional agent-dependent guard, optional `assume always`
/ `assume initially` clauses, an optional outline (with or without an unknown `?x`), and a
goal `holding` or `holding and at == dock`. The state count is kept at most `max_states`
(default 2500) by retrying with derived seeds, so `solve_explicit` stays fast (well under a
second per game).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import random
from collections.abc import Iterator

from tmpdsl import model as m
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.motion.graph import Edge, Node, PlacementGraph

PLACE = m.PLACE
BOOL = m.BOOL
REAL = m.REAL


def _and(*items: m.Expr) -> m.Expr:
    out = items[0]
    for e in items[1:]:
        out = m.BoolOp("and", out, e)
    return out


def _graph(rng: random.Random, names: list[str]) -> tuple[PlacementGraph, list[tuple[float, float]]]:
    xy = [(rng.randint(0, 12) / 2.0, rng.randint(0, 8) / 2.0) for _ in names]
    nodes = tuple(Node(n, (x, y, 0.0), True) for n, (x, y) in zip(names, xy))
    pairs: set[tuple[int, int]] = set()
    order = list(range(len(names)))
    rng.shuffle(order)
    for a, b in itertools.pairwise(order):
        if rng.random() < 0.9:
            pairs.add((min(a, b), max(a, b)))
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            if rng.random() < 0.25:
                pairs.add((a, b))
    edges = []
    for a, b in sorted(pairs):
        pa, pb = nodes[a].pose, nodes[b].pose
        edges.append(Edge(a, b, math.dist(pa[:2], pb[:2]), (pa, pb)))
    return PlacementGraph(nodes, tuple(edges)), xy


def _build(rng: random.Random, name: str, max_grid: int = 3, max_step: int = 2,
           xr: random.Random | None = None) -> tuple[m.Spec, PlacementGraph]:
    n_places = rng.randint(3, 6)
    names = ["dock", "sink"] + [f"p{i}" for i in range(n_places - 2)]
    graph, xy = _graph(rng, names)

    # Region where the chefs move.
    cols, rows = rng.randint(1, max_grid), rng.randint(1, max_grid)
    x0, y0 = rng.randint(1, 6) / 2.0, rng.randint(0, 4) / 2.0
    prep = m.Region("prep", m.Rect(x0, y0, x0 + rng.randint(2, 6) / 2.0, y0 + rng.randint(2, 4) / 2.0),
                    (cols, rows))
    zx, zy = rng.randint(0, 10) / 2.0, rng.randint(0, 6) / 2.0
    zone = m.Region("zone", m.Rect(zx, zy, zx + 1.0, zy + 1.0), None)

    n_chefs = rng.choices([0, 1, 2], weights=[0.15, 0.5, 0.35])[0]
    chef_positions: list[m.AgentPos] = []
    agents: list[m.Agent] = []
    if n_chefs:
        step = rng.choice([1, 1, 2]) if max_step == 2 else rng.randint(1, max_step)
        start_kind = rng.random()
        if start_kind < 0.5:
            start: m.StartIn | m.StartAt | None = m.StartIn("prep")
        elif start_kind < 0.8:
            start = m.StartAt(rng.randrange(cols), rng.randrange(rows))
        else:
            start = None
        count = None if n_chefs == 1 else 2
        # Points, not discs: a solid chef that can walk onto the robot's road makes almost
        # every random game unrealizable (bodies: tests/game/test_agent_bodies.py).
        agents.append(m.Agent("chef", count, None, m.Moves("prep", step), start, (), ()))
        chef_positions = ([m.AgentPos("chef", None)] if count is None
                          else [m.AgentPos("chef", i) for i in range(count)])

    has_door = rng.random() < 0.3
    door_open = m.AgentVar("door", None, "open", BOOL)
    # Extras (only with `xr`): the robot shuts the door (a robot effect on an agent var);
    # the door reads the robot's state in a guard and resets a robot var; a robot var is
    # set from a chef's cell (an effect reading agent components).
    x_shut = xr is not None and has_door and xr.random() < 0.6
    x_mark = xr is not None and bool(chef_positions) and xr.random() < 0.6
    x_door_reads = xr is not None and has_door and xr.random() < 0.5
    mark_t = m.IntT(0, cols - 1)
    mark = m.RobotVar("mark", mark_t)
    if has_door:
        self_open = m.SelfVar("open", BOOL)
        open_pre: m.Expr = m.Not(self_open)
        if x_door_reads:
            open_pre = _and(open_pre, m.Not(m.Compare("==", m.At(), m.PlaceLit("dock"))))
        door_actions = [
            m.Action("open", (), open_pre, (m.Effect(self_open, m.Const(True, BOOL)),)),
            m.Action("close", (), self_open, (m.Effect(self_open, m.Const(False, BOOL)),)),
        ]
        if rng.random() < 0.5:
            door_actions.append(m.Action("hold", (), m.TRUE, ()))
        if x_door_reads and x_mark:
            door_actions.append(m.Action("reset", (), self_open, (m.Effect(mark, m.Const(0, m.INT)),)))
        agents.append(m.Agent("door", None, None, None, None,
                              (m.Var("open", BOOL, rng.random() < 0.5),), tuple(door_actions)))

    # Robot.
    holding = m.RobotVar("holding", BOOL)
    robot_vars = [m.Var("holding", BOOL, False)]
    to = m.ArgRef("to", PLACE)
    move_pre: m.Expr = m.Adjacent(to)
    move_effects = [m.Effect(m.AtTarget(), to)]
    energy_cap = None
    if rng.random() < 0.3:
        energy_cap = rng.randint(2, 5)
        et = m.IntT(0, energy_cap)
        energy = m.RobotVar("energy", et)
        robot_vars.append(m.Var("energy", et, energy_cap))
        cost = m.Arith("*", m.Length(to), m.Const(rng.choice([0.5, 1.0]), REAL), REAL)
        move_effects.append(m.Effect(energy, m.Floor(m.Arith("-", energy, cost, REAL))))
    pick_pre: m.Expr = _and(m.Compare("==", m.At(), m.PlaceLit("sink")), m.Not(holding))
    if has_door and rng.random() < 0.7:
        pick_pre = _and(pick_pre, door_open)
    if chef_positions and rng.random() < 0.3:
        pick_pre = _and(pick_pre, m.Compare(">=", m.Distance(m.RobotPos(), chef_positions[0]),
                                            m.Const(rng.choice([0.5, 1.0, 1.5]), REAL)))
    actions = [
        m.Action("move", (m.ParamSpec("to", PLACE),), move_pre, tuple(move_effects)),
        m.Action("pick", (), pick_pre, (m.Effect(holding, m.Const(True, BOOL)),)),
    ]
    if rng.random() < 0.6:
        actions.append(m.Action("wait", (), m.TRUE, ()))
    if x_shut:
        actions.append(m.Action("shut", (), m.Compare("==", m.At(), m.PlaceLit("dock")),
                                (m.Effect(door_open, m.Const(False, BOOL)),)))
    if x_mark:
        robot_vars.append(m.Var("mark", mark_t, 0))
        cell = m.AgentCell(chef_positions[0].agent, chef_positions[0].index, "col")
        actions.append(m.Action("look", (), m.TRUE, (m.Effect(mark, cell),)))
        if xr is not None and xr.random() < 0.5:
            actions[1] = m.Action("pick", (), _and(actions[1].pre, m.Compare("==", mark, m.Const(0, m.INT))),
                                  actions[1].effects)
    if energy_cap is not None and rng.random() < 0.6:
        et = m.IntT(0, energy_cap)
        actions.append(m.Action("charge", (), m.Compare("==", m.At(), m.PlaceLit("dock")),
                                (m.Effect(m.RobotVar("energy", et), m.Const(energy_cap, m.INT)),)))
    robot = m.Robot("r", m.DiscBody(0.2), m.NoRoadmap(),
                    tuple(m.Place(n, x, y, None) for n, (x, y) in zip(names, xy)), (), "dock",
                    tuple(robot_vars), tuple(actions))

    # Requirements and assumptions.
    requires = []
    for i, pos in enumerate(chef_positions):
        clearance = rng.choice([0.3, 0.5, 1.0, 1.5, 2.0])
        requires.append(m.Require(f"clear{i}", m.Compare(">=", m.Distance(m.RobotPos(), pos),
                                                         m.Const(clearance, REAL))))
    if energy_cap is not None:
        requires.append(m.Require("power", m.Compare(">", m.RobotVar("energy", m.IntT(0, energy_cap)),
                                                     m.Const(0, m.INT))))
    assumes = []
    if len(chef_positions) == 2 and rng.random() < 0.4:
        c0 = [m.AgentCell("chef", 0, ax) for ax in ("col", "row")]
        c1 = [m.AgentCell("chef", 1, ax) for ax in ("col", "row")]
        assumes.append(m.Assume("apart", "always", m.BoolOp(
            "or", m.Compare("!=", c0[0], c1[0]), m.Compare("!=", c0[1], c1[1]))))
    if chef_positions and rng.random() < 0.2:
        assumes.append(m.Assume("nozone", "always", m.Not(m.InRegion(chef_positions[0], "zone"))))
    if has_door and chef_positions and rng.random() < 0.3:
        # The door only opens while the chef keeps a distance from the sink.
        assumes.append(m.Assume("doorsafe", "always", m.BoolOp(
            "implies", door_open,
            m.Compare(">", m.Distance(chef_positions[0], m.PlacePos(m.PlaceLit("sink"))),
                      m.Const(0.5, REAL)))))
    if chef_positions and rng.random() < 0.25:
        assumes.append(m.Assume("away", "initially", m.Compare(
            ">=", m.Distance(m.RobotPos(), chef_positions[-1]), m.Const(1.0, REAL))))

    outlines = []
    if rng.random() < 0.25:
        walk: m.Regex = m.OAction("move", None)
        if "wait" in [a.name for a in actions]:
            walk = m.OAlt((walk, m.OAction("wait", None)))
        if rng.random() < 0.5:
            regex: m.Regex = m.OSeq((m.ORepeat(walk, "*"), m.OAction("pick", None), m.ORepeat(walk, "*")))
            outlines.append(m.Outline("plan", regex, ()))
        else:
            via = m.OAction("move", (m.UnknownArg("x"),))
            regex = m.OSeq((m.ORepeat(m.OAlt((via, m.OAction("pick", None))), "+"),
                            m.ORepeat(walk, "*")))
            outlines.append(m.Outline("plan", regex, (("x", m.ParamSpec("to", PLACE)),)))

    goal_body: m.Expr = holding
    if rng.random() < 0.4:
        goal_body = _and(holding, m.Compare("==", m.At(), m.PlaceLit("dock")))
    spec = m.Spec(
        name=name, source_path="<random>", source_sha256="0" * 64, params=(), enums=(),
        workspace=m.Workspace(m.Rect(0, 0, 7, 5), (prep, zone), ()),
        robot=robot, agents=tuple(agents), outlines=tuple(outlines),
        goals=(m.Goal("served", "eventually", goal_body),),
        requires=tuple(requires), assumes=tuple(assumes),
    )
    return spec, graph


def _gr1_objective(rng: random.Random, spec: m.Spec) -> m.Spec:
    """Replace the one reach goal by a random GR(1) objective: 0-2 reach goals, 0-2
    recurrence goals (at least one goal in all) and 0-2 fairness assumptions on the agents."""
    places = [p.name for p in spec.robot.places]
    holding = m.RobotVar("holding", BOOL)

    def at(place: str) -> m.Expr:
        return m.Compare("==", m.At(), m.PlaceLit(place))

    candidates: list[m.Expr] = [holding, at("dock"), at("sink"),
                                _and(holding, at("dock")), *(at(p) for p in places[2:3])]
    goals: list[m.Goal] = []
    for i in range(rng.choice([0, 1, 1, 2])):
        goals.append(m.Goal(f"reach{i}", "eventually", rng.choice(candidates)))
    for i in range(rng.choice([0, 1, 1, 2])):
        goals.append(m.Goal(f"patrol{i}", "always eventually", rng.choice(candidates)))
    if not goals:
        goals.append(m.Goal("patrol0", "always eventually", rng.choice(candidates)))
    rng.shuffle(goals)
    fair: list[m.Expr] = []
    for agent in spec.agents:
        if agent.moves is not None:
            pos = m.AgentPos(agent.name, None if agent.count is None else 0)
            fair.append(m.Not(m.InRegion(pos, "zone")))
            fair.append(m.Compare(">=", m.Distance(m.RobotPos(), pos), m.Const(1.0, REAL)))
            fair.append(m.Compare("==", m.AgentCell(agent.name, None if agent.count is None else 0,
                                                    "col"), m.Const(0, m.INT)))
        if agent.name == "door":
            fair.append(m.AgentVar("door", None, "open", BOOL))
    assumes = list(spec.assumes)
    if fair:
        for j in range(rng.choice([0, 1, 1, 2])):
            assumes.append(m.Assume(f"fair{j}", "always eventually", rng.choice(fair)))
    return dataclasses.replace(spec, goals=tuple(goals), assumes=tuple(assumes))


def random_spec(seed: int, *, max_states: int = 2500, max_grid: int = 3,
                max_step: int = 2, extras: bool = False,
                gr1: bool = False) -> tuple[m.Spec, PlacementGraph]:
    """A random small spec and its placement graph, deterministic in `seed`, whose lowered
    game has at most `max_states` states; the chefs' grid has at most `max_grid` columns and
    rows, their step is at most `max_step` (larger values exercise wide windows). With
    `extras`, also effects across owners (the robot shuts the door, the door resets a robot
    var), a door guard reading the robot's place, and a robot var set from a chef's cell.
    With `gr1`, the goal is replaced by a random GR(1) objective (`_gr1_objective`, its own
    random stream: the game is otherwise the one without `gr1`)."""
    for attempt in range(1000):
        rng = random.Random(seed * 1000 + attempt)
        xr = random.Random(seed * 7919 + attempt) if extras else None
        spec, graph = _build(rng, f"random{seed}", max_grid, max_step, xr)
        if gr1:
            spec = _gr1_objective(random.Random(seed * 15485863 + attempt), spec)
        if lower(spec, graph).state_count <= max_states:
            return spec, graph
    raise RuntimeError(f"no game of at most {max_states} states for seed {seed}")


def random_game(seed: int, *, max_states: int = 2500, max_grid: int = 3, max_step: int = 2,
                extras: bool = False, gr1: bool = False) -> Game:
    """The lowered game of `random_spec(seed, ...)`."""
    return lower(*random_spec(seed, max_states=max_states, max_grid=max_grid, max_step=max_step,
                              extras=extras, gr1=gr1))


def random_games(count: int, seed: int = 0, *, max_states: int = 2500, max_grid: int = 3,
                 max_step: int = 2, extras: bool = False,
                 gr1: bool = False) -> Iterator[tuple[int, Game]]:
    """(seed, game) for seeds `seed`, `seed + 1`, ..., `count` games in all."""
    for s in range(seed, seed + count):
        yield s, random_game(s, max_states=max_states, max_grid=max_grid, max_step=max_step,
                             extras=extras, gr1=gr1)
