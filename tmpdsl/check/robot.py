"""Pass: the robot block's frame — body, roadmap, places, links and start — evaluated and
checked (a URDF path must exist next to the spec; places inside the bounds, on grid
centres, clear of obstacles).
"""

from __future__ import annotations

from typing import Protocol, TypeVar

from tmpdsl import errors, model
from tmpdsl.check.constants import const
from tmpdsl.check.geometry import check_place_geometry, fmt
from tmpdsl.check.state import CheckState, a_kind, did_you_mean
from tmpdsl.source import Span
from tmpdsl.syntax import ast


class _HasSpan(Protocol):
    @property
    def span(self) -> Span: ...


_Spanned = TypeVar("_Spanned", bound=_HasSpan)


def one_of(state: CheckState, items: list[_Spanned], what: str, owner: str,
           owner_span: Span) -> _Spanned | None:
    """The single member of a kind (body, roadmap, start); report a missing or second one."""
    if not items:
        state.diags.error(errors.MISSING_MEMBER, f"{owner} needs {what}", owner_span)
        return None
    for extra in items[1:]:
        state.diags.error(errors.DUPLICATE_NAME,
                          f"{owner} has a second `{_keyword(extra)}`; the first is at line "
                          f"{items[0].span.line}", extra.span)
    return items[0]


def _keyword(item: object) -> str:
    return {ast.BodyDisc: "body", ast.BodyUrdf: "body", ast.RoadmapPrm: "roadmap",
            ast.RoadmapGrid: "roadmap", ast.RoadmapNone: "roadmap", ast.StartPlace: "start",
            ast.Moves: "moves", ast.StartIn: "start", ast.StartAt: "start"}[type(item)]


def string_span(state: CheckState, span: Span) -> Span:
    """The span of the quoted string inside a one-line construct such as `body urdf "x"`."""
    text = state.source.line_text(span.line)
    start = text.find('"', span.col - 1)
    if start < 0:
        return span
    end = text.find('"', start + 1)
    end = len(text) if end < 0 else end + 1
    return Span(span.line, start + 1, span.line, end + 1)


def check_body(state: CheckState, body: ast.BodyDisc | ast.BodyUrdf) -> model.Body | None:
    if isinstance(body, ast.BodyDisc):
        r = const(state).real(body.radius)
        if r is None:
            return None
        if r <= 0:
            state.diags.error(errors.BAD_RANGE, f"a disc's radius must be positive, not {fmt(r)}",
                              body.radius.span)
            return None
        return model.DiscBody(r, body.span)
    path = (state.source.directory / body.path).resolve()
    if not path.is_file():
        state.diags.error(errors.URDF_ERROR,
                          f"URDF file '{body.path}' not found (a path is relative to the spec's "
                          "directory)",
                          string_span(state, body.span))
        return None
    return model.UrdfBody(str(path), body.span)


def _positive_int(state: CheckState, e: ast.Expr, what: str, least: int) -> int | None:
    n = const(state).integer(e, what)
    if n is not None and n < least:
        state.diags.error(errors.ROADMAP_ERROR, f"{what} must be at least {least}, not {n}",
                          e.span)
        return None
    return n


def check_roadmap(state: CheckState, rm: ast.RoadmapPrm | ast.RoadmapGrid | ast.RoadmapNone
                  ) -> model.Roadmap | None:
    match rm:
        case ast.RoadmapPrm():
            count = _positive_int(state, rm.count, "the number of PRM samples", 1)
            seed = _positive_int(state, rm.seed, "the seed", 0)
            connect = 8 if rm.connect is None else _positive_int(
                state, rm.connect, "the number of neighbours", 1)
            reach = None if rm.range is None else const(state).real(rm.range)
            if reach is not None and reach <= 0:
                state.diags.error(errors.ROADMAP_ERROR,
                                  f"a roadmap's range must be positive, not {reach:g}",
                                  rm.range.span)  # type: ignore[union-attr]
                return None
            if count is None or seed is None or connect is None:
                return None
            if rm.range is not None and reach is None:
                return None
            return model.PrmRoadmap(count, seed, connect, rm.span, max_length=reach)
        case ast.RoadmapGrid():
            size = const(state).real(rm.size)
            connect = 8 if rm.connect is None else const(state).integer(rm.connect, "connect")
            ok = size is not None and connect is not None
            if size is not None and size <= 0:
                state.diags.error(errors.ROADMAP_ERROR,
                                  f"a grid's cell size must be positive, not {fmt(size)}",
                                  rm.size.span)
                ok = False
            elif size is not None and state.bounds is not None and size > min(
                    state.bounds.width, state.bounds.height) + 1e-9:
                state.diags.error(errors.ROADMAP_ERROR,
                                  f"a grid cell of {fmt(size)} m does not fit in the bounds",
                                  rm.size.span)
                ok = False
            if connect is not None and connect not in (4, 8):
                assert rm.connect is not None
                state.diags.error(errors.ROADMAP_ERROR,
                                  f"a grid connects 4 or 8 neighbours, not {connect}",
                                  rm.connect.span)
                ok = False
            if not ok:
                return None
            return model.GridRoadmap(size, connect, rm.span)  # type: ignore[arg-type]
        case ast.RoadmapNone():
            return model.NoRoadmap(rm.span)
    raise AssertionError(rm)


def place_ref(state: CheckState, name: ast.Name) -> str | None:
    """A name that must be a place (in `start`, `link`)."""
    sym = state.symbols.get(name.ident)
    if sym is None:
        places = [s.name for s in state.symbols.values() if s.kind == "place"]
        state.diags.error(errors.UNKNOWN_NAME,
                          f"unknown place '{name.ident}'{did_you_mean(name.ident, places)}",
                          name.span)
        return None
    if sym.kind != "place":
        state.diags.error(errors.WRONG_KIND, f"'{name.ident}' is {a_kind(sym.kind)}, not a place",
                          name.span)
        return None
    return name.ident


def _distinct_places(state: CheckState) -> None:
    """Two names for one configuration would make one roadmap node twice (on a grid, one
    cell is one node whatever the heading)."""
    grid = isinstance(state.roadmap, model.GridRoadmap)
    seen: dict[tuple[object, ...], model.Place] = {}
    for place in state.places.values():
        key = (round(place.x, 9), round(place.y, 9)) + (() if grid else (place.facing,))
        first = seen.setdefault(key, place)
        if first is not place:
            state.diags.error(errors.ROADMAP_ERROR,
                              f"places '{first.name}' and '{place.name}' are the same "
                              f"{'grid node' if grid else 'configuration'} "
                              f"({fmt(place.x)}, {fmt(place.y)}); give one name to one place",
                              state.symbols[place.name].span)


def check_robot(state: CheckState) -> None:
    decl = state.robot_decl
    if decl is None:
        return
    state.robot_name = decl.name.ident
    owner = f"robot '{decl.name.ident}'"
    items = decl.items
    bodies = [i for i in items if isinstance(i, (ast.BodyDisc, ast.BodyUrdf))]
    roadmaps = [i for i in items if isinstance(i, (ast.RoadmapPrm, ast.RoadmapGrid,
                                                   ast.RoadmapNone))]
    starts = [i for i in items if isinstance(i, ast.StartPlace)]
    body = one_of(state, bodies, "a body (`body disc R` or `body urdf \"file\"`)", owner,
                  decl.name.span)
    if body is not None:
        state.body = check_body(state, body)
    roadmap = one_of(state, roadmaps, "a roadmap (`roadmap prm K seed S`, `roadmap grid H` "
                     "or `roadmap none`)", owner, decl.name.span)
    if roadmap is not None:
        state.roadmap = check_roadmap(state, roadmap)
    ev = const(state)
    for item in items:
        if isinstance(item, ast.PlaceDecl):
            x, y = ev.real(item.point.x), ev.real(item.point.y)
            facing = None if item.facing is None else ev.real(item.facing)
            if x is None or y is None or (item.facing is not None and facing is None):
                continue
            place = model.Place(item.name.ident, x, y, facing, item.span)
            if state.symbol(place.name, "place") and state.symbols[place.name].decl is item:
                state.places[place.name] = place
                check_place_geometry(state, place, item)
        elif isinstance(item, ast.LinkDecl):
            a, b = place_ref(state, item.a), place_ref(state, item.b)
            if a is not None and b is not None:
                if a == b:
                    state.diags.error(errors.ROADMAP_ERROR,
                                      f"a link joins two different places, not '{a}' to itself",
                                      item.span)
                else:
                    state.links.append(model.Link(a, b, item.span))
    _distinct_places(state)
    start = one_of(state, starts, "a start place (`start PLACE`)", owner, decl.name.span)
    if start is not None:
        state.start = place_ref(state, start.place)
        state.start_span = start.span
