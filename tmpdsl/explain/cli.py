"""`tmpc explain` and the short form a compile prints when it ends unrealizable. The command
line itself lives in `tmpdsl.cli`; its helpers (reading, printing, writing) are handed in."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from tmpdsl.explain.report import text_lines, to_json_text
from tmpdsl.explain.run import explain_source
from tmpdsl.source import Diagnostic, Source

if TYPE_CHECKING:
    from tmpdsl.explain.trap import Trap
    from tmpdsl.play.simulate import Trace

EXIT_OK, EXIT_SPEC_ERROR, EXIT_USAGE, EXIT_UNREALIZABLE, EXIT_LIMIT = 0, 1, 2, 3, 4


SHORT_BUDGET = 10.0  # seconds the compile's short form may spend on its own solve and the trap
SHORT_MAX_STATES = 500_000_000  # larger games: the short form names the causes only (kitchen_blocked N = 40: 465,920,000 states, its trap ~3 s CPU)


def short_form(result: object, source: Source, spec: str,
               overrides: Sequence[tuple[str, str]] = ()) -> list[str]:
    """What a compile that ended unrealizable (or with its goal out of reach) prints after
    its error: the cheap causes with their lines, else the trap in the spec's terms (which
    agent holds which cells and blocks which places) and one shortest losing play as a
    numbered story, then where the core and the repairs are. Bounded: no core, no repairs,
    `SHORT_BUDGET` seconds for the trap."""
    from tmpdsl.explain.causes import goal_causes
    from tmpdsl.explain.trap import story

    game = getattr(result, "game", None)
    lines = []
    causes = goal_causes(game) if game is not None else []
    lines += [f"  cause: {c.message}" + (f" (line {c.spans[0][1].line})" if c.spans else "") for c in causes]
    if game is not None and not causes and getattr(result, "status", "") == "unrealizable" \
            and game.state_count <= SHORT_MAX_STATES:
        checked_model, graph = getattr(result, "model", None), getattr(result, "graph", None)
        e = explain_source(source, list(overrides), budget=SHORT_BUDGET, parts=("causes", "trap"),
                           max_states=SHORT_MAX_STATES,
                           lowered=(checked_model, graph, game)
                           if checked_model is not None and graph is not None else None,
                           solved=getattr(result, "solved", None),
                           # an unrealizable compile's vacuity check raised no error (every
                           # code read as a cause is an error) and `goal_causes` found none
                           causes=causes)
        if e.trap is not None:
            lines.append("  the trap:")
            lines += [f"    {line}" for line in story(e.trap)]
        elif e.status == "limit":
            lines.append(f"  (the trap was not made within {SHORT_BUDGET:g} s)")
    lines.append(f"  (tmpc explain {spec} names the minimal unrealizable core and checked repairs)")
    return lines


def trace_of(trap: Trap) -> Trace:
    """The trap's losing play as a `tmpdsl.play.simulate.Trace`, for the play renderer."""
    from tmpdsl.play.simulate import Round, Trace

    rounds = [Round(r.state, None) for r in trap.rounds]
    last = trap.rounds[-1] if trap.rounds else None
    if last is not None and last.answer is not None:
        rounds.append(Round(last.answer, None))
    return Trace("adversarial", 0, tuple(rounds), "unsafe" if trap.ending == "requirement" else "steps",
                 "the trap of tmpc explain")


def run_explain(args: argparse.Namespace, read_source: Callable[[str], Source | None],
                print_diagnostics: Callable[[Sequence[Diagnostic], Source], None],
                parse_overrides: Callable[[Sequence[str] | None], list[tuple[str, str]]],
                write_file: Callable[..., bool]) -> int:
    if args.render and Path(args.render).suffix.lower() not in (".png", ".gif"):
        print(f"tmpc explain: error: --render takes a .png or .gif file, not {args.render!r}",
              file=sys.stderr)
        return EXIT_USAGE
    source = read_source(args.spec)
    if source is None:
        return EXIT_SPEC_ERROR
    e = explain_source(source, parse_overrides(args.define), budget=args.budget)
    shown = [d for d in e.diagnostics if d.severity == "error"] if e.status == "unrealizable" else e.diagnostics
    if args.format == "json":
        sys.stdout.write(to_json_text(e, args.spec))
    else:
        print_diagnostics(list(shown) + e.core_diagnostics(), source)
        for line in text_lines(e, args.spec):
            print(line)
    if getattr(args, "timings", False):  # wall-clock seconds: to stderr, outputs stay byte-identical
        print("timings: " + ", ".join(f"{k} {v:.2f}" for k, v in e.timings.items() if k != "engine_calls")
              + f"; {int(e.timings.get('engine_calls', 0))} engine calls", file=sys.stderr)
    if e.status == "spec_error":
        return EXIT_SPEC_ERROR
    if e.status == "vacuous":
        return EXIT_SPEC_ERROR
    if e.status == "limit":
        return EXIT_LIMIT
    if e.status == "realizable":
        return EXIT_OK
    if args.render and e.trap is not None and e.game is not None and e.graph is not None \
            and e.model is not None:
        from tmpdsl.play.render import render_trace

        names = e.game.geometry.place_names
        blocked = sorted({p for h in e.trap.holdings if h.breaks for p, _ in h.blocks})
        ringed = [e.game.geometry.place_xy[names.index(p)] for p in blocked]
        if not ringed and e.trap.cycle_from is not None:  # a lasso blocking nothing: ring its cycle
            cycle = e.trap.rounds[e.trap.cycle_from - 1:]
            ringed = [e.game.geometry.place_xy[i] for i in sorted({r.state[e.game.at] for r in cycle})]
        data = render_trace(e.model, e.graph, e.game, trace_of(e.trap),
                            Path(args.render).suffix, highlight=ringed)
        if not write_file(args.render, data, inputs=[args.spec]):
            return EXIT_SPEC_ERROR
    return EXIT_UNREALIZABLE

