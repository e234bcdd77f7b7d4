"""The canonical printer: exact round trips, idempotence, minimal parentheses, comments."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tmpdsl.source import Source
from tmpdsl.syntax import ast
from tmpdsl.syntax.parse import parse
from tmpdsl.syntax.printer import format_expr, format_regex, format_spec

HERE = Path(__file__).resolve().parent
# Every spec that must parse: the repository's specs and the checker's broken-but-parsable ones.
SPECS = sorted((HERE.parent / "specs").glob("**/*.tmp")) + sorted(
    (HERE.parent / "check" / "semantic_errors").glob("*.tmp"))

EVERY_CONSTRUCT = """\
# Every construct of LANGUAGE.md, plus the extensions.
param N = 20  # overridable
param emin = 1e-2
param k = 2 * N + 1
type Mode = {idle, busy}

workspace {
  bounds (0, 0) .. (10, 6)
  region foodprep = rect (3, 1) .. (7, 5) cells N x N
  region dishwasher = rect (8.5, 0) .. (10, 1)
  obstacle counter = box (4, 5.5) .. (8, 6)
  obstacle shelf = box (0, 4) .. (1, 6) height 1.5
}

robot pr2 {
  body disc 0.35
  roadmap prm 80 seed 1 connect 8
  place dock = (0.5, 0.5)
  place sink = (9.2, 1.4) facing -90
  link dock -- sink
  start dock
  var holding: bool = false
  var energy: 0..100 = 100
  var mode: Mode = idle
  var level: {low, high}
  action move(to: place) { pre adjacent(to); eff at := to; energy -= length(to) }
  action pick { pre at == sink and not holding; eff holding := true }
  action set(m: Mode, n: 0..3) { eff mode := m; energy += n * 2 }
  action wait { }
}

agent chef[2] {
  body disc 0.3
  moves in foodprep step 1
  start in foodprep
}

agent door {
  body urdf "robots/door \\"v2\\".urdf"
  var open: bool = true
  start at (1, 2)
  action toggle { eff open := not open }
  action stay { }
}

outline fetch = move*, pick(sink) | (a(?x), b)+?
outline other = (a | b), c, d(1, ?y)*
goal served: eventually holding
goal patrol: always eventually at == dock or pr2 in dishwasher
require clear: always distance(pr2, chef) >= 1.0
require power: always energy > emin implies not (a or b) and -(2) < -x
assume apart: initially distance(pr2, chef[0]) >= 2.0 and chef[0].col != chef[1].row
assume calm: always door.open == true
"""


def parsed(text: str) -> ast.Spec:
    spec, diags = parse(Source(text, "t.tmp"))
    assert diags == [], [d.message for d in diags]
    assert spec is not None
    return spec


def assert_round_trip(text: str) -> str:
    spec = parsed(text)
    out = format_spec(spec)
    again = parsed(out)
    assert again == spec
    assert format_spec(again) == out
    return out


def test_every_construct_is_already_canonical() -> None:
    assert assert_round_trip(EVERY_CONSTRUCT) == EVERY_CONSTRUCT


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_repository_specs_round_trip(path: Path) -> None:
    assert_round_trip(path.read_text(encoding="utf-8"))


def test_messy_input_becomes_canonical() -> None:
    messy = (
        "param   N=20;param M = ( N+1 )\n\n\n\n"
        "robot r\n{ body disc 0.3 ; start   d\n"
        "  action a(x:place,k:0..N) {pre adjacent(x)\n eff at:=x\n energy-=1 }\n}\n"
        "goal g:eventually ((a and b) or c)\n"
    )
    assert assert_round_trip(messy) == (
        "param N = 20\n"
        "param M = N + 1\n"
        "\n"
        "robot r {\n"
        "  body disc 0.3\n"
        "  start d\n"
        "  action a(x: place, k: 0..N) { pre adjacent(x); eff at := x; energy -= 1 }\n"
        "}\n"
        "\n"
        "goal g: eventually (a and b) or c\n"  # the parentheses aid reading: kept
    )


def test_long_actions_get_one_clause_per_line() -> None:
    text = (
        "robot r {\n"
        "  action go(to: place) { pre adjacent(to) and energy > length(to) + reserve_margin_m;"
        " eff at := to; energy -= length(to); trips += 1 }\n"
        "}\n"
    )
    assert assert_round_trip(text) == (
        "robot r {\n"
        "  action go(to: place) {\n"
        "    pre adjacent(to) and energy > length(to) + reserve_margin_m\n"
        "    eff at := to\n"
        "        energy -= length(to)\n"
        "        trips += 1\n"
        "  }\n"
        "}\n"
    )


def test_comments_are_kept_in_place() -> None:
    text = (
        "# header\n"
        "\n"
        "param a = 1  # trailing\n"
        "# before the robot\n"
        "robot r {  # on the header\n"
        "  body disc 1\n"
        "\n"
        "  # before an action\n"
        "  action a {\n"
        "    pre x  # why\n"
        "    # between clauses\n"
        "    eff y := 1\n"
        "  }\n"
        "  # last in the block\n"
        "}  # after the block\n"
        "# at the end\n"
    )
    out = assert_round_trip(text)
    assert out == text.replace("param a = 1  # trailing\n", "param a = 1  # trailing\n\n")


def test_comment_positions_survive_a_messy_layout() -> None:
    text = "param a = 1 # one\n   # two\nparam b = 2;param c = 3 # three\n"
    out = assert_round_trip(text)
    assert out == "param a = 1  # one\n# two\nparam b = 2\nparam c = 3  # three\n"


def test_every_comment_survives_formatting() -> None:
    for path in SPECS:
        text = path.read_text(encoding="utf-8")
        spec = parsed(text)
        out = format_spec(spec)
        assert [c.text for c in parsed(out).comments] == [c.text for c in spec.comments], path


# ---------------------------------------------------------------- hand-built trees

N = ast.Name


def B(op: str, left: ast.Expr, right: ast.Expr) -> ast.Binary:
    return ast.Binary(op, left, right)  # type: ignore[arg-type]


@pytest.mark.parametrize("tree, text", [
    (B("*", B("+", N("a"), N("b")), N("c")), "(a + b) * c"),
    (B("-", N("a"), B("-", N("b"), N("c"))), "a - (b - c)"),
    (B("-", B("-", N("a"), N("b")), N("c")), "a - b - c"),
    (B("implies", B("implies", N("a"), N("b")), N("c")), "(a implies b) implies c"),
    (B("implies", N("a"), B("implies", N("b"), N("c"))), "a implies b implies c"),
    (B("==", B("<", N("a"), N("b")), N("c")), "(a < b) == c"),
    (ast.Unary("not", B("and", N("a"), N("b"))), "not (a and b)"),
    (ast.Unary("-", ast.Number(2, "2")), "-(2)"),
    (ast.Unary("-", ast.Number(-2, "-2")), "-(-2)"),
    (ast.Unary("-", ast.Unary("-", N("x"))), "-(-x)"),
    (B("-", N("x"), ast.Number(-2, "-2")), "x - -2"),
    (ast.Attr(ast.Index(N("chef"), ast.Number(0)), "col"), "chef[0].col"),
    (ast.InRegion(B("+", N("a"), N("b")), N("r")), "a + b in r"),
    (ast.InRegion(B("and", N("a"), N("b")), N("r")), "(a and b) in r"),
    (ast.Number(0.5), "0.5"),
    (ast.Number(3, "3.0"), "3.0"),
])
def test_minimal_parentheses(tree: ast.Expr, text: str) -> None:
    assert format_expr(tree) == text
    spec = parsed(f"param p = {text}")
    assert spec.decls[0] == ast.ParamDecl(N("p"), tree)


names = st.sampled_from(["a", "b", "x", "chef", "at"]).map(ast.Name)
numbers = st.one_of(
    st.integers(-1000, 1000).map(ast.Number),
    st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False).map(ast.Number),
)
leaves = st.one_of(names, numbers, st.booleans().map(ast.Bool))


def _compound(children: st.SearchStrategy[ast.Expr]) -> st.SearchStrategy[ast.Expr]:
    ops = st.sampled_from(["and", "or", "implies", "==", "!=", "<", "<=", ">", ">=",
                           "+", "-", "*", "/"])
    return st.one_of(
        st.builds(ast.Binary, ops, children, children),
        st.builds(ast.Unary, st.sampled_from(["not", "-"]), children),
        st.builds(ast.InRegion, children, st.sampled_from(["r", "dock"]).map(ast.Name)),
        st.builds(ast.Attr, children, st.sampled_from(["col", "row", "open"])),
        st.builds(ast.Index, st.sampled_from(["chef", "x"]).map(ast.Name), children),
        st.builds(ast.Call, st.sampled_from(["distance", "adjacent"]),
                  st.lists(children, max_size=3).map(tuple)),
    )


expressions = st.recursive(leaves, _compound, max_leaves=12)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(expressions)
def test_any_expression_prints_back_to_itself(tree: ast.Expr) -> None:
    text = format_expr(tree)
    spec = parsed(f"param p = {text}")
    assert spec.decls[0] == ast.ParamDecl(N("p"), tree), text


regex_leaves = st.builds(
    ast.OAction,
    st.sampled_from(["move", "pick", "a"]).map(ast.Name),
    st.one_of(st.none(), st.lists(st.one_of(names, st.sampled_from(["x", "y"]).map(ast.Unknown)),
                                  max_size=2).map(tuple)),
)


def _regex_compound(children: st.SearchStrategy[ast.Regex]) -> st.SearchStrategy[ast.Regex]:
    many = st.lists(children, min_size=2, max_size=3).map(tuple)
    return st.one_of(
        st.builds(ast.OSeq, many),
        st.builds(ast.OAlt, many),
        st.builds(ast.ORepeat, children, st.sampled_from(["*", "+", "?"])),
    )


regexes = st.recursive(regex_leaves, _regex_compound, max_leaves=8)


@settings(max_examples=200, deadline=None)
@given(regexes)
def test_any_outline_prints_back_to_itself(tree: ast.Regex) -> None:
    text = format_regex(tree)
    spec = parsed(f"outline o = {text}\ngoal g: eventually x")
    assert spec.decls[0] == ast.OutlineDecl(N("o"), tree), text


def test_hand_built_spec_without_positions() -> None:
    spec = ast.Spec((
        ast.ParamDecl(N("N"), ast.Number(4)),
        ast.RobotDecl(N("r"), (ast.StartPlace(N("p")),)),
        ast.GoalDecl(N("g"), "eventually", N("x")),
        ast.AgentDecl(N("door"), None, ()),
    ))
    out = format_spec(spec)
    assert out == ("param N = 4\n\nrobot r {\n  start p\n}\n\ngoal g: eventually x\n\n"
                   "agent door { }\n")
    assert parsed(out) == spec


def _sprinkle_comments(text: str, rng: random.Random) -> str:
    out, k = [], 0
    for line in text.split("\n"):
        r = rng.random()
        if r < 0.15:
            out.append(" " * rng.randint(0, 4) + f"# own {k}")
            k += 1
        if r > 0.8 and "#" not in line and line.strip():
            line += f"  # trailing {k}"
            k += 1
        out.append(line)
    return "\n".join(out)


def test_comments_anywhere_survive_in_order_and_formatting_is_idempotent() -> None:
    rng = random.Random(1)
    texts = [EVERY_CONSTRUCT] + [p.read_text(encoding="utf-8") for p in SPECS]
    for _ in range(120):
        spec = parsed(_sprinkle_comments(rng.choice(texts), rng))  # comments never break a spec
        out = format_spec(spec)
        again = parsed(out)
        assert again == spec
        assert [c.text for c in again.comments] == [c.text for c in spec.comments]
        assert format_spec(again) == out


def test_parentheses_that_aid_reading_are_kept() -> None:
    """`tmpc fmt` keeps the parentheses a user wrote around mixed and/or (and mixed
    arithmetic), drops the ones that say nothing, and adds none (issue #11)."""
    text = ("goal g: eventually (a and b) or c\n"
            "require r: always (a or b) and c\n"
            "require s: always ((a)) and (a and b) and x + (y * 2) > 1\n"
            "require t: always a and b or c implies (d or e)\n"
            "require u: always not (x in r) and not (a == b) and not (a)\n")
    assert assert_round_trip(text) == (
        "goal g: eventually (a and b) or c\n"
        "require r: always (a or b) and c\n"
        "require s: always a and (a and b) and x + (y * 2) > 1\n"
        "require t: always a and b or c implies (d or e)\n"
        "require u: always not (x in r) and not (a == b) and not a\n")


ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("path", sorted([*(ROOT / "specs").glob("*.tmp"),
                                         *(ROOT / "examples").glob("*.tmp")]),
                         ids=lambda p: p.name)
def test_specs_and_examples_are_fmt_clean(path: Path) -> None:
    """Every spec users read is in `tmpc fmt`'s canonical form (`tmpc fmt --check`)."""
    text = path.read_text(encoding="utf-8")
    assert format_spec(parsed(text)) == text, f"run: tmpc fmt --write {path.relative_to(ROOT)}"
