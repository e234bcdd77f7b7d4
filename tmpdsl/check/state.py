"""The checker's working state: the AST going in, the symbol tables and model pieces the passes
build, and the diagnostics sink. Each pass reads what earlier passes left here and adds its own.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import field
from typing import Literal

from tmpdsl import model
from tmpdsl.source import Diagnostics, Source, Span
from tmpdsl.syntax import ast
from tmpdsl.tree import Record, Struct, record, struct

SymbolKind = Literal[
    "param", "type", "region", "obstacle", "place", "robot", "agent", "outline", "goal",
    "require", "assume", "var", "action", "enum value",
]


@record
class Symbol(Record):
    """A name in the spec-wide namespace and what it names."""

    name: str
    kind: SymbolKind
    span: Span
    decl: object  # the AST node that declares it (ParamDecl, RegionDecl, PlaceDecl, ...)


@struct
class AgentInfo(Struct):
    """What the checker knows about one `agent` declaration while checking."""

    decl: ast.AgentDecl
    count: int | None = None           # None for a lone agent
    count_ok: bool = True              # False when the `[K]` did not check (members unknown)
    vars: dict[str, model.Var] = field(default_factory=dict)
    var_decls: dict[str, ast.VarDecl] = field(default_factory=dict)
    action_decls: dict[str, ast.ActionDecl] = field(default_factory=dict)
    action_params: dict[str, tuple[model.ParamSpec, ...]] = field(default_factory=dict)
    moves: model.Moves | None = None
    moves_region: model.Region | None = None
    start: model.StartIn | model.StartAt | None = None
    body_radius: float | None = None
    actions: tuple[model.Action, ...] = ()

    @property
    def name(self) -> str:
        return self.decl.name.ident

    @property
    def is_array(self) -> bool:
        return self.decl.count is not None

    @property
    def has_cell(self) -> bool:
        return self.decl is not None and any(isinstance(i, ast.Moves) for i in self.decl.items)


@struct
class CheckState(Struct):
    tree: ast.Spec
    source: Source
    overrides: list[tuple[str, str]]
    diags: Diagnostics = field(default_factory=Diagnostics)

    # names.py
    symbols: dict[str, Symbol] = field(default_factory=dict)
    robot_decl: ast.RobotDecl | None = None
    agents: dict[str, AgentInfo] = field(default_factory=dict)
    enum_of_value: dict[str, model.EnumT] = field(default_factory=dict)
    named_enums: dict[str, model.EnumT] = field(default_factory=dict)
    enums: list[model.EnumT] = field(default_factory=list)  # every enum, first use order

    # constants.py
    params: dict[str, int | float] = field(default_factory=dict)
    # The `constants.ConstEval` that `fold_params` leaves; typed loosely here so that this
    # module, which every pass imports, imports none of them (`constants.const` narrows it).
    const: object | None = None

    # geometry.py
    bounds: model.Rect | None = None
    regions: dict[str, model.Region] = field(default_factory=dict)
    obstacles: dict[str, model.Obstacle] = field(default_factory=dict)
    workspace_span: Span | None = None

    # robot.py
    robot_name: str | None = None
    body: model.Body | None = None
    roadmap: model.Roadmap | None = None
    places: dict[str, model.Place] = field(default_factory=dict)
    links: list[model.Link] = field(default_factory=list)
    start: str | None = None
    start_span: Span | None = None
    robot_vars: dict[str, model.Var] = field(default_factory=dict)
    robot_action_decls: dict[str, ast.ActionDecl] = field(default_factory=dict)
    robot_action_params: dict[str, tuple[model.ParamSpec, ...]] = field(default_factory=dict)
    robot_actions: list[model.Action] = field(default_factory=list)

    # task.py
    outlines: list[model.Outline] = field(default_factory=list)
    goals: list[model.Goal] = field(default_factory=list)
    requires: list[model.Require] = field(default_factory=list)
    assumes: list[model.Assume] = field(default_factory=list)

    def symbol(self, name: str, *kinds: SymbolKind) -> Symbol | None:
        sym = self.symbols.get(name)
        if sym is None or (kinds and sym.kind not in kinds):
            return None
        return sym

    def register_enum(self, enum: model.EnumT) -> None:
        if enum not in self.enums:
            self.enums.append(enum)

    def whole_file_span(self) -> Span:
        """Where to report a problem with the file as a whole (a missing robot, ...)."""
        return Span(1, 1, 1, 2)


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """`; did you mean 'holding'?` for the closest candidate, or ''."""
    import difflib  # here: only a spec with an unknown name needs it (start-up)

    close = difflib.get_close_matches(name, sorted(set(candidates)), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


ARTICLE = {"enum value": "an", "action": "an", "agent": "an", "obstacle": "an",
           "outline": "an", "assume": "an"}


def a_kind(kind: str) -> str:
    """`a place`, `an agent`."""
    return f"{ARTICLE.get(kind, 'a')} {kind}"
