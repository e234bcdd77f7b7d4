"""`tmpc explain` on a suite of small unrealizable specs, each with a known cause, written in
its first line: `# expect: cause=KIND core=NAME,NAME repair=KNOB status=STATUS`.

Checked for each: the cause named; the core holds the culprits and nothing removable (each
member left out makes the core realizable again, re-decided by the engine); every repair is
realizable (re-decided by the engine on the repaired spec)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tmpdsl.explain.report import text_lines, to_json, to_json_text
from tmpdsl.explain.run import Explanation, explain_source
from tmpdsl.explain.variants import Oracle, candidates, names_in, span_key
from tmpdsl.source import Source
from tmpdsl.syntax import ast
from tmpdsl.syntax.parse import parse

SPECS = sorted((Path(__file__).parent / "specs").glob("*.tmp"))


def _expect(path: Path) -> dict[str, str]:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect:"), path
    return dict(item.split("=", 1) for item in first.removeprefix("# expect:").split())


def test_the_suite_has_at_least_fifteen_unrealizable_specs():
    assert len(SPECS) >= 15


@pytest.fixture(scope="module")
def explained() -> dict[str, Explanation]:
    return {p.name: explain_source(Source.from_file(str(p)), budget=60) for p in SPECS}


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_cause_status_and_core(path: Path, explained: dict[str, Explanation]):
    want = _expect(path)
    e = explained[path.name]
    assert e.status == want.get("status", "unrealizable")
    kinds = [c.kind for c in e.causes]
    if want.get("cause"):
        assert want["cause"] in kinds, (kinds, [c.message for c in e.causes])
    else:
        assert kinds == [], [c.message for c in e.causes]
    if e.status != "unrealizable":
        assert e.core is None
        return
    assert e.core is not None and e.core.minimal
    names = sorted(m.name for m in e.core.members)
    assert names == sorted(n for n in want.get("core", "").split(",") if n)


@pytest.mark.parametrize("path", [p for p in SPECS if _expect(p).get("status", "unrealizable") == "unrealizable"],
                         ids=lambda p: p.stem)
def test_core_is_unrealizable_and_no_member_is_removable(path: Path, explained: dict[str, Explanation]):
    e = explained[path.name]
    source = Source.from_file(str(path))
    tree, _ = parse(source)
    statements = candidates(tree)
    oracle = Oracle(source, tree, [], statements)  # a fresh cache: every verdict re-decided
    core = {statements.index(m) for m in e.core.members}
    robot = next(d for d in tree.decls if isinstance(d, ast.RobotDecl))
    assert oracle.verdict(frozenset(core)) == "unrealizable"
    for k in core:
        rest = core - {k}
        verdict = oracle.verdict(frozenset(rest))
        if statements[k].kind == "goal" and not any(statements[j].kind == "goal" for j in rest):
            assert verdict in ("realizable", "spec_error"), statements[k]  # a spec needs a goal
        elif statements[k].kind == "agent" and statements[k].name in names_in(robot):
            # the robot's own actions read it (unfair_door's `door.open`): not leavable
            assert verdict in ("realizable", "spec_error"), statements[k]
        else:
            assert verdict == "realizable", statements[k]


@pytest.mark.parametrize("path", [p for p in SPECS if "repair" in _expect(p)], ids=lambda p: p.stem)
def test_each_repair_is_realizable_and_the_expected_knob_is_among_them(path: Path,
                                                                        explained: dict[str, Explanation]):
    e = explained[path.name]
    assert e.repairs
    knob = _expect(path)["repair"]
    assert any(f"`{knob}`" in r.knob.label for r in e.repairs), [r.text for r in e.repairs]
    source = Source.from_file(str(path))
    tree, _ = parse(source)
    statements = candidates(tree)
    oracle = Oracle(source, tree, [], statements)
    everything = frozenset(range(len(statements)))
    for r in e.repairs:
        assert oracle.verdict(everything, {span_key(r.knob.span): r.value}) == "realizable", r.text
        assert r.value != r.knob.value


@pytest.mark.parametrize("path", [p for p in SPECS if "goal" in _expect(p)], ids=lambda p: p.stem)
def test_gr1_trap_is_a_checked_lasso_missing_the_named_goal(path: Path, explained: dict[str, Explanation]):
    """GR(1) specs: the trap is the environment's lasso, replayed on the reference rules
    (`checked`), its cycle missing the goal named in the expectation."""
    e = explained[path.name]
    assert e.trap is not None and e.trap.checked
    assert e.trap.ending == "lasso" and e.trap.goal == _expect(path)["goal"]
    assert e.trap.cycle_from is not None and 1 <= e.trap.cycle_from < len(e.trap.rounds)
    assert f"`{e.trap.goal}` never holds" in e.trap.rounds[-1].text


@pytest.mark.parametrize("path", [p for p in SPECS if "fair" in _expect(p)], ids=lambda p: p.stem)
def test_fairness_candidate_is_realizable_once_added(path: Path, explained: dict[str, Explanation]):
    """The suggested fairness assumption is the expected one and, added to the spec, is
    realizable (re-decided here by a fresh oracle); the spec without it is not."""
    e = explained[path.name]
    assert [f.name for f in e.fairness] == [_expect(path)["fair"]], [f.text for f in e.fairness]
    source = Source.from_file(str(path))
    tree, _ = parse(source)
    statements = candidates(tree)
    oracle = Oracle(source, tree, [], statements)
    assert oracle.verdict(frozenset(range(len(statements)))) == "unrealizable"
    verdict, game = oracle.decide_text(e.fairness[0].statement + "\n")
    assert verdict == "realizable" and game is not None and game.fairness


def test_a_fairness_candidate_is_not_suggested_when_it_does_not_repair():
    """patrol_blocked: the guard leaving the table's cell is what its cycle breaks first, but
    the guard steps back in the round the robot does: not realizable, so not suggested."""
    path = Path(__file__).parent / "specs" / "patrol_blocked.tmp"
    source = Source.from_file(str(path))
    tree, _ = parse(source)
    oracle = Oracle(source, tree, [], candidates(tree))
    verdict, _ = oracle.decide_text("assume leaves: always eventually not (guard in tablezone)\n")
    assert verdict == "unrealizable"


@pytest.mark.parametrize("path", [p for p in SPECS if "initial" in _expect(p) or "goal" in _expect(p)],
                         ids=lambda p: p.stem)
def test_initial_states_restrictable_only_when_some_is_won(path: Path, explained: dict[str, Explanation]):
    e = explained[path.name]
    assert e.initial is not None and e.initial.total is not None
    assert e.initial.restrictable == (_expect(path).get("initial") == "restrictable")
    notes = [d for d in e.core_diagnostics() if "restrict `initially`" in d.message]
    assert len(notes) == (len(e.initial.assumptions) if e.initial.restrictable else 0)


def test_the_trap_names_the_blocking_agent_and_ends_the_play():
    e = explain_source(Source.from_file(str(Path(__file__).parent / "specs" / "strict_distance.tmp")))
    assert e.trap is not None
    guard = next(h for h in e.trap.holdings if h.member == "guard")
    assert "c" in dict(guard.blocks)  # the place the guard makes unsafe
    assert e.trap.ending in ("lasso", "requirement", "stuck")
    assert [r.number for r in e.trap.rounds] == list(range(1, len(e.trap.rounds) + 1))


def test_energy_cause_reports_cost_and_budget():
    e = explain_source(Source.from_file(str(Path(__file__).parent / "specs" / "energy.tmp")), budget=20)
    cause = next(c for c in e.causes if c.kind == "energy")
    assert cause.details["cost"] == 4 and cause.details["budget"] == 3
    assert cause.details["path"] == ["a", "b", "c", "d", "e"]


def _tmpc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tmpdsl", *args], capture_output=True, text=True,
                          timeout=300, check=False)


def test_cli_json_and_exit_status(tmp_path: Path, explained: dict[str, Explanation]):
    spec = str(Path(__file__).parent / "specs" / "strict_distance.tmp")
    run = _tmpc("explain", spec, "--format", "json", "--render", str(tmp_path / "why.png"))
    assert run.returncode == 3, run.stderr
    assert run.stdout == to_json_text(explained["strict_distance.tmp"], spec)  # another process: same bytes
    data = json.loads(run.stdout)
    assert data["schema"] == 2 and data["status"] == "unrealizable"
    assert sorted(m["name"] for m in data["core"]["members"]) == ["clear", "guard"]
    assert all(r["verified"] for r in data["repairs"])
    assert (tmp_path / "why.png").read_bytes().startswith(b"\x89PNG")


def _assert_gr1_json(data: dict[str, Any]) -> None:
    trap = data["trap"]
    assert trap["goal"] == "visit_room" and trap["ending"] == "lasso" and trap["checked"]
    assert trap["play"][trap["cycle_from"] - 1]["state"] == trap["play"][-1]["state"]
    assert [f["statement"] for f in data["fairness"]] == ["assume door_open_on: always eventually door.open"]
    assert data["initial"]["states"] == 1 and not data["initial"]["restrictable"]


def test_json_of_a_gr1_spec(explained: dict[str, Explanation]):
    spec = str(Path(__file__).parent / "specs" / "unfair_door.tmp")
    _assert_gr1_json(to_json(explained["unfair_door.tmp"], spec))


@pytest.mark.slow
def test_cli_json_of_a_gr1_spec(tmp_path: Path):
    spec = str(Path(__file__).parent / "specs" / "unfair_door.tmp")
    run = _tmpc("explain", spec, "--format", "json", "--render", str(tmp_path / "why.gif"))
    assert run.returncode == 3, run.stderr
    data = json.loads(run.stdout)
    _assert_gr1_json(data)
    assert (tmp_path / "why.gif").read_bytes().startswith(b"GIF8")


def test_cli_text_notes_at_core_lines_and_compile_short_form(tmp_path: Path):
    spec = str(Path(__file__).parent / "specs" / "two_guards.tmp")
    run = _tmpc("explain", spec)
    assert run.returncode == 3
    assert "two_guards.tmp:24:1: note[E0510]: part of the unrealizable core: agent `guard`" in run.stderr
    assert "idler" not in run.stderr.split("causes")[0]
    compiled = _tmpc(spec, "-o", str(tmp_path / "c.py"), "--quiet")
    assert compiled.returncode == 3
    assert "tmpc explain " in compiled.stderr and "minimal unrealizable core" in compiled.stderr
    # the short form: the trap in the spec's terms and one numbered losing play, no branch dump
    assert "guard keeps to cells (0, 0) of post and blocks `c` whenever the robot is at `b`" in compiled.stderr
    assert "      1. at `a` the robot does move(b); the agents stay" in compiled.stderr
    assert "still cannot win" not in compiled.stderr and "round 1:" not in compiled.stderr


def test_compile_short_form_of_a_gr1_spec_tells_the_cycle(tmp_path: Path):
    spec = str(Path(__file__).parent / "specs" / "patrol_blocked.tmp")
    compiled = _tmpc(spec, "-o", str(tmp_path / "c.py"), "--quiet")
    assert compiled.returncode == 3
    assert "the environment keeps `visit_table` from holding with the cycle from round 2" in compiled.stderr
    assert "2. at `b` the robot does wait; the agents stay (the cycle starts here)" in compiled.stderr


def test_realizable_spec_has_nothing_to_explain():
    text = (Path(__file__).parent / "specs" / "strict_distance.tmp").read_text().replace(">= 2.5", ">= 1.5")
    e = explain_source(Source(text, "ok.tmp"))
    assert e.status == "realizable" and e.core is None and not e.repairs
    assert text_lines(e, "ok.tmp") == ["ok.tmp: the spec is realizable: nothing to explain"]


def test_language_server_explainer_causes_on_change_core_on_save_and_cancel():
    import threading

    from tmpdsl.explain.lsp import Explainer

    ready = threading.Event()
    explainer = Explainer(lambda uri, version: ready.set())
    spec = Path(__file__).parent / "specs"
    source = Source.from_file(str(spec / "energy.tmp"))
    explainer.submit("file:///e.tmp", 1, source, core=False)
    assert ready.wait(60)
    (cause,) = explainer.diagnostics("file:///e.tmp", 1)
    assert cause.code == "E0509" and "costs 4" in cause.message
    assert explainer.diagnostics("file:///e.tmp", 2) == []  # another version: not shown
    ready.clear()
    explainer.submit("file:///s.tmp", 1, Source.from_file(str(spec / "strict_distance.tmp")), core=True)
    assert ready.wait(120)
    notes = explainer.diagnostics("file:///s.tmp", 1)
    assert sorted(d.message for d in notes) == ["part of the unrealizable core: agent `guard`",
                                                 "part of the unrealizable core: require `clear`"]
    explainer.submit("file:///s.tmp", 2, Source.from_file(str(spec / "two_guards.tmp")), core=True)
    explainer.cancel("file:///s.tmp")  # the next change cancels it: version 2 never lands
    explainer.shutdown()
    assert explainer.diagnostics("file:///s.tmp", 2) == []


def test_a_compile_stopped_by_an_unreachable_goal_prints_the_cause(tmp_path: Path):
    spec = str(Path(__file__).parent / "specs" / "energy.tmp")
    run = _tmpc(spec, "-o", str(tmp_path / "c.py"), "--quiet")
    assert run.returncode == 1
    assert "cause: `battery` is too small even with no agent about" in run.stderr
    assert "costs 4 and the start leaves 3" in run.stderr


@pytest.mark.parametrize("name", [pytest.param("two_routes.tmp", marks=pytest.mark.slow), "patrol_blocked.tmp"])
def test_json_output_is_byte_identical_across_runs(name: str, explained: dict[str, Explanation]):
    """Another process (another hash seed) writes the bytes this one made."""
    spec = str(Path(__file__).parent / "specs" / name)
    run = _tmpc("explain", spec, "--format", "json")
    assert run.returncode == 3
    assert run.stdout == to_json_text(explained[name], spec)


@pytest.mark.slow
def test_kitchen_blocked_core_trap_and_a_checked_repair():
    root = Path(__file__).resolve().parents[2]
    source = Source.from_file(str(root / "specs" / "kitchen_blocked.tmp"))
    e = explain_source(source, budget=120)
    assert e.status == "unrealizable" and e.causes == []
    assert [m.label for m in e.core.members] == ["agent `chef`"] and e.core.minimal
    assert {h.member for h in e.trap.holdings} == {"chef[0]", "chef[1]"}
    assert e.repairs
    tree, _ = parse(source)
    statements = candidates(tree)
    oracle = Oracle(source, tree, [], statements)
    for r in e.repairs:
        assert oracle.verdict(frozenset(range(len(statements))), {span_key(r.knob.span): r.value}) == "realizable"


@pytest.mark.slow
def test_kitchen_unfair_fairness_candidate_is_the_fair_kitchens_assumption():
    """specs/kitchen_unfair.tmp (chefs free in FoodPrep, no fairness) at N = 10: the core is
    the chefs, some initial states are won (the chefs start far from every pass), and the
    fairness candidate read off the environment's cycle is kitchen_fair's `chef in corner`,
    realizable once added (re-decided by a fresh oracle)."""
    root = Path(__file__).resolve().parents[2]
    source = Source.from_file(str(root / "specs" / "kitchen_unfair.tmp"))
    e = explain_source(source, budget=300)
    assert e.status == "unrealizable"
    assert [m.label for m in e.core.members] == ["agent `chef`"]
    assert e.initial is not None and e.initial.restrictable
    assert [f.expression for f in e.fairness] == ["chef in corner"]
    tree, _ = parse(source)
    oracle = Oracle(source, tree, [], candidates(tree))
    verdict, game = oracle.decide_text(e.fairness[0].statement + "\n")
    assert verdict == "realizable" and [a.name for a in game.fairness] == ["chef_visit_corner"]


@pytest.mark.slow
def test_free_chef_patrol_lasso_at_kitchen_scale():
    """specs/patrol.tmp without `at_pass` (chefs free in FoodPrep) at N = 10: unrealizable; the
    trap is the environment's lasso, replayed on the reference rules, missing a patrol goal."""
    root = Path(__file__).resolve().parents[2]
    text = "\n".join(line for line in (root / "specs" / "patrol.tmp").read_text().splitlines()
                     if not line.startswith("assume at_pass"))
    e = explain_source(Source(text + "\n", "patrol_free.tmp"), budget=300, parts=("causes", "trap"))
    assert e.status == "unrealizable" and e.trap is not None and e.trap.checked
    assert e.trap.ending == "lasso" and e.trap.goal in ("fetch", "deliver")


def test_language_server_explainer_on_a_gr1_spec():
    """The editor's core on save for a GR(1) spec: the same notes as `tmpc explain`."""
    import threading

    from tmpdsl.explain.lsp import Explainer

    ready = threading.Event()
    explainer = Explainer(lambda uri, version: ready.set())
    source = Source.from_file(str(Path(__file__).parent / "specs" / "unfair_door.tmp"))
    explainer.submit("file:///d.tmp", 1, source, core=True)
    assert ready.wait(120)
    notes = explainer.diagnostics("file:///d.tmp", 1)
    explainer.shutdown()
    assert sorted(d.message for d in notes) == ["part of the unrealizable core: agent `door`",
                                                 "part of the unrealizable core: goal `visit_room`"]
