"""Fuzzing with hostile families: mutated specs (tests/syntax/test_mutation.py's token
mutations plus huge and non-finite numbers, deep nesting, long chains, control and bidi
characters, non-ASCII digits) never crash a stage (exit 70), never write outside the
requested regular files, and every limit they hit is an exit 4.

A few hundred in-process front-end runs and a handful of whole CLI runs by default; the slow
suite (`-m slow`) runs 10,000 mutants through the front end and 60 through the whole CLI."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.syntax.test_mutation import POOL, TEXTS, join, tokens
from tmpdsl import errors, limits
from tmpdsl.driver import check_source, format_source
from tmpdsl.source import Source, render_pretty

HOSTILE_TOKENS = [
    "1" * 4400, "1" + "0" * 320, "1e309", "1e308", "10000000000000000", "1e-400", "0.0",
    "(" * 250, ")" * 250, "[" * 250, "\u202e", "\u2066", "\x00", "\x1b[2J", "\x7f", "\r",
    "\u2028", "\ufeff", "\u0663", "\uff11", "1_000", "ceil(1e308 * 10)", "round(0 / 0)",
    '"\u202e"', '"\\', "#", "\\", "{", "}", ";", "..", "-" * 50, "not " * 400,
    " and ".join(["true"] * 600), " + ".join(["1"] * 3000), "x" * 5000,
]
CODES = set(errors.REGISTRY)
SAFE = {"\n", "\t"}


@st.composite
def hostile_mutant(draw: st.DrawFn) -> str:
    toks = tokens(draw(st.sampled_from(TEXTS)))
    for _ in range(draw(st.integers(1, 4))):
        if not toks:
            break
        i = draw(st.integers(0, len(toks) - 1))
        kind = draw(st.sampled_from(["drop", "dup", "hostile", "hostile", "pool", "chain",
                                     "nest"]))
        if kind == "drop":
            del toks[i]
        elif kind == "dup":
            toks.insert(i, toks[i])
        elif kind == "hostile":
            toks.insert(i, draw(st.sampled_from(HOSTILE_TOKENS)))
        elif kind == "pool":
            toks[i] = draw(st.sampled_from(POOL))
        elif kind == "chain":  # a slice repeated: long operator chains, many declarations
            j = min(len(toks), i + draw(st.integers(1, 6)))
            toks[i:j] = toks[i:j] * draw(st.integers(2, 400))
        else:  # wrap a token in deep brackets
            depth = draw(st.integers(1, 400))
            toks[i] = "(" * depth + toks[i] + ")" * depth
    return join(toks)


def _front_end(text: str) -> None:
    """Check and format `text` as the CLI does (in the CLI's deep-stack thread, under a
    budget); fail on any exception or malformed diagnostic."""
    source = Source(text, "fuzz.tmp")
    budget = limits.Budget.start(60, None)

    def run() -> None:
        result = check_source(source)
        lines = text.count("\n") + 2
        for d in result.diagnostics:
            assert d.code in CODES, d
            assert 0 <= d.span.line <= lines, d
            shown = render_pretty(d, source)
            assert not any(ord(c) < 0x20 and c not in SAFE for c in shown), shown[:200]
            assert "\u202e" not in shown and "\u2066" not in shown
        if result.tree is not None:
            format_source(source)

    t0 = time.process_time()  # CPU time: load does not stretch it
    limits.run_limited(run, budget, lambda message: None)
    assert time.process_time() - t0 < 30


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(hostile_mutant())
def test_hostile_mutants_never_crash_the_front_end(text: str) -> None:
    _front_end(text)


@pytest.mark.slow
@settings(max_examples=10_000, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(hostile_mutant())
def test_10000_hostile_mutants_never_crash_the_front_end(text: str) -> None:
    _front_end(text)


def _mutants(count: int, seed: int) -> list[str]:
    """Deterministic mutants for the CLI runs (hypothesis's examples, drawn with a seed)."""
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        toks = tokens(rng.choice(TEXTS))
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(toks))
            choice = rng.random()
            if choice < 0.4:
                toks.insert(i, rng.choice(HOSTILE_TOKENS))
            elif choice < 0.7:
                toks[i] = rng.choice(POOL)
            else:
                del toks[i]
        out.append(join(toks))
    return out


def _cli(args: list[str], cwd: Path, home: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, HOME=str(home), XDG_CACHE_HOME=str(home / "cache"))
    return subprocess.run([sys.executable, "-m", "tmpdsl", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120, check=False)


def _whole_cli(tmp_path: Path, index: int, text: str) -> None:
    work = tmp_path / f"run{index}"
    home = tmp_path / "home"
    work.mkdir()
    home.mkdir(exist_ok=True)
    (work / "spec.tmp").write_text(text, encoding="utf-8", errors="surrogatepass")
    runs = [
        (["spec.tmp", "--quiet", "--no-cache", "--timeout", "5", "-o", "out.py"], "out.py"),
        (["export", "spec.tmp", "--to", "slugs", "--no-cache", "--timeout", "5", "-o", "g.slugs"],
         "g.slugs"),
    ]
    for args, output in runs:
        before = set(os.listdir(work))
        done = _cli(args, work, home)
        assert done.returncode in (0, 1, 2, 3, 4), (args, done.returncode, done.stderr[-2000:])
        assert "internal error" not in done.stderr and "Traceback" not in done.stderr
        if done.returncode == 4:
            assert "limit" in done.stderr or "memory" in done.stderr or "2^62" in done.stderr
        after = set(os.listdir(work))
        assert after - before <= {output}, after - before
        if output in after:
            assert done.returncode == 0
            assert (work / output).is_file()


@pytest.mark.parametrize("index", range(2))
def test_hostile_mutants_through_the_whole_cli(tmp_path: Path, index: int) -> None:
    _whole_cli(tmp_path, index, _mutants(2, seed=12)[index])


@pytest.mark.slow
@pytest.mark.parametrize("index", range(60))
def test_60_hostile_mutants_through_the_whole_cli(tmp_path: Path, index: int) -> None:
    _whole_cli(tmp_path, index, _mutants(60, seed=1200)[index])
