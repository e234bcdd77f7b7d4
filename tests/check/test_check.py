"""The semantic checker: golden diagnostics for broken specs, and the checked model of good ones.

`tests/semantic_errors/NAME.tmp` holds a spec with semantic errors; `NAME.err` beside it the
exact `render_pretty` output of every diagnostic. `UPDATE_GOLDENS=1 pytest tests/test_check.py`
rewrites the goldens; review the diff.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from tmpdsl import errors, model
from tmpdsl.check import PASSES, check, run_passes
from tmpdsl.driver import check_source
from tmpdsl.source import Source, render_pretty
from tmpdsl.syntax.parse import parse

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "tests" / "check" / "semantic_errors"
SPECS = ROOT / "specs"
BROKEN = sorted(CASES.glob("*.tmp"))
GOOD = sorted(SPECS.glob("*.tmp"))
CODES = {v for k, v in vars(errors).items() if k.isupper() and isinstance(v, str)}


def render_all(path: Path) -> tuple[str, list]:
    source = Source(path.read_text(encoding="utf-8"), str(path))
    result = check_source(source)
    shown = Source(source.text, f"semantic_errors/{path.name}")
    text = "\n".join(render_pretty(d, shown) for d in result.diagnostics)
    return text + "\n", list(result.diagnostics)


def test_enough_broken_specs() -> None:
    assert len(BROKEN) >= 20


@pytest.mark.parametrize("path", BROKEN, ids=lambda p: p.stem)
def test_semantic_error_golden(path: Path) -> None:
    text, diags = render_all(path)
    golden = path.with_suffix(".err")
    if os.environ.get("UPDATE_GOLDENS"):
        golden.write_text(text, encoding="utf-8")
    assert golden.exists(), f"no golden {golden.name}; run with UPDATE_GOLDENS=1"
    assert text == golden.read_text(encoding="utf-8")
    # Semantic, not syntax, errors: the parser accepted the file and every code is registered.
    assert diags and all(d.severity == "error" for d in diags)
    assert all(d.code in CODES and not d.code.startswith("E01") for d in diags)


@pytest.mark.parametrize("path", BROKEN, ids=lambda p: p.stem)
def test_broken_spec_spans_are_real(path: Path) -> None:
    source = Source(path.read_text(encoding="utf-8"), str(path))
    lines = source.text.splitlines()
    for d in check_source(source).diagnostics:
        s = d.span
        assert 1 <= s.line <= s.end_line <= len(lines)
        assert 1 <= s.col <= len(lines[s.line - 1]) + 1
        assert (s.end_line, s.end_col) > (s.line, s.col)


@pytest.mark.parametrize("path", GOOD, ids=lambda p: p.stem)
def test_specs_check_clean(path: Path) -> None:
    source = Source.from_file(path)
    result = check_source(source)
    assert result.diagnostics == ()
    m = result.model
    assert m is not None
    assert m.name == path.stem
    assert m.source_sha256 == hashlib.sha256(source.text.encode("utf-8")).hexdigest()


# ---------------------------------------------------------------- the checked model


def checked(text: str, overrides: list[tuple[str, str]] | None = None) -> model.Spec:
    source = Source(text, "t.tmp")
    tree, diags = parse(source)
    assert tree is not None, diags
    m, diags = check(tree, source, overrides or [])
    assert m is not None, [d.message for d in diags]
    return m


def errors_of(text: str, overrides: list[tuple[str, str]] | None = None) -> list[str]:
    source = Source(text, "t.tmp")
    tree, diags = parse(source)
    assert tree is not None, diags
    m, diags = check(tree, source, overrides or [])
    assert m is None
    return [d.message for d in diags]


def kitchen() -> model.Spec:
    return check_source(Source.from_file(SPECS / "kitchen.tmp")).model  # type: ignore


BASE = """
workspace {
  bounds (0, 0) .. (10, 6)
  region foodprep = rect (3, 1) .. (7, 5) cells 4 x 4
  region dishwasher = rect (8.5, 0) .. (10, 1)
}
robot pr2 {
  body disc 0.35
  roadmap prm 20 seed 1
  place dock = (0.5, 0.5)
  place sink = (9, 1.5)
  start dock
  var holding: bool = false
  var energy: 0..10 = 10
  %s
}
agent chef[2] {
  moves in foodprep step 1
  start in foodprep
}
agent door {
  var open: bool = true
  var mode: {idle, busy} = idle
  action toggle { pre mode == idle; eff open := not open; mode := busy }
  action rest { }
}
goal g: eventually %s
"""


def spec(robot_items: str = "", goal: str = "holding") -> str:
    return BASE % (robot_items, goal)


def test_kitchen_model() -> None:
    m = kitchen()
    assert m.params == (("clearance", 0.8), ("N", 10), ("chef_step", 1))
    assert m.robot.name == "pr2" and m.robot.start == "dock"
    assert m.robot.body == model.DiscBody(0.35)
    assert m.robot.roadmap == model.PrmRoadmap(80, 1, 8, max_length=1.5)
    names = [p.name for p in m.robot.places]
    assert names[:2] == ["dock", "sink"] and "door_mid" in names
    assert m.robot.place("sink").facing == 0
    assert m.workspace.region("foodprep").cells == (10, 10)
    chef = m.agent("chef")
    assert chef.count == 2 and chef.moves == model.Moves("foodprep", 1)
    assert chef.start == model.StartIn("foodprep") and chef.body_radius == 0.3
    move = next(a for a in m.robot.actions if a.name == "move")
    assert move.params == (model.ParamSpec("to", model.PLACE),)
    assert move.pre == model.Adjacent(model.ArgRef("to", model.PLACE))
    assert move.effects == (model.Effect(model.AtTarget(), model.ArgRef("to", model.PLACE)),)
    wait = next(a for a in m.robot.actions if a.name == "wait")
    assert wait.pre == model.TRUE and wait.effects == ()


def test_agent_array_expands_per_member() -> None:
    m = kitchen()
    (clear,) = m.requires
    member = [model.Compare(">=", model.Distance(model.RobotPos(), model.AgentPos("chef", i)),
                            model.Const(0.8, model.REAL)) for i in (0, 1)]
    assert clear.body == model.BoolOp("and", member[0], member[1])
    assert [a.kind for a in m.assumes] == ["initially", "always"]


def test_two_arrays_expand_to_their_product() -> None:
    text = spec(goal="distance(chef, crowd) > 1").replace(
        "agent door {", "agent crowd[3] {\n  moves in foodprep step 1\n}\nagent door {")
    body = checked(text).goals[0].body
    pairs = []

    def walk(e: model.Expr) -> None:
        if isinstance(e, model.BoolOp):
            walk(e.left)
            walk(e.right)
        else:
            assert isinstance(e, model.Compare) and isinstance(e.left, model.Distance)
            pairs.append((e.left.a.index, e.left.b.index))  # type: ignore[union-attr]

    walk(body)
    assert pairs == [(i, j) for i in range(2) for j in range(3)]


def test_expansion_happens_at_the_innermost_atom() -> None:
    body = checked(spec(goal="holding or chef in foodprep")).goals[0].body
    assert isinstance(body, model.BoolOp) and body.op == "or"
    assert body.left == model.RobotVar("holding", model.BOOL)
    assert body.right == model.BoolOp(
        "and", model.InRegion(model.AgentPos("chef", 0), "foodprep"),
        model.InRegion(model.AgentPos("chef", 1), "foodprep"))


def test_lowering_of_names() -> None:
    m = checked(spec(goal="at == sink and door.mode == busy and chef[1].col >= 2"))
    body = m.goals[0].body
    assert isinstance(body, model.BoolOp)
    mode = model.EnumT(None, ("idle", "busy"))
    inner = body.left
    assert isinstance(inner, model.BoolOp)
    assert inner.left == model.Compare("==", model.At(), model.PlaceLit("sink"))
    assert inner.right == model.Compare("==", model.AgentVar("door", None, "mode", mode),
                                        model.Const("busy", mode))
    assert body.right == model.Compare(">=", model.AgentCell("chef", 1, "col"),
                                       model.Const(2, model.INT))
    assert mode in m.enums


def test_agent_actions_use_self_vars() -> None:
    door = checked(spec()).agent("door")
    toggle = door.actions[0]
    mode = model.EnumT(None, ("idle", "busy"))
    assert toggle.pre == model.Compare("==", model.SelfVar("mode", mode), model.Const("idle", mode))
    assert toggle.effects[0] == model.Effect(model.SelfVar("open", model.BOOL),
                                             model.Not(model.SelfVar("open", model.BOOL)))
    assert door.var("mode").init == "idle" and door.members == (("door", None),)


def test_compound_assignment_and_floor() -> None:
    m = checked(spec("action move(to: place) { pre adjacent(to); pre energy > 2\n"
                     "  eff at := to; energy -= length(to) }\n"
                     "action charge { eff energy += 2 }"))
    move, charge = m.robot.actions
    energy = model.RobotVar("energy", model.IntT(0, 10))
    assert move.pre == model.BoolOp("and", model.Adjacent(model.ArgRef("to", model.PLACE)),
                                    model.Compare(">", energy, model.Const(2, model.INT)))
    assert move.effects[1] == model.Effect(energy, model.Floor(model.Arith(
        "-", energy, model.Length(model.ArgRef("to", model.PLACE)), model.REAL)))
    assert charge.effects[0] == model.Effect(energy, model.Arith(
        "+", energy, model.Const(2, model.INT), model.INT))


def test_constant_arithmetic_folds() -> None:
    m = checked("param N = 4\n" + spec(goal="energy > N * 0.5 + 1"))
    body = m.goals[0].body
    assert body == model.Compare(">", model.RobotVar("energy", model.IntT(0, 10)),
                                 model.Const(3.0, model.REAL))


def test_int_valued_real_where_an_int_is_needed() -> None:
    text = "param N = 20\n" + spec().replace("step 1", "step N / 10").replace(
        "cells 4 x 4", "cells N x N")
    m = checked(text)
    assert m.agent("chef").moves == model.Moves("foodprep", 2)
    assert any("must be an integer, but this is 1.5" in e
               for e in errors_of(text, [("N", "15")]))


def test_ceil_floor_round_fold_constants() -> None:
    text = "param N = 16\nparam s = ceil(N / 10)\nparam f = floor(N / 10)\nparam r = round(2.6)\n"
    m = checked(text + spec())
    assert m.params[1:] == (("s", 2), ("f", 1), ("r", 3))


def test_outline_unknowns_and_constants() -> None:
    text = spec("action move(to: place) { pre adjacent(to); eff at := to }\n"
                "action pick(k: 0..2) { eff holding := true }") + \
        "outline o = move*, move(?x), pick(1), move(?x), pick(_)\n"
    (outline,) = checked(text).outlines
    assert outline.unknowns == (("x", model.ParamSpec("x", model.PLACE)),)
    seq = outline.regex
    assert isinstance(seq, model.OSeq)
    assert seq.items[0] == model.ORepeat(model.OAction("move", None), "*")
    assert seq.items[1] == model.OAction("move", (model.UnknownArg("x"),))
    assert seq.items[2] == model.OAction("pick", (model.Const(1, model.IntT(0, 2)),))
    assert seq.items[4] == model.OAction("pick", (None,))


def test_named_types_and_enum_params() -> None:
    text = "type Tool = {cup, plate}\n" + spec(
        "var tool: Tool = cup\naction take(t: Tool) { eff tool := t }",
        goal="tool == plate") + "outline o = take(plate)\n"
    m = checked(text)
    tool = model.EnumT("Tool", ("cup", "plate"))
    assert m.enums[0] == tool
    take = m.robot.actions[0]
    assert take.params == (model.ParamSpec("t", tool),)
    assert take.effects == (model.Effect(model.RobotVar("tool", tool), model.ArgRef("t", tool)),)
    assert m.outlines[0].regex == model.OAction("take", (model.Const("plate", tool),))


def test_robot_actions_may_set_agent_vars() -> None:
    m = checked(spec("action slam { eff door.open := false }"))
    (effect,) = m.robot.actions[0].effects
    assert effect.target == model.AgentVar("door", None, "open", model.BOOL)


def test_distance_positions() -> None:
    m = checked(spec(goal="distance(chef[0], dishwasher) < 1 and distance(sink, at) > 0"))
    body = m.goals[0].body
    assert isinstance(body, model.BoolOp)
    assert body.left == model.Compare("<", model.Distance(model.AgentPos("chef", 0),
                                                          model.RegionArea("dishwasher")),
                                      model.Const(1, model.INT))
    assert body.right == model.Compare(">", model.Distance(
        model.PlacePos(model.PlaceLit("sink")), model.PlacePos(model.At())),
        model.Const(0, model.INT))


def test_own_name_inside_an_agent_action_is_the_acting_member() -> None:
    text = spec().replace("start in foodprep\n}", "start in foodprep\n"
                          "  var near: bool = false\n"
                          "  action look { eff near := distance(chef, pr2) < 1 }\n"
                          "  action stay { pre chef.col > 0 }\n}")
    chef = checked(text).agent("chef")
    look, stay = chef.actions
    assert look.effects[0].value == model.Compare(
        "<", model.Distance(model.SelfPos(), model.RobotPos()), model.Const(1, model.INT))
    assert stay.pre == model.Compare(">", model.SelfCell("col"), model.Const(0, model.INT))


def test_grid_roadmap_places_on_cell_centres() -> None:
    text = """
workspace { bounds (0, 0) .. (4, 2) }
robot bot {
  body disc 0.2
  roadmap grid 0.5 connect 4
  place a = (0.25, 0.25)
  place b = (3.75, 1.75)
  start a
}
goal g: eventually at == b
"""
    m = checked(text)
    assert m.robot.roadmap == model.GridRoadmap(0.5, 4)
    assert any("not on a cell centre" in e for e in errors_of(text.replace("3.75", "3.7")))


def test_all_independent_errors_in_one_run() -> None:
    text = spec("action a { pre holdng; eff energy := true }", goal="door.opn")
    found = errors_of(text)
    assert any("did you mean 'holding'?" in e for e in found)
    assert any("'energy' is int 0..10, but this is bool" in e for e in found)
    assert any("did you mean 'open'?" in e for e in found)


def test_missing_variable_initial_value_is_an_error() -> None:
    found = errors_of(spec("var count: 0..3"))
    assert found == ["variable 'count' needs an initial value: `var count: TYPE = INIT`"]


def test_urdf_body_resolves_next_to_the_spec(tmp_path: Path) -> None:
    (tmp_path / "bot.urdf").write_text("<robot name='bot'/>", encoding="utf-8")
    text = spec().replace("body disc 0.35", 'body urdf "bot.urdf"')
    source = Source(text, str(tmp_path / "s.tmp"))
    result = check_source(source)
    assert result.model is not None
    assert result.model.robot.body == model.UrdfBody(str((tmp_path / "bot.urdf").resolve()))


def test_passes_are_data_and_can_stop_early() -> None:
    source = Source.from_file(SPECS / "kitchen.tmp")
    tree, _ = parse(source)
    assert tree is not None
    state = run_passes(tree, source, [], PASSES[:2])
    assert state.params == {"clearance": 0.8, "N": 10, "chef_step": 1}
    assert state.robot_actions == [] and not state.diags.has_errors


def test_array_expansion_is_bounded() -> None:
    text = spec(goal="distance(chef, crowd) > 1").replace("agent chef[2]", "agent chef[400]") \
        .replace("agent door {", "agent crowd[400] {\n  moves in foodprep step 1\n}\nagent door {")
    source = Source(text, "t.tmp")
    tree, _ = parse(source)
    assert tree is not None
    m, diags = check(tree, source, [])
    assert m is None
    (d,) = diags
    assert d.code == errors.LIMIT
    assert d.message.startswith("this condition stands for 160000 combinations of agents")


def test_diagnostics_are_sorted_and_unique() -> None:
    # one bad atom under an unindexed array is checked once per member but reported once
    found = errors_of(spec(goal="distance(chef, holding) > 1 and chef.col == sink"))
    assert found == [
        "a position is needed here (the robot, an agent, a place or a region), but this is bool",
        "cannot compare int with place",
    ]


def test_constant_effect_outside_the_range_is_a_warning() -> None:
    source = Source(spec("action over { eff energy := 12 }"), "t.tmp")
    tree, _ = parse(source)
    assert tree is not None
    m, diags = check(tree, source, [])
    assert m is not None  # a warning does not stop the model
    (d,) = diags
    assert d.severity == "warning" and d.code == errors.BAD_RANGE
    assert d.message == ("'energy' := 12 is outside its range 0..10, so action 'over' is never "
                         "enabled")
