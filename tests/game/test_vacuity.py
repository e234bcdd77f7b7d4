"""Vacuous specs are errors (or warnings) at the statements that cause them, found after
lowering and before synthesis (tmpdsl.game.vacuity; issue #11). Each spec below compiled to a
"realizable" or misleading verdict before these checks."""

from __future__ import annotations

import time

import pytest

from tmpdsl import errors
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game.vacuity import check_vacuity
from tmpdsl.source import Source

ROOM = """
workspace {
  bounds (0, 0) .. (10, 10)
  region floor = rect (0, 0) .. (10, 10) cells 10 x 10
}
robot r {
  body disc 0.2
  roadmap none
  place a = (1, 1)
  place b = (3, 1)
  place c = (8, 8)
  link a -- b
  start a
  var holding: bool = false
  action move(to: place) { pre adjacent(to); eff at := to }
  action pick { pre at == b and not holding; eff holding := true }
}
agent guard {
  moves in floor step 1
  start in floor
}
"""


def _compile(body: str, engine: str = "exact"):
    text = ROOM + body
    return compile_spec(Source(text, "room.tmp"), CompileOptions(engine=engine, use_cache=False))


def _line(body: str, needle: str) -> int:
    return (ROOM + body).splitlines().index(next(line for line in (ROOM + body).splitlines()
                                                 if needle in line)) + 1


def _codes(result) -> list[tuple[str, str, int]]:
    return [(d.severity, d.code, d.span.line) for d in result.diagnostics]


def test_no_initial_state_is_an_error_at_the_assumption():
    body = ("goal g: eventually holding\n"
            "assume far: initially distance(r, guard) >= 25\n")
    result = _compile(body)
    assert result.status == "spec_error"
    assert ("error", errors.NO_INITIAL_STATE, _line(body, "assume far")) in _codes(result)


def test_two_assumptions_that_exclude_each_other_are_both_named():
    body = ("goal g: eventually holding\n"
            "assume left: initially guard.col <= 2\n"
            "assume right: always guard.col >= 5\n")
    result = _compile(body)
    assert result.status == "spec_error"
    lines = {d.span.line for d in result.diagnostics if d.code == errors.NO_INITIAL_STATE}
    assert lines == {_line(body, "assume left"), _line(body, "assume right")}
    assert "`left` and assume `right`" in result.diagnostics[0].message


def test_an_assumption_with_two_impossible_conjuncts_is_reported_once():
    body = ("goal g: eventually holding\n"
            "assume off: always guard.col >= 11 and guard.row >= 11\n")
    result = _compile(body)
    assert result.status == "spec_error"
    assert [c for c in _codes(result) if c[1] == errors.NO_INITIAL_STATE] == [
        ("error", errors.NO_INITIAL_STATE, _line(body, "assume off"))]


LAMP = """
agent lamp {
  var on: bool = false
  action flip { eff on := not on }
}
goal g: eventually holding
"""


def test_an_environment_cornered_by_its_assumptions_is_an_error():
    # The lamp must flip every round; `assume dark` forbids the flip: after the first round
    # no move of the environment is allowed, and the robot "wins" every play without doing
    # anything. Before: realizable.
    body = LAMP + "assume dark: always not lamp.on\n"
    result = _compile(body)
    assert result.status == "spec_error"
    (d,) = [d for d in result.diagnostics if d.severity == "error"]
    assert d.code == errors.ENVIRONMENT_CORNERED and d.span.line == _line(body, "assume dark")
    assert "lamp.on = False" in d.message and "allow deadlock" in d.notes[0]


def test_the_pragma_says_a_cornered_environment_is_intended():
    body = LAMP + "assume dark: always not lamp.on  # tmpc: allow deadlock\n"
    result = _compile(body)
    assert not [d for d in result.diagnostics if d.severity == "error"]
    assert result.status == "realizable"


def test_an_agent_that_can_stay_put_is_never_cornered():
    # The guard may stay put, so `always guard.col >= 3` corners it nowhere: no error.
    body = ("goal g: eventually holding\n"
            "assume east: always guard.col >= 3\n")
    result = _compile(body)
    assert result.status == "realizable", _codes(result)


def test_requirement_false_in_every_initial_state():
    body = ("goal g: eventually holding\n"
            "require far: always distance(r, guard) >= 25\n")
    result = _compile(body)
    assert result.status == "spec_error"
    assert ("error", errors.REQUIREMENT_NEVER_INITIAL, _line(body, "require far")) in _codes(result)


def test_goal_no_state_satisfies():
    body = "goal g: eventually holding and not holding\n"
    result = _compile(body)
    assert result.status == "spec_error"
    assert ("error", errors.GOAL_UNSATISFIABLE, _line(body, "goal g")) in _codes(result)


def test_each_gr1_goal_is_judged_alone():
    """Several goals (GR(1)): E0507 on the goal no state satisfies, none on the others,
    although no state satisfies all of them at once (they need not hold together)."""
    body = ("goal g: eventually holding\n"
            "goal back: always eventually at == a and not holding\n"
            "goal never: always eventually holding and not holding\n")
    result = _compile(body)
    assert result.status == "spec_error"
    unsatisfiable = [d.span.line for d in result.diagnostics if d.code == errors.GOAL_UNSATISFIABLE]
    assert unsatisfiable == [_line(body, "goal never")]


def test_each_gr1_goal_out_of_reach_is_reported():
    body = ("goal g: eventually holding\n"
            "goal far: always eventually at == c\n")
    result = _compile(body)
    assert result.status == "spec_error"
    (d,) = [d for d in result.diagnostics if d.code == errors.GOAL_UNREACHABLE]
    assert d.span.line == _line(body, "goal far") and "`far`" in d.message


def test_a_fairness_assumption_no_state_satisfies_is_an_error():
    """Every play would be unfair, so every play won: realizable vacuously (E0511)."""
    body = ("goal g: always eventually holding\n"
            "assume never: always eventually guard.col > 20\n")
    result = _compile(body, engine="symbolic")
    assert result.status == "spec_error"
    assert ("error", errors.FAIRNESS_UNSATISFIABLE, _line(body, "assume never")) in _codes(result)
    fair = _compile("goal g: always eventually holding\n"
                    "assume sometimes: always eventually guard.col > 5\n", engine="symbolic")
    assert not [d for d in fair.diagnostics if d.code == errors.FAIRNESS_UNSATISFIABLE]


def test_goal_place_in_another_component_of_the_placement_graph():
    body = "goal g: eventually at == c\n"
    result = _compile(body)
    assert result.status == "spec_error"
    (d,) = [d for d in result.diagnostics if d.code == errors.GOAL_UNREACHABLE]
    assert d.span.line == _line(body, "goal g")
    assert "`c`" in d.notes[0] and "components" in d.notes[0]


def test_action_never_enabled_is_a_warning_at_the_action():
    body = ("goal g: eventually holding\n")
    text = ROOM.replace("  action pick", "  action jump { pre at == c; eff holding := true }\n  action pick")
    result = compile_spec(Source(text + body, "room.tmp"), CompileOptions(engine="exact", use_cache=False))
    warnings = [d for d in result.diagnostics if d.code == errors.ACTION_NEVER_ENABLED]
    assert [d.span.line for d in warnings] == [next(i for i, line in enumerate((text + body).splitlines(), 1)
                                                    if "action jump" in line)]
    assert "jump" in warnings[0].message and result.status == "realizable"


def test_a_cost_below_one_unit_is_a_warning():
    text = ROOM.replace("var holding: bool = false",
                        "var holding: bool = false\n  var battery: 0..9 = 9").replace(
        "eff at := to }", "eff at := to; battery -= 0.25 * length(to) }")
    body = "goal g: eventually holding\n"
    result = compile_spec(Source(text + body, "room.tmp"), CompileOptions(engine="exact", use_cache=False))
    (d,) = [d for d in result.diagnostics if d.code == errors.COST_BELOW_UNIT]
    assert "battery" in d.message and "0.5" in d.message and "step" in d.notes[0]


def test_kitchen_specs_are_not_vacuous():
    for name in ("kitchen", "kitchen_blocked"):
        result = compile_spec(Source.from_file(f"specs/{name}.tmp"), CompileOptions(until="lower"))
        assert check_vacuity(result.game, Source.from_file(f"specs/{name}.tmp")) == []


@pytest.mark.slow
def test_vacuity_checks_are_cheap_at_kitchen_n40():
    source = Source.from_file("specs/kitchen.tmp")
    result = compile_spec(source, CompileOptions(until="lower", overrides=(("N", "40"),)))
    t = time.perf_counter()
    assert check_vacuity(result.game, source) == []
    assert time.perf_counter() - t < 1.5  # ~0.45 s alone on the 2-core machine; shared, slack
