"""Pass: each agent's frame — member count, body, `moves` and `start` — evaluated and checked
(`moves in R` needs a region with cells; `start at (col, row)` inside that grid).
"""

from __future__ import annotations

import math

from tmpdsl import errors, model
from tmpdsl.check.constants import const
from tmpdsl.check.geometry import fmt
from tmpdsl.check.robot import one_of
from tmpdsl.check.state import AgentInfo, CheckState, a_kind, did_you_mean
from tmpdsl.syntax import ast


def _region(state: CheckState, name: ast.Name) -> model.Region | None:
    sym = state.symbols.get(name.ident)
    if sym is None:
        regions = [s.name for s in state.symbols.values() if s.kind == "region"]
        state.diags.error(errors.UNKNOWN_NAME,
                          f"unknown region '{name.ident}'{did_you_mean(name.ident, regions)}",
                          name.span)
        return None
    if sym.kind != "region":
        state.diags.error(errors.WRONG_KIND, f"'{name.ident}' is {a_kind(sym.kind)}, not a region",
                          name.span)
        return None
    return state.regions.get(name.ident)


def _count(state: CheckState, info: AgentInfo) -> None:
    expr = info.decl.count
    if expr is None:
        return
    n = const(state).integer(expr, "the number of agents in an array")
    if n is None:
        info.count_ok = False
    elif n < 1:
        state.diags.error(errors.BAD_RANGE,
                          f"agent array '{info.name}' must have at least one member, not {n}",
                          expr.span)
        info.count_ok = False
    else:
        info.count = n


def _moves(state: CheckState, info: AgentInfo, moves: ast.Moves) -> None:
    region = _region(state, moves.region)
    step = const(state).integer(moves.step, "a step (cells per round)")
    if step is not None and step < 0:
        state.diags.error(errors.BAD_RANGE, f"a step must be 0 or more cells, not {step}",
                          moves.step.span)
        step = None
    if region is not None and region.cells is None:
        decl = state.symbols[region.name].decl
        if isinstance(decl, ast.RegionDecl) and decl.cells is None:  # else reported at `cells`
            state.diags.error(errors.BAD_CELLS,
                              f"`moves in {region.name}` needs region '{region.name}' to have a "
                              "grid (`cells C x R`)", moves.region.span)
        region = None
    info.moves_region = region
    if region is not None and step is not None:
        info.moves = model.Moves(region.name, step, moves.span)


def _centres_inside(grid: model.Region, rect: model.Rect) -> bool:
    """Whether a cell centre of `grid` lies in `rect` (without visiting every cell)."""
    assert grid.cells is not None
    for lo, hi, origin, extent, n in ((rect.x0, rect.x1, grid.rect.x0, grid.rect.width,
                                       grid.cells[0]),
                                      (rect.y0, rect.y1, grid.rect.y0, grid.rect.height,
                                       grid.cells[1])):
        size = extent / n
        first = max(0, math.ceil((lo - origin) / size - 0.5 - 1e-9))
        last = min(n - 1, math.floor((hi - origin) / size - 0.5 + 1e-9))
        if first > last:
            return False
    return True


def _start(state: CheckState, info: AgentInfo, start: ast.StartIn | ast.StartAt) -> None:
    grid = info.moves_region
    if isinstance(start, ast.StartIn):
        region = _region(state, start.region)
        if region is None or grid is None or grid.cells is None:
            return
        if not _centres_inside(grid, region.rect):
            state.diags.error(errors.OUT_OF_BOUNDS,
                              f"no cell centre of region '{grid.name}' (where '{info.name}' "
                              f"moves) lies in region '{region.name}'", start.region.span)
            return
        info.start = model.StartIn(region.name, start.span)
        return
    ev = const(state)
    col = ev.integer(start.col, "a column")
    row = ev.integer(start.row, "a row")
    if col is None or row is None or grid is None or grid.cells is None:
        return
    cols, rows = grid.cells
    for value, limit, expr, axis in ((col, cols, start.col, "column"),
                                     (row, rows, start.row, "row")):
        if not 0 <= value < limit:
            state.diags.error(errors.OUT_OF_BOUNDS,
                              f"{axis} {value} is outside the grid of region '{grid.name}' "
                              f"({axis}s 0 .. {limit - 1})", expr.span)
            return
    info.start = model.StartAt(col, row, start.span)


def check_agents(state: CheckState) -> None:
    for info in state.agents.values():
        decl = info.decl
        owner = f"agent '{info.name}'"
        _count(state, info)
        bodies = [i for i in decl.items if isinstance(i, (ast.BodyDisc, ast.BodyUrdf))]
        moves = [i for i in decl.items if isinstance(i, ast.Moves)]
        starts = [i for i in decl.items if isinstance(i, (ast.StartIn, ast.StartAt))]
        if bodies:
            body = one_of(state, bodies, "a body", owner, decl.name.span)
            if isinstance(body, ast.BodyUrdf):
                state.diags.error(errors.URDF_ERROR,
                                  "an agent's body is a disc (`body disc R`); URDF models are "
                                  "for the robot", body.span)
            elif body is not None:
                r = const(state).real(body.radius)
                if r is not None and r <= 0:
                    state.diags.error(errors.BAD_RANGE,
                                      f"a disc's radius must be positive, not {fmt(r)}",
                                      body.radius.span)
                elif r is not None:
                    info.body_radius = r
        if moves:
            move = one_of(state, moves, "`moves`", owner, decl.name.span)
            assert move is not None  # one_of gives None only for an empty list
            _moves(state, info, move)
        if starts:
            start = one_of(state, starts, "a start", owner, decl.name.span)
            assert start is not None  # one_of gives None only for an empty list
            if not moves:
                state.diags.error(errors.MISSING_MEMBER,
                                  f"`start` places an agent on a grid, but {owner} has no "
                                  "`moves in REGION step S`", start.span)
            else:
                _start(state, info, start)
