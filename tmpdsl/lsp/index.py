"""An editor's index over a spec's AST: declarations, the name each identifier refers to, and
what is in scope at a cursor, for `tmpdsl.lsp.server` (hover, definition, symbols, completion).

Built from the AST alone, so it works on specs with semantic errors; scopes mirror the
checker's (`tmpdsl.check.names`): one spec-wide namespace, agent variables and actions in
their agent's scope, action parameters in their action. Positions are the AST's: 1-based
line and column in code points. Nothing here imports pygls.
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

from tmpdsl import model
from tmpdsl.source import NO_SPAN, Source, Span
from tmpdsl.syntax import ast
from tmpdsl.tree import Node

SymbolKind = Literal[
    "param", "type", "enum value", "workspace", "region", "obstacle", "robot", "agent",
    "place", "var", "action", "action param", "outline", "unknown", "goal", "require",
    "assume", "builtin",
]


@dataclass(frozen=True, eq=False)
class Symbol:
    """A declared name. `span` is the name itself; `decl_span` the whole declaration."""

    name: str
    kind: SymbolKind
    span: Span
    decl_span: Span
    detail: str  # the declaration as written (its head, for blocks)
    owner: str | None = None  # the robot, agent or action that declares it
    children: tuple[Symbol, ...] = ()
    doc: str = ""  # for builtins: what the name means


@dataclass(frozen=True, slots=True)
class Reference:
    """One identifier in the text and the symbol it names (None when unresolved)."""

    span: Span
    symbol: Symbol | None


def _builtin(name: str, detail: str, doc: str) -> Symbol:
    return Symbol(name, "builtin", NO_SPAN, NO_SPAN, detail, doc=doc)


AT = _builtin("at", "at: place", "The robot's current place; `at := p` moves it along a "
              "roadmap edge to `p`.")
COL = _builtin("col", "col: int", "The agent's cell column in its region's grid (0 at the "
               "region's left edge).")
ROW = _builtin("row", "row: int", "The agent's cell row in its region's grid (0 at the "
               "region's bottom edge).")
PLACE_TYPE = _builtin("place", "place", "The type of the robot's places (roadmap nodes).")
BOOL_TYPE = _builtin("bool", "bool", "The boolean type: `true` or `false`.")
BUILTIN_FUNCTIONS = {
    "distance": _builtin("distance", "distance(A, B): real",
                         "Euclidean distance in metres between the positions of the robot, an "
                         "agent, a place or a region's nearest point. An agent array stands for "
                         "every member."),
    "adjacent": _builtin("adjacent", "adjacent(p: place): bool",
                         "True when a roadmap edge joins `at` and `p`."),
    "length": _builtin("length", "length(p: place): real",
                       "The length in metres of the roadmap edge from `at` to `p`."),
    **{name: _builtin(name, f"{name}(x): int", f"{doc} (a constant function, evaluated at "
                      "compile time: where an integer is needed, e.g. `ceil(N / 10)`).")
       for name, doc in (("ceil", "The least integer not below x"),
                         ("floor", "The greatest integer not above x"),
                         ("round", "x rounded to the nearest integer"))},
}

# What each keyword means, for hover; completion offers them by context (`keywords_at`).
KEYWORDS: dict[str, str] = {
    "param": "`param NAME = NUMBER` — a compile-time constant, overridable with `-D NAME=VALUE`.",
    "type": "`type NAME = {a, b, c}` — a named enumeration for variables and action parameters.",
    "workspace": "`workspace { … }` — the bounds, regions and static obstacles, in metres.",
    "bounds": "`bounds (x0, y0) .. (x1, y1)` — the workspace rectangle.",
    "region": "`region NAME = rect (x0, y0) .. (x1, y1) [cells C x R]` — a named area; "
              "`cells` splits it into a grid agents move on.",
    "rect": "`rect (x0, y0) .. (x1, y1)` — an axis-aligned rectangle.",
    "cells": "`cells C x R` — split a region into C columns and R rows.",
    "x": "`cells C x R` — columns x rows.",
    "obstacle": "`obstacle NAME = box (x0, y0) .. (x1, y1) [height H]` — static, solid "
                "collision geometry.",
    "box": "`box (x0, y0) .. (x1, y1)` — an obstacle's footprint.",
    "height": "`height H` — makes an obstacle a 3-D box from the floor (for URDF models).",
    "robot": "`robot NAME { … }` — the controllable robot: body, roadmap, places, variables, "
             "actions. Exactly one per spec.",
    "agent": "`agent NAME[K] { … }` — an uncontrollable agent (or K identical ones): its "
             "body, moves, start, variables and actions.",
    "body": "`body disc R` or `body urdf \"file\"` — the collision shape.",
    "disc": "`disc R` — a disc of radius R metres.",
    "urdf": "`urdf \"file\"` — a URDF robot model, path relative to the spec.",
    "roadmap": "`roadmap prm K seed S [connect M] [range R]`, `roadmap grid H [connect 4|8]` or "
               "`roadmap none` — how the placement graph is made.",
    "prm": "`prm K seed S [connect M] [range R]` — K sampled configurations, each joined to "
           "up to M "
           "(default 8) nearest neighbours.",
    "grid": "`grid H [connect 4|8]` — a node at the centre of every free H×H cell.",
    "none": "`roadmap none` — the graph is exactly the named places and the links.",
    "seed": "`seed S` — the roadmap sampler's seed: same spec and seed, same graph.",
    "connect": "`connect M` — how many neighbours each roadmap node is joined to.",
    "range": "`range R` (extension) — no PRM edge longer than R metres: the robot's reach "
             "per round.",
    "link": "`link a -- b` — an explicit roadmap edge, checked for collisions.",
    "place": "`place NAME = (x, y) [facing DEG]` — a named placement (a roadmap node); also "
             "the type of places.",
    "facing": "`facing DEG` — the placement's heading in degrees.",
    "start": "`start PLACE` (robot), `start in REGION` or `start at (col, row)` (agent) — the "
             "initial state.",
    "var": "`var NAME: bool | LO..HI | {a, b} = INIT` — a discrete state variable.",
    "bool": "The boolean type: `true` or `false`.",
    "action": "`action NAME[(param: TYPE, …)] { pre EXPR; eff ASSIGN; … }` — a move chosen "
              "each round (by the policy for the robot, freely for an agent).",
    "pre": "`pre EXPR` — the action is enabled only where EXPR holds (default true).",
    "eff": "`eff x := e; y -= 1` — the action's effects, applied at once, reading the old state.",
    "moves": "`moves in REGION step S` — each round the agent moves up to S cells along each "
             "axis, inside REGION's grid.",
    "step": "`step S` — the most cells an agent moves per round along each axis.",
    "in": "`A in REGION` — the position of A is inside REGION; also `moves in`, `start in`.",
    "outline": "`outline NAME = REGEX` — the robot may only perform prefixes of these action "
               "sequences (`,` sequence, `|` choice, `*`, `+`, `?`; `?x` an unknown).",
    "goal": "`goal NAME: eventually E` — liveness: every play must reach a state where E holds.",
    "require": "`require NAME: always E` — E must hold in every state until a goal is reached.",
    "assume": "`assume NAME: initially E | always E` — restricts the initial states or the "
              "environment's moves.",
    "eventually": "`eventually E` — E holds in some reachable state of every play.",
    "always": "`always E` — E holds in every state (`always eventually E`: recurrence).",
    "initially": "`initially E` — E holds in the initial state.",
    "and": "Boolean conjunction.",
    "or": "Boolean disjunction.",
    "not": "Boolean negation.",
    "implies": "`A implies B` — if A then B.",
    "true": "The boolean literal true.",
    "false": "The boolean literal false.",
    "at": AT.doc,
    "col": COL.doc,
    "row": ROW.doc,
    **{name: f"`{sym.detail}` — {sym.doc}" for name, sym in BUILTIN_FUNCTIONS.items()},
}

IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


# ---------------------------------------------------------------- the index


@dataclass
class SpecIndex:
    """Declarations (as a tree, for document symbols) and every identifier's target."""

    symbols: tuple[Symbol, ...]
    references: list[Reference]  # sorted by start position
    global_scope: dict[str, Symbol]
    agent_scopes: dict[str, dict[str, Symbol]]
    action_scopes: dict[tuple[str, str], dict[str, Symbol]]  # (owner, action) -> params
    _starts: list[tuple[int, int]] = field(default_factory=list, repr=False)

    def reference_at(self, line: int, col: int) -> Reference | None:
        """The identifier under a 1-based (line, col); the one just before the cursor when the
        cursor sits right after a name."""
        i = bisect.bisect_right(self._starts, (line, col)) - 1
        touching = None
        for ref in self.references[max(0, i - 1): i + 1]:
            s = ref.span
            if s.line == line and s.col <= col < s.end_col:
                return ref
            if s.line == line and col == s.end_col:
                touching = ref
        return touching

    def references_to(self, symbol: Symbol) -> list[Reference]:
        return [r for r in self.references if r.symbol is symbol]

    def flat_symbols(self) -> Iterator[Symbol]:
        def walk(syms: tuple[Symbol, ...]) -> Iterator[Symbol]:
            for s in syms:
                yield s
                yield from walk(s.children)
        return walk(self.symbols)

    def names_in_scope(self, agent: str | None, action: str | None) -> list[Symbol]:
        """Names a bare identifier may take inside `agent` (None: the robot or top level)
        and `action`; inner scopes shadow outer ones."""
        visible: dict[str, Symbol] = dict(self.global_scope)
        if agent is not None:
            visible.update(self.agent_scopes.get(agent, {}))
        if action is not None:
            visible.update(self.action_scopes.get((agent or self._robot_name(), action), {}))
        visible["at"] = AT
        return sorted(visible.values(), key=lambda s: s.name)

    def agent_fields(self, agent: str) -> list[Symbol]:
        """What may follow `agent.`: its variables, `col` and `row`."""
        own = [s for s in self.agent_scopes.get(agent, {}).values() if s.kind == "var"]
        return sorted(own, key=lambda s: s.name) + [COL, ROW]

    def _robot_name(self) -> str:
        return next((s.name for s in self.symbols if s.kind == "robot"), "")


def build_index(tree: ast.Spec, source: Source) -> SpecIndex:
    return _Indexer(source).build(tree)


class _Indexer:
    def __init__(self, source: Source):
        self.source = source
        self.line_starts = [0]
        for m in re.finditer("\n", source.text):
            self.line_starts.append(m.end())
        self.global_scope: dict[str, Symbol] = {}
        self.agent_scopes: dict[str, dict[str, Symbol]] = {}
        self.action_scopes: dict[tuple[str, str], dict[str, Symbol]] = {}
        self.refs: list[Reference] = []
        self.declared: dict[int, Symbol] = {}  # id(Name node) -> the symbol it declares

    # -- text

    def text_of(self, span: Span) -> str:
        if span.line <= 0:
            return ""
        start = self.line_starts[span.line - 1] + span.col - 1
        end = self.line_starts[min(span.end_line, len(self.line_starts)) - 1] + span.end_col - 1
        return self.source.text[start:end]

    def head(self, span: Span) -> str:
        """A declaration as written, up to its block's `{`, on one line."""
        text = re.sub(r"#[^\n]*", "", self.text_of(span))
        if re.match(r"\s*(workspace|robot|agent|action)\b", text):
            depth = 0  # the block's `{` is the first outside the parameters' parentheses
            for i, ch in enumerate(text):
                depth += {"(": 1, ")": -1}.get(ch, 0)
                if ch == "{" and depth == 0:
                    text = text[:i]
                    break
        text = " ".join(text.split())
        return text if len(text) <= 120 else text[:117] + "..."

    # -- declarations

    def symbol(self, name: ast.Name, kind: SymbolKind, decl: object, *, owner: str | None = None,
               children: tuple[Symbol, ...] = (), detail: str | None = None) -> Symbol:
        span = getattr(decl, "span", name.span)
        sym = Symbol(name.ident, kind, name.span, span,
                     self.head(span) if detail is None else detail, owner, children)
        self.declared[id(name)] = sym
        return sym

    def declare(self, scope: dict[str, Symbol], sym: Symbol) -> Symbol:
        scope.setdefault(sym.name, sym)  # the first declaration wins, as in the checker
        return sym

    def enum_values(self, t: ast.TypeExpr | ast.EnumType, owner: str,
                    type_name: str | None = None) -> tuple[Symbol, ...]:
        """The values of `{a, b}`: spec-wide names, typed `a: Mode` (a named type) or
        `a: {a, b}` (inline in `owner`'s declaration)."""
        if not isinstance(t, ast.EnumType):
            return ()
        shown = type_name or "{" + ", ".join(v.ident for v in t.values) + "}"
        return tuple(
            self.declare(self.global_scope,
                         self.symbol(v, "enum value", v, owner=owner, detail=f"{v.ident}: {shown}"))
            for v in t.values
        )

    def var(self, item: ast.VarDecl, scope: dict[str, Symbol], owner: str) -> Symbol:
        values = self.enum_values(item.type, item.name.ident)
        return self.declare(scope, self.symbol(item.name, "var", item, owner=owner,
                                               children=values))

    def action(self, item: ast.ActionDecl, scope: dict[str, Symbol], owner: str) -> Symbol:
        params: dict[str, Symbol] = {}
        children = []
        for p in item.params:
            values = self.enum_values(p.type, p.name.ident)
            children.append(self.declare(params, self.symbol(
                p.name, "action param", p, owner=item.name.ident, children=values)))
        self.action_scopes.setdefault((owner, item.name.ident), params)
        return self.declare(scope, self.symbol(item.name, "action", item, owner=owner,
                                               children=tuple(children)))

    def declarations(self, tree: ast.Spec) -> list[Symbol]:
        g = self.global_scope
        top: list[Symbol] = []
        for decl in tree.decls:
            if isinstance(decl, ast.ParamDecl):
                top.append(self.declare(g, self.symbol(decl.name, "param", decl)))
            elif isinstance(decl, ast.TypeDecl):
                sym = self.symbol(decl.name, "type", decl,
                                  children=self.enum_values(decl.values, decl.name.ident,
                                                            decl.name.ident))
                top.append(self.declare(g, sym))
            elif isinstance(decl, ast.Workspace):
                top.append(self.workspace(decl))
            elif isinstance(decl, ast.RobotDecl):
                top.append(self.robot_decl(decl))
            elif isinstance(decl, ast.AgentDecl):
                top.append(self.agent_decl(decl))
            elif isinstance(decl, ast.OutlineDecl):
                top.append(self.declare(g, self.symbol(decl.name, "outline", decl,
                                                       children=self.unknowns(decl))))
            elif isinstance(decl, (ast.GoalDecl, ast.RequireDecl, ast.AssumeDecl)):
                kind: SymbolKind = ("goal" if isinstance(decl, ast.GoalDecl) else
                                    "require" if isinstance(decl, ast.RequireDecl) else "assume")
                top.append(self.declare(g, self.symbol(decl.name, kind, decl)))
        return top

    def workspace(self, decl: ast.Workspace) -> Symbol:
        members = []
        for item in decl.items:
            if isinstance(item, (ast.RegionDecl, ast.ObstacleDecl)):
                kind: SymbolKind = "region" if isinstance(item, ast.RegionDecl) else "obstacle"
                members.append(self.declare(self.global_scope, self.symbol(item.name, kind, item)))
        return Symbol("workspace", "workspace", _first_word(decl.span), decl.span, "workspace",
                      children=tuple(members))

    def robot_decl(self, decl: ast.RobotDecl) -> Symbol:
        g, robot = self.global_scope, decl.name.ident
        members = []
        for item in decl.items:
            if isinstance(item, ast.PlaceDecl):
                members.append(self.declare(g, self.symbol(item.name, "place", item, owner=robot)))
            elif isinstance(item, ast.VarDecl):
                members.append(self.var(item, g, robot))
            elif isinstance(item, ast.ActionDecl):
                members.append(self.action(item, g, robot))
        return self.declare(g, self.symbol(decl.name, "robot", decl, children=tuple(members)))

    def agent_decl(self, decl: ast.AgentDecl) -> Symbol:
        agent = decl.name.ident
        scope = self.agent_scopes.setdefault(agent, {})
        members = []
        for item in decl.items:
            if isinstance(item, ast.VarDecl):
                members.append(self.var(item, scope, agent))
            elif isinstance(item, ast.ActionDecl):
                members.append(self.action(item, scope, agent))
        return self.declare(self.global_scope,
                            self.symbol(decl.name, "agent", decl, children=tuple(members)))

    def unknowns(self, decl: ast.OutlineDecl) -> tuple[Symbol, ...]:
        """`?x` in an outline: its first occurrence declares it, the others refer to it."""
        first: dict[str, Symbol] = {}
        for node in decl.regex.walk():
            if isinstance(node, ast.Unknown):
                sym = first.get(node.name)
                if sym is None:
                    sym = first[node.name] = Symbol(
                        node.name, "unknown", node.span, node.span,
                        f"?{node.name}: chosen by the policy", owner=decl.name.ident)
                self.refs.append(Reference(node.span, sym))
        return tuple(first.values())

    # -- references

    def resolve(self, ident: str, agent: str | None, action: str | None,
                prefer: tuple[SymbolKind, ...] = ()) -> Symbol | None:
        scopes = []
        if action is not None:
            scopes.append(self.action_scopes.get((agent or self.robot, action), {}))
        if agent is not None:
            scopes.append(self.agent_scopes.get(agent, {}))
        scopes.append(self.global_scope)
        if prefer:
            for scope in scopes:
                sym = scope.get(ident)
                if sym is not None and sym.kind in prefer:
                    return sym
        for scope in scopes:
            if ident in scope:
                return scope[ident]
        if ident == "at":
            return AT
        return None

    def name(self, node: ast.Name, agent: str | None, action: str | None,
             prefer: tuple[SymbolKind, ...] = ()) -> None:
        sym = self.declared.get(id(node))
        if sym is None:
            sym = self.resolve(node.ident, agent, action, prefer)
        self.refs.append(Reference(node.span, sym))

    def visit(self, node: object, agent: str | None, action: str | None) -> None:
        """Every identifier under `node`, resolved in the scope of `agent` and `action`."""
        if isinstance(node, ast.Name):
            self.name(node, agent, action)
        elif isinstance(node, ast.Attr):
            self.visit(node.base, agent, action)
            self.refs.append(Reference(node.attr_span, self.field(node, agent, action)))
        elif isinstance(node, ast.Call):
            self.refs.append(Reference(node.func_span, BUILTIN_FUNCTIONS.get(node.func)))
            for arg in node.args:
                self.visit(arg, agent, action)
        elif isinstance(node, ast.NamedType):
            builtin = {"place": PLACE_TYPE, "bool": BOOL_TYPE}.get(node.name.ident)
            if builtin is not None:
                self.refs.append(Reference(node.name.span, builtin))
            else:
                self.name(node.name, agent, action, ("type",))
        elif isinstance(node, ast.InRegion):
            self.visit(node.subject, agent, action)
            self.name(node.region, agent, action, ("region",))
        elif isinstance(node, (ast.Moves, ast.StartIn)):
            self.name(node.region, agent, action, ("region",))
            for child in _children(node):
                if child is not node.region:
                    self.visit(child, agent, action)
        elif isinstance(node, (ast.StartPlace, ast.LinkDecl)):
            for child in _children(node):
                if isinstance(child, ast.Name):
                    self.name(child, agent, action, ("place",))
        elif isinstance(node, ast.OAction):
            self.name(node.name, agent, action, ("action",))
            for oarg in node.args or ():
                self.visit(oarg, agent, action)
        elif isinstance(node, ast.Unknown):
            pass  # indexed with its outline
        elif isinstance(node, ast.AgentDecl):
            self.name(node.name, None, None)
            if node.count is not None:
                self.visit(node.count, None, None)
            for agent_item in node.items:
                self.visit(agent_item, node.name.ident, None)
        elif isinstance(node, ast.ActionDecl):
            self.name(node.name, agent, None)
            for child in (*node.params, *node.body):
                self.visit(child, agent, node.name.ident)
        else:
            for child in _children(node):
                self.visit(child, agent, action)

    def field(self, node: ast.Attr, agent: str | None, action: str | None) -> Symbol | None:
        """`base.attr`: a variable of the agent `base` names (or of this agent), or col/row."""
        base = node.base.base if isinstance(node.base, ast.Index) else node.base
        owner = None
        if isinstance(base, ast.Name):
            target = self.resolve(base.ident, agent, action)
            if target is not None and target.kind == "agent":
                owner = target.name
        if node.attr in ("col", "row"):
            return COL if node.attr == "col" else ROW
        if owner is None:
            return None
        sym = self.agent_scopes.get(owner, {}).get(node.attr)
        return sym if sym is not None and sym.kind == "var" else None

    @property
    def robot(self) -> str:
        return next((s.name for s in self.global_scope.values() if s.kind == "robot"), "")

    def build(self, tree: ast.Spec) -> SpecIndex:
        top = self.declarations(tree)
        for decl in tree.decls:
            self.visit(decl, None, None)
        refs = sorted(self.refs, key=lambda r: (r.span.line, r.span.col))
        return SpecIndex(tuple(top), refs, self.global_scope, self.agent_scopes,
                         self.action_scopes, [(r.span.line, r.span.col) for r in refs])


def _children(node: object) -> Iterator[Node]:
    """The AST nodes directly under `node` (nothing under a leaf value such as None)."""
    return node.children() if isinstance(node, Node) else iter(())


def _first_word(span: Span) -> Span:
    return Span(span.line, span.col, span.line, span.col + len("workspace"))


# ---------------------------------------------------------------- hover text


def describe(sym: Symbol, checked: model.Spec | None) -> str:
    """Markdown for hovering a name: its declaration as written, what it is, its type."""
    if sym.kind == "builtin":
        return f"```tmp\n{sym.detail}\n```\n{sym.doc}"
    facts = _facts(sym, checked)
    lines = [f"```tmp\n{sym.detail}\n```", _what(sym)]
    if facts:
        lines.append(facts)
    if sym.span.line > 0:
        lines.append(f"Declared at line {sym.span.line}.")
    return "\n\n".join(lines)


def _what(sym: Symbol) -> str:
    owner = f" of `{sym.owner}`" if sym.owner else ""
    return {
        "param": "*parameter* (a compile-time constant)",
        "type": "*enumeration type*",
        "enum value": f"*enum value*{owner}",
        "workspace": "*workspace*",
        "region": "*region*",
        "obstacle": "*obstacle* (static collision geometry)",
        "robot": "*robot* (controllable)",
        "agent": "*agent* (uncontrollable)",
        "place": f"*place*{owner}",
        "var": f"*variable*{owner}",
        "action": f"*action*{owner}",
        "action param": f"*parameter* of action `{sym.owner}`",
        "outline": "*outline* (allowed robot action sequences)",
        "unknown": f"*unknown* of outline `{sym.owner}`, chosen by the policy",
        "goal": "*goal* (liveness)",
        "require": "*requirement* (safety)",
        "assume": "*assumption* about the environment",
    }.get(sym.kind, sym.kind)


def type_text(t: model.Type) -> str:
    if isinstance(t, model.BoolT):
        return "bool"
    if isinstance(t, model.IntT):
        if t.lo is not None and t.hi is not None:
            return f"integer {t.lo}..{t.hi}"
        return "integer"
    if isinstance(t, model.RealT):
        return "real"
    if isinstance(t, model.EnumT):
        values = "{" + ", ".join(t.values) + "}"
        return f"{t.name} = {values}" if t.name else values
    return "place"


def _facts(sym: Symbol, checked: model.Spec | None) -> str:
    """Types and values from the checked model (None when the spec has errors)."""
    if checked is None:
        return ""
    if sym.kind == "param":
        value = dict(checked.params).get(sym.name)
        if value is None:
            return ""
        kind = "integer" if isinstance(value, int) else "real"
        return f"Type: {kind}; value: `{value}`"
    if sym.kind == "var":
        var = _find_var(checked, sym)
        if var is None:
            return ""
        init = str(var.init).lower() if isinstance(var.init, bool) else str(var.init)
        return f"Type: {type_text(var.domain)}; initially `{init}`"
    if sym.kind == "place":
        place = next((p for p in checked.robot.places if p.name == sym.name), None)
        if place is None:
            return ""
        facing = f", facing {place.facing:g}°" if place.facing is not None else ""
        return f"Type: place at ({place.x:g}, {place.y:g}){facing}"
    if sym.kind == "region":
        region = next((r for r in checked.workspace.regions if r.name == sym.name), None)
        if region is None:
            return ""
        r = region.rect
        cells = f"; {region.cells[0]} x {region.cells[1]} cells" if region.cells else ""
        return f"Type: region ({r.x0:g}, {r.y0:g}) .. ({r.x1:g}, {r.y1:g}){cells}"
    if sym.kind == "agent":
        agent = next((a for a in checked.agents if a.name == sym.name), None)
        if agent is None:
            return ""
        members = ", ".join(name for name, _ in agent.members)
        return f"Members: {members}"
    if sym.kind == "action param":
        for owner in _all_actions(checked):
            if owner.name == sym.owner:
                p = next((p for p in owner.params if p.name == sym.name), None)
                if p is not None:
                    return f"Type: {type_text(p.type)}"
        return ""
    if sym.kind == "action":
        action = next((a for a in _all_actions(checked, sym.owner) if a.name == sym.name), None)
        if action is None:
            return ""
        params = ", ".join(f"{p.name}: {type_text(p.type)}" for p in action.params)
        return f"Signature: `{sym.name}({params})`, {len(action.effects)} effect(s)"
    if sym.kind == "enum value":
        enum = next((e for e in checked.enums if sym.name in e.values), None)
        return f"Type: {type_text(enum)}" if enum is not None else ""
    return ""


def _all_actions(checked: model.Spec, owner: str | None = None) -> list[model.Action]:
    actions: list[model.Action] = []
    if owner is None or owner == checked.robot.name:
        actions.extend(checked.robot.actions)
    for agent in checked.agents:
        if owner is None or owner == agent.name:
            actions.extend(agent.actions)
    return actions


def _find_var(checked: model.Spec, sym: Symbol) -> model.Var | None:
    if sym.owner == checked.robot.name:
        return next((v for v in checked.robot.vars if v.name == sym.name), None)
    agent = next((a for a in checked.agents if a.name == sym.owner), None)
    if agent is None:
        return None
    return next((v for v in agent.vars if v.name == sym.name), None)


# ---------------------------------------------------------------- cursor context (lexical)


@dataclass(frozen=True, slots=True)
class Context:
    """Where the cursor is, found from the text alone (it may not parse while being typed)."""

    block: Literal["top", "workspace", "robot", "agent", "action", "enum"]
    agent: str | None  # the enclosing agent block
    action: str | None  # the enclosing action block
    statement: tuple[str, ...]  # the words of the statement so far, before the cursor's word
    prefix: str  # the part of the word under the cursor before it
    after_dot: str | None  # `chef.` / `chef[0].`: the base's name
    after_question: bool  # `?x` in an outline


_TOKEN = re.compile(r'#[^\n]*|"[^"\n]*"?|[A-Za-z_][A-Za-z0-9_]*|[{};\n]|\S')


def context_at(text: str, line: int, col: int) -> Context:
    """The block, statement and word before a 1-based (line, col)."""
    lines = text.split("\n")
    before = "\n".join(lines[: line - 1] + [lines[line - 1][: col - 1] if line <= len(lines)
                                             else ""])
    m = re.search(r"[A-Za-z_][A-Za-z0-9_]*\Z", before)
    prefix = m.group(0) if m else ""
    head = before[: len(before) - len(prefix)]
    stack: list[tuple[str, str | None]] = []  # (block kind, its name)
    statement: list[str] = []
    for tok in _TOKEN.findall(head):
        if tok.startswith("#"):
            continue
        if tok == "{":
            stack.append(_block_of(statement))
            statement = []
        elif tok == "}":
            if stack:
                stack.pop()
            statement = []
        elif tok in (";", "\n"):
            if not stack or stack[-1][0] != "enum":
                statement = []
        else:
            statement.append(tok)
    block = stack[-1][0] if stack else "top"
    agent = next((name for kind, name in stack if kind == "agent"), None)
    action = next((name for kind, name in reversed(stack) if kind == "action"), None)
    dot = re.search(r"([A-Za-z_][A-Za-z0-9_]*)\s*(\[[^\]]*\])?\s*\.[ \t]*\Z", head)
    after_dot = dot.group(1) if dot and not head.endswith("..") else None
    return Context(block, agent, action, tuple(statement), prefix, after_dot,  # type: ignore[arg-type]
                   head.endswith("?"))


def _block_of(statement: list[str]) -> tuple[str, str | None]:
    """The block a `{` opens, from the statement before it: `robot pr2 {`, `action move(…) {`;
    any other brace is an enum's `{a, b}`."""
    words = [w for w in statement if IDENT.fullmatch(w)]
    if words and words[0] in ("workspace", "robot", "agent", "action"):
        return words[0], words[1] if len(words) > 1 else None
    return "enum", None


STATEMENT_KEYWORDS: dict[str, tuple[str, ...]] = {
    "top": ("param", "type", "workspace", "robot", "agent", "outline", "goal", "require",
            "assume"),
    "workspace": ("bounds", "region", "obstacle"),
    "robot": ("body", "roadmap", "place", "link", "start", "var", "action"),
    "agent": ("body", "moves", "start", "var", "action"),
    "action": ("pre", "eff"),
    "enum": (),
}

# Keywords that may follow a statement's first word (besides expressions).
FOLLOWING_KEYWORDS: dict[str, tuple[str, ...]] = {
    "region": ("rect", "cells", "x"),
    "obstacle": ("box", "height"),
    "body": ("disc", "urdf"),
    "roadmap": ("prm", "grid", "none", "seed", "connect", "range"),
    "place": ("facing",),
    "start": ("in", "at"),
    "moves": ("in", "step"),
    "var": ("bool",),
    "goal": ("eventually", "always"),
    "require": ("always",),
    "assume": ("initially", "always"),
}

EXPRESSION_KEYWORDS = ("and", "or", "not", "implies", "in", "true", "false", "at",
                       *BUILTIN_FUNCTIONS)

# Statements whose words after the first are expressions (where names make sense).
_WITH_EXPRESSIONS = {"param", "region", "obstacle", "bounds", "body", "roadmap", "place",
                     "link", "start", "var", "action", "pre", "eff", "moves", "outline",
                     "goal", "require", "assume", "agent"}


def keywords_at(ctx: Context) -> tuple[str, ...]:
    """The keywords that may be typed at the cursor."""
    if ctx.after_dot is not None or ctx.after_question:
        return ()
    if not ctx.statement:
        return STATEMENT_KEYWORDS[ctx.block]
    first = ctx.statement[0]
    following = FOLLOWING_KEYWORDS.get(first, ())
    if first == "action" and ctx.statement[-1] == ":":
        following = ("place", "bool")
    if first in ("eff", "pre") or ctx.block == "action":
        return following + EXPRESSION_KEYWORDS
    return following + (EXPRESSION_KEYWORDS if first in _WITH_EXPRESSIONS else ())


def wants_names(ctx: Context) -> bool:
    """Whether the cursor is where a name may stand (not where a new name is declared)."""
    if ctx.after_dot is not None or ctx.after_question:
        return True
    if not ctx.statement:
        return ctx.block == "action"  # `eff x := …` has no statement keyword once inside eff
    first = ctx.statement[0]
    declaring = first in ("param", "type", "region", "obstacle", "place", "var", "action",
                          "robot", "agent", "outline", "goal", "require", "assume")
    return not (declaring and len(ctx.statement) == 1) and ctx.block != "enum"
