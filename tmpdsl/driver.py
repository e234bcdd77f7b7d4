"""Compose the compiler's stages: source -> AST -> checked model -> graph -> game -> policy -> text.

Each stage is a pure function in its own module; this module only chains them and gathers
diagnostics. It never prints, reads files (other than through the stages' explicit inputs)
or exits: that is `tmpdsl.cli`'s job.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import field, replace
from typing import TYPE_CHECKING

from tmpdsl import limits, model
from tmpdsl.source import Diagnostic, Source
from tmpdsl.syntax import ast
from tmpdsl.tree import Record, record

if TYPE_CHECKING:
    from tmpdsl.game.game import Game
    from tmpdsl.motion.graph import PlacementGraph
    from tmpdsl.synth.policy import MemoryPolicy, Policy


@record
class CheckResult(Record):
    """The front end's answer: the AST (None on a syntax error), the checked model (None when
    there are errors) and every diagnostic found."""

    tree: ast.Spec | None
    model: model.Spec | None
    diagnostics: tuple[Diagnostic, ...] = field(default=())


def check_source(source: Source, overrides: list[tuple[str, str]] | None = None) -> CheckResult:
    """Parse and check a spec. `overrides` are `-D NAME=VALUE` pairs (text values)."""
    from tmpdsl.check import check
    from tmpdsl.syntax.parse import parse

    tree, syntax_diags = parse(source)
    if tree is None:
        return CheckResult(None, None, tuple(syntax_diags))
    checked, diags = check(tree, source, overrides or [])
    all_diags = tuple(syntax_diags) + tuple(diags)
    has_errors = any(d.severity == "error" for d in all_diags)
    return CheckResult(tree, None if has_errors else checked, all_diags)


def format_source(source: Source) -> tuple[str | None, tuple[Diagnostic, ...]]:
    """Canonical text of a spec, or None with the syntax errors that prevent it."""
    from tmpdsl.syntax.parse import parse
    from tmpdsl.syntax.printer import format_spec

    tree, diags = parse(source)
    if tree is None:
        return None, tuple(diags)
    return format_spec(tree), tuple(diags)


# ---------------------------------------------------------------- the whole compile


@record
class CompileOptions(Record):
    """What `tmpc SPEC -o OUT` was asked to do (everything but file names)."""

    overrides: tuple[tuple[str, str], ...] = ()
    engine: str = "auto"  # "auto" | "cegis" | "exact"
    generalize: bool = True
    timeout: float | None = None  # seconds, for synthesis
    cache_dir: str | None = None
    use_cache: bool = True
    until: str = "emit"  # stop after this stage: "check" | "graph" | "lower" | "emit"
    # progress(stage, detail): "check", "graph", "lower", "vacuity", "synth", "emit"; detail is a
    # short text (an engine's round) or "" when a stage starts.
    progress: Callable[[str, str], None] | None = field(default=None, compare=False)


@record
class CompileResult(Record):
    """The compile's answer. `status`: "realizable" (with `controller` text), "spec_error"
    (see `diagnostics`), "unrealizable" (see `explanation`), "limit" (see `message`), or
    "stopped" when `options.until` ended the pipeline early (with what was made so far).
    `timings` are seconds per stage, in pipeline order."""

    status: str
    diagnostics: tuple[Diagnostic, ...] = ()
    controller: str | None = None
    explanation: tuple[str, ...] = ()
    message: str = ""
    timings: tuple[tuple[str, float], ...] = ()
    stats: dict[str, object] = field(default_factory=dict)
    model: model.Spec | None = None
    graph: PlacementGraph | None = None
    game: Game | None = None
    policy: Policy | MemoryPolicy | None = None  # MemoryPolicy: a GR(1) spec
    decided_by: str | None = None
    solved: object = None  # unrealizable by the symbolic engine: its solve, which the short form reuses


# The compile's stages as limit messages say them ("time limit of 4 s reached while ...").
STAGE_WORDS = {
    "check": "checking the spec",
    "graph": "building the placement graph",
    "lower": "lowering the spec to a game",
    "vacuity": "checking that no verdict holds vacuously",
    "synth": "synthesizing a policy",
    "emit": "emitting the controller",
}


def _synth_timeout(timeout: float | None) -> float | None:
    """The engine's own timeout: what is left of the command's deadline (`tmpdsl.limits`),
    so that it stops by itself before the watchdog has to stop it."""
    remaining = limits.budget().remaining()
    if remaining is None:
        return timeout
    return remaining if timeout is None else min(timeout, remaining)


def compile_spec(source: Source, options: CompileOptions | None = None) -> CompileResult:
    """check -> placement graph -> lower -> synthesize -> emit, stopping at the first stage
    that fails. Never prints; stage timings and sizes are in the result."""
    import time
    from pathlib import Path

    from tmpdsl.game.lower import lower
    from tmpdsl.game.vacuity import check_vacuity
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import CompileError
    from tmpdsl.synth import synthesize

    opts = options or CompileOptions()
    timings: list[tuple[str, float]] = []

    def stage(name: str) -> float:
        limits.enter_stage(STAGE_WORDS[name])  # what a limit's message says was running
        if opts.progress is not None:
            opts.progress(name, "")
        return time.monotonic()

    t = stage("check")
    checked = check_source(source, list(opts.overrides))
    timings.append(("check", time.monotonic() - t))
    diags = checked.diagnostics
    if checked.model is None:
        return CompileResult("spec_error", diags, timings=tuple(timings))
    spec = checked.model
    if opts.until == "check":
        return CompileResult("stopped", diags, timings=tuple(timings), model=spec)

    t = stage("graph")
    try:
        graph = build_placement_graph(spec, cache_dir=Path(opts.cache_dir) if opts.cache_dir else None,
                                      use_cache=opts.use_cache)
    except CompileError as e:
        timings.append(("graph", time.monotonic() - t))
        return CompileResult("spec_error", diags + tuple(e.diagnostics), timings=tuple(timings),
                             model=spec)
    timings.append(("graph", time.monotonic() - t))
    if opts.until == "graph":
        return CompileResult("stopped", diags, timings=tuple(timings), model=spec, graph=graph)

    t = stage("lower")
    try:
        game = lower(spec, graph)
    except CompileError as e:
        timings.append(("lower", time.monotonic() - t))
        return CompileResult("spec_error", diags + tuple(e.diagnostics), timings=tuple(timings),
                             model=spec, graph=graph)
    timings.append(("lower", time.monotonic() - t))
    try:
        limits.check_game_size(game.state_count, len(game.components))
    except limits.LimitExceeded as e:
        return CompileResult("limit", diags, message=str(e), timings=tuple(timings), model=spec,
                             graph=graph)
    if opts.until == "lower":
        return CompileResult("stopped", diags, timings=tuple(timings), model=spec, graph=graph,
                             game=game)

    # A verdict must never hold vacuously: refuse such specs before synthesis.
    # One evaluator for the vacuity check and the engines: its tables (guards, requirements,
    # the agents' body checks) are computed once.
    from tmpdsl.game.vectorize import Vectorizer

    vectorizer = Vectorizer(game)
    t = stage("vacuity")
    diags += tuple(check_vacuity(game, source, vectorizer=vectorizer))
    timings.append(("vacuity", time.monotonic() - t))
    if any(d.severity == "error" for d in diags):
        return CompileResult("spec_error", diags, timings=tuple(timings), model=spec, graph=graph,
                             game=game)

    t = stage("synth")

    def engine_progress(engine: str, what: str, step: int, total: int | None) -> None:
        if opts.progress is not None:
            opts.progress("synth", f"{engine} {what} {step}" + (f"/{total}" if total else ""))

    outcome = synthesize(game, engine=opts.engine, generalize=opts.generalize,  # type: ignore[arg-type]
                         timeout=_synth_timeout(opts.timeout), progress=engine_progress,
                         vectorizer=vectorizer)
    timings.append(("synth", time.monotonic() - t))
    base = CompileResult("limit", diags, timings=tuple(timings), stats=dict(outcome.stats),
                         model=spec, graph=graph, game=game, decided_by=outcome.decided_by)
    if outcome.status == "unrealizable":
        return replace(base, status="unrealizable", explanation=outcome.explanation,
                       solved=outcome.solved)
    if outcome.status == "limit" or outcome.policy is None:
        return replace(base, message=outcome.message)

    t = stage("emit")
    from tmpdsl.emit.controller import emit  # Jinja and the view model: a controller's only

    text = emit(game, outcome.policy, graph, spec)
    timings.append(("emit", time.monotonic() - t))
    return replace(base, status="realizable", controller=text, policy=outcome.policy,
                   timings=tuple(timings))
