"""The placement-graph cache: hits, misses, invalidation by every input that matters, and
corrupt or stale entries rebuilt rather than trusted."""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

import pytest

from tmpdsl.driver import check_source
from tmpdsl.motion import cache, roadmap
from tmpdsl.motion.roadmap import build_graph_uncached, build_placement_graph
from tmpdsl.source import Source

SPECS = Path(__file__).resolve().parents[2] / "specs"

TEXT = """
workspace {
  bounds (0, 0) .. (10, 6)
  region prep = rect (3, 1) .. (7, 5) cells 4 x 4
  obstacle island = box (4.5, 2.5) .. (6.5, 3.5) height 0.9
}
robot r {
  body BODY
  roadmap prm 30 seed 1
  place dock = (1, 1)
  start dock
  action move(to: place) { pre adjacent(to); eff at := to }
}
goal g: eventually at == dock
"""


def spec_of(text: str, directory: Path = SPECS, body: str = "disc 0.3"):
    source = Source(textwrap.dedent(text.replace("BODY", body)), str(directory / "t.tmp"))
    result = check_source(source)
    assert result.model is not None, result.diagnostics
    return result.model


@pytest.fixture
def counting(monkeypatch):
    """Count real builds behind build_placement_graph."""
    calls = []
    real = roadmap.build_graph_uncached

    def counted(spec):
        calls.append(spec.name)
        return real(spec)

    monkeypatch.setattr(roadmap, "build_graph_uncached", counted)
    return calls


def test_miss_then_hit_returns_the_same_graph(tmp_path, counting):
    spec = spec_of(TEXT)
    first = build_placement_graph(spec, cache_dir=tmp_path)
    entries = list((tmp_path / "graphs").glob("*.json"))
    assert len(entries) == 1
    second = build_placement_graph(spec, cache_dir=tmp_path)
    assert counting == ["t"]  # built once
    assert second == first
    assert second.to_json() == first.to_json()
    assert [n.named for n in second.nodes] == [n.named for n in first.nodes]


def test_no_cache_neither_reads_nor_writes(tmp_path, counting):
    spec = spec_of(TEXT)
    build_placement_graph(spec, cache_dir=tmp_path, use_cache=False)
    build_placement_graph(spec, cache_dir=tmp_path, use_cache=False)
    assert counting == ["t", "t"]
    assert not (tmp_path / "graphs").exists()


@pytest.mark.parametrize("change", [
    ("seed 1", "seed 2"),
    ("prm 30", "prm 31"),
    ("prm 30 seed 1", "prm 30 seed 1 connect 5"),
    ("height 0.9", "height 1.0"),
    ("(4.5, 2.5)", "(4.5, 2.4)"),
    ("place dock = (1, 1)", "place dock = (1, 1) facing 90"),
    ("bounds (0, 0) .. (10, 6)", "bounds (0, 0) .. (10, 7)"),
])
def test_every_graph_input_is_in_the_key(change):
    assert cache.graph_key(spec_of(TEXT)) != cache.graph_key(spec_of(TEXT.replace(*change)))


def test_inputs_that_do_not_shape_the_graph_are_not_in_the_key():
    other = TEXT.replace("cells 4 x 4", "cells 8 x 8").replace("goal g", "goal other")
    assert cache.graph_key(spec_of(TEXT)) == cache.graph_key(spec_of(other))


def test_version_is_in_the_key(monkeypatch):
    before = cache.graph_key(spec_of(TEXT))
    monkeypatch.setattr(cache, "__version__", "999.0")
    assert cache.graph_key(spec_of(TEXT)) != before


def test_urdf_and_mesh_contents_invalidate(tmp_path, counting):
    import trimesh

    (tmp_path / "m.stl").write_bytes(trimesh.creation.box((0.3, 0.3, 0.2)).export(
        file_type="stl"))
    urdf = """<?xml version="1.0"?>
<robot name="b"><link name="base"><collision><origin xyz="0 0 0.1"/>
<geometry><mesh filename="m.stl"/></geometry></collision></link></robot>
"""
    (tmp_path / "b.urdf").write_text(urdf, encoding="utf-8")
    spec = spec_of(TEXT, tmp_path, 'urdf "b.urdf"')
    key = cache.graph_key(spec)
    build_placement_graph(spec, cache_dir=tmp_path / "c")
    build_placement_graph(spec, cache_dir=tmp_path / "c")
    assert len(counting) == 1

    (tmp_path / "m.stl").write_bytes(trimesh.creation.box((0.3, 0.3, 0.25)).export(
        file_type="stl"))
    assert cache.graph_key(spec) != key
    build_placement_graph(spec, cache_dir=tmp_path / "c")
    assert len(counting) == 2

    (tmp_path / "b.urdf").write_text(urdf.replace('xyz="0 0 0.1"', 'xyz="0 0 0.12"'),
                                     encoding="utf-8")
    build_placement_graph(spec, cache_dir=tmp_path / "c")
    assert len(counting) == 3


def _entry(tmp_path: Path) -> Path:
    (entry,) = (tmp_path / "graphs").glob("*.json")
    return entry


@pytest.mark.parametrize("corrupt", [
    lambda text: "",
    lambda text: text[: len(text) // 2],
    lambda text: "\x00\xff garbage",
    lambda text: text.replace('"format":1', '"format":0'),
    lambda text: json.dumps({**json.loads(text), "key": "0" * 64}),
    lambda text: json.dumps({**json.loads(text), "named": []}),
    lambda text: json.dumps({**json.loads(text),
                             "nodes": json.loads(text)["nodes"][:-1]}),  # an edge's end gone
    lambda text: json.dumps({**json.loads(text), "edges": [
        {**e, "path": [[9.0, 9.0, 0.0]] + e["path"][1:]} for e in json.loads(text)["edges"]]}),
    lambda text: json.dumps({**json.loads(text), "edges": json.loads(text)["edges"][::-1]}),
])
def test_corrupt_or_stale_entries_are_rebuilt(tmp_path, counting, corrupt):
    spec = spec_of(TEXT)
    good = build_placement_graph(spec, cache_dir=tmp_path)
    entry = _entry(tmp_path)
    entry.write_bytes(corrupt(entry.read_text(encoding="utf-8")).encode("utf-8", "surrogatepass"))
    again = build_placement_graph(spec, cache_dir=tmp_path)
    assert again == good
    assert len(counting) == 2  # rebuilt, not trusted
    assert cache.load(tmp_path, cache.graph_key(spec)) == good  # and the entry repaired


def test_an_unwritable_cache_is_skipped(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory", encoding="utf-8")
    spec = spec_of(TEXT)
    g = build_placement_graph(spec, cache_dir=blocker / "sub")
    assert g == build_graph_uncached(spec)


def test_default_cache_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setattr(cache.sys, "platform", "linux")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.default_cache_dir() == tmp_path / "tmpc"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache.default_cache_dir() == Path(os.path.expanduser("~")) / ".cache" / "tmpc"
