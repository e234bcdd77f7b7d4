"""Mutated specs never crash the front end: take a valid spec from specs/, drop, duplicate,
swap or replace tokens, and require either a model with no errors, or errors that are
well-formed (registered code, a span inside the text, renderable) — never an exception."""

from __future__ import annotations

import json
import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tmpdsl import errors
from tmpdsl.driver import check_source
from tmpdsl.source import Source, render_json, render_pretty

ROOT = Path(__file__).resolve().parents[2]
OURS = ("kitchen", "kitchen_energy", "door", "pursuit", "warehouse")
SPECS = [p for p in sorted((ROOT / "specs").glob("*.tmp")) if p.stem in OURS]
TEXTS = [p.read_text(encoding="utf-8") for p in SPECS]
TOKEN = re.compile(r'"[^"\n]*"|[A-Za-z_][A-Za-z0-9_]*|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?|'
                   r":=|\+=|-=|==|!=|<=|>=|\.\.|--|\n|\S")
CODES = {v for k, v in vars(errors).items() if k.isupper() and isinstance(v, str)}
POOL = sorted({t for text in TEXTS for t in TOKEN.findall(text)} | {
    "type", "always", "initially", "implies", "?", "_", "0", "-1", "1.5", "{", "}", "[", "]",
    "chef[0]", "outline", "link", "roadmap", "grid", "none", "facing", "in", "at", "ceil"})


def tokens(text: str) -> list[str]:
    return TOKEN.findall(text)


def join(toks: list[str]) -> str:
    out = []
    for t in toks:
        out.append(t if t == "\n" else t + " ")
    return "".join(out)


@st.composite
def mutated(draw: st.DrawFn) -> str:
    toks = tokens(draw(st.sampled_from(TEXTS)))
    for _ in range(draw(st.integers(1, 4))):
        if not toks:
            break
        i = draw(st.integers(0, len(toks) - 1))
        kind = draw(st.sampled_from(["drop", "dup", "swap", "replace"]))
        if kind == "drop":
            del toks[i]
        elif kind == "dup":
            toks.insert(i, toks[i])
        elif kind == "swap" and i + 1 < len(toks):
            toks[i], toks[i + 1] = toks[i + 1], toks[i]
        else:
            toks[i] = draw(st.sampled_from(POOL))
    return join(toks)


def test_unmutated_token_streams_still_check() -> None:
    # the mutation base itself is valid once re-joined, so mutations start from a good spec
    assert len(SPECS) >= 4
    for text in TEXTS:
        result = check_source(Source(join(tokens(text)), "m.tmp"))
        assert result.model is not None, [d.message for d in result.diagnostics]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutations_give_a_model_or_wellformed_diagnostics(text: str) -> None:
    source = Source(text, "m.tmp")
    result = check_source(source)
    has_errors = any(d.severity == "error" for d in result.diagnostics)
    assert (result.model is None) == has_errors
    lines = text.splitlines()
    for d in result.diagnostics:
        assert d.code in CODES and d.severity in ("error", "warning", "note") and d.message
        s = d.span
        assert 1 <= s.line <= s.end_line <= max(len(lines), 1), (d, s)
        assert s.col >= 1 and (s.end_line, s.end_col) >= (s.line, s.col)
        assert render_pretty(d, source).startswith(f"m.tmp:{s.line}:{s.col}: ")
        assert json.loads(render_json(d, source))["code"] == d.code
