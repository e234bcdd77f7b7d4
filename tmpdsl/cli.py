"""The `tmpc` command line: the only module that reads files, prints and exits.

`tmpc SPEC -o OUT` compiles; `tmpc check|fmt|graph|verify|simulate|export|lsp ...` are the
other jobs. Every handler returns an exit status (LANGUAGE.md): 0 ok/realizable, 1 errors in
the spec, 2 a bad command line, 3 unrealizable, 4 a time or memory limit, 70 internal error.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from tmpdsl import __version__
from tmpdsl.source import Diagnostic, Source, render_json, render_pretty, terminal_safe

if TYPE_CHECKING:
    import types

    from typing_extensions import Self  # an annotation only: 30 ms of start-up to import

    from tmpdsl.driver import CompileOptions, CompileResult
    from tmpdsl.limits import Budget

EXIT_OK = 0
EXIT_SPEC_ERROR = 1
EXIT_USAGE = 2
EXIT_UNREALIZABLE = 3
EXIT_LIMIT = 4
EXIT_INTERNAL = 70

SUBCOMMANDS = ("check", "fmt", "graph", "verify", "simulate", "export", "sweep", "lsp",
               "explain", "explain-code")


# ---------------------------------------------------------------- helpers shared by handlers


def write_file(path: str, data: str | bytes, inputs: Sequence[str] = ()) -> bool:
    """Write one output through `tmpdsl.outputs` (regular files only, never over an input,
    `-` for stdout); on refusal or failure print the one-line error and return False."""
    from tmpdsl.outputs import OutputError, write_output

    try:
        write_output(path, data, inputs=inputs)
    except OutputError as e:
        print(e, file=sys.stderr)
        return False
    return True


def output_problem(path: str | None, inputs: Sequence[str] = ()) -> int | None:
    """Check an output path before the work that produces it: None when it can be written,
    else the exit status after printing why (2 for a refusal: a device, a directory, the
    input spec; 1 for a failure: no such directory)."""
    from tmpdsl.outputs import STDOUT, OutputError, resolve_output

    if path is None or path == STDOUT:
        return None
    try:
        resolve_output(path, inputs)
    except OutputError as e:
        print(e, file=sys.stderr)
        return EXIT_USAGE if e.refused else EXIT_SPEC_ERROR
    return None


def read_source(path: str) -> Source | None:
    """Read a spec (a regular file of bounded size, see `tmpdsl.outputs`); on failure print
    a one-line error and return None."""
    from tmpdsl.outputs import InputError, read_input_text

    try:
        return Source(read_input_text(path), path)
    except InputError as e:
        print(e, file=sys.stderr)
    return None


def print_diagnostics(diags: Sequence[Diagnostic], source: Source, fmt: str = "text") -> None:
    render = render_json if fmt == "json" else render_pretty
    stream = sys.stdout if fmt == "json" else sys.stderr
    for d in diags:
        print(render(d, source), file=stream)
    if fmt != "json":
        errors = sum(1 for d in diags if d.severity == "error")
        if errors > 1:
            print(f"{errors} errors", file=sys.stderr)


def parse_overrides(items: Sequence[str] | None) -> list[tuple[str, str]]:
    """`-D NAME=VALUE` strings as (name, text) pairs; the checker validates them."""
    pairs = []
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise argparse.ArgumentTypeError(f"-D expects NAME=VALUE, got {item!r}")
        pairs.append((name.strip(), value.strip()))
    return pairs


# ---------------------------------------------------------------- handlers


def cmd_check(args: argparse.Namespace) -> int:
    from tmpdsl.driver import check_source

    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    result = check_source(source, parse_overrides(args.define))
    print_diagnostics(result.diagnostics, source, args.format)
    if result.model is None:
        return EXIT_SPEC_ERROR
    if args.format == "text":  # one line saying so, as `ruff check` does (JSON stays records)
        warnings = sum(d.severity == "warning" for d in result.diagnostics)
        counted = f" ({warnings} warning{'s' if warnings != 1 else ''})" if warnings else ""
        print(f"{terminal_safe(args.spec)}: ok{counted}")
    return EXIT_OK


def cmd_fmt(args: argparse.Namespace) -> int:
    from tmpdsl.driver import format_source

    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    formatted, diags = format_source(source)
    if formatted is None:
        print_diagnostics(diags, source)
        return EXIT_SPEC_ERROR
    if args.check:
        if formatted != source.text:
            print(f"{terminal_safe(args.spec)}: would reformat", file=sys.stderr)
            return 1
        return EXIT_OK
    if args.write:
        if formatted != source.text and not write_file(args.spec, formatted):
            return EXIT_SPEC_ERROR
        return EXIT_OK
    return EXIT_OK if write_file("-", formatted) else EXIT_SPEC_ERROR


def cmd_graph(args: argparse.Namespace) -> int:
    from tmpdsl.driver import check_source
    from tmpdsl.source import CompileError

    for out in (args.json, args.plot):
        if (status := output_problem(out, [args.spec])) is not None:
            return status
    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    result = check_source(source, parse_overrides(args.define))
    print_diagnostics(result.diagnostics, source)
    if result.model is None:
        return EXIT_SPEC_ERROR
    spec = result.model  # bound here: the plot's lambda below needs it narrowed to a Spec
    from tmpdsl.motion.roadmap import build_placement_graph

    try:
        graph = build_placement_graph(
            result.model, cache_dir=Path(args.cache_dir) if args.cache_dir else None,
            use_cache=not args.no_cache)
    except CompileError as e:
        print_diagnostics(e.diagnostics, source)
        return EXIT_SPEC_ERROR
    outputs: list[tuple[str, Callable[[], str | bytes]]] = []
    if args.json and args.json != "-":
        outputs.append((args.json, graph.to_json))
    if args.plot:
        from tmpdsl.motion.plot import plot_graph

        outputs.append((args.plot, lambda: plot_graph(spec, graph)))
    for path, render in outputs:
        if not write_file(path, render(), inputs=[args.spec]):
            return EXIT_SPEC_ERROR
    if args.json == "-":
        return EXIT_OK if write_file("-", graph.to_json()) else EXIT_SPEC_ERROR
    else:
        named = sum(1 for n in graph.nodes if n.named)
        print(f"{terminal_safe(args.spec)}: placement graph of {len(graph.nodes)} nodes "
              f"({named} named) and "
              f"{len(graph.edges)} edges")
    return EXIT_OK


class _ProgressDisplay:
    """A rich status line on stderr for runs that last over a second (TTY only)."""

    DELAY = 1.0

    def __init__(self, enabled: bool, label: str):
        import threading

        self.enabled = enabled and sys.stderr.isatty()
        self.label = label
        self.text = ""
        self._status: object | None = None
        self._lock = threading.Lock()
        self._timer = threading.Timer(self.DELAY, self._start) if self.enabled else None

    def __enter__(self) -> Self:
        if self._timer is not None:
            self._timer.daemon = True
            self._timer.start()
        return self

    def _start(self) -> None:
        from rich.console import Console

        with self._lock:
            if self._timer is None:
                return
            status = Console(stderr=True).status(f"{self.label}: {self.text}")
            status.start()
            self._status = status

    def update(self, stage: str, detail: str) -> None:
        self.text = f"{stage} {detail}".strip()
        with self._lock:
            if self._status is not None:
                self._status.update(f"{self.label}: {self.text}")  # type: ignore[attr-defined]

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            if self._status is not None:
                self._status.stop()  # type: ignore[attr-defined]
                self._status = None


def _compile_options(args: argparse.Namespace, until: str = "emit",
                     progress: Callable[[str, str], None] | None = None) -> CompileOptions:
    from tmpdsl.driver import CompileOptions

    return CompileOptions(
        overrides=tuple(parse_overrides(args.define)),
        engine=getattr(args, "engine", "auto"),
        generalize=not getattr(args, "no_generalize", False),
        timeout=getattr(args, "timeout", None),
        cache_dir=args.cache_dir,
        use_cache=not args.no_cache,
        until=until,
        progress=progress,
    )


def _summary(args: argparse.Namespace, result: CompileResult) -> str:
    stats = result.stats
    parts = [f"{stats.get('states', 0):,} states"]
    if "iterations" in stats:
        parts.append(f"{stats['iterations']} iterations")
    if result.policy is not None:
        parts.append(f"winning region {result.policy.region_size:,}")
    times = ", ".join(f"{name} {seconds:.2f}s" for name, seconds in result.timings)
    engine = f" by {result.decided_by}" if result.decided_by else ""
    return f"{terminal_safe(args.spec)}: {result.status}{engine}: {', '.join(parts)}; {times}"


def _front_end(args: argparse.Namespace) -> tuple[Source, CompileResult] | int:
    """Check, build the graph and lower (for verify and simulate): the result, or an exit
    status after printing the diagnostics. The parameters the controller `args.controller`
    was compiled with (its `SPEC_PARAMS`) apply; a `-D` contradicting them is a usage
    error."""
    from dataclasses import replace

    from tmpdsl import limits
    from tmpdsl.driver import check_source, compile_spec
    from tmpdsl.emit.recorded import reconcile, recorded_params

    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    try:
        options = _compile_options(args, until="lower")
    except argparse.ArgumentTypeError as e:
        print(f"tmpc: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        controller = getattr(args, "controller", None)  # export has no controller
        recorded = recorded_params(Path(controller).read_text(encoding="utf-8")) \
            if controller else None
    except (OSError, UnicodeDecodeError):
        recorded = None  # the controller's loader reports an unreadable file
    if recorded:
        checked = check_source(source, list(options.overrides))
        if checked.model is not None:
            given = [name for name, _ in options.overrides]
            plan = reconcile(recorded, dict(checked.model.params), given)
            for message in plan.conflicts:
                print(f"{terminal_safe(args.controller)}: error: {message}", file=sys.stderr)
            if plan.conflicts:
                return EXIT_USAGE
            options = replace(options, overrides=plan.overrides + options.overrides)
    result = compile_spec(source, options)
    limits.enter_stage("")  # what runs next (verify, simulate, export) is no compile stage
    print_diagnostics(result.diagnostics, source)
    if result.status == "limit":
        print(f"{terminal_safe(args.spec)}: error: {result.message}", file=sys.stderr)
        return EXIT_LIMIT
    if result.game is None:
        return EXIT_SPEC_ERROR
    return source, result


def _load_controller_module(path: str) -> types.ModuleType | None:
    from tmpdsl.verify.states import ControllerLoadError, load_controller

    try:
        return load_controller(path)
    except ControllerLoadError as e:
        print(f"error: {e}", file=sys.stderr)
        return None
    except SystemExit as e:  # `raise SystemExit(0)` at import must not end tmpc with 0
        print(f"error: {terminal_safe(path)}: cannot import: the module exited "
              f"(SystemExit {e.code!r})",
              file=sys.stderr)
        return None


def cmd_compile(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tmpdsl.driver import compile_spec

    if (status := output_problem(args.output, [args.spec])) is not None:
        return status
    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    try:
        options = _compile_options(args)
    except argparse.ArgumentTypeError as e:
        print(f"tmpc: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    with _ProgressDisplay(not args.quiet, f"tmpc {terminal_safe(args.spec)}") as display:
        result = compile_spec(source, replace(options, progress=display.update))
    print_diagnostics(result.diagnostics, source)
    if result.status == "spec_error":
        if result.game is not None and any(d.code == "E0508" for d in result.diagnostics):
            from tmpdsl.explain.cli import short_form  # the goal out of reach: say why

            for line in short_form(result, source, args.spec):
                print(line, file=sys.stderr)
        return EXIT_SPEC_ERROR
    if not args.quiet:
        print(_summary(args, result), file=sys.stderr)
    if result.status == "unrealizable":
        print(f"{terminal_safe(args.spec)}: error: the spec is unrealizable: "
              "no policy wins every play",
              file=sys.stderr)
        from tmpdsl.explain.cli import short_form  # the cause, else the trap (tmpc explain's short form)

        for line in short_form(result, source, args.spec, options.overrides):
            print(line, file=sys.stderr)
        return EXIT_UNREALIZABLE
    if result.status == "limit":
        print(f"{terminal_safe(args.spec)}: error: {result.message}", file=sys.stderr)
        return EXIT_LIMIT
    assert result.controller is not None
    ok = write_file(args.output or "-", result.controller, inputs=[args.spec])
    return EXIT_OK if ok else EXIT_SPEC_ERROR


def cmd_verify(args: argparse.Namespace) -> int:
    from tmpdsl.verify.isolated import verify_file
    from tmpdsl.verify.report import checked_what, failure_lines, verified_claim

    front = _front_end(args)
    if isinstance(front, int):
        return front
    _source, result = front
    assert result.game is not None and result.model is not None
    from tmpdsl.verify.sets import applicable

    if getattr(args, "method", "auto") == "sets" and not applicable(result.game):
        print(f"tmpc verify: error: --method sets needs agents that move on grids without variables "
              f"or actions, which {terminal_safe(args.spec)} does not have "
              "(use --method states)", file=sys.stderr)
        return EXIT_USAGE
    with _ProgressDisplay(True, f"tmpc verify {terminal_safe(args.controller)}") as display:
        # In a child process: a controller that exits or crashes is a failure, not a pass.
        report = verify_file(
            result.game, args.controller,
            max_states=getattr(args, "max_states", None),
            method=getattr(args, "method", "auto"),
            step_every_state=getattr(args, "step_check", "every-state") == "every-state",
            progress=lambda states: display.update("closed loop", f"{states:,} states"))
    if report.load_error is not None:
        print(f"error: {report.load_error}", file=sys.stderr)
        return EXIT_SPEC_ERROR
    if report.spec_sha256 is not None and report.spec_sha256 != result.model.source_sha256:
        spec = terminal_safe(args.spec)
        print(f"{terminal_safe(args.controller)}: note: generated from a different source "
              f"text than {spec} (SPEC_SHA256 differs); checking it against {spec}",
              file=sys.stderr)
    if report.verdict is None:
        print(f"{terminal_safe(args.controller)} against {terminal_safe(args.spec)}: FAILED: "
              f"{report.problem}")
        return EXIT_UNREALIZABLE
    verdict = report.verdict
    how = checked_what(verdict)
    where = f"{terminal_safe(args.controller)} against {terminal_safe(args.spec)}"
    if verdict.status == "verified" and verdict.initial == 0:
        print(f"{terminal_safe(args.spec)}: warning: the spec has no initial state (its start "
              "and `initially` "
              "assumptions exclude every state), so there is no play to check", file=sys.stderr)
    if verdict.status == "verified":
        print(f"{where}: verified: every play from each of the {verdict.initial:,} initial "
              f"states {verified_claim(result.game, verdict)} ({verdict.states:,} closed-loop states "
              f"checked, {how}, {verdict.seconds:.2f}s)")
        return EXIT_OK
    if verdict.status == "limit":
        print(f"{where}: error: {verdict.message}", file=sys.stderr)
        return EXIT_LIMIT
    print(f"{where}: FAILED: {verdict.message}")
    for line in failure_lines(result.game, verdict):
        print(line)
    return EXIT_UNREALIZABLE


EXACT_RANKS_UP_TO = 1_000_000  # states; the adversary ranks larger games greedily


def cmd_simulate(args: argparse.Namespace) -> int:
    from tmpdsl.play.simulate import describe_trace, simulate

    if args.steps < 0:
        print("tmpc simulate: error: --steps must be at least 0", file=sys.stderr)
        return EXIT_USAGE
    if args.fair_within < 1:
        print("tmpc simulate: error: --fair-within must be at least 1", file=sys.stderr)
        return EXIT_USAGE
    if args.render and Path(args.render).suffix.lower() not in (".png", ".gif"):
        print(f"tmpc simulate: error: --render takes a .png or .gif file, not {args.render!r}",
              file=sys.stderr)
        return EXIT_USAGE
    if (status := output_problem(args.render, [args.spec, args.controller])) is not None:
        return status
    front = _front_end(args)
    if isinstance(front, int):
        return front
    _source, result = front
    assert result.game is not None and result.model is not None and result.graph is not None
    module = _load_controller_module(args.controller)
    if module is None:
        return EXIT_SPEC_ERROR
    rank = None
    # Exact ranks need a full solve: only where that is quick; else the greedy opponent.
    if args.env == "adversarial" and result.game.state_count <= EXACT_RANKS_UP_TO \
            and not result.game.is_gr1:  # the exact ranks are a reach game's
        from tmpdsl.play.simulate import hostile_ranks
        from tmpdsl.synth.exact import LimitExceeded

        try:
            rank = hostile_ranks(result.game)
        except LimitExceeded:
            rank = None
    with _ProgressDisplay(True, f"tmpc simulate {terminal_safe(args.controller)}") as display:
        trace = simulate(result.game, module, env=args.env, steps=args.steps, seed=args.seed,
                         rank=rank, progress=lambda k: display.update("play", f"round {k}"),
                         fair_within=args.fair_within)
    for line in describe_trace(result.game, trace):
        print(line)
    if args.render:
        from tmpdsl.play.render import render_trace

        data = render_trace(result.model, result.graph, result.game, trace,
                            Path(args.render).suffix)
        if not write_file(args.render, data, inputs=[args.spec, args.controller]):
            return EXIT_SPEC_ERROR
    return EXIT_OK if trace.outcome in ("goal", "steps", "no_env_move") else EXIT_UNREALIZABLE


def cmd_export(args: argparse.Namespace) -> int:
    from tmpdsl.export import ExportError, export_omega, export_slugs

    if (status := output_problem(args.output, [args.spec])) is not None:
        return status
    front = _front_end(args)
    if isinstance(front, int):
        return front
    _, result = front
    assert result.game is not None
    try:
        if args.to == "omega":
            text = export_omega(result.game, Path(args.output).name)
        else:
            text = export_slugs(result.game, Path(args.output).name)
    except ExportError as e:
        print(f"{terminal_safe(args.spec)}: error: cannot export to {args.to}: {e}",
              file=sys.stderr)
        return EXIT_SPEC_ERROR
    if not write_file(args.output, text, inputs=[args.spec]):
        return EXIT_SPEC_ERROR
    if args.output == "-":
        return EXIT_OK
    print(f"{terminal_safe(args.spec)}: wrote the game ({result.game.state_count:,} states) "
          f"for {args.to} "
          f"to {terminal_safe(args.output)}", file=sys.stderr)
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from tmpdsl.sweep.command import cmd_sweep as sweep  # imports Dask only when run

    return sweep(args, read_source, print_diagnostics)  # passed in: sweep never imports cli


def cmd_lsp(args: argparse.Namespace) -> int:
    import importlib.util

    if importlib.util.find_spec("pygls") is None:
        print("tmpc lsp: the language server needs pygls 2.x: pip install 'tmpc[lsp]'",
              file=sys.stderr)
        return EXIT_USAGE
    from tmpdsl.lsp.server import serve  # imports pygls (~0.5 s): only this command pays for it

    serve()
    return EXIT_OK


def cmd_explain(args: argparse.Namespace) -> int:
    from tmpdsl.explain.cli import run_explain

    return run_explain(args, read_source, print_diagnostics, parse_overrides, write_file)


def cmd_explain_code(args: argparse.Namespace) -> int:
    from tmpdsl import errors

    entry = errors.find(args.code)
    if entry is None:
        near = errors.suggest(args.code)
        hint = f"; did you mean {near}?" if near else ""
        print(f"tmpc explain-code: error: no diagnostic code {args.code!r}{hint} "
              "(the codes are listed in docs/diagnostics.md)", file=sys.stderr)
        return EXIT_USAGE
    sys.stdout.write(errors.explain(entry))
    return EXIT_OK


# ---------------------------------------------------------------- argument parsers


def _define(text: str) -> str:
    """argparse type of `-D`: a malformed override is a usage error (exit 2)."""
    parse_overrides([text])
    return text


def _add_spec_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", metavar="SPEC", help="a .tmp specification")
    p.add_argument("-D", dest="define", action="append", metavar="NAME=VALUE", type=_define,
                   help="override a param (repeatable)")
    _add_limit_options(p)


def _timeout(text: str) -> float:
    from tmpdsl.limits import parse_timeout

    try:
        return parse_timeout(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("--timeout takes ")) from None


def _memory(text: str) -> int:
    from tmpdsl.limits import parse_memory

    try:
        return parse_memory(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_limit_options(p: argparse.ArgumentParser) -> None:
    """--timeout and --memory: limits on the whole command, every stage (docs/limits.md)."""
    p.add_argument("--timeout", type=_timeout, metavar="S",
                   help="give up after S seconds, whatever the stage (exit 4)")
    p.add_argument("--memory", type=_memory, metavar="SIZE",
                   help="memory budget, e.g. 4G or 512M (default: 80%% of the machine's); "
                   "past it, exit 4")


def _add_graph_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cache-dir", metavar="DIR", help="placement-graph cache directory")
    p.add_argument("--no-cache", action="store_true", help="always rebuild the placement graph")


def _add_synth_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", choices=("auto", "ranked", "cegis", "exact", "symbolic"), default="auto",
                   help="synthesis engine (default: auto)")
    p.add_argument("--no-generalize", action="store_true",
                   help="CEGIS: do not generalize counterexamples by relative pose")


def build_main_parser() -> argparse.ArgumentParser:
    """The parser of `tmpc SPEC ...` (the compile)."""
    version = f"tmpc {__version__}"
    main = argparse.ArgumentParser(
        prog="tmpc",
        description="Compile a .tmp task-and-motion game spec into a verified controller. "
        f"Other commands: {', '.join(SUBCOMMANDS)} (tmpc COMMAND --help). "
        "What a diagnostic code means: tmpc explain-code CODE.",
    )
    main.add_argument("--version", action="version", version=version)
    _add_spec_options(main)
    main.add_argument("-o", "--output", metavar="OUT", help="write the controller module here")
    _add_synth_options(main)
    _add_graph_options(main)
    main.add_argument("--quiet", action="store_true", help="no progress display")
    main.set_defaults(handler=cmd_compile)
    return main


def build_sub_parser(name: str) -> argparse.ArgumentParser:
    """The parser of `tmpc NAME ...` (NAME in SUBCOMMANDS), built alone: argparse's
    construction (a help formatter and gettext look-ups per argument) is a visible part
    of start-up when every command's parser is made on every run."""
    version = f"tmpc {__version__}"

    def sub(name: str, handler: Callable[[argparse.Namespace], int], help_: str
            ) -> argparse.ArgumentParser:
        p = argparse.ArgumentParser(prog=f"tmpc {name}", description=help_)
        p.add_argument("--version", action="version", version=version)
        p.set_defaults(handler=handler)
        return p

    if name == "check":
        p = sub("check", cmd_check, "Parse and check a spec (fast; no synthesis).")
        _add_spec_options(p)
        p.add_argument("--format", choices=("text", "json"), default="text",
                       help="diagnostics as text (default) or one JSON record per line")
    elif name == "fmt":
        p = sub("fmt", cmd_fmt, "Print a spec in canonical form.")
        p.add_argument("spec", metavar="SPEC")
        g = p.add_mutually_exclusive_group()
        g.add_argument("--write", action="store_true", help="rewrite the file in place")
        g.add_argument("--check", action="store_true", help="exit 1 if the file would change")
    elif name == "graph":
        p = sub("graph", cmd_graph, "Build the placement graph; write JSON and/or a plot.")
        _add_spec_options(p)
        _add_graph_options(p)
        p.add_argument("--json", metavar="OUT",
                       help="write nodes and edges as JSON ('-': stdout)")
        p.add_argument("--plot", metavar="PNG", help="draw the workspace and graph")
    elif name == "verify":
        p = sub("verify", cmd_verify, "Check a controller module against a spec's game.")
        _add_spec_options(p)
        p.add_argument("controller", metavar="CONTROLLER")
        p.add_argument("--method", choices=("auto", "states", "sets"), default="auto",
                       help="states: one closed-loop state at a time (budget --max-states, "
                       "default 10^6); sets: set-based over the agents' cells (agents on "
                       "grids); auto: sets where it applies")
        p.add_argument("--max-states", type=int, default=None, metavar="N",
                       help="stop with exit status 4 past N closed-loop states")
        p.add_argument("--step-check", choices=("every-state", "per-part"),
                       default="every-state",
                       help="set-based method: check step() tracking at every state, or once "
                       "per robot part, move and successor robot part (faster)")
        _add_graph_options(p)
    elif name == "simulate":
        p = sub("simulate", cmd_simulate, "Play a controller against an environment.")
        _add_spec_options(p)
        p.add_argument("controller", metavar="CONTROLLER")
        p.add_argument("--env", choices=("random", "adversarial", "fair"), default="random",
                       help="the agents: random (seeded), or adversarial: maximizing the exact "
                       "engine's rank on games of up to 1,000,000 states, else greedy (a broken "
                       "requirement, a state the controller refuses, agents close to the "
                       "robot); fair: random, but an `always eventually` assumption that has "
                       "not held for --fair-within states is forced (adversarial plays obey "
                       "that rule too)")
        p.add_argument("--fair-within", type=int, default=10, metavar="K",
                       help="fair and adversarial environments: force an assumption not held "
                       "in the last K states (default 10)")
        p.add_argument("--steps", type=int, default=50)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--render", metavar="OUT", help="draw the play (.png) or animate it (.gif)")
        _add_graph_options(p)
    elif name == "export":
        p = sub("export", cmd_export, "Export the lowered game for a GR(1) tool.")
        _add_spec_options(p)
        p.add_argument("--to", choices=("slugs", "omega"), required=True)
        p.add_argument("-o", "--output", metavar="FILE", required=True)
        _add_graph_options(p)
    elif name == "sweep":
        p = sub("sweep", cmd_sweep, "Compile a spec over a grid of param values (on Dask).")
        from tmpdsl.sweep.arguments import add_arguments as add_sweep_arguments

        add_sweep_arguments(p)
    elif name == "lsp":
        p = sub("lsp", cmd_lsp, "Run the language server over stdio.")
    elif name == "explain":
        p = sub("explain", cmd_explain, "Why a spec is unrealizable: causes, a minimal core, the "
                "trap, checked repairs (docs/explain.md).")
        _add_spec_options(p)
        p.add_argument("--format", choices=("text", "json"), default="text")
        p.add_argument("--render", metavar="OUT",
                       help="draw the trap's losing play (.png or .gif)")
        p.add_argument("--budget", type=float, default=60.0, metavar="S",
                       help="seconds for the core and the repairs (default 60)")
        p.add_argument("--timings", action="store_true",
                       help="print each part's seconds to stderr")
    elif name == "explain-code":
        p = sub("explain-code", cmd_explain_code,
                "Explain a diagnostic code (the E0503 in `error[E0503]`).")
        p.add_argument("code", metavar="CODE",
                       help="a code such as E0503, or its name (UNSUPPORTED)")
    else:
        raise ValueError(f"no such command: {name}")
    return p


def build_parsers() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The main parser and every command's (the command line's whole surface)."""
    return build_main_parser(), {name: build_sub_parser(name) for name in SUBCOMMANDS}


def main(argv: Sequence[str] | None = None) -> int:
    from tmpdsl.outputs import finish_stdout, guard_standard_streams

    guard_standard_streams()
    status = _run(argv)
    problem = finish_stdout()
    if problem is not None:
        print(f"tmpc: error: cannot write to standard output: {problem}", file=sys.stderr)
        return max(status, EXIT_SPEC_ERROR) if status != EXIT_INTERNAL else status
    return status


def _budget(args: argparse.Namespace) -> Budget | None:
    """The limits a command runs under (None: it runs unwrapped in the main thread)."""
    from tmpdsl.limits import Budget, default_memory

    if args.handler in (cmd_lsp, cmd_sweep):
        return None
    memory = getattr(args, "memory", None) or default_memory()
    return Budget.start(getattr(args, "timeout", None), memory)


def _print_hard_stop(message: str) -> None:
    print(f"tmpc: error: {message}", file=sys.stderr)


def _run(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        args = build_sub_parser(argv[0]).parse_args(argv[1:])
    else:
        args = build_main_parser().parse_args(argv)
    from tmpdsl.limits import DeadlineInterrupt, LimitExceeded

    budget = _budget(args)
    try:
        if budget is None:  # commands that run their own loop (lsp, sweep): main thread
            return int(args.handler(args))
        from tmpdsl.limits import run_limited

        return int(run_limited(lambda: args.handler(args), budget, _print_hard_stop))
    except LimitExceeded as e:
        print(f"tmpc: error: {e}", file=sys.stderr)
        return EXIT_LIMIT
    except DeadlineInterrupt:
        from tmpdsl.limits import current_stage

        assert budget is not None
        print(f"tmpc: error: {budget.time_message(current_stage())}", file=sys.stderr)
        return EXIT_LIMIT
    except MemoryError:
        from tmpdsl.limits import format_bytes

        limit = budget.memory if budget is not None else None
        shown = f" of {format_bytes(limit)}" if limit else ""
        print(f"tmpc: error: out of memory: the memory budget{shown} is used up (--memory)",
              file=sys.stderr)
        return EXIT_LIMIT
    except BrokenPipeError:
        return EXIT_SPEC_ERROR  # the reader went away; `main` reports it
    except KeyboardInterrupt:
        print("tmpc: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the one place a fault becomes a report
        where = ""
        tb = e.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        if tb is not None:
            where = f" at {Path(tb.tb_frame.f_code.co_filename).name}:{tb.tb_lineno}"
        print(f"internal error: {type(e).__name__}: {e}{where} (tmpc {__version__}), "
              "please report", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
