"""The trap's safety look-up tables (`trap.SafetyTest`) agree with the reference evaluation
(`semantics.is_safe`) state by state, on the fixture specs and on kitchen_blocked (agents'
bodies, distances), over random states of each game."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from tmpdsl.driver import check_source
from tmpdsl.explain.trap import HoldsTest, SafetyTest
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import CompileError, Source

ROOT = Path(__file__).resolve().parents[2]
SPECS = [(p, []) for p in sorted((Path(__file__).parent / "specs").glob("*.tmp"))] + [
    (ROOT / "specs" / "kitchen_blocked.tmp", [("N", "6")])]


@pytest.mark.parametrize(("path", "overrides"), SPECS, ids=[p.stem + "".join(v for _, v in o) for p, o in SPECS])
def test_safety_tables_equal_the_reference(path: Path, overrides: list[tuple[str, str]]):
    checked = check_source(Source.from_file(str(path)), overrides)
    assert checked.model is not None, path
    try:
        game = lower(checked.model, build_placement_graph(checked.model))
    except CompileError:
        pytest.skip("does not lower (its cause is reported before any game)")
    test = SafetyTest(game)
    rng = random.Random(path.name)
    sizes = [c.size for c in game.components]
    states = [tuple(rng.randrange(n) for n in sizes) for _ in range(400)]
    assert [test(s) for s in states] == [sem.is_safe(game, s) for s in states]
    admitted = HoldsTest(game, game.env_invariant)  # the trap's `assume always` filter
    assert [admitted(s) for s in states] == [sem.holds(game, game.env_invariant, s) for s in states]


def test_kitchen_blocked_safety_is_tabulated_and_both_ways():
    checked = check_source(Source.from_file(str(ROOT / "specs" / "kitchen_blocked.tmp")), [("N", "6")])
    assert checked.model is not None
    game = lower(checked.model, build_placement_graph(checked.model))
    test = SafetyTest(game)
    assert test.tables and not test.rest  # every conjunct by look-up, none by the reference
    rng = random.Random(0)
    states = [tuple(rng.randrange(c.size) for c in game.components) for _ in range(400)]
    outcomes = {test(s) for s in states}
    assert outcomes == {True, False}
    admitted = HoldsTest(game, game.env_invariant)
    assert admitted.tables and not admitted.rest
    assert {admitted(s) for s in states} == {True, False}
