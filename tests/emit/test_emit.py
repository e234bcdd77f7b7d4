"""The code generator: literal/identifier/comment filters, the view model, and emitted
controllers that decide exactly like their policy and track the robot like the semantics.

Policies come from the reference solver (`semantics.solve_explicit`, an explicit Table) and
from hand-built trees exercising every node and test kind, so these tests do not depend on
which engine made a policy.
"""

from __future__ import annotations

import ast
import itertools
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support.controllers import (
    assert_matches_policy,
    corridor,
    explicit_policy,
    hand_tree,
    write_controller,
)
from tests.support.random_games import random_spec
from tmpdsl import emit
from tmpdsl.emit import filters, tables
from tmpdsl.emit import policy as emit_policy
from tmpdsl.game import semantics
from tmpdsl.game.lower import lower
from tmpdsl.synth import policy as P

ROOT = Path(__file__).resolve().parents[2]



# ---------------------------------------------------------------- filters


literals = st.recursive(
    st.none() | st.booleans() | st.integers(-10**12, 10**12)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=30),
    lambda inner: st.lists(inner, max_size=5).map(tuple) | st.lists(inner, max_size=5)
    | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=25,
)


@settings(max_examples=300, deadline=None)
@given(literals, st.integers(0, 40))
def test_literal_round_trips(value: object, lead: int) -> None:
    text = filters.py_literal(value, 0, lead)
    assert ast.literal_eval(text) == value
    assert text.isascii()


def test_literal_strings_as_ruff_writes_them() -> None:
    assert filters.py_literal("a") == '"a"'
    assert filters.py_literal('say "hi"') == "'say \"hi\"'"
    assert filters.py_literal("it's") == '"it\'s"'
    assert filters.py_literal("\x1b\n\u202e\U0001f600") == '"\\x1b\\n\\u202e\\U0001f600"'
    assert filters.py_literal(1e16) == "1e16"
    assert filters.py_literal(float("inf")) == 'float("inf")'
    assert filters.py_literal((1,)) == "(1,)"
    assert filters.py_literal({"a": 1}, explode=True) == '{\n    "a": 1,\n}'
    long = tuple(float(i) + 0.5 for i in range(30))
    exploded = filters.py_literal(long, 0, 10)
    assert exploded.startswith("(\n    0.5,\n") and exploded.endswith(",\n)")


def test_literals_are_stable_under_ruff_format(tmp_path: Path) -> None:
    ruff = pytest.importorskip("ruff")  # noqa: F841 - only the executable is used
    values = [
        ("k" * 70, (1.25, 2.5, -3.75, 4.0, 5.5)),
        {"a": [(0.1, 0.2, 0.3)] * 6, "b": "x" * 100},
        tuple(range(40)),
        ('q"uote', "it's", "\t", "é"),
    ]
    lines = [f"X{i} = {filters.py_literal(v, 0, 5, 0, explode=True)}" for i, v in enumerate(values)]
    path = tmp_path / "lits.py"
    path.write_text("\n".join(lines) + "\n")
    done = subprocess.run([sys.executable, "-m", "ruff", "format", "--isolated", "--check",
                           str(path)], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr


def test_identifier_filter_refuses_unsafe_names() -> None:
    assert filters.py_identifier("I_AT") == "I_AT"
    for bad in ("import os", "a-b", "1x", "class", "match", "x\n", ""):
        with pytest.raises(ValueError):
            filters.py_identifier(bad)


def test_mangle_makes_distinct_safe_identifiers() -> None:
    names = ["chef[0].col", "chef_0.col", "chef[0]_col", "door.open", "", "é", "x" * 80,
             "__import__('os')", "class"]
    out = filters.mangle(names, "I_")
    assert len(set(out)) == len(out)
    for ident in out:
        assert filters.py_identifier(ident) == ident
        assert len(ident) <= 26


def test_comment_filter_cannot_break_out_of_a_comment() -> None:
    text = filters.py_comment("a\nb\r# noqa\u2028\u202e\x0c")
    assert "\n" not in text and "\r" not in text and "#" not in text
    assert text.isascii() and text.isprintable()


# ---------------------------------------------------------------- controllers


def test_table_policy_controller_matches_policy_and_semantics(tmp_path: Path) -> None:
    game, graph, spec = corridor(energy=6)
    policy = explicit_policy(game)
    for size in (0, 10_000):  # encoded tables, readable code
        module = write_controller(tmp_path, emit.emit(game, policy, graph, spec,  # type: ignore[arg-type]
                                                      readable_size=size), f"c{size}")
        assert assert_matches_policy(game, policy, module) > 20




def test_every_tree_node_and_test_kind_matches_the_policy(tmp_path: Path) -> None:
    game, graph, spec = corridor(energy=6)
    decide, region = hand_tree(game)
    policy = P.Policy(decide, region, "cegis", 10)
    for size in (0, 10_000):
        text = emit.emit(game, policy, graph, spec, readable_size=size)  # type: ignore[arg-type]
        assert ("_DECIDE_TREE = _Tree(" in text) == (size == 0)
        module = write_controller(tmp_path, text, f"h{size}")
        assert_matches_policy(game, policy, module)


def test_readable_policy_is_nested_code_with_spec_comments(tmp_path: Path) -> None:
    game, graph, spec = corridor(energy=6)
    decide, region = hand_tree(game)
    text = emit.emit(game, P.Policy(decide, region, "cegis", 10), graph, spec)  # type: ignore[arg-type]
    body = text[text.index("def _decide"):text.index("def _goal")]
    assert "match s[I_AT]:  # switch on at" in body
    assert "case 0:  # case dock" in body
    assert "(s[I_CHEF_COL], s[I_CHEF_ROW]) in _DECIDE_CELLS_0" in body
    assert "# play move(mid)" in body
    assert "if s[I_HOLDING] == 1:  # test holding == true" in body


def test_random_games_controllers_match_their_policies(tmp_path: Path) -> None:
    checked = 0
    for seed in range(12):
        spec, graph = random_spec(seed, max_states=600)
        game = lower(spec, graph)
        policy = explicit_policy(game)
        if not any(policy.in_region(s) for s in semantics.initial_states(game)):
            continue
        for size in (0, 10_000):
            module = write_controller(tmp_path, emit.emit(game, policy, graph, spec,
                                                          readable_size=size), f"r{seed}_{size}")
            checked += assert_matches_policy(game, policy, module)
    assert checked > 100


def test_module_surface(tmp_path: Path) -> None:
    game, graph, spec = corridor(energy=6)
    module = write_controller(tmp_path, emit.emit(game, explicit_policy(game), graph, spec))  # type: ignore[arg-type]
    assert module.SPEC_NAME == "corridor"
    assert module.SPEC_SHA256 == "0" * 64
    assert module.GENERATOR.startswith("tmpc ")
    assert module.PLACES == {"dock": (0.5, 0.5, 0.0), "mid": (2.5, 0.5, 0.0), "sink": (4.5, 0.5, 0.0)}
    assert module.EDGES[("dock", "mid")] == ((0.5, 0.5, 0.0), (2.5, 0.5, 0.0))
    assert module.EDGES[("mid", "dock")] == ((2.5, 0.5, 0.0), (0.5, 0.5, 0.0))
    ctl = module.Controller()
    assert ctl.state == {"at": "dock", "holding": False, "energy": 6}
    action = ctl.step({"chef": (2, 0)})
    assert action.name == "move" and action.args == {"to": "mid"}
    assert action.path == module.EDGES[("dock", "mid")]
    assert ctl.state == {"at": "mid", "holding": False, "energy": 4}
    with pytest.raises(module.AssumptionViolated) as violated:  # agents stay in their region
        ctl.step({"chef": (9, 9)})
    assert violated.value.assumption == "chef"
    with pytest.raises(module.InvalidState):  # the pure policy: not a state of the game
        module.Controller.decide({"at": "mid", "holding": False, "energy": 4, "chef": (9, 9)})
    with pytest.raises(module.InvalidState):
        ctl.step({"chef": (0, 0), "at": "sink"})  # robot names are not observations
    with pytest.raises(module.InvalidState):
        ctl.step({"cook": (0, 0)})
    with pytest.raises(module.InvalidState):
        module.Controller({"energy": True})
    starved = module.Controller({"energy": 1})  # too little energy to ever reach the sink
    with pytest.raises(module.OutsideWinningRegion) as info:
        starved.step({"chef": (0, 0)})
    assert info.value.state == {"at": "dock", "holding": False, "energy": 1, "chef": (0, 0)}
    header = Path(module.__file__).read_text().splitlines()[:20]
    assert any(line.startswith("# Goal: served: eventually holding") for line in header)
    assert any("# Requirement: clear: always distance(r, chef) >= 1.0" in line for line in header)
    assert any("# Agent: chef moves in prep step 1" in line for line in header)
    assert any("# Proof: exact engine" in line for line in header)


def test_goal_state_returns_none(tmp_path: Path) -> None:
    game, graph, spec = corridor()
    module = write_controller(tmp_path, emit.emit(game, explicit_policy(game), graph, spec))  # type: ignore[arg-type]
    ctl = module.Controller({"at": "sink", "holding": True})
    assert ctl.step({"chef": (0, 0)}) is None
    assert ctl.state["holding"] is True


def test_emission_is_byte_identical_across_processes(tmp_path: Path) -> None:
    script = (
        f"import sys; sys.path.insert(0, {str(ROOT)!r})\n"
        "from tests.support.controllers import corridor, explicit_policy\n"
        "from tmpdsl import emit\n"
        "game, graph, spec = corridor(energy=6)\n"
        "sys.stdout.write(emit.emit(game, explicit_policy(game), graph, spec))\n"
    )
    outs = set()
    for seed in ("0", "1", "12345"):
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False,
                              env={"PYTHONHASHSEED": seed, "PATH": "/usr/bin:/bin"}, cwd=ROOT)
        assert done.returncode == 0, done.stderr
        outs.add(done.stdout)
    assert len(outs) == 1


def test_large_tables_are_encoded_compactly() -> None:
    game, graph, spec = corridor(cols=6, rows=5, energy=30)
    policy = explicit_policy(game)
    text = emit.emit(game, policy, graph, spec)  # type: ignore[arg-type]
    entries = len(policy.decide.entries) + len(policy.region.entries)  # type: ignore[union-attr]
    assert entries > 2000
    small_game, _, small_spec = corridor(energy=6)
    small = emit.emit(small_game, explicit_policy(small_game), graph, small_spec)  # type: ignore[arg-type]
    # Runs of keys, not one line per entry.
    assert len(text.splitlines()) - len(small.splitlines()) < entries / 20


def test_encode_runs_merges_consecutive_keys() -> None:
    entries = [((0, 0), 5), ((0, 1), 5), ((0, 2), 7), ((2, 1), 5)]
    assert tables.encode_runs(entries, (3, 3)) == "0 2 5 0 1 7 4 1 5"


def test_chunks_never_rejoin_on_one_line() -> None:
    for n in range(0, 300, 7):
        pieces = tables.chunk("9" * n)
        assert "".join(pieces) == "9" * n
        if len(pieces) > 1:  # even inside parentheses the joined string would not fit
            assert 4 + n + 2 > filters.WIDTH


@pytest.mark.parametrize("tree", [
    P.Leaf(1),
    P.Branch(P.Eq(0, 1), P.Leaf(2), P.Leaf(2)),
    P.Switch((0,), (((0,), P.Leaf(1)), ((1,), P.Leaf(4))), P.Leaf(4)),
])
def test_simplify_keeps_the_function(tree: P.Tree) -> None:
    simple = emit_policy.simplify(tree)
    for s in itertools.product(range(3), range(2), range(2)):
        assert P.evaluate(simple, s) == P.evaluate(tree, s)
    assert P.tree_size(simple) <= P.tree_size(tree)


def test_engine_learned_trees_match_their_policies(tmp_path: Path) -> None:
    """Trees as the exact engine learns them (InCells zones, Le thresholds, switches)."""
    from tmpdsl.synth import exact

    kinds: set[str] = set()
    for seed in range(40, 70):
        spec, graph = random_spec(seed, max_states=800)
        game = lower(spec, graph)
        result = exact.solve(game)
        if result.policy is None:
            continue
        text = repr(result.policy.decide) + repr(result.policy.region)
        kinds.update(k for k in ("InCells", "Le(", "Switch", "Table") if k in text)
        for size in (0, 10_000):
            module = write_controller(tmp_path, emit.emit(game, result.policy, graph, spec,
                                                          readable_size=size), f"x{seed}_{size}")
            assert_matches_policy(game, result.policy, module)
    assert "Switch" in kinds and len(kinds) >= 2  # (every kind: test_every_tree_node_...)


def test_encoded_trees_decode_nodes_on_demand(tmp_path: Path) -> None:
    """A 44 MB kitchen N = 40 controller took 80+ s to import when every node was decoded
    at load; a decision decodes only the nodes on its path."""
    game, graph, spec = corridor(energy=6)
    decide, region = hand_tree(game)
    text = emit.emit(game, P.Policy(decide, region, "cegis", 10), graph, spec, readable_size=0)  # type: ignore[arg-type]
    module = write_controller(tmp_path, text, "lazy")
    assert module._DECIDE_TREE.nodes == {}
    total = len(module._DECIDE_TREE.parts)
    state = {"at": "dock", "holding": False, "energy": 6, "chef": (0, 0)}
    try:
        module.Controller.decide(state)
    except module.OutsideWinningRegion:
        pass
    assert 0 < len(module._REGION_TREE.nodes) + len(module._DECIDE_TREE.nodes)
    assert len(module._DECIDE_TREE.nodes) < total


def test_rounding_down_matches_the_reference_semantics(tmp_path: Path) -> None:
    """The controller's `_floor` is the semantics' `Floor`, infinities included (a move whose
    cost is infinite lands outside every domain; it must not crash the controller)."""
    import math

    from tmpdsl import model

    game, graph, spec = corridor(energy=6)
    module = write_controller(tmp_path, emit.emit(game, explicit_policy(game), graph, spec),  # type: ignore[arg-type]
                              "rounding")
    state = next(iter(semantics.initial_states(game)))
    for x in (2.5, 2.9999999999, 3.0, -0.5, -1e-12, 7.0 - 1e-10, math.inf, -math.inf):
        want = semantics.eval_expr(game, model.Floor(model.Const(x, model.REAL)), state)
        assert module._floor(x) == want, x


def test_templates_count_no_columns() -> None:
    """Layout is measured in Python (`py_assignment` measures from the text before a
    literal); the templates hold no column arithmetic or line-width constants (issue #10)."""
    import re

    for template in sorted((ROOT / "codegen").glob("*.j2")):
        text = template.read_text(encoding="utf-8")
        assert not re.search(r"lit\(\s*\d", text), template.name
        assert not re.search(r"\b(88|100)\b", text), template.name
        assert not re.search(r"\|\s*length\)\s*[+<>]", text), template.name
