"""The one tree walker (tmpdsl.tree): children in field order, spans and types never walked
into, tuples of nodes walked, rebuild sharing untouched subtrees."""

from __future__ import annotations

from tmpdsl import model
from tmpdsl.source import Source, Span
from tmpdsl.syntax import ast
from tmpdsl.syntax.parse import parse
from tmpdsl.tree import Node, rebuild

SPAN = Span(3, 1, 3, 9)


def _expr() -> model.Expr:
    # at == a and not (x and distance(robot, chef[0]) >= 1.0)
    dist = model.Compare(">=", model.Distance(model.RobotPos(), model.AgentPos("chef", 0)),
                         model.Const(1.0, model.REAL), span=SPAN)
    return model.BoolOp("and", model.Compare("==", model.At(), model.PlaceLit("a")),
                        model.Not(model.BoolOp("and", model.RobotVar("x", model.BOOL), dist)))


def test_walk_is_depth_first_in_field_order_without_spans_or_types() -> None:
    names = [type(n).__name__ for n in _expr().walk()]
    assert names == ["BoolOp", "Compare", "At", "PlaceLit", "Not", "BoolOp", "RobotVar", "Compare",
                     "Distance", "RobotPos", "AgentPos", "Const"]
    assert all(isinstance(n, Node) for n in _expr().walk())
    assert not isinstance(model.BOOL, Node) and not isinstance(SPAN, Node)


def test_children_include_tuples_of_nodes() -> None:
    spec, diagnostics = parse(Source("workspace { bounds (0, 0) .. (4, 4) }\n"
                                     "robot r { body disc 0.1; roadmap none; place a = (1, 1); start a }\n"
                                     "goal g: eventually at == a\n", "t.tmp"))
    assert spec is not None, diagnostics
    kinds = {type(n).__name__ for n in spec.walk()}
    assert {"Workspace", "RobotDecl", "PlaceDecl", "Number", "Name"} <= kinds
    assert list(spec.children()) == list(spec.decls)
    assert next(spec.find_all(ast.PlaceDecl)).name.ident == "a"


def test_rebuild_replaces_and_shares() -> None:
    e = _expr()
    out = rebuild(e, lambda n: model.PlaceLit("b") if isinstance(n, model.PlaceLit) else None)
    assert isinstance(out, model.BoolOp) and isinstance(out.left, model.Compare)
    assert out.left.right == model.PlaceLit("b")
    assert out.right is e.right  # untouched subtree shared, not copied
    same = rebuild(e, lambda n: None)
    assert same is e
    spanned = rebuild(e, lambda n: None if not isinstance(n, model.Const) else model.Const(2.0, model.REAL))
    dist = spanned.right.operand.right  # type: ignore[union-attr]
    assert dist.span == SPAN and dist.right == model.Const(2.0, model.REAL)
