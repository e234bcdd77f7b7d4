"""Sweep result stores: every format reads back what it wrote, a line torn by a kill is
dropped, --resume refuses results of another spec or options, Parquet without pyarrow is a
clear usage error; the placement-graph cache stays whole under concurrent writers."""

from __future__ import annotations

import json
import multiprocessing
import sys
from pathlib import Path

import pytest

from tests.support import SPECS
from tmpdsl.source import Source
from tmpdsl.sweep.params import SweepUsageError, grid, parse_axis
from tmpdsl.sweep.point import FIELDS, PointOptions, base_record
from tmpdsl.sweep.run import ordered, resumable
from tmpdsl.sweep.store import CsvStore, JsonArrayStore, JsonLinesStore, open_store

SOURCE = Source("param N = 1\nparam safe = 0.5\n", "t.tmp")
OPTIONS = PointOptions(engine="exact", timeout=30.0)


def record(n: str, safe: str, status: str = "realizable") -> dict[str, object]:
    r = base_record(f"N={n},safe={safe}", {"N": n, "safe": safe}, "grid", SOURCE.text, OPTIONS)
    r.update(status=status, decided_by="exact", states=1234, total_s=0.25,
             explanation=None if status == "realizable" else "the chef, \"quoted\", wins",
             controller_sha256="ab" * 32 if status == "realizable" else None)
    return r


RECORDS = [record("1", "0.5"), record("1", "0.75", "unrealizable"), record("2", "0.5", "limit")]


@pytest.mark.parametrize("suffix", [".jsonl", ".json", ".csv", ".parquet"])
def test_every_store_reads_back_what_it_wrote(tmp_path, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    path = tmp_path / f"r{suffix}"
    store = open_store(str(path), ["N", "safe"])
    store.begin(RECORDS[:1])
    for r in RECORDS[1:]:
        store.add(r)
    assert open_store(str(path), ["N", "safe"]).load() == RECORDS  # streamed: readable now
    store.finish(RECORDS[::-1])
    assert open_store(str(path), ["N", "safe"]).load() == RECORDS[::-1]
    assert list(RECORDS[0]) == list(FIELDS)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporaries left


def test_csv_has_a_column_per_param(tmp_path):
    path = tmp_path / "r.csv"
    store = CsvStore(path, ["N", "safe"])
    store.begin([])
    store.add(RECORDS[1])
    header, row = path.read_text().splitlines()
    assert header.startswith("point,param.N,param.safe,origin,status,")
    assert row.startswith('"N=1,safe=0.75",1,0.75,grid,unrealizable,')


@pytest.mark.parametrize("store_class, torn", [
    (JsonLinesStore, '{"point": "N=2,sa'),
    (CsvStore, '"N=2,safe=0.5",2,0.5,grid,reali'),
])
def test_a_line_cut_by_a_kill_is_dropped(tmp_path, store_class, torn):
    path = tmp_path / ("r.jsonl" if store_class is JsonLinesStore else "r.csv")
    store = store_class(path) if store_class is JsonLinesStore else store_class(path, ["N", "safe"])
    store.begin(RECORDS[:2])
    store.finish(RECORDS[:2])
    with path.open("a") as f:
        f.write(torn)
    reread = store_class(path) if store_class is JsonLinesStore else store_class(path, [])
    assert reread.load() == RECORDS[:2]
    reread.begin(RECORDS[:2])  # resuming rewrites the file whole, without the torn line
    reread.add(RECORDS[2])
    assert store_class.load(reread) == RECORDS


def test_a_json_file_that_is_not_results_is_refused(tmp_path):
    path = tmp_path / "r.json"
    path.write_text('{"a": 1}')
    with pytest.raises(SweepUsageError, match="not a JSON array"):
        JsonArrayStore(path).load()


def test_unknown_suffix_is_a_usage_error():
    with pytest.raises(SweepUsageError, match=r"\.jsonl, \.ndjson, \.json, \.csv, \.parquet"):
        open_store("results.txt", [])


def test_parquet_without_pyarrow_says_how_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow -> ImportError
    with pytest.raises(SweepUsageError, match=r"pip install 'tmpc\[parquet\]'"):
        open_store("r.parquet", [])


def test_resume_keeps_verdicts_and_retries_errors():
    errored = {**record("2", "0.75"), "status": "error", "message": "worker died"}
    kept = resumable([*RECORDS, errored], SOURCE, OPTIONS, "r.jsonl")
    assert list(kept) == [r["point"] for r in RECORDS]


@pytest.mark.parametrize("other_source, other_options", [
    (Source(SOURCE.text + "# edited\n", "t.tmp"), OPTIONS),
    (SOURCE, PointOptions(engine="cegis", timeout=30.0)),
    (SOURCE, PointOptions(engine="exact", timeout=60.0)),
])
def test_resume_refuses_results_of_another_spec_or_options(other_source, other_options):
    with pytest.raises(SweepUsageError, match="another spec text or other options"):
        resumable(RECORDS, other_source, other_options, "r.jsonl")


def test_records_are_ordered_grid_first_then_refined_by_value():
    points = grid((parse_axis("N=2,1"), parse_axis("safe=0.5")))
    refined = {**record("1", "0.625"), "origin": "refine"}
    by_id = {r["point"]: r for r in [refined, *RECORDS]}
    assert [r["point"] for r in ordered(by_id, points)] == [
        "N=2,safe=0.5", "N=1,safe=0.5", "N=1,safe=0.625", "N=1,safe=0.75"]


# ---------------------------------------------------------------- the graph cache


def _write_and_read(directory: str, rounds: int) -> int:
    """A worker that stores the kitchen's graph and reads it back, over and over; returns
    how many reads found a whole entry (every one must)."""
    from tmpdsl.driver import check_source
    from tmpdsl.motion import cache
    from tmpdsl.motion.roadmap import build_graph_uncached

    spec = check_source(Source.from_file(SPECS / "door.tmp")).model
    assert spec is not None
    key = cache.graph_key(spec)
    graph = build_graph_uncached(spec)
    whole = 0
    for _ in range(rounds):
        assert cache.store(Path(directory), key, graph)
        got = cache.load(Path(directory), key)
        whole += got == graph
    return whole


def test_concurrent_writers_and_readers_never_see_a_torn_entry(tmp_path):
    rounds = 60
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with context.Pool(3) as pool:
        counts = pool.starmap(_write_and_read, [(str(tmp_path), rounds)] * 3)
    assert counts == [rounds] * 3
    assert [p.name for p in (tmp_path / "graphs").iterdir()] != []
    assert all(not p.name.endswith(".tmp") for p in (tmp_path / "graphs").iterdir())
    entry = next((tmp_path / "graphs").iterdir())
    assert json.loads(entry.read_text())["format"] >= 1
