"""The compile's short form reuses the compile's lowered game and tells the trap beyond the
old 2M-state cap; the robot's moves answered safely (`SafeMoves.answered_safely`, which lets
the trap skip the scan for an unsafe answer) are exactly those no answer of which, by the
reference semantics, breaks a requirement."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from tmpdsl.driver import CompileOptions, check_source, compile_spec
from tmpdsl.explain.cli import SHORT_MAX_STATES, short_form
from tmpdsl.explain.run import explain_source
from tmpdsl.explain.trap import story
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source
from tmpdsl.synth.symbolic.gr1_counter import SafeMoves
from tmpdsl.synth.symbolic.transitions import build

KITCHEN_BLOCKED = Path(__file__).resolve().parents[2] / "specs" / "kitchen_blocked.tmp"


def test_answered_safely_equals_the_reference_scan():
    checked = check_source(Source.from_file(str(KITCHEN_BLOCKED)), [("N", "6")])
    assert checked.model is not None
    game = lower(checked.model, build_placement_graph(checked.model))
    safe = SafeMoves(build(game))
    rng = random.Random(1)
    seen = set()
    for _ in range(60):
        state = tuple(rng.randrange(c.size) for c in game.components)
        if not sem.holds(game, game.env_invariant, state) or not sem.is_safe(game, state):
            continue
        told = safe.answered_safely(state)
        for mi in sem.enabled_moves(game, state):
            half = sem.robot_step(game, state, mi)
            if half is None:
                continue
            answers = list(sem.env_successors(game, state, half))
            expected = bool(answers) and all(sem.is_safe(game, t) for t in answers)
            assert (mi in told) == expected, (state, mi)
            seen.add(expected)
    assert seen == {True, False}  # both kinds of move met


def test_the_compiles_lowered_game_gives_the_same_trap():
    source = Source.from_file(str(KITCHEN_BLOCKED))
    overrides = [("N", "6")]
    result = compile_spec(source, CompileOptions(overrides=tuple(overrides)))
    assert result.status == "unrealizable" and result.game is not None
    assert result.model is not None and result.graph is not None
    fresh = explain_source(source, overrides, budget=None, parts=("causes", "trap"))
    reused = explain_source(source, overrides, budget=None, parts=("causes", "trap"),
                            lowered=(result.model, result.graph, result.game))
    assert reused.game is result.game
    assert fresh.trap is not None and reused.trap is not None
    assert story(fresh.trap) == story(reused.trap)


@pytest.fixture(scope="module")
def compiled_n12():
    """kitchen_blocked at N = 12 (over 2M states: the compile decides it symbolically)."""
    source = Source.from_file(str(KITCHEN_BLOCKED))
    overrides = (("N", "12"),)
    return source, overrides, compile_spec(source, CompileOptions(overrides=overrides))


def test_short_form_tells_the_trap_beyond_two_million_states(compiled_n12):
    source, overrides, result = compiled_n12
    assert result.status == "unrealizable" and result.game is not None
    assert 2_000_000 < result.game.state_count <= SHORT_MAX_STATES
    lines = short_form(result, source, str(KITCHEN_BLOCKED), overrides)
    assert "  the trap:" in lines
    assert any("a shortest losing play from" in line for line in lines)


def test_the_compiles_symbolic_solve_is_reused_with_the_same_trap(compiled_n12, monkeypatch):
    from tmpdsl.explain import run
    from tmpdsl.synth.symbolic.solve import SymbolicResult

    source, overrides, result = compiled_n12
    overrides = list(overrides)
    assert result.status == "unrealizable" and isinstance(result.solved, SymbolicResult)
    assert result.model is not None and result.graph is not None and result.game is not None
    fresh = explain_source(source, overrides, budget=None, parts=("causes", "trap"))

    def no_second_solve(*_args, **_kw):
        raise AssertionError("the short form solved the game again")

    monkeypatch.setattr(run, "_solve", no_second_solve)
    reused = explain_source(source, overrides, budget=None, parts=("causes", "trap"),
                            lowered=(result.model, result.graph, result.game), solved=result.solved)
    assert fresh.trap is not None and reused.trap is not None
    assert story(fresh.trap) == story(reused.trap)


def test_the_compiles_exact_solve_is_reused_with_the_same_trap(monkeypatch):
    """A small game (pursuit, 1,224 states) is decided by the exact engine: the short form
    reads the trap off that solve instead of solving again, with the same story."""
    from tmpdsl.explain import run
    from tmpdsl.synth.exact import ExactResult

    source = Source.from_file(str(KITCHEN_BLOCKED.parent / "pursuit.tmp"))
    result = compile_spec(source, CompileOptions())
    assert result.status == "unrealizable" and result.decided_by == "exact"
    assert isinstance(result.solved, ExactResult)
    assert result.model is not None and result.graph is not None and result.game is not None
    fresh = explain_source(source, [], budget=None, parts=("causes", "trap"))

    def no_second_solve(*_args, **_kw):
        raise AssertionError("the short form solved the game again")

    monkeypatch.setattr(run, "_solve", no_second_solve)
    reused = explain_source(source, [], budget=None, parts=("causes", "trap"),
                            lowered=(result.model, result.graph, result.game), solved=result.solved,
                            causes=[])
    assert fresh.trap is not None and reused.trap is not None
    assert story(fresh.trap) == story(reused.trap)
