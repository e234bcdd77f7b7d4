"""`var battery: 0..4 step 0.1`: a real variable on a grid, rounded down to it (issue #11: the
resolution that makes short moves cost what they cost). End to end: syntax, printer, checker,
semantics, numpy evaluators, engines and the emitted controller."""

from __future__ import annotations

import pytest

from tests.game.test_energy_rounding import CHAIN
from tests.support.controllers import stepped_values
from tmpdsl import errors, model
from tmpdsl.driver import CompileOptions, check_source, compile_spec, format_source
from tmpdsl.game import semantics as sem
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.source import Source


def _text(battery: str = "4", decl: str | None = None) -> str:
    decl = decl or f"var battery: 0..{battery} step 0.1 = {battery}"
    return CHAIN.replace("var battery: 0..BATTERY = BATTERY", decl)


def _compile(text: str, engine: str = "exact", until: str = "emit"):
    return compile_spec(Source(text, "chain.tmp"), CompileOptions(engine=engine, until=until,
                                                                  use_cache=False))


def test_the_printer_keeps_the_step():
    formatted, diags = format_source(Source(_text(), "chain.tmp"))
    assert formatted is not None and "var battery: 0..4 step 0.1 = 4" in formatted
    again, _ = format_source(Source(formatted, "chain.tmp"))
    assert again == formatted


def test_the_checker_builds_the_grid():
    checked = check_source(Source(_text(), "chain.tmp"))
    var = checked.model.robot.vars[0]
    assert var.domain == model.StepT(0.0, 4.0, 0.1, 41)
    assert var.values()[:4] == (0.0, 0.1, 0.2, 0.3) and var.values()[-1] == 4.0 and var.init == 4.0


@pytest.mark.parametrize("decl, code, needle", [
    ("var battery: 0..4 step 0 = 4", errors.BAD_RANGE, "positive"),
    ("var battery: 0..4.05 step 0.1 = 4", errors.BAD_RANGE, "whole number of steps"),
    ("var battery: 0..4 step 0.1 = 3.95", errors.BAD_RANGE, "not one of"),
    ("var battery: 0..4 step 0.1 = true", errors.TYPE_MISMATCH, "must be a number"),
])
def test_bad_stepped_ranges_are_errors(decl, code, needle):
    checked = check_source(Source(_text(decl=decl), "chain.tmp"))
    assert checked.model is None
    (d,) = [d for d in checked.diagnostics if d.severity == "error"]
    assert d.code == code and needle in d.message


def test_a_parameter_range_takes_no_step():
    text = _text().replace("action move(to: place)", "action hop(n: 0..3 step 1) { }\n  action move(to: place)")
    checked = check_source(Source(text, "chain.tmp"))
    assert any(d.code == errors.TYPE_MISMATCH and "step" in d.message for d in checked.diagnostics)


def test_semantics_and_vectorize_round_down_to_the_grid():
    game = _compile(_text(), until="lower").game
    battery = game.component_index["battery"]
    move = next(i for i, m in enumerate(game.robot_moves) if m.args == (("to", "p1"),))
    start = sem.initial_states(game)[0]
    half = sem.robot_step(game, start, move)
    assert game.components[battery].labels[half[battery]] == 3.4  # 4 - 0.6, exactly on the grid
    (value,) = [e for c, e in game.robot_moves[move].effects if c == battery]
    index, valid = Vectorizer(game).effect(battery, value)
    at_start = tuple(0 if n == 1 else s for n, s in zip(index.shape, start))
    assert bool(valid[at_start]) and int(index[at_start]) == half[battery]


@pytest.mark.parametrize("engine", ["exact", "ranked", "symbolic"])
def test_engines_count_tenths(engine):
    # 6 moves of 0.6 m cost 3.6: a battery of 4 keeps above 0, one of 3.6 does not.
    assert _compile(_text("4"), engine=engine).status == "realizable"
    status = _compile(_text("3.6"), engine=engine).status
    assert status == ("unrealizable" if engine == "exact" else status) and status != "realizable"


def test_cegis_says_it_does_not_take_stepped_variables():
    result = _compile(_text("4"), engine="cegis")
    assert result.status == "limit" and "step" in result.message


def test_the_emitted_controller_tracks_tenths(tmp_path):
    result = _compile(_text("4"))
    levels, _ = stepped_values(tmp_path, result.controller, "stepped_controller", "battery", 6)
    assert levels == [3.4, 2.8, 2.2, 1.6, 1.0, 0.4]


def test_a_cost_below_the_step_is_a_warning():
    text = _text(decl="var battery: 0..4 step 2 = 4")
    result = _compile(text)
    assert any(d.code == errors.COST_BELOW_UNIT and "step 2" in d.message for d in result.diagnostics)
