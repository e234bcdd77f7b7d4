"""`roadmap prm K seed S range R` (extension): no edge longer than R metres."""

from __future__ import annotations

from tmpdsl.driver import check_source
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source
from tmpdsl.syntax.parse import parse
from tmpdsl.syntax.printer import format_spec

SPEC = """param R = 1.2
workspace { bounds (0, 0) .. (4, 4) }
robot r {
  body disc 0.2
  roadmap prm 30 seed 3 connect 8 range R
  place a = (0.5, 0.5)
  start a
}
goal g: eventually at == a
"""


def _graph(text: str):
    result = check_source(Source(text, "r.tmp"))
    assert result.model is not None, result.diagnostics
    return result.model, build_placement_graph(result.model, cache_dir=None, use_cache=False)


def test_range_bounds_every_edge_and_drops_only_longer_ones():
    spec, limited = _graph(SPEC)
    assert spec.robot.roadmap.max_length == 1.2
    _, unlimited = _graph(SPEC.replace(" range R", ""))
    assert max(e.length for e in limited.edges) <= 1.2
    kept = {(e.a, e.b) for e in unlimited.edges if e.length <= 1.2}
    assert {(e.a, e.b) for e in limited.edges} == kept
    assert len(limited.edges) < len(unlimited.edges)


def test_range_round_trips_through_the_printer():
    tree, diags = parse(Source(SPEC))
    assert tree is not None and not diags
    again, _ = parse(Source(format_spec(tree)))
    assert again == tree
    assert "range R" in format_spec(tree)


def test_a_range_must_be_positive():
    result = check_source(Source(SPEC.replace("param R = 1.2", "param R = 0"), "r.tmp"))
    assert result.model is None
    [d] = [d for d in result.diagnostics if d.severity == "error"]
    assert d.message == "a roadmap's range must be positive, not 0"
    assert (d.span.line, d.span.col) == (5, 41)
