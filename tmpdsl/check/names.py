"""Pass 1: collect every declared name into the checker's tables; report duplicates and a
missing or second robot, workspace or goal.

One namespace holds every spec-wide name: params, types, regions, obstacles, places, the
robot, agents, outlines, goals, requirements, assumptions, robot variables, robot actions and
enum values (a bare name in an expression may be any of them, so they must not collide).
Agent variables and actions live in their agent's own scope (`door.open`).
"""

from __future__ import annotations

from tmpdsl import errors, model
from tmpdsl.check.state import AgentInfo, CheckState, Symbol, SymbolKind, a_kind
from tmpdsl.source import Span
from tmpdsl.syntax import ast

# Names with a meaning of their own inside expressions and agent scopes.
RESERVED = frozenset({"at", "col", "row", "place", "bool", "true", "false"})


def declare(state: CheckState, name: ast.Name, kind: SymbolKind, decl: object) -> bool:
    """Add a spec-wide name; on a clash report it at the second declaration."""
    if name.ident in RESERVED:
        state.diags.error(errors.DUPLICATE_NAME,
                          f"'{name.ident}' is reserved and cannot name {a_kind(kind)}", name.span)
        return False
    prior = state.symbols.get(name.ident)
    if prior is not None:
        where = f" at line {prior.span.line}" if prior.span.line > 0 else ""
        state.diags.error(
            errors.DUPLICATE_NAME,
            f"'{name.ident}' is already declared as {a_kind(prior.kind)}{where}",
            name.span,
        )
        return False
    state.symbols[name.ident] = Symbol(name.ident, kind, name.span, decl)
    return True


def declare_local(state: CheckState, scope: dict[str, ast.VarDecl | ast.ActionDecl],
                  name: ast.Name, what: str, decl: ast.VarDecl | ast.ActionDecl,
                  owner: str) -> bool:
    """Add a name to an agent's scope (its variables and actions share one)."""
    if name.ident in RESERVED:
        state.diags.error(errors.DUPLICATE_NAME,
                          f"'{name.ident}' is reserved and cannot name {what}", name.span)
        return False
    if name.ident in scope:
        prior = scope[name.ident]
        state.diags.error(
            errors.DUPLICATE_NAME,
            f"'{name.ident}' is already declared in {owner} at line {prior.span.line}",
            name.span,
        )
        return False
    scope[name.ident] = decl
    return True


def enum_from(state: CheckState, values: ast.EnumType, type_name: str | None) -> model.EnumT:
    """Build an enum from `{a, b, c}` and make its values spec-wide names."""
    seen: dict[str, ast.Name] = {}
    for v in values.values:
        if v.ident in seen:
            state.diags.error(errors.DUPLICATE_NAME,
                              f"enum value '{v.ident}' is listed twice", v.span)
        else:
            seen[v.ident] = v
    enum = model.EnumT(type_name, tuple(seen))
    if not seen:
        state.diags.error(errors.BAD_RANGE, "an enum needs at least one value", values.span)
        return enum
    for ident, v in seen.items():
        owner = state.enum_of_value.get(ident)
        if owner is not None:
            if owner != enum:
                state.diags.error(
                    errors.DUPLICATE_NAME,
                    f"enum value '{ident}' already belongs to {describe_enum(owner)}",
                    v.span,
                )
            continue
        if declare(state, v, "enum value", enum):
            state.enum_of_value[ident] = enum
    state.register_enum(enum)
    return enum


def describe_enum(enum: model.EnumT) -> str:
    listing = "{" + ", ".join(enum.values) + "}"
    return f"type {enum.name} = {listing}" if enum.name else listing


def _inline_enums(state: CheckState, items: tuple[object, ...]) -> None:
    for item in items:
        if isinstance(item, ast.VarDecl) and isinstance(item.type, ast.EnumType):
            enum_from(state, item.type, None)
        if isinstance(item, ast.ActionDecl):
            for p in item.params:
                if isinstance(p.type, ast.EnumType):
                    enum_from(state, p.type, None)


def collect_names(state: CheckState) -> None:
    workspaces: list[ast.Workspace] = []
    goals = 0
    for decl in state.tree.decls:
        match decl:
            case ast.ParamDecl():
                declare(state, decl.name, "param", decl)
            case ast.TypeDecl():
                if declare(state, decl.name, "type", decl):
                    state.named_enums[decl.name.ident] = enum_from(
                        state, decl.values, decl.name.ident)
            case ast.Workspace():
                workspaces.append(decl)
                if len(workspaces) > 1:
                    state.diags.error(
                        errors.DUPLICATE_NAME,
                        f"a second workspace block; the first is at line "
                        f"{workspaces[0].span.line}", _head(decl.span))
                    continue
                for item in decl.items:
                    if isinstance(item, ast.RegionDecl):
                        declare(state, item.name, "region", item)
                    elif isinstance(item, ast.ObstacleDecl):
                        declare(state, item.name, "obstacle", item)
            case ast.RobotDecl():
                if state.robot_decl is not None:
                    state.diags.error(
                        errors.ROBOT_COUNT,
                        f"a second robot '{decl.name.ident}'; a spec has exactly one robot "
                        f"(the first, '{state.robot_decl.name.ident}', is at line "
                        f"{state.robot_decl.span.line})", decl.name.span)
                    continue
                state.robot_decl = decl
                declare(state, decl.name, "robot", decl)
                for r_item in decl.items:
                    if isinstance(r_item, ast.PlaceDecl):
                        declare(state, r_item.name, "place", r_item)
                    elif isinstance(r_item, ast.VarDecl):
                        declare(state, r_item.name, "var", r_item)
                    elif isinstance(r_item, ast.ActionDecl) and declare(
                            state, r_item.name, "action", r_item):
                        state.robot_action_decls[r_item.name.ident] = r_item
                _inline_enums(state, decl.items)
            case ast.AgentDecl():
                if not declare(state, decl.name, "agent", decl):
                    continue
                info = AgentInfo(decl)
                state.agents[decl.name.ident] = info
                scope: dict[str, ast.VarDecl | ast.ActionDecl] = {}
                owner = f"agent '{decl.name.ident}'"
                for a_item in decl.items:
                    if isinstance(a_item, ast.VarDecl):
                        if declare_local(state, scope, a_item.name, "a variable", a_item, owner):
                            info.var_decls[a_item.name.ident] = a_item
                    elif isinstance(a_item, ast.ActionDecl) and declare_local(
                            state, scope, a_item.name, "an action", a_item, owner):
                        info.action_decls[a_item.name.ident] = a_item
                _inline_enums(state, decl.items)
            case ast.OutlineDecl():
                declare(state, decl.name, "outline", decl)
            case ast.GoalDecl():
                goals += 1
                declare(state, decl.name, "goal", decl)
            case ast.RequireDecl():
                declare(state, decl.name, "require", decl)
            case ast.AssumeDecl():
                declare(state, decl.name, "assume", decl)
            case _:
                raise AssertionError(f"unhandled declaration {type(decl).__name__}")
    where = state.whole_file_span()
    if state.robot_decl is None:
        state.diags.error(errors.ROBOT_COUNT,
                          "the spec declares no robot; it needs exactly one `robot` block", where)
    if not workspaces:
        state.diags.error(errors.MISSING_MEMBER,
                          "the spec has no `workspace` block (bounds, regions, obstacles)",
                          where)
    if goals == 0:
        state.diags.error(errors.MISSING_MEMBER,
                          "the spec has no goal; add `goal NAME: eventually E`", where)


def _head(span: Span) -> Span:
    """The first line of a multi-line declaration, for a caret that reads well."""
    if span.end_line == span.line:
        return span
    return Span(span.line, span.col, span.line, span.col + 9)
