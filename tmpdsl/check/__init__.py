"""The semantic checker: an `ast.Spec` (plus `-D` overrides) -> a checked `model.Spec`.

`check` runs `PASSES` in order over one `CheckState`; every pass reports what it finds and
goes on, so one run shows all independent errors. The model is built only when no pass
reported an error. Pure: no printing; the only file access is checking that a
`body urdf "file"` exists next to the spec.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

from tmpdsl import model
from tmpdsl.check.actions import declare_variables, lower_actions
from tmpdsl.check.agents import check_agents
from tmpdsl.check.constants import fold_params
from tmpdsl.check.geometry import check_workspace
from tmpdsl.check.names import collect_names
from tmpdsl.check.restrictions import check_restrictions
from tmpdsl.check.robot import check_robot
from tmpdsl.check.state import CheckState
from tmpdsl.check.task import check_task
from tmpdsl.source import Diagnostic, Source
from tmpdsl.syntax import ast

Pass = Callable[[CheckState], None]

PASSES: tuple[Pass, ...] = (
    collect_names,      # the namespace, duplicates, exactly one robot
    fold_params,        # params to numbers, -D overrides
    check_workspace,    # bounds, regions, obstacles
    check_robot,        # body, roadmap, places, links, start
    check_agents,       # member counts, bodies, moves, starts
    declare_variables,  # variable domains and initial values, action signatures
    lower_actions,      # pre conditions and effects
    check_task,         # outlines, goals, requirements, assumptions
    check_restrictions,  # what the compiler does not take yet (E0503): one rule each
)


def run_passes(tree: ast.Spec, source: Source, overrides: list[tuple[str, str]],
               passes: tuple[Pass, ...] = PASSES) -> CheckState:
    """Run `passes` (a prefix of PASSES, say) and return the state they leave."""
    state = CheckState(tree, source, list(overrides))
    for run in passes:
        run(state)
    return state


def check(tree: ast.Spec, source: Source, overrides: list[tuple[str, str]]
          ) -> tuple[model.Spec | None, list[Diagnostic]]:
    state = run_passes(tree, source, overrides)
    diags = _unique(state.diags.sorted())
    if state.diags.has_errors:
        return None, diags
    return build_model(state), diags


def _unique(diags: list[Diagnostic]) -> list[Diagnostic]:
    """Drop repeats (an expression checked once per member of an agent array)."""
    seen: set[tuple[object, ...]] = set()
    out = []
    for d in diags:
        key = (d.severity, d.code, d.message, d.span)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def build_model(state: CheckState) -> model.Spec:
    assert state.bounds is not None and state.robot_decl is not None
    assert state.body is not None and state.roadmap is not None and state.start is not None
    source = state.source
    params = tuple((s.name, state.params[s.name]) for s in state.symbols.values()
                   if s.kind == "param")
    ws_span = state.workspace_span or state.tree.span
    workspace = model.Workspace(state.bounds, tuple(state.regions.values()),
                                tuple(state.obstacles.values()), ws_span)
    robot_vars = [state.robot_vars[s.name] for s in state.symbols.values() if s.kind == "var"]
    robot = model.Robot(
        name=state.robot_decl.name.ident,
        body=state.body,
        roadmap=state.roadmap,
        places=tuple(state.places.values()),
        links=tuple(state.links),
        start=state.start,
        vars=tuple(robot_vars),
        actions=tuple(state.robot_actions),
        span=state.robot_decl.span,
        start_span=state.start_span or state.robot_decl.span,
    )
    agents = tuple(
        model.Agent(
            name=info.name,
            count=info.count,
            body_radius=info.body_radius,
            moves=info.moves,
            start=info.start,
            vars=tuple(info.vars.values()),
            actions=info.actions,
            span=info.decl.span,
        )
        for info in state.agents.values()
    )
    stem = Path(source.path).stem if source.path != "<input>" else "input"
    return model.Spec(
        name=stem,
        source_path=source.path,
        source_sha256=hashlib.sha256(source.text.encode("utf-8")).hexdigest(),
        params=params,
        enums=tuple(state.enums),
        workspace=workspace,
        robot=robot,
        agents=agents,
        outlines=tuple(state.outlines),
        goals=tuple(state.goals),
        requires=tuple(state.requires),
        assumes=tuple(state.assumes),
        span=state.tree.span,
    )


__all__ = ["PASSES", "CheckState", "build_model", "check", "run_passes"]
