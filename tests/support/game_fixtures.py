"""Small hand-built models and graphs for game-layer tests (independent of the parser)."""

from __future__ import annotations

import math

from tmpdsl import model as m
from tmpdsl.motion.graph import Edge, Node, PlacementGraph


def line_graph(xs: list[tuple[str, float, float]]) -> PlacementGraph:
    """Places joined in a chain, in the given order."""
    nodes = tuple(Node(n, (x, y, 0.0), True) for n, x, y in xs)
    edges = []
    for i in range(len(nodes) - 1):
        a, b = nodes[i].pose, nodes[i + 1].pose
        edges.append(Edge(i, i + 1, math.dist(a[:2], b[:2]), (a, b)))
    return PlacementGraph(nodes, tuple(edges))


def corridor_spec(*, cols: int = 3, rows: int = 1, step: int = 1, clearance: float = 1.0,
                  energy: int | None = None, outline: m.Regex | None = None,
                  places: list[tuple[str, float, float]] | None = None) -> m.Spec:
    """A robot walks a row of places past a region where one chef moves."""
    places = places or [("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]
    robot_vars = [m.Var("holding", m.BOOL, False)]
    move_effects = [m.Effect(m.AtTarget(), m.ArgRef("to", m.PLACE))]
    if energy is not None:
        robot_vars.append(m.Var("energy", m.IntT(0, energy), energy))
        move_effects.append(m.Effect(
            m.RobotVar("energy", m.IntT(0, energy)),
            m.Floor(m.Arith("-", m.RobotVar("energy", m.IntT(0, energy)),
                           m.Length(m.ArgRef("to", m.PLACE)), m.REAL))))
    actions = (
        m.Action("move", (m.ParamSpec("to", m.PLACE),), m.Adjacent(m.ArgRef("to", m.PLACE)),
                 tuple(move_effects)),
        m.Action("pick", (), m.BoolOp("and", m.Compare("==", m.At(), m.PlaceLit("sink")),
                                      m.Not(m.RobotVar("holding", m.BOOL))),
                 (m.Effect(m.RobotVar("holding", m.BOOL), m.Const(True, m.BOOL)),)),
        m.Action("wait", (), m.TRUE, ()),
    )
    robot = m.Robot("r", m.DiscBody(0.2), m.NoRoadmap(),
                    tuple(m.Place(n, x, y, None) for n, x, y in places), (), places[0][0],
                    tuple(robot_vars), actions)
    region = m.Region("prep", m.Rect(1.5, 1.0, 1.5 + cols, 1.0 + rows), (cols, rows))
    chef = m.Agent("chef", None, 0.3, m.Moves("prep", step), m.StartIn("prep"), (), ())
    requires = [m.Require("clear", m.Compare(">=", m.Distance(m.RobotPos(), m.AgentPos("chef", None)),
                                             m.Const(clearance, m.REAL)))]
    if energy is not None:
        requires.append(m.Require("power", m.Compare(">", m.RobotVar("energy", m.IntT(0, energy)),
                                                     m.Const(0, m.INT))))
    outlines = (m.Outline("plan", outline, ()),) if outline is not None else ()
    return m.Spec(
        name="corridor", source_path="<test>", source_sha256="0" * 64, params=(), enums=(),
        workspace=m.Workspace(m.Rect(0, 0, 6, 3), (region,), ()),
        robot=robot, agents=(chef,), outlines=outlines,
        goals=(m.Goal("served", "eventually", m.RobotVar("holding", m.BOOL)),),
        requires=tuple(requires), assumes=(),
    )
