"""The parser cache in `$XDG_CACHE_HOME/tmpc` (tmpdsl.syntax.parse.build_parser): written whole
or not at all, loaded to the same parser, and never the reason a parse fails."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support import SPECS
from tmpdsl.source import Source
from tmpdsl.syntax import parse as P


def _parse_with(parser: object, source: Source, monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setattr(P, "_parser", lambda: parser)
    tree, diags = P.parse(source)
    assert tree is not None, diags
    return repr(tree)


def test_the_cache_is_written_whole_and_loads_the_same_parser(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    built = P.build_parser()
    (entry,) = (tmp_path / "tmpc").iterdir()  # one file, no temporary left beside it
    assert entry.name.startswith("grammar-") and entry.stat().st_size > 1000
    loaded = P.build_parser()
    kitchen = Source.from_file(SPECS / "kitchen.tmp")
    assert _parse_with(loaded, kitchen, monkeypatch) == _parse_with(built, kitchen, monkeypatch)
    entry.write_bytes(b"\x80\x04 not a pickle")  # damaged (a disk error, a foreign file)
    again = P.build_parser()
    assert _parse_with(again, kitchen, monkeypatch) == _parse_with(built, kitchen, monkeypatch)
    assert [p.name for p in (tmp_path / "tmpc").iterdir()] == [entry.name]
    assert entry.stat().st_size > 1000  # written again


def test_an_unusable_cache_directory_never_fails_a_parse(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert P._cache_file("grammar text") is False
    parser = P.build_parser()
    assert _parse_with(parser, Source.from_file(SPECS / "door.tmp"), monkeypatch)
    assert blocker.read_text() == "not a directory"
