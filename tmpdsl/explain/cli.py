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
    from tmpdsl.game.game import Game
    from tmpdsl.play.simulate import Trace

EXIT_OK, EXIT_SPEC_ERROR, EXIT_USAGE, EXIT_UNREALIZABLE, EXIT_LIMIT = 0, 1, 2, 3, 4


SHORT_LASSO_STATES = 200_000  # GR(1) games whose lasso the compile's short form tells
SHORT_CYCLE_ROUNDS = 4


def _short_lasso(game: Game) -> list[str]:
    """The environment's cycle in one line: the goal it keeps from holding and the rounds."""
    from tmpdsl.explain.lasso import check_lasso, counter_lasso, lasso_trap
    from tmpdsl.synth.symbolic.gr1 import solve_gr1
    from tmpdsl.synth.symbolic.gr1_counter import Gr1Counter

    result = solve_gr1(game)
    if result.realizable or result.losing_initial is None:
        return []
    lasso = counter_lasso(game, Gr1Counter(game, result), result.losing_initial)
    if lasso.ending != "lasso" or check_lasso(game, lasso):
        return []
    trap = lasso_trap(game, lasso, checked=True)
    assert trap.cycle_from is not None
    cycle = [r.text.removesuffix(" (the cycle starts here)") for r in trap.rounds[trap.cycle_from - 1:-1]]
    shown = "; ".join(cycle[:SHORT_CYCLE_ROUNDS]) + ("; …" if len(cycle) > SHORT_CYCLE_ROUNDS else "")
    fair = ", meeting every fairness assumption," if game.fairness else ""
    return [f"  the environment keeps `{trap.goal}` from holding{fair} by repeating: {shown}"]


def short_form(result: object, source: Source, spec: str) -> list[str]:
    """The cheap causes of a compile that ended unrealizable (its game is lowered already),
    and where to look next."""
    from tmpdsl.explain.causes import goal_causes

    game = getattr(result, "game", None)
    lines = []
    if game is not None:
        lines += [f"  cause: {c.message}" for c in goal_causes(game)]
        if game.is_gr1 and getattr(result, "status", "") == "unrealizable" \
                and game.state_count <= SHORT_LASSO_STATES:
            lines += _short_lasso(game)
    lines.append(f"  (tmpc explain {spec} names the minimal unrealizable core, the trap and "
                 "checked repairs)")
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

