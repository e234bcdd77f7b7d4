"""Pass 3: the workspace (bounds, regions, obstacles) evaluated to metres and checked for
sanity; helpers for places (inside the bounds, on a grid roadmap's cell centres, clear of
obstacles for a disc body).
"""

from __future__ import annotations

import math

from tmpdsl import errors, model
from tmpdsl.check.constants import const
from tmpdsl.check.state import CheckState
from tmpdsl.source import Span
from tmpdsl.syntax import ast

# Metres of slack in the checker's geometric tests (inside the bounds, on the grid), far
# coarser than model.EPS: a spec's coordinates are written to a few decimals.
SLACK = 1e-6


def fmt(v: float) -> str:
    return f"{v:g}"


def eval_rect(state: CheckState, rect: ast.Rect, what: str) -> model.Rect | None:
    ev = const(state)
    values = [ev.real(e) for e in (rect.lo.x, rect.lo.y, rect.hi.x, rect.hi.y)]
    coords = [c for c in values if c is not None]
    if len(coords) < 4:
        return None
    x0, y0, x1, y1 = coords
    if x0 >= x1 or y0 >= y1:
        axis = "x" if x0 >= x1 else "y"
        lo, hi = (x0, x1) if axis == "x" else (y0, y1)
        shape = "empty" if lo == hi else "inverted"
        state.diags.error(
            errors.BAD_RECT,
            f"the rectangle of {what} is {shape}: {axis} runs from {fmt(lo)} to {fmt(hi)} "
            "(write the lower-left corner first)", rect.span)
        return None
    return model.Rect(x0, y0, x1, y1)


def _inside(outer: model.Rect, inner: model.Rect) -> bool:
    return outer.contains(inner.x0, inner.y0, SLACK) and outer.contains(inner.x1, inner.y1, SLACK)


def describe_rect(r: model.Rect) -> str:
    return f"({fmt(r.x0)}, {fmt(r.y0)}) .. ({fmt(r.x1)}, {fmt(r.y1)})"


def check_workspace(state: CheckState) -> None:
    ws = next((d for d in state.tree.decls if isinstance(d, ast.Workspace)), None)
    if ws is None:
        return
    state.workspace_span = ws.span
    ev = const(state)
    bounds_items = [i for i in ws.items if isinstance(i, ast.Bounds)]
    if not bounds_items:
        state.diags.error(errors.MISSING_MEMBER,
                          "the workspace has no `bounds (x0, y0) .. (x1, y1)`",
                          Span(ws.span.line, ws.span.col, ws.span.line, ws.span.col + 9))
    for extra in bounds_items[1:]:
        state.diags.error(errors.DUPLICATE_NAME,
                          f"a second `bounds`; the first is at line {bounds_items[0].span.line}",
                          extra.span)
    if bounds_items:
        state.bounds = eval_rect(state, bounds_items[0].rect, "the bounds")
    for item in ws.items:
        if isinstance(item, ast.RegionDecl):
            name = item.name.ident
            rect = eval_rect(state, item.rect, f"region '{name}'")
            if rect is not None:
                _check_in_bounds(state, rect, f"region '{name}'", item.rect.span)
            cells: tuple[int, int] | None = None
            if item.cells is not None:
                counts = [ev.integer(e, "a cell count") for e in item.cells]
                for n, e in zip(counts, item.cells):
                    if n is not None and n < 1:
                        state.diags.error(errors.BAD_CELLS,
                                          f"a cell count must be at least 1, not {n}", e.span)
                if all(n is not None and n >= 1 for n in counts):
                    cells = (counts[0], counts[1])  # type: ignore[assignment]
            if rect is not None and state.symbol(name, "region"):
                state.regions[name] = model.Region(name, rect, cells, item.span)
        elif isinstance(item, ast.ObstacleDecl):
            name = item.name.ident
            rect = eval_rect(state, item.rect, f"obstacle '{name}'")
            if rect is not None:
                _check_in_bounds(state, rect, f"obstacle '{name}'", item.rect.span)
            height = None
            if item.height is not None:
                height = ev.real(item.height)
                if height is not None and height <= 0:
                    state.diags.error(errors.BAD_RECT,
                                      f"an obstacle's height must be positive, not {fmt(height)}",
                                      item.height.span)
            if rect is not None and state.symbol(name, "obstacle"):
                state.obstacles[name] = model.Obstacle(name, rect, height, item.span)


def _check_in_bounds(state: CheckState, rect: model.Rect, what: str, span: Span) -> None:
    if state.bounds is not None and not _inside(state.bounds, rect):
        state.diags.error(
            errors.OUT_OF_BOUNDS,
            f"{what} {describe_rect(rect)} is not inside the bounds "
            f"{describe_rect(state.bounds)}", span)


def check_place_geometry(state: CheckState, place: model.Place, decl: ast.PlaceDecl) -> None:
    """Inside the bounds, on a grid roadmap's cell centre, and clear of obstacles."""
    span = decl.point.span
    where = f"({fmt(place.x)}, {fmt(place.y)})"
    b = state.bounds
    if b is None:
        return
    if not b.contains(place.x, place.y, SLACK):
        state.diags.error(errors.OUT_OF_BOUNDS,
                          f"place '{place.name}' at {where} is outside the bounds "
                          f"{describe_rect(b)}", span)
        return
    if isinstance(state.roadmap, model.GridRoadmap):
        h = state.roadmap.size
        cols, rows = math.floor(b.width / h + SLACK), math.floor(b.height / h + SLACK)
        i = (place.x - b.x0) / h - 0.5
        j = (place.y - b.y0) / h - 0.5
        on_centre = abs(i - round(i)) < SLACK and abs(j - round(j)) < SLACK
        if not (on_centre and 0 <= round(i) < cols and 0 <= round(j) < rows):
            ci = min(max(round(i), 0), max(cols - 1, 0))
            cj = min(max(round(j), 0), max(rows - 1, 0))
            near = (b.x0 + (ci + 0.5) * h, b.y0 + (cj + 0.5) * h)
            state.diags.error(
                errors.NOT_ON_GRID,
                f"place '{place.name}' at {where} is not on a cell centre of the "
                f"{fmt(h)} m grid roadmap; the nearest is ({fmt(near[0])}, {fmt(near[1])})",
                span)
            return
    if isinstance(state.body, model.DiscBody):
        r = state.body.radius
        if not (b.contains(place.x - r, place.y - r, SLACK) and b.contains(place.x + r, place.y + r,
                                                                          SLACK)):
            state.diags.error(errors.OUT_OF_BOUNDS,
                              f"place '{place.name}' at {where}: the robot's disc (radius "
                              f"{fmt(r)}) does not fit inside the bounds", span)
            return
        for obs in state.obstacles.values():
            dx = max(obs.rect.x0 - place.x, 0.0, place.x - obs.rect.x1)
            dy = max(obs.rect.y0 - place.y, 0.0, place.y - obs.rect.y1)
            if math.hypot(dx, dy) < r - SLACK:
                state.diags.error(
                    errors.IN_COLLISION,
                    f"place '{place.name}' at {where}: the robot's disc (radius {fmt(r)}) "
                    f"overlaps obstacle '{obs.name}'", span)
                return
