"""An Explanation as text (the terminal) or JSON (other tools; schema in docs/explain.md)."""

from __future__ import annotations

import json

from tmpdsl.explain.run import Explanation
from tmpdsl.source import Span

SCHEMA_VERSION = 2


def _span(span: Span) -> dict[str, int]:
    return {"line": span.line, "col": span.col, "end_line": span.end_line, "end_col": span.end_col}


def to_json(e: Explanation, spec: str) -> dict[str, object]:
    return {
        "schema": SCHEMA_VERSION,
        "spec": spec,
        "status": e.status,
        "message": e.message,
        "causes": [{"kind": c.kind, "message": c.message,
                    "statements": [{"statement": s, "span": _span(sp)} for s, sp in c.spans],
                    "places": list(c.places),
                    "details": c.details} for c in e.causes],
        "core": None if e.core is None else {
            "minimal": e.core.minimal,
            "members": [{"kind": m.kind, "name": m.name, "span": _span(m.span)} for m in e.core.members]},
        "initial": None if e.initial is None else {
            "states": e.initial.total, "losing": e.initial.losing, "example": e.initial.example,
            "restrictable": e.initial.restrictable,
            "assumptions": [{"name": n, "span": _span(sp)} for n, sp, _ in e.initial.assumptions],
            "text": e.initial.text},
        "trap": None if e.trap is None else {
            "initial": e.trap.initial,
            "ending": e.trap.ending,
            "goal": e.trap.goal,
            "cycle_from": e.trap.cycle_from,
            "fair": list(e.trap.fair),
            "checked": e.trap.checked,
            "agents": [{"member": h.member, "region": h.region, "cells": [list(c) for c in h.cells],
                        "blocks": [{"place": p, "when_robot_at": list(fs)} for p, fs in h.blocks],
                        "text": h.text} for h in e.trap.holdings],
            "play": [{"round": r.number, "move": r.move, "text": r.text,
                      "state": None if e.game is None else e.game.state_mapping(r.state)}
                     for r in e.trap.rounds]},
        "repairs": [{"knob": r.knob.label, "statement": r.knob.statement, "span": _span(r.knob.span),
                     "now": r.knob.value, "value": r.value, "verified": True, "text": r.text}
                    for r in e.repairs],
        "fairness": [{"name": f.name, "expression": f.expression, "statement": f.statement,
                      "verified": f.realizable, "text": f.text} for f in e.fairness],
        "engine_calls": int(e.timings.get("engine_calls", 0)),
    }


def to_json_text(e: Explanation, spec: str) -> str:
    return json.dumps(to_json(e, spec), indent=2, sort_keys=False) + "\n"


def text_lines(e: Explanation, spec: str, short: bool = False) -> list[str]:
    out: list[str] = []
    if e.status == "realizable":
        return [f"{spec}: the spec is realizable: nothing to explain"]
    if e.causes:
        out.append("causes:")
        out += [f"  - {c.message} (line {c.spans[0][1].line})" if c.spans else f"  - {c.message}"
                for c in e.causes]
    elif e.status == "unrealizable":
        out.append("causes: none with the robot alone: the agents make it unrealizable")
    if short:
        return out
    if e.core is not None:
        if e.core.members:
            out.append("minimal unrealizable core" + ("" if e.core.minimal else " (not shown minimal: out of time)")
                       + ": " + ", ".join(f"{m.label} (line {m.span.line})" for m in e.core.members))
        else:
            out.append("minimal unrealizable core: the goal and the robot alone (no requirement, "
                       "agent or outline needed)")
    if e.initial is not None:
        out.append(f"initial states: {e.initial.text}")
    if e.trap is not None:
        out.append("the trap:")
        from tmpdsl.explain.trap import story

        out += [f"  {line}" for line in story(e.trap)]
    if e.repairs or e.fairness:
        out.append("checked repairs (each decided realizable by the engine):")
        out += [f"  - {r.text}" for r in e.repairs]
        out += [f"  - {f.text}" for f in e.fairness]
    elif e.status == "unrealizable":
        out.append("checked repairs: none found among the core's numbers")
    if e.message:
        out.append(f"note: {e.message}")
    return out
