"""The parser: grammar health, the AST of every construct, spans, layout, syntax errors.

Golden syntax errors live in tests/syntax_errors/ (NAME.tmp + NAME.err, the exact
`render_pretty` output); regenerate with `UPDATE_GOLDENS=1 pytest tests/test_syntax.py`.
"""

from __future__ import annotations

import dataclasses
import os
import random
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmpdsl import errors
from tmpdsl.source import NO_SPAN, Source, Span, render_pretty
from tmpdsl.syntax import ast
from tmpdsl.syntax.parse import CONTINUES_AFTER, _cache_file, build_parser, parse
from tmpdsl.syntax.printer import format_spec

HERE = Path(__file__).resolve().parent
ERROR_DIR = HERE / "syntax_errors"
# Every spec that must parse: the repository's specs and the checker's broken-but-parsable ones.
SPECS = sorted((HERE.parent / "specs").glob("**/*.tmp")) + sorted(
    (HERE.parent / "check" / "semantic_errors").glob("*.tmp"))


def tree(text: str) -> ast.Spec:
    spec, diags = parse(Source(text, "t.tmp"))
    assert diags == [], [d.message for d in diags]
    assert spec is not None
    return spec


def errors_of(text: str) -> list[str]:
    spec, diags = parse(Source(text, "t.tmp"))
    assert spec is None and diags
    return [d.message for d in diags]


def expr(text: str) -> ast.Expr:
    decl = tree(f"param p = {text}").decls[0]
    assert isinstance(decl, ast.ParamDecl)
    return decl.value


def robot_items(body: str) -> tuple[ast.RobotItem, ...]:
    decl = tree(f"robot r {{\n{body}\n}}").decls[0]
    assert isinstance(decl, ast.RobotDecl)
    return decl.items


N = ast.Name


def num(v: float) -> ast.Number:
    return ast.Number(v)


def B(op: str, left: ast.Expr, right: ast.Expr) -> ast.Binary:
    return ast.Binary(op, left, right)  # type: ignore[arg-type]


# ---------------------------------------------------------------- the grammar itself


def test_grammar_has_no_conflicts_under_strict_mode() -> None:
    build_parser(strict=True)


def test_every_terminal_is_named() -> None:
    names = [t.name for t in build_parser(cache=False).terminals]
    assert not [n for n in names if n.startswith("__")]


def test_grammar_cache_stays_out_of_the_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                ) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = _cache_file("grammar text")
    assert isinstance(path, str) and Path(path).parent == tmp_path / "tmpc"
    if os.geteuid() != 0:  # root can write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        monkeypatch.setenv("XDG_CACHE_HOME", str(locked))
        assert _cache_file("grammar text") is False


# ---------------------------------------------------------------- declarations


def test_params_and_types() -> None:
    spec = tree("param N = 20\nparam emin = 0.25\ntype Mode = {idle, busy}\n")
    assert spec.decls == (
        ast.ParamDecl(N("N"), num(20)),
        ast.ParamDecl(N("emin"), num(0.25)),
        ast.TypeDecl(N("Mode"), ast.EnumType((N("idle"), N("busy")))),
    )


def test_workspace_items_in_source_order() -> None:
    spec = tree(
        "workspace {\n"
        "  bounds (0, 0) .. (10, 6)\n"
        "  region foodprep   = rect (3, 1) .. (7, 5) cells N x N\n"
        "  obstacle counter  = box (4, 5.5) .. (8, 6)\n"
        "  region dishwasher = rect (8.5, 0) .. (10, 1)\n"
        "  obstacle shelf = box (0, 0) .. (1, 1) height 2\n"
        "}\n"
    )

    def rect(a: float, b: float, c: float, d: float) -> ast.Rect:
        return ast.Rect(ast.Point(num(a), num(b)), ast.Point(num(c), num(d)))

    assert spec.decls == (ast.Workspace((
        ast.Bounds(rect(0, 0, 10, 6)),
        ast.RegionDecl(N("foodprep"), rect(3, 1, 7, 5), (N("N"), N("N"))),
        ast.ObstacleDecl(N("counter"), rect(4, 5.5, 8, 6), None),
        ast.RegionDecl(N("dishwasher"), rect(8.5, 0, 10, 1), None),
        ast.ObstacleDecl(N("shelf"), rect(0, 0, 1, 1), num(2)),
    )),)


def test_cells_accepts_glued_counts() -> None:
    ws = tree("workspace { region r = rect (0, 0) .. (1, 1) cells 4x6 }").decls[0]
    assert isinstance(ws, ast.Workspace)
    region = ws.items[0]
    assert isinstance(region, ast.RegionDecl) and region.cells == (num(4), num(6))


def test_robot_members() -> None:
    items = robot_items(
        "body disc 0.35\n"
        "roadmap prm 80 seed 1 connect 8\n"
        "place dock = (0.5, 0.5)\n"
        "place sink = (9.2, 1.4) facing -90\n"
        "link dock -- sink\n"
        "start dock\n"
        "var holding: bool = false\n"
        "var energy: 0..100 = 100\n"
        "var mode: {idle, busy}\n"
        "var m2: Mode = idle\n"
    )
    assert items == (
        ast.BodyDisc(num(0.35)),
        ast.RoadmapPrm(num(80), num(1), num(8)),
        ast.PlaceDecl(N("dock"), ast.Point(num(0.5), num(0.5)), None),
        ast.PlaceDecl(N("sink"), ast.Point(num(9.2), num(1.4)), num(-90)),
        ast.LinkDecl(N("dock"), N("sink")),
        ast.StartPlace(N("dock")),
        ast.VarDecl(N("holding"), ast.BoolType(), ast.Bool(False)),
        ast.VarDecl(N("energy"), ast.RangeType(num(0), num(100)), num(100)),
        ast.VarDecl(N("mode"), ast.EnumType((N("idle"), N("busy"))), None),
        ast.VarDecl(N("m2"), ast.NamedType(N("Mode")), N("idle")),
    )


@pytest.mark.parametrize("text, expected", [
    ("roadmap prm K seed S", ast.RoadmapPrm(N("K"), N("S"), None)),
    ("roadmap grid 0.5", ast.RoadmapGrid(num(0.5), None)),
    ("roadmap grid 0.5 connect 4", ast.RoadmapGrid(num(0.5), num(4))),
    ("roadmap none", ast.RoadmapNone()),
    ('body urdf "robots/pr2.urdf"', ast.BodyUrdf("robots/pr2.urdf")),
    ('body urdf "a \\"q\\".urdf"', ast.BodyUrdf('a "q".urdf')),
])
def test_robot_member_variants(text: str, expected: ast.RobotItem) -> None:
    assert robot_items(text) == (expected,)


def test_action_effects_collect_every_assignment_after_eff() -> None:
    (move,) = robot_items(
        "action move(to: place) { pre adjacent(to); eff at := to; energy -= length(to) }"
    )
    assert move == ast.ActionDecl(
        N("move"),
        (ast.ActionParam(N("to"), ast.NamedType(N("place"))),),
        (
            ast.Pre(ast.Call("adjacent", (N("to"),))),
            ast.Eff((
                ast.Assign(N("at"), ":=", N("to")),
                ast.Assign(N("energy"), "-=", ast.Call("length", (N("to"),))),
            )),
        ),
    )


def test_action_bodies_across_lines_and_clauses() -> None:
    (act,) = robot_items(
        "action set(m: Mode, k: 0..3) {\n"
        "  eff mode := m\n"
        "      count += k\n"
        "  pre k > 0\n"
        "  eff door.open := not door.open\n"
        "}"
    )
    assert isinstance(act, ast.ActionDecl)
    assert act.params == (
        ast.ActionParam(N("m"), ast.NamedType(N("Mode"))),
        ast.ActionParam(N("k"), ast.RangeType(num(0), num(3))),
    )
    assert act.body == (
        ast.Eff((ast.Assign(N("mode"), ":=", N("m")), ast.Assign(N("count"), "+=", N("k")))),
        ast.Pre(B(">", N("k"), num(0))),
        ast.Eff((ast.Assign(ast.Attr(N("door"), "open"), ":=",
                            ast.Unary("not", ast.Attr(N("door"), "open"))),)),
    )


def test_empty_action_and_action_without_parameters() -> None:
    assert robot_items("action stay { }\naction wait {}") == (
        ast.ActionDecl(N("stay"), (), ()), ast.ActionDecl(N("wait"), (), ()),
    )


def test_agents() -> None:
    spec = tree(
        "agent chef[2] {\n  body disc 0.3\n  moves in foodprep step 1\n  start in foodprep\n}\n"
        "agent door {\n  var open: bool = true\n  start at (1, 2)\n"
        "  action toggle { eff open := not open }\n  action stay { }\n}\n"
    )
    assert spec.decls == (
        ast.AgentDecl(N("chef"), num(2), (
            ast.BodyDisc(num(0.3)), ast.Moves(N("foodprep"), num(1)), ast.StartIn(N("foodprep")),
        )),
        ast.AgentDecl(N("door"), None, (
            ast.VarDecl(N("open"), ast.BoolType(), ast.Bool(True)),
            ast.StartAt(num(1), num(2)),
            ast.ActionDecl(N("toggle"), (), (
                ast.Eff((ast.Assign(N("open"), ":=", ast.Unary("not", N("open"))),)),)),
            ast.ActionDecl(N("stay"), (), ()),
        )),
    )


def test_task_declarations() -> None:
    spec = tree(
        "goal    served: eventually holding\n"
        "goal    patrol: always eventually at == dock\n"
        "require clear:  always distance(pr2, chef) >= 1.0\n"
        "assume  apart:  initially distance(pr2, chef) >= 2.0\n"
        "assume  calm:   always door.open\n"
    )
    dist = ast.Call("distance", (N("pr2"), N("chef")))
    assert spec.decls == (
        ast.GoalDecl(N("served"), "eventually", N("holding")),
        ast.GoalDecl(N("patrol"), "always eventually", B("==", N("at"), N("dock"))),
        ast.RequireDecl(N("clear"), B(">=", dist, num(1.0))),
        ast.AssumeDecl(N("apart"), "initially", B(">=", dist, num(2.0))),
        ast.AssumeDecl(N("calm"), "always", ast.Attr(N("door"), "open")),
    )


def outline(text: str) -> ast.Regex:
    decl = tree(f"outline o = {text}").decls[0]
    assert isinstance(decl, ast.OutlineDecl)
    return decl.regex


def A(name: str, *args: ast.OutlineArg) -> ast.OAction:
    return ast.OAction(N(name), tuple(args))


def test_outlines() -> None:
    move, pick = ast.OAction(N("move"), None), ast.OAction(N("pick"), None)
    assert outline("move*, pick") == ast.OSeq((ast.ORepeat(move, "*"), pick))
    assert outline("move*, pick(sink) | (a(?x), b)+ ?") == ast.OAlt((
        ast.OSeq((ast.ORepeat(move, "*"), A("pick", N("sink")))),
        ast.ORepeat(ast.ORepeat(ast.OSeq((A("a", ast.Unknown("x")), ast.OAction(N("b"), None))),
                                "+"), "?"),
    ))
    # `,` binds tighter than `|`; parentheses keep their grouping.
    assert outline("a | b, c") == ast.OAlt((ast.OAction(N("a"), None),
                                            ast.OSeq((ast.OAction(N("b"), None),
                                                      ast.OAction(N("c"), None)))))
    assert outline("(a, b), c") == ast.OSeq((
        ast.OSeq((ast.OAction(N("a"), None), ast.OAction(N("b"), None))),
        ast.OAction(N("c"), None)))
    assert outline("a()") == A("a")


def test_outline_postfix_operators_may_end_a_line() -> None:
    spec = tree("outline o = move*\ngoal g: eventually x\noutline q = a+\noutline r = b?\n")
    assert [type(d).__name__ for d in spec.decls] == [
        "OutlineDecl", "GoalDecl", "OutlineDecl", "OutlineDecl"]


# ---------------------------------------------------------------- expressions


@pytest.mark.parametrize("text, expected", [
    ("a implies b implies c", B("implies", N("a"), B("implies", N("b"), N("c")))),
    ("a or b implies c", B("implies", B("or", N("a"), N("b")), N("c"))),
    ("a or b and c", B("or", N("a"), B("and", N("b"), N("c")))),
    ("not a and b", B("and", ast.Unary("not", N("a")), N("b"))),
    ("not a == b", ast.Unary("not", B("==", N("a"), N("b")))),
    ("a + b < c * d", B("<", B("+", N("a"), N("b")), B("*", N("c"), N("d")))),
    ("a - b - c", B("-", B("-", N("a"), N("b")), N("c"))),
    ("a / b * c", B("*", B("/", N("a"), N("b")), N("c"))),
    ("a - (b - c)", B("-", N("a"), B("-", N("b"), N("c")))),
    ("-a * b", B("*", ast.Unary("-", N("a")), N("b"))),
    ("pr2 in foodprep == true", B("==", ast.InRegion(N("pr2"), N("foodprep")), ast.Bool(True))),
    ("chef[0] in r and x", B("and", ast.InRegion(ast.Index(N("chef"), num(0)), N("r")), N("x"))),
    ("a + 1 in r", ast.InRegion(B("+", N("a"), num(1)), N("r"))),
    ("chef[i + 1].col", ast.Attr(ast.Index(N("chef"), B("+", N("i"), num(1))), "col")),
    ("door.open", ast.Attr(N("door"), "open")),
    ("distance(pr2, chef[1])", ast.Call("distance", (N("pr2"), ast.Index(N("chef"), num(1))))),
    ("f()", ast.Call("f", ())),
    ("at == dock", B("==", N("at"), N("dock"))),
    ("2 * N + 1", B("+", B("*", num(2), N("N")), num(1))),
])
def test_precedence(text: str, expected: ast.Expr) -> None:
    assert expr(text) == expected


@pytest.mark.parametrize("text, value, spelling", [
    ("3", 3, "3"), ("0.25", 0.25, "0.25"), ("1e-2", 0.01, "1e-2"), ("-2", -2, "-2"),
    ("-0.5", -0.5, "-0.5"), ("2.5E3", 2500.0, "2.5E3"),
])
def test_numbers_keep_their_spelling(text: str, value: float, spelling: str) -> None:
    value_expr = expr(text)
    assert isinstance(value_expr, ast.Number)
    assert value_expr.value == value and value_expr.text == spelling
    assert type(value_expr.value) is type(value)


def test_minus_signs() -> None:
    assert expr("-(2)") == ast.Unary("-", num(2))
    assert expr("- -2") == ast.Unary("-", num(-2))
    assert expr("x - -2") == B("-", N("x"), num(-2))
    assert expr("-x") == ast.Unary("-", N("x"))


def test_comparisons_do_not_chain() -> None:
    (message,) = errors_of("require r: always a < b < c")
    assert "comparisons do not chain" in message


# ---------------------------------------------------------------- layout


def test_statement_ends_and_continuations() -> None:
    spec = tree(
        "\n\n# leading comment\n"
        "param a = 1; param b = 2;;\n"
        "param c = a +\n    b\n"
        "param d = distance(\n  a,\n  b\n)\n"
        "require r: always a and\n  # a comment in the middle\n  b\n"
        "\n\n\n"
    )
    assert [d.name.ident for d in spec.decls] == ["a", "b", "c", "d", "r"]  # type: ignore[union-attr]
    assert spec.decls[2] == ast.ParamDecl(N("c"), B("+", N("a"), N("b")))


def test_a_new_line_before_a_non_starting_token_continues_the_statement() -> None:
    (place,) = robot_items("place p = (1, 2)\n    facing 90")
    assert place == ast.PlaceDecl(N("p"), ast.Point(num(1), num(2)), num(90))
    decl = tree("robot r\n{\n  start p\n}\n").decls[0]
    assert isinstance(decl, ast.RobotDecl) and decl.items == (ast.StartPlace(N("p")),)


def test_a_keyword_that_needs_an_operand_continues_the_line() -> None:
    spec = tree("goal g: eventually\n  holding\nrobot r {\n  body disc\n    0.3\n}\n")
    assert spec.decls == (
        ast.GoalDecl(N("g"), "eventually", N("holding")),
        ast.RobotDecl(N("r"), (ast.BodyDisc(num(0.3)),)),
    )
    # ... but `at`, `true`, `false`, `none`, `bool` and `place` can end a statement.
    assert len(robot_items("roadmap none\nstart p")) == 2
    assert len(robot_items("var a: bool\nvar b: place\nvar c: bool = true\nvar d: bool = false"
                           "\nvar e: place = at\nstart p")) == 6
    (act,) = robot_items("action a {\n  pre at\n  eff at := p\n}")
    assert isinstance(act, ast.ActionDecl) and len(act.body) == 2


def test_the_layout_never_joins_a_line_after_a_token_that_can_end_a_statement() -> None:
    # Operators (`*_op` rules) are left out: only outlines end on one, handled apart.
    can_end = {r.expansion[-1].name for r in build_parser(cache=False).rules
               if r.expansion and r.expansion[-1].is_term and not r.origin.name.endswith("_op")}
    assert {"BOOL", "NONE", "RPAR"} <= can_end
    assert can_end & CONTINUES_AFTER == set()


def test_windows_line_endings() -> None:
    spec = tree("param a = 1\r\nrobot r {\r\n  start p\r\n}\r\n")
    assert len(spec.decls) == 2


def test_empty_and_comment_only_specs() -> None:
    assert tree("").decls == ()
    spec = tree("# nothing here\n\n   # at all")
    assert spec.decls == () and [c.text for c in spec.comments] == ["# nothing here", "# at all"]


def test_comments_are_recorded_with_positions_but_not_compared() -> None:
    spec = tree('param a = 1  # one\nrobot r { body urdf "x#y.urdf" }  # two\n')
    assert [(c.text, c.span) for c in spec.comments] == [
        ("# one", Span(1, 14, 1, 19)), ("# two", Span(2, 35, 2, 40))]
    assert spec == tree('param a = 1\nrobot r { body urdf "x#y.urdf" }')


def test_keywords_are_reserved() -> None:
    spec, diags = parse(Source("robot r { var in: bool }", "t.tmp"))
    assert spec is None
    assert diags[0].message == "expected a name after 'var', found keyword 'in'"
    assert diags[0].notes == ("'in' is a reserved word",)
    assert errors_of("param goal = 1")


def test_x_is_an_ordinary_name_outside_cells() -> None:
    assert expr("x * x") == B("*", N("x"), N("x"))


# ---------------------------------------------------------------- spans


def _nodes(node: object):  # type: ignore[no-untyped-def]
    if dataclasses.is_dataclass(node) and not isinstance(node, (Span, ast.Comment)):
        yield node
        for f in dataclasses.fields(node):
            yield from _nodes(getattr(node, f.name))
    elif isinstance(node, tuple):
        for child in node:
            yield from _nodes(child)


def test_every_node_has_a_span() -> None:
    for path in SPECS:
        spec, diags = parse(Source.from_file(path))
        assert spec is not None, (path, diags)
        missing = [n for n in _nodes(spec) if n.span == NO_SPAN]  # type: ignore[attr-defined]
        assert missing == [], path


def test_spans_point_at_the_source() -> None:
    text = "param p = 1\nrequire far: always distance(pr2, chef[0].col) >= -1.5\n"
    spec = tree(text)
    req = spec.decls[1]
    assert isinstance(req, ast.RequireDecl)
    assert req.span == Span(2, 1, 2, 55)
    assert req.name.span == Span(2, 9, 2, 12)
    cmp = req.body
    assert isinstance(cmp, ast.Binary) and cmp.span == Span(2, 21, 2, 55)
    call = cmp.left
    assert isinstance(call, ast.Call) and call.func_span == Span(2, 21, 2, 29)
    attr = call.args[1]
    assert isinstance(attr, ast.Attr) and attr.attr_span == Span(2, 43, 2, 46)
    assert cmp.right.span == Span(2, 51, 2, 55)
    # A parenthesized operand's node spans the parentheses of the expression around it.
    inner = expr("(a + b) * c")
    assert isinstance(inner, ast.Binary) and inner.span == Span(1, 11, 1, 22)


def test_eff_span_covers_all_its_assignments() -> None:
    (act,) = robot_items("action a { pre p; eff x := 1; y -= 2 }")
    assert isinstance(act, ast.ActionDecl)
    eff = act.body[1]
    assert isinstance(eff, ast.Eff) and eff.span == Span(2, 19, 2, 37)


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_every_spec_in_the_repository_parses(path: Path) -> None:
    spec, diags = parse(Source.from_file(path))
    assert diags == [] and spec is not None


# ---------------------------------------------------------------- errors


def test_one_error_per_broken_declaration() -> None:
    spec, diags = parse(Source(
        "param a = 1 2\nparam b = 3\ngoal g eventually x\nrequire r: always (y\n", "t.tmp"))
    assert spec is None
    assert [(d.span.line, d.message) for d in diags] == [
        (1, "expected ';' or a new line after '1'"),
        (3, "expected ':' after 'g', found keyword 'eventually'"),
        (4, "unexpected end of file, expected ')' after 'y'"),
    ]
    assert diags[2].code == errors.UNEXPECTED_EOF


def test_missing_statement_end_points_just_after_the_previous_token() -> None:
    _, diags = parse(Source("robot r { body disc 0.35 roadmap none }", "t.tmp"))
    assert diags[0].span == Span(1, 25, 1, 26)


def test_unterminated_string_has_its_own_code() -> None:
    _, diags = parse(Source('robot r { body urdf "pr2.urdf }\n', "t.tmp"))
    assert diags[0].code == errors.BAD_STRING


def test_malformed_number() -> None:
    _, diags = parse(Source("param a = 12abc\n", "t.tmp"))
    assert diags[0].code == errors.BAD_NUMBER and diags[0].message == "malformed number '12abc'"


def _mutations(text: str, count: int, seed: int) -> list[str]:
    rng = random.Random(seed)
    alphabet = list("(){}[],;:=.<>!+-*/|?#@\"\n x0") + ["robot", "eff", "in", "--", ".."]
    out = []
    for _ in range(count):
        chars = list(text)
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(chars) + 1)
            if rng.random() < 0.5 and chars:
                del chars[min(i, len(chars) - 1)]
            else:
                chars.insert(i, rng.choice(alphabet))
        out.append("".join(chars))
    return out


def test_parse_never_raises_and_errors_point_into_the_text() -> None:
    base = (HERE.parent / "specs" / "kitchen.tmp")
    text = base.read_text() if base.exists() else "robot r { body disc 1\n start p }\n"
    for mutated in _mutations(text, 120, seed=7):
        source = Source(mutated, "m.tmp")
        spec, diags = parse(source)
        assert (spec is None) == bool(diags)
        lines = mutated.split("\n")
        for d in diags:
            assert 1 <= d.span.line <= len(lines) + 1, d
            assert not any("__ANON" in d.message or "$END" in d.message or "_NL" in d.message
                           for d in diags)
            render_pretty(d, source)


_PIECES = st.sampled_from([
    "robot", "agent", "goal", "param", "action", "eff", "pre", "start", "in", "at", "x",
    "eventually", "always", "{", "}", "(", ")", "[", "]", ",", ";", ":", "=", ":=", "==", "..",
    "--", "-", "+", "*", "?", "|", ".", "\n", " ", "#c\n", '"s"', '"', "1", "2.5", "1e-2",
    "@", "\t", "\r\n", "\ufeff",
])


@settings(max_examples=300, deadline=None)
@given(st.lists(_PIECES, max_size=40).map("".join))
def test_parse_never_raises_on_any_token_soup(text: str) -> None:
    source = Source(text, "soup.tmp")
    spec, diags = parse(source)
    assert (spec is None) == any(d.severity == "error" for d in diags)
    for d in diags:
        render_pretty(d, source)


def test_long_operator_chains_parse_and_print() -> None:
    text = "param a = " + " + ".join(f"x{i}" for i in range(3000)) + "\n"
    spec = tree(text)
    assert format_spec(spec) == text
    minus = tree("param a = " + "- " * 3000 + "x\n")
    assert format_spec(minus).count("-") == 3000


# ---------------------------------------------------------------- golden syntax errors


ERROR_CASES = sorted(ERROR_DIR.glob("*.tmp"))


def test_there_are_enough_error_goldens() -> None:
    assert len(ERROR_CASES) >= 15


@pytest.mark.parametrize("path", ERROR_CASES, ids=lambda p: p.stem)
def test_syntax_error_golden(path: Path) -> None:
    source = Source(path.read_text(encoding="utf-8"), f"{path.stem}.tmp")
    spec, diags = parse(source)
    assert spec is None, "a syntax-error case must not parse"
    rendered = "\n".join(render_pretty(d, source) for d in diags) + "\n"
    golden = path.with_suffix(".err")
    if os.environ.get("UPDATE_GOLDENS"):
        golden.write_text(rendered, encoding="utf-8")
    assert golden.exists(), f"missing {golden.name}: run with UPDATE_GOLDENS=1"
    assert rendered == golden.read_text(encoding="utf-8")
