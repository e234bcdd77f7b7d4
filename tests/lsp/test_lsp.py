"""`tmpc lsp` through a real stdio client (pytest-lsp): diagnostics, hover, definition,
symbols, completion and formatting, answered by the server process `python -m tmpdsl lsp`."""

from __future__ import annotations

import asyncio
import os
import statistics
import sys
import time
from pathlib import Path

import pytest
import pytest_lsp
from lsprotocol import types
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities

from tests.support import SEMANTIC_ERRORS, SYNTAX_ERRORS
from tmpdsl.driver import check_source, format_source
from tmpdsl.lsp.server import CHECK_THREAD
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]
KITCHEN = ROOT / "specs" / "kitchen.tmp"
KITCHEN_URI = KITCHEN.as_uri()

SERVER = ClientServerConfig(
    server_command=[sys.executable, "-m", "tmpdsl", "lsp"],
    server_env={**os.environ,
                "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])},
)

# A small spec with every kind of declaration (the kitchen spec's shape, plus a named enum,
# an agent with variables and an outline); it checks without errors.
DEMO = """\
# A robot fetches a dish while two chefs move around.
param N = 4
param emin = 10
type Mode = {idle, busy}

workspace {
  bounds (0, 0) .. (10, 6)
  region foodprep = rect (3, 1) .. (7, 5) cells N x N
  obstacle counter = box (4, 5.5) .. (8, 6)
}

robot pr2 {
  body disc 0.35
  roadmap none
  place dock = (0.5, 0.5)
  place sink = (9.2, 1.4) facing -90
  link dock -- sink
  start dock
  var holding: bool = false
  var energy: 0..100 = 100
  var mode: Mode = idle
  action move(to: place) { pre adjacent(to); eff at := to; energy -= length(to) }
  action pick { pre at == sink and not holding; eff holding := true; mode := busy }
}

agent chef[2] {
  body disc 0.3
  moves in foodprep step 1
  start in foodprep
}

agent door {
  var open: bool = true
  action toggle { eff open := not open }
}

outline fetch = move*, pick
goal served: eventually holding
require power: always energy > emin
assume apart: initially distance(pr2, chef) >= 2.0 and door.open
"""

DEMO_URI = "file:///work/demo.tmp"


@pytest_lsp.fixture(config=SERVER)
async def client(lsp_client: LanguageClient):
    await lsp_client.initialize_session(
        types.InitializeParams(capabilities=client_capabilities("visual-studio-code")))
    yield
    await lsp_client.shutdown_session()


# Clients that ask for UTF-16 positions (VS Code, by saying nothing), UTF-8 (Neovim) and
# UTF-32 (Emacs): the server must take the client's first choice.
ENCODINGS = {"visual-studio-code": "utf-16", "neovim@v0.11.0": "utf-8", "emacs": "utf-32"}


@pytest_lsp.fixture(config=SERVER, params=sorted(ENCODINGS))
async def any_client(lsp_client: LanguageClient, request):
    result = await lsp_client.initialize_session(
        types.InitializeParams(capabilities=client_capabilities(request.param)))
    assert (result.capabilities.position_encoding or "utf-16") == ENCODINGS[request.param]
    lsp_client.encoding = ENCODINGS[request.param]  # type: ignore[attr-defined]
    yield
    await lsp_client.shutdown_session()


# ---------------------------------------------------------------- helpers


def position(text: str, needle: str, nth: int = 0, offset: int = 0) -> types.Position:
    """The LSP position (UTF-16) of the `nth` occurrence of `needle`, plus `offset` chars."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    at += offset
    line = text.count("\n", 0, at)
    col = at - (text.rfind("\n", 0, at) + 1)
    line_text = text.split("\n")[line]
    return types.Position(line, len(line_text[:col].encode("utf-16-le")) // 2)


def span_range(text: str, needle: str, nth: int = 0) -> types.Range:
    start = position(text, needle, nth)
    return types.Range(start, types.Position(start.line, start.character + len(needle)))


async def open_doc(client: LanguageClient, uri: str, text: str):
    """Open a document and return the diagnostics published for it."""
    published = client.protocol.wait_for_notification_async(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    client.text_document_did_open(types.DidOpenTextDocumentParams(
        types.TextDocumentItem(uri=uri, language_id="tmp", version=1, text=text)))
    params = await asyncio.wait_for(published, 10)
    assert params.uri == uri
    return params


async def change_doc(client: LanguageClient, uri: str, version: int, text: str):
    """Replace the document's text; return the diagnostics published for that version."""
    published = client.protocol.wait_for_notification_async(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    client.text_document_did_change(types.DidChangeTextDocumentParams(
        text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=version),
        content_changes=[types.TextDocumentContentChangeWholeDocument(text=text)]))
    params = await asyncio.wait_for(published, 10)
    assert params.version == version
    return params


def expected_diagnostics(text: str, path: str) -> list[tuple]:
    """What `tmpc check` reports, as (code, message and notes, 0-based UTF-16 range); a
    column past the end of its line stands for the line's end."""
    lines = text.split("\n")

    def utf16(line: int, col: int) -> int:
        prefix = lines[line - 1][: col - 1]
        return len(prefix.encode("utf-16-le")) // 2

    out = []
    for d in check_source(Source(text, path)).diagnostics:
        s = d.span
        where = ((s.line - 1, utf16(s.line, s.col), s.end_line - 1, utf16(s.end_line, s.end_col))
                 if s.line > 0 else (0, 0, 0, 0))
        out.append((d.code, "\n".join([d.message, *(f"note: {n}" for n in d.notes)]), where))
    return sorted(out)


def as_tuples(diags) -> list[tuple]:
    return sorted((d.code, d.message, (d.range.start.line, d.range.start.character,
                                       d.range.end.line, d.range.end.character)) for d in diags)


# ---------------------------------------------------------------- diagnostics


@pytest.mark.asyncio
async def test_a_clean_spec_has_no_diagnostics(client: LanguageClient):
    params = await open_doc(client, DEMO_URI, DEMO)
    assert params.diagnostics == ()
    assert params.version == 1


@pytest.mark.asyncio
async def test_semantic_errors_match_tmpc_check_and_clear_once_fixed(client: LanguageClient):
    broken = DEMO.replace("eventually holding", "eventually carrying").replace(
        "energy > emin", "energy > true")
    params = await open_doc(client, DEMO_URI, broken)
    got = as_tuples(params.diagnostics)
    assert got == expected_diagnostics(broken, "/work/demo.tmp")
    codes = {d.code for d in params.diagnostics}
    assert "E0201" in codes  # the unknown name
    unknown = next(d for d in params.diagnostics if d.code == "E0201")
    assert unknown.range == span_range(broken, "carrying")
    assert all(d.source == "tmpc" and d.severity == types.DiagnosticSeverity.Error
               for d in params.diagnostics)

    fixed = await change_doc(client, DEMO_URI, 2, DEMO)
    assert fixed.diagnostics == ()


@pytest.mark.asyncio
async def test_a_syntax_error_is_reported_where_the_parser_stops(client: LanguageClient):
    broken = DEMO.replace("param emin = 10", "param emin = = 10")
    params = await open_doc(client, DEMO_URI, broken)
    assert as_tuples(params.diagnostics) == expected_diagnostics(broken, "/work/demo.tmp")
    first = params.diagnostics[0]
    assert first.code == "E0101"
    assert first.range.start == position(broken, "= = 10", offset=2)

    cleared = await change_doc(client, DEMO_URI, 2, DEMO)
    assert cleared.diagnostics == ()


@pytest.mark.asyncio
async def test_every_golden_error_spec_gets_the_diagnostics_tmpc_check_reports(
        client: LanguageClient):
    specs = sorted([*SEMANTIC_ERRORS.glob("*.tmp"), *SYNTAX_ERRORS.glob("*.tmp")])
    assert len(specs) >= 20
    for spec in specs:
        text = spec.read_text(encoding="utf-8")
        params = await open_doc(client, spec.as_uri(), text)
        assert params.diagnostics, spec.name
        assert as_tuples(params.diagnostics) == expected_diagnostics(text, str(spec)), spec.name


@pytest.mark.asyncio
async def test_incremental_changes_are_applied_and_checked(client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    published = client.protocol.wait_for_notification_async(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    where = span_range(DEMO, "holding", nth=3)  # in `goal served: eventually holding`
    client.text_document_did_change(types.DidChangeTextDocumentParams(
        text_document=types.VersionedTextDocumentIdentifier(uri=DEMO_URI, version=2),
        content_changes=[types.TextDocumentContentChangePartial(range=where, text="hold")]))
    params = await asyncio.wait_for(published, 10)
    assert [d.code for d in params.diagnostics] == ["E0201"]
    assert params.diagnostics[0].range == types.Range(where.start, types.Position(
        where.start.line, where.start.character + len("hold")))


@pytest.mark.asyncio
async def test_diagnostics_on_save_and_close(client: LanguageClient):
    broken = DEMO.replace("start dock", "start kitchen")
    await open_doc(client, DEMO_URI, broken)
    published = client.protocol.wait_for_notification_async(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    client.text_document_did_save(types.DidSaveTextDocumentParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI)))
    saved = await asyncio.wait_for(published, 10)
    assert [d.range for d in saved.diagnostics] == [span_range(broken, "kitchen")]

    published = client.protocol.wait_for_notification_async(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    client.text_document_did_close(types.DidCloseTextDocumentParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI)))
    closed = await asyncio.wait_for(published, 10)
    assert closed.diagnostics == ()


@pytest.mark.asyncio
async def test_positions_follow_the_clients_encoding(any_client: LanguageClient):
    """`😀` is 1 code point, 2 UTF-16 units and 4 UTF-8 bytes: a diagnostic after it on the
    same line must land where `tmpc check` puts it, counted in the client's units."""
    line = '  body urdf "😀é.urdf" kitchen'
    text = DEMO.replace("  body disc 0.35", line)
    params = await open_doc(any_client, DEMO_URI, text)
    (expected,) = check_source(Source(text, "/work/demo.tmp")).diagnostics
    assert expected.span.line == expected.span.end_line and expected.span.col > line.index("é")

    def units(prefix: str) -> int:
        return {"utf-8": len(prefix.encode("utf-8")),
                "utf-16": len(prefix.encode("utf-16-le")) // 2,
                "utf-32": len(prefix)}[any_client.encoding]  # type: ignore[attr-defined]

    (got,) = params.diagnostics
    lineno = expected.span.line - 1
    assert got.range == types.Range(
        types.Position(lineno, units(line[: expected.span.col - 1])),
        types.Position(lineno, units(line[: expected.span.end_col - 1])))
    assert got.message.startswith(expected.message)


@pytest.mark.asyncio
async def test_diagnostics_are_debounced_to_the_last_change(client: LanguageClient):
    """A burst of changes is checked at most at its start and once after its end, and the
    last publication is of the newest text."""
    # Opened with an error, so that no background explanation (of a valid version) competes
    # with the burst for the server's time.
    await open_doc(client, DEMO_URI, DEMO.replace("start dock", "start dock1"))
    seen: list[types.PublishDiagnosticsParams] = []

    def record(params: types.PublishDiagnosticsParams) -> None:
        seen.append(params)
        client.protocol.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS, record)

    client.protocol.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS, record)
    for version in range(2, 12):
        client.text_document_did_change(types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=DEMO_URI, version=version),
            content_changes=[types.TextDocumentContentChangeWholeDocument(
                text=DEMO.replace("start dock", f"start dock{version}"))]))
    deadline = time.monotonic() + 10
    while not (seen and seen[-1].version == 11) and time.monotonic() < deadline:
        await asyncio.sleep(0.01)
    await asyncio.sleep(0.2)  # any further (stale) publication would arrive by now
    versions = [p.version for p in seen]
    assert versions[-1] == 11 and versions == sorted(versions)
    assert len(versions) <= 3, versions  # ten changes, folded
    (last,) = seen[-1].diagnostics
    assert last.message.startswith("unknown place 'dock11'")
    assert client.diagnostics[DEMO_URI] == seen[-1].diagnostics


# ---------------------------------------------------------------- navigation


async def hover_at(client: LanguageClient, text: str, needle: str, nth: int = 0,
                   offset: int = 1) -> types.Hover | None:
    return await client.text_document_hover_async(types.HoverParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI),
        position=position(text, needle, nth, offset)))


@pytest.mark.asyncio
async def test_hover_shows_declaration_and_type(client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    hover = await hover_at(client, DEMO, "energy >")
    assert hover is not None
    assert "var energy: 0..100 = 100" in hover.contents.value
    assert "integer 0..100" in hover.contents.value
    assert "variable* of `pr2`" in hover.contents.value
    assert hover.range == span_range(DEMO, "energy", nth=2)

    param = await hover_at(client, DEMO, "emin", nth=1)
    assert "param emin = 10" in param.contents.value and "value: `10`" in param.contents.value

    place = await hover_at(client, DEMO, "sink and")
    assert "place at (9.2, 1.4), facing -90°" in place.contents.value

    agent_var = await hover_at(client, DEMO, "open", nth=3)  # `door.open`
    assert "var open: bool = true" in agent_var.contents.value
    assert "variable* of `door`" in agent_var.contents.value

    enum = await hover_at(client, DEMO, "busy", nth=1)
    assert "Mode = {idle, busy}" in enum.contents.value


@pytest.mark.asyncio
async def test_hover_explains_keywords_and_builtins(client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    eventually = await hover_at(client, DEMO, "eventually")
    assert "**eventually** (keyword)" in eventually.contents.value
    adjacent = await hover_at(client, DEMO, "adjacent")
    assert "roadmap edge joins `at`" in adjacent.contents.value
    at = await hover_at(client, DEMO, "at :=")
    assert "robot's current place" in at.contents.value
    # Words in comments are not keywords.
    assert await hover_at(client, DEMO, "robot fetches") is None


async def definition_at(client: LanguageClient, text: str, needle: str, nth: int = 0):
    return await client.text_document_definition_async(types.DefinitionParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI),
        position=position(text, needle, nth, offset=1)))


@pytest.mark.asyncio
async def test_go_to_definition(client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    cases = [  # (a use, which occurrence) -> (the declaration's text, the declared name)
        ("emin", 1, "emin", "emin"),              # param
        ("foodprep", 1, "foodprep", "foodprep"),  # region, from `moves in`
        ("sink", 1, "sink", "sink"),              # place, from `link`
        ("to)", 0, "to:", "to"),                  # action parameter
        ("move*", 0, "move(", "move"),            # action, from the outline
        ("open", 3, "open", "open"),              # agent variable, from `door.open`
        ("idle", 1, "idle", "idle"),              # enum value
        ("Mode", 1, "Mode", "Mode"),              # named type
        ("chef)", 0, "chef[2]", "chef"),          # agent
    ]
    for use, nth, decl, name in cases:
        locations = await definition_at(client, DEMO, use, nth)
        assert len(locations) == 1, use
        start = position(DEMO, decl)
        assert locations[0].range == types.Range(
            start, types.Position(start.line, start.character + len(name))), use
        assert locations[0].uri == DEMO_URI
    assert await definition_at(client, DEMO, "distance") == []  # a builtin


@pytest.mark.asyncio
async def test_navigation_works_despite_semantic_errors(client: LanguageClient):
    broken = DEMO.replace("energy > emin", "energy > true")
    params = await open_doc(client, DEMO_URI, broken)
    assert params.diagnostics
    locations = await definition_at(client, broken, "energy >")
    assert locations[0].range == span_range(broken, "energy", nth=0)
    hover = await hover_at(client, broken, "energy >")
    assert "var energy: 0..100 = 100" in hover.contents.value


@pytest.mark.asyncio
async def test_while_the_text_does_not_parse_unchanged_names_still_resolve(
        client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    broken = DEMO + "goal extra: eventually (\n"
    params = await change_doc(client, DEMO_URI, 2, broken)
    assert params.diagnostics[0].code in ("E0101", "E0102")
    locations = await definition_at(client, broken, "energy >")
    assert locations[0].range == span_range(broken, "energy", nth=0)
    symbols = await client.text_document_document_symbol_async(types.DocumentSymbolParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI)))
    assert "served" in [s.name for s in symbols]


@pytest.mark.asyncio
async def test_references(client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    refs = await client.text_document_references_async(types.ReferenceParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI),
        position=position(DEMO, "holding", 1, 1),
        context=types.ReferenceContext(include_declaration=True)))
    assert sorted((r.range.start.line, r.range.start.character) for r in refs) == sorted(
        (p.line, p.character) for p in (position(DEMO, "holding", n) for n in range(4)))


@pytest.mark.asyncio
async def test_document_symbols(client: LanguageClient):
    await open_doc(client, DEMO_URI, DEMO)
    symbols = await client.text_document_document_symbol_async(types.DocumentSymbolParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI)))
    top = {s.name: s for s in symbols}
    assert list(top) == ["N", "emin", "Mode", "workspace", "pr2", "chef", "door", "fetch",
                         "served", "power", "apart"]
    K = types.SymbolKind
    assert top["N"].kind == K.Constant
    assert top["pr2"].kind == K.Class and top["chef"].kind == K.Class
    assert [(c.name, c.kind) for c in top["workspace"].children] == [
        ("foodprep", K.Struct), ("counter", K.Object)]
    assert [(c.name, c.kind) for c in top["pr2"].children] == [
        ("dock", K.Field), ("sink", K.Field), ("holding", K.Variable), ("energy", K.Variable),
        ("mode", K.Variable), ("move", K.Method), ("pick", K.Method)]
    assert [c.name for c in top["pr2"].children[5].children] == ["to"]
    assert [c.name for c in top["door"].children] == ["open", "toggle"]
    assert [c.name for c in top["Mode"].children] == ["idle", "busy"]
    assert top["served"].kind == K.Event
    sink = top["pr2"].children[1]
    assert sink.selection_range == span_range(DEMO, "sink")
    assert sink.range.start == position(DEMO, "place sink")
    assert sink.detail == "place sink = (9.2, 1.4) facing -90"


# ---------------------------------------------------------------- completion


async def open_then_type(client: LanguageClient, text: str) -> None:
    """Open the demo, then change it to `text` (which may not parse), as while typing."""
    await open_doc(client, DEMO_URI, DEMO)
    await change_doc(client, DEMO_URI, 2, text)


async def complete(client: LanguageClient, uri: str, pos: types.Position) -> dict[str, types.CompletionItem]:
    result = await client.text_document_completion_async(types.CompletionParams(
        text_document=types.TextDocumentIdentifier(uri=uri), position=pos))
    items = result.items if isinstance(result, types.CompletionList) else result
    return {item.label: item for item in items}


@pytest.mark.asyncio
async def test_completion_offers_keywords_by_block(client: LanguageClient):
    text = DEMO.replace("  start dock\n", "  start dock\n  \n").replace(
        "goal served", "\ngoal served")
    await open_doc(client, DEMO_URI, text)
    in_robot = await complete(client, DEMO_URI, position(text, "  \n", offset=2))
    assert {"var", "action", "place", "link", "roadmap", "body"} <= set(in_robot)
    assert not {"param", "workspace", "goal", "moves"} & set(in_robot)
    assert not {"energy", "emin"} & set(in_robot)  # a new statement starts with a keyword
    top = await complete(client, DEMO_URI, position(text, "\n\ngoal served", offset=1))
    assert {"param", "type", "workspace", "robot", "agent", "outline", "goal", "require",
            "assume"} <= set(top)
    assert top["goal"].kind == types.CompletionItemKind.Keyword


@pytest.mark.asyncio
async def test_completion_offers_names_in_scope(client: LanguageClient):
    text = DEMO.replace("eff at := to;", "eff at := to; ene")
    await open_then_type(client, text)
    items = await complete(client, DEMO_URI, position(text, "to; ene", offset=7))
    assert {"to", "energy", "holding", "sink", "emin", "at", "pre", "eff"} <= set(items)
    assert items["to"].kind == types.CompletionItemKind.Variable
    assert items["energy"].detail == "var energy: 0..100 = 100"
    assert "open" not in items  # the door's variable is not in the robot's scope

    in_goal = await complete(client, DEMO_URI, position(text, "eventually holding", offset=11))
    assert {"holding", "energy", "and", "distance"} <= set(in_goal)
    assert "to" not in in_goal  # an action parameter is local to its action


@pytest.mark.asyncio
async def test_completion_after_a_dot_lists_agent_fields(client: LanguageClient):
    text = DEMO.replace("and door.open", "and door.")
    await open_then_type(client, text)
    items = await complete(client, DEMO_URI, position(text, "door.", offset=5))
    assert set(items) == {"open", "col", "row"}


@pytest.mark.asyncio
async def test_completion_inside_an_agent_sees_its_own_variables(client: LanguageClient):
    text = DEMO.replace("eff open := not open", "eff open := not o")
    await open_doc(client, DEMO_URI, text)
    items = await complete(client, DEMO_URI, position(text, "not o", offset=5))
    assert "open" in items and "holding" in items


# ---------------------------------------------------------------- formatting


@pytest.mark.asyncio
async def test_formatting_is_tmpc_fmt(client: LanguageClient):
    messy = DEMO.replace("param N = 4", "param   N=4").replace("goal served: eventually holding",
                                                           "goal served :eventually   holding")
    await open_doc(client, DEMO_URI, messy)
    edits = await client.text_document_formatting_async(types.DocumentFormattingParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI),
        options=types.FormattingOptions(tab_size=2, insert_spaces=True)))
    expected, _ = format_source(Source(messy, "/work/demo.tmp"))
    assert expected is not None and expected != messy
    assert len(edits) == 1
    assert edits[0].new_text == expected
    assert edits[0].range.start == types.Position(0, 0)
    assert edits[0].range.end == types.Position(messy.count("\n"), 0)


@pytest.mark.asyncio
async def test_formatting_a_spec_with_a_syntax_error_changes_nothing(client: LanguageClient):
    broken = DEMO.replace("param N = 4", "param N = = 4")
    await open_doc(client, DEMO_URI, broken)
    edits = await client.text_document_formatting_async(types.DocumentFormattingParams(
        text_document=types.TextDocumentIdentifier(uri=DEMO_URI),
        options=types.FormattingOptions(tab_size=2, insert_spaces=True)))
    assert not edits


# ---------------------------------------------------------------- responsiveness


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time the server has used so far for checking and publishing (Linux
    /proc): its main thread (the event loop) and the threads that check documents for it
    (named CHECK_THREAD); background explain work runs on other threads."""
    total = 0
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            comm = (task / "comm").read_text().strip()
            stat = (task / "stat").read_text()
        except OSError:  # the thread ended meanwhile
            continue
        if task.name == str(pid) or comm == CHECK_THREAD:
            fields = stat.rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


def _slowdown(text: str) -> float:
    """How much slower than its CPU time this machine runs a check right now (>= 1): 1 on an
    idle machine, about 4 at load 8 on 2 cores, where every process gets a quarter of a core."""
    check_source(Source(text, "kitchen.tmp"))  # warm
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(5):
        check_source(Source(text, "kitchen.tmp"))
    return max(1.0, (time.perf_counter() - wall) / max(time.process_time() - cpu, 1e-3))


@pytest.mark.asyncio
async def test_diagnostics_arrive_within_100ms_of_a_change(client: LanguageClient):
    """Typing on kitchen.tmp at a brisk 10 keys a second: a character added to the goal's
    name (an unknown name) and removed again (clean), each answered by its diagnostics.

    The budget is 100 ms from a change to its diagnostics on an idle machine. The suite runs
    on shared, loaded machines, so the test holds the server to it in two ways that load
    cannot fake: the server's event-loop CPU time per change (independent of load) is under
    100 ms,
    and the median wall-clock latency is under 100 ms or, when the machine is loaded, twice
    the time that CPU work takes at the slowdown measured just before (so a debounce, a queue
    or a wait still fails it on a loaded machine, and on an idle one it is the 100 ms)."""
    text = KITCHEN.read_text(encoding="utf-8")
    await open_doc(client, KITCHEN_URI, text)
    assert client._server is not None
    server_pid = client._server.pid
    slowdown = _slowdown(text)
    cpu_before = _cpu_seconds(server_pid)
    goal = next(i for i, line in enumerate(text.split("\n")) if line.startswith("goal"))
    end = len(text.split("\n")[goal])
    latencies = []
    for version in range(2, 32):
        typed = version % 2 == 0
        change = types.TextDocumentContentChangePartial(
            range=types.Range(types.Position(goal, end), types.Position(goal, end + (not typed))),
            text="x" if typed else "")
        published = client.protocol.wait_for_notification_async(
            types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        start = time.perf_counter()
        client.text_document_did_change(types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=KITCHEN_URI, version=version),
            content_changes=[change]))
        params = await asyncio.wait_for(published, 10)
        latencies.append(time.perf_counter() - start)
        assert params.version == version
        assert [d.code for d in params.diagnostics] == (["E0201"] if typed else [])
        await asyncio.sleep(0.1)
    cpu_per_change = (_cpu_seconds(server_pid) - cpu_before) / len(latencies)
    median = statistics.median(latencies)
    print(f"change -> diagnostics on kitchen.tmp: median {median * 1000:.1f} ms, "
          f"max {max(latencies) * 1000:.1f} ms over {len(latencies)} changes; server CPU "
          f"{cpu_per_change * 1000:.1f} ms a change; machine slowdown {slowdown:.1f}x")
    assert cpu_per_change < 0.100
    assert median < max(0.100, 2 * slowdown * cpu_per_change)


# ---------------------------------------------------------------- on specs/kitchen.tmp


@pytest.fixture
def kitchen() -> str:
    return KITCHEN.read_text(encoding="utf-8")



async def kitchen_hover(client: LanguageClient, text: str, needle: str, nth: int = 0) -> str:
    hover = await client.text_document_hover_async(types.HoverParams(
        text_document=types.TextDocumentIdentifier(uri=KITCHEN_URI),
        position=position(text, needle, nth, offset=1)))
    assert hover is not None, needle
    return hover.contents.value


@pytest.mark.asyncio
async def test_kitchen_diagnostics_point_at_the_mistake_and_clear(client: LanguageClient,
                                                                  kitchen: str):
    assert (await open_doc(client, KITCHEN_URI, kitchen)).diagnostics == ()
    broken = kitchen.replace("eventually holding", "eventually hold1ng").replace(
        "moves in foodprep", "moves in foodprop")
    params = await change_doc(client, KITCHEN_URI, 2, broken)
    assert as_tuples(params.diagnostics) == expected_diagnostics(broken, str(KITCHEN))
    assert sorted((d.range.start.line, d.range.start.character) for d in params.diagnostics) == \
        sorted((r.start.line, r.start.character) for r in (span_range(broken, "hold1ng"),
                                                           span_range(broken, "foodprop")))
    assert (await change_doc(client, KITCHEN_URI, 3, kitchen)).diagnostics == ()


@pytest.mark.asyncio
async def test_kitchen_hover(client: LanguageClient, kitchen: str):
    await open_doc(client, KITCHEN_URI, kitchen)
    holding = await kitchen_hover(client, kitchen, "holding", nth=kitchen.count("holding") - 1)
    assert "var holding: bool = false" in holding and "Type: bool; initially `false`" in holding
    step = await kitchen_hover(client, kitchen, "chef_step", nth=1)  # `step chef_step`
    assert "param chef_step = ceil(N * 0.5 / 5.2)" in step and "value: `1`" in step
    foodprep = await kitchen_hover(client, kitchen, "foodprep step")
    assert "Type: region (2.4, 0.4) .. (7.6, 5.6); 10 x 10 cells" in foodprep
    sink = await kitchen_hover(client, kitchen, "sink and")
    assert "place sink = (9.2, 3) facing 0" in sink and "facing 0°" in sink
    chef = await kitchen_hover(client, kitchen, "chef)")
    assert "agent chef[2]" in chef and "chef[0], chef[1]" in chef
    assert "constant function" in await kitchen_hover(client, kitchen, "ceil(")
    assert "(keyword)" in await kitchen_hover(client, kitchen, "require")


@pytest.mark.asyncio
async def test_kitchen_definition(client: LanguageClient, kitchen: str):
    await open_doc(client, KITCHEN_URI, kitchen)
    for use, nth, decl, name in [
        ("N * 0.5", 0, "N = 10", "N"), ("foodprep step", 0, "foodprep =", "foodprep"),
        ("to)", 0, "to:", "to"), ("sink and", 0, "sink =", "sink"),
        ("chef)", 0, "chef[2]", "chef"), ("pr2,", 0, "pr2 {", "pr2"),
        ("holding", 1, "holding:", "holding"), ("chef_step", 1, "chef_step =", "chef_step"),
    ]:
        locations = await client.text_document_definition_async(types.DefinitionParams(
            text_document=types.TextDocumentIdentifier(uri=KITCHEN_URI),
            position=position(kitchen, use, nth, offset=1)))
        start = position(kitchen, decl)
        assert [loc.range for loc in locations] == [types.Range(
            start, types.Position(start.line, start.character + len(name)))], use


@pytest.mark.asyncio
async def test_kitchen_symbols(client: LanguageClient, kitchen: str):
    await open_doc(client, KITCHEN_URI, kitchen)
    symbols = await client.text_document_document_symbol_async(types.DocumentSymbolParams(
        text_document=types.TextDocumentIdentifier(uri=KITCHEN_URI)))

    def tree(syms) -> list:
        return [(s.name, tree(s.children)) if s.children else s.name for s in syms]

    assert tree(symbols) == [
        "clearance", "N", "chef_step",
        ("workspace", ["charge", "foodprep", "pass_lo", "pass_mid", "pass_hi", "dishwasher",
                       "counter0", "counter1", "counter2", "counter3", "washer"]),
        ("pr2", ["dock", "sink", "front_lo", "door_lo", "back_lo", "front_mid", "door_mid",
                 "back_mid", "front_hi", "door_hi", "back_hi", "holding", ("move", ["to"]),
                 "pick", "wait"]),
        "chef", "served", "clear", "apart", "at_pass",
    ]
    for s in symbols:  # every name's range lies inside its declaration's
        assert (s.range.start.line, s.range.start.character) <= (
            s.selection_range.start.line, s.selection_range.start.character)
        assert s.range.end.line >= s.selection_range.end.line


@pytest.mark.asyncio
async def test_kitchen_completion(client: LanguageClient, kitchen: str):
    typing = kitchen.replace("require clear:", "goal other: eventually \nrequire clear:")
    await open_doc(client, KITCHEN_URI, kitchen)
    await change_doc(client, KITCHEN_URI, 2, typing)  # does not parse yet
    items = await complete(client, KITCHEN_URI, position(typing, "eventually \n", offset=11))
    assert {"holding", "pr2", "chef", "sink", "dock", "foodprep", "N", "at", "not",
            "distance", "true"} <= set(items)
    assert "to" not in items and "param" not in items
    assert items["holding"].kind == types.CompletionItemKind.Variable
    assert items["foodprep"].detail.startswith("region foodprep = rect (2.4, 0.4) .. (7.6, 5.6)")

    in_action = kitchen.replace("action wait { }", "action wait { h }")
    await change_doc(client, KITCHEN_URI, 3, in_action)
    items = await complete(client, KITCHEN_URI, position(in_action, "{ h }", offset=3))
    assert {"pre", "eff", "holding"} <= set(items)
    assert "moves" not in items

    dotted = kitchen.replace(">= clearance", ">= chef[0].")
    await change_doc(client, KITCHEN_URI, 4, dotted)
    items = await complete(client, KITCHEN_URI, position(dotted, "chef[0].", offset=8))
    assert set(items) == {"col", "row"}


# ---------------------------------------------------------------- the VS Code extension's files
# (`npm test` in editors/vscode runs the grammar through the real TextMate engine; these
# checks need no Node and run everywhere.)

VSCODE = ROOT / "editors" / "vscode"


def _grammar_rules(node) -> list[dict]:
    """Every rule of a TextMate grammar, depth first."""
    rules = []
    if isinstance(node, dict):
        if any(k in node for k in ("match", "begin", "include")):
            rules.append(node)
        for value in node.values():
            rules.extend(_grammar_rules(value))
    elif isinstance(node, list):
        for value in node:
            rules.extend(_grammar_rules(value))
    return rules


def test_the_extension_manifest_points_at_files_that_exist():
    import json

    manifest = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    (language,) = manifest["contributes"]["languages"]
    assert language["extensions"] == [".tmp"]
    config = json.loads((VSCODE / language["configuration"]).read_text(encoding="utf-8"))
    assert config["comments"] == {"lineComment": "#"}
    assert ["{", "}"] in config["brackets"] and ["(", ")"] in config["brackets"]
    (grammar,) = manifest["contributes"]["grammars"]
    tm = json.loads((VSCODE / grammar["path"]).read_text(encoding="utf-8"))
    assert tm["scopeName"] == grammar["scopeName"] == "source.tmp"
    assert (VSCODE / manifest["main"]).is_file()


def test_the_textmate_grammar_is_well_formed_and_covers_every_keyword():
    import json
    import re

    tm = json.loads((VSCODE / "syntaxes" / "tmp.tmLanguage.json").read_text(encoding="utf-8"))
    rules = _grammar_rules(tm)
    for rule in rules:
        for key in ("match", "begin", "end"):
            if key in rule:
                re.compile(rule[key])  # the patterns use only syntax Python shares with Oniguruma
        if rule.get("include", "").startswith("#"):
            assert rule["include"][1:] in tm["repository"], rule["include"]

    lark = (ROOT / "grammar" / "tmp.lark").read_text(encoding="utf-8")
    keywords = sorted(set(re.findall(r'"([a-z]+)"', lark)))
    assert len(keywords) > 40
    word_rules = [re.compile(r["match"]) for r in _grammar_rules(tm["repository"]["keyword"])]
    missing = [k for k in keywords if not any(p.fullmatch(k) for p in word_rules)]
    assert missing == [], f"keywords the highlighter does not know: {missing}"
    # ... and hover can explain each of them.
    from tmpdsl.lsp.index import KEYWORDS

    assert [k for k in keywords if k not in KEYWORDS] == []
