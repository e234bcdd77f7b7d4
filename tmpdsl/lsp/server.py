"""The language server behind `tmpc lsp`: LSP over stdio (pygls 2.x) in, editor answers out.

Diagnostics are `tmpdsl.driver.check_source`'s, the same values `tmpc check` prints,
published on open and save at once and after a short debounce on change. Hover, definition,
document symbols and completion come from `tmpdsl.lsp.index` over the AST (so they work on
specs with semantic errors); formatting is `tmpc fmt`'s. Positions cross the protocol in the
client's negotiated encoding (UTF-16 by default): `_range` and `_cursor` are the only places
that convert. Importing this module imports pygls (~0.5 s): only `tmpc lsp` does.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from urllib.parse import unquote

from lsprotocol import types
from pygls.exceptions import JsonRpcException
from pygls.lsp.server import LanguageServer
from pygls.protocol import LanguageServerProtocol
from pygls.uris import to_fs_path
from pygls.workspace import TextDocument

from tmpdsl import __version__, errors
from tmpdsl.driver import CheckResult, check_source, format_source
from tmpdsl.explain.lsp import Explainer
from tmpdsl.lsp.index import (
    KEYWORDS,
    Reference,
    SpecIndex,
    Symbol,
    build_index,
    context_at,
    describe,
    keywords_at,
    wants_names,
)
from tmpdsl.source import Diagnostic, Source, Span

# A change that comes alone is checked at once; changes that follow a check within this
# time are folded into one check this long after the last of them. Long enough to fold a
# burst of edits (a paste, an editor's multi-cursor change), short enough that diagnostics
# arrive well within 100 ms of a change.
DEBOUNCE_SECONDS = 0.025
# A document larger than this is not analysed (one diagnostic says so): checking it would
# block the server for seconds; real specs are a few kB.
MAX_DOCUMENT_CHARS = 1_000_000

# The worker threads that check documents and format, named so at the OS level too (`ps -L`,
# /proc/PID/task/*/comm: the tests read their CPU time there).
CHECK_THREAD = "tmpc-lsp-check"

_SEVERITY = {
    "error": types.DiagnosticSeverity.Error,
    "warning": types.DiagnosticSeverity.Warning,
    "note": types.DiagnosticSeverity.Information,
}

_SYMBOL_KIND = {
    "param": types.SymbolKind.Constant,
    "type": types.SymbolKind.Enum,
    "enum value": types.SymbolKind.EnumMember,
    "workspace": types.SymbolKind.Namespace,
    "region": types.SymbolKind.Struct,
    "obstacle": types.SymbolKind.Object,
    "robot": types.SymbolKind.Class,
    "agent": types.SymbolKind.Class,
    "place": types.SymbolKind.Field,
    "var": types.SymbolKind.Variable,
    "action": types.SymbolKind.Method,
    "action param": types.SymbolKind.Variable,
    "outline": types.SymbolKind.Function,
    "unknown": types.SymbolKind.TypeParameter,
    "goal": types.SymbolKind.Event,
    "require": types.SymbolKind.Interface,
    "assume": types.SymbolKind.Interface,
    "builtin": types.SymbolKind.Key,
}

_COMPLETION_KIND = {
    "param": types.CompletionItemKind.Constant,
    "type": types.CompletionItemKind.Enum,
    "enum value": types.CompletionItemKind.EnumMember,
    "region": types.CompletionItemKind.Struct,
    "obstacle": types.CompletionItemKind.Struct,
    "robot": types.CompletionItemKind.Class,
    "agent": types.CompletionItemKind.Class,
    "place": types.CompletionItemKind.Value,
    "var": types.CompletionItemKind.Variable,
    "action": types.CompletionItemKind.Function,
    "action param": types.CompletionItemKind.Variable,
    "outline": types.CompletionItemKind.Interface,
    "unknown": types.CompletionItemKind.TypeParameter,
    "goal": types.CompletionItemKind.Event,
    "require": types.CompletionItemKind.Event,
    "assume": types.CompletionItemKind.Event,
    "builtin": types.CompletionItemKind.Variable,
}

_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class Analysis:
    """One document version, checked and indexed."""

    version: int | None
    text: str
    result: CheckResult
    index: SpecIndex | None  # None when the text does not parse


@dataclass(frozen=True)
class View:
    """The index answering a request, and the text it was built from: the current text, or
    the last that parsed while the current one has a syntax error."""

    index: SpecIndex
    text: str
    stale: bool
    analysis: Analysis


class _Protocol(LanguageServerProtocol):
    """pygls's protocol, except that a request whose parameters do not deserialize gets an
    InvalidParams error response (pygls only logs it, and the client waits forever)."""

    def structure_message(self, data: dict[str, Any]) -> Any:
        try:
            return super().structure_message(data)
        except JsonRpcException as error:
            if isinstance(data, dict) and "id" in data and "method" in data:
                self._send_response(data["id"], None, error.to_response_error())
            return None  # `handle_message` drops it

    def handle_message(self, message: Any) -> None:
        if message is not None:
            super().handle_message(message)


class TmpLanguageServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__("tmpc", __version__, protocol_cls=_Protocol)
        self.analyses: dict[str, Analysis] = {}
        self.last_parsed: dict[str, Analysis] = {}  # the newest analysis with a tree
        self.pending: dict[str, asyncio.TimerHandle] = {}
        self.last_check: dict[str, float] = {}  # event-loop time of each document's last check
        self.explainer: Explainer | None = None  # `tmpc explain` in the background, started lazily
        # Requests' long work (a new version's analysis, formatting) runs off the event loop,
        # so that the loop reads `$/cancelRequest` meanwhile and answers RequestCancelled.
        self.workers = concurrent.futures.ThreadPoolExecutor(2, thread_name_prefix=CHECK_THREAD,
                                                             initializer=_name_thread)
        self.in_flight: dict[tuple[str, int | None], asyncio.Future[Analysis]] = {}

    # -- analysis

    def analyse(self, uri: str) -> Analysis:
        """The analysis of the document's current text, computed at most once per version
        (here, on the event loop, only when no worker has made it: requests and checks
        wait for `analysed` first)."""
        doc = self.workspace.get_text_document(uri)
        cached = self.current(uri)
        if cached is not None:
            return cached
        return self.store(uri, analyse_text(uri, doc.version, doc.source))

    def current(self, uri: str) -> Analysis | None:
        """The cached analysis of the document's current version, if any."""
        doc = self.workspace.text_documents.get(uri)
        cached = self.analyses.get(uri)
        if doc is None or cached is None or cached.version != doc.version or \
                cached.text != doc.source:
            return None
        return cached

    def store(self, uri: str, analysis: Analysis) -> Analysis:
        if uri in self.workspace.text_documents:  # not closed while it was being analysed
            self.analyses[uri] = analysis
            if analysis.index is not None:
                self.last_parsed[uri] = analysis
        return analysis

    def analysed(self, uri: str) -> asyncio.Future[Analysis] | None:
        """None when the current version is analysed; else the analysis under way in a
        worker thread (shared by every request and check of that version), so that the
        event loop stays free to read changes and `$/cancelRequest`. Cancelling a request
        that waits for it leaves it running: the next request or check finds it cached."""
        if self.current(uri) is not None:
            return None
        doc = self.workspace.get_text_document(uri)
        key = (uri, doc.version)
        running = self.in_flight.get(key)
        if running is None:
            work = self.workers.submit(analyse_text, uri, doc.version, doc.source)
            running = asyncio.wrap_future(work)
            self.in_flight[key] = running

            def done(future: asyncio.Future[Analysis]) -> None:
                self.in_flight.pop(key, None)
                if not future.cancelled() and future.exception() is None:
                    self.store(uri, future.result())

            running.add_done_callback(done)
        return running

    def view(self, uri: str) -> View | None:
        analysis = self.analyse(uri)
        if analysis.index is not None:
            return View(analysis.index, analysis.text, False, analysis)
        last = self.last_parsed.get(uri)
        if last is None or last.index is None:
            return None
        return View(last.index, last.text, True, last)

    # -- diagnostics

    def publish(self, uri: str, explain: bool = True) -> None:
        """Publish the check's diagnostics (and the explainer's for this version); with
        `explain`, ask the explainer for the causes of this version too."""
        self.pending.pop(uri, None)
        doc = self.workspace.get_text_document(uri)
        running = self.analysed(uri)
        if running is not None:  # analysed in a worker: publish then, if still current
            version = doc.version
            self.last_check[uri] = asyncio.get_running_loop().time()  # a check has begun

            def then(_: asyncio.Future[Analysis]) -> None:
                now = self.workspace.text_documents.get(uri)
                if now is not None and now.version == version:
                    self.publish(uri, explain)

            running.add_done_callback(then)
            return
        analysis = self.analyse(uri)
        found = list(analysis.result.diagnostics)
        if self.explainer is not None:
            found += self.explainer.diagnostics(uri, analysis.version)
        diagnostics = [_diagnostic(d, doc) for d in found]
        self.text_document_publish_diagnostics(types.PublishDiagnosticsParams(
            uri=uri, version=analysis.version, diagnostics=diagnostics))
        self.last_check[uri] = asyncio.get_running_loop().time()
        if explain:
            self.explain(uri, core=False)

    def publish_explained(self, uri: str, version: int | None) -> None:
        """The explainer's diagnostics for `version` are ready: publish them, unless the
        document changed since (the newer version's own check is published or pending)."""
        doc = self.workspace.text_documents.get(uri)
        if doc is not None and doc.version == version:
            self.publish(uri, False)

    def explain(self, uri: str, *, core: bool) -> None:
        """The explain diagnostics of a spec without errors (causes; the core on save), in
        the background: published again when they are ready (tmpdsl.explain.lsp)."""
        analysis = self.analyse(uri)
        if analysis.result.model is None:
            if self.explainer is not None:
                self.explainer.cancel(uri)
            return
        if self.explainer is None:
            loop = asyncio.get_running_loop()

            def publish_soon(u: str, version: int | None) -> None:  # the explainer's thread
                loop.call_soon_threadsafe(self.publish_explained, u, version)

            self.explainer = Explainer(publish_soon)
        self.explainer.submit(uri, analysis.version, Source(analysis.text, _path_of(uri)), core=core)

    def publish_soon(self, uri: str) -> None:
        """Debounce: check now if nothing was checked lately, else after a quiet spell."""
        loop = asyncio.get_running_loop()
        quiet = loop.time() - self.last_check.get(uri, float("-inf")) >= DEBOUNCE_SECONDS
        if quiet and uri not in self.pending:
            self.publish(uri)
            return
        self.cancel(uri)
        self.pending[uri] = loop.call_later(DEBOUNCE_SECONDS, self.publish, uri)

    def cancel(self, uri: str) -> None:
        handle = self.pending.pop(uri, None)
        if handle is not None:
            handle.cancel()

    def forget(self, uri: str) -> None:
        self.cancel(uri)
        if self.explainer is not None:
            self.explainer.forget(uri)
        self.analyses.pop(uri, None)
        self.last_parsed.pop(uri, None)
        self.last_check.pop(uri, None)
        self.text_document_publish_diagnostics(types.PublishDiagnosticsParams(uri=uri,
                                                                              diagnostics=[]))


def _name_thread() -> None:
    """Give the calling thread the OS name CHECK_THREAD (Linux prctl; elsewhere nothing)."""
    import ctypes

    try:
        ctypes.CDLL(None).prctl(15, CHECK_THREAD.encode(), 0, 0, 0)  # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def analyse_text(uri: str, version: int | None, text: str) -> Analysis:
    """Check and index one version of a document (pure: runs in a worker thread)."""
    source = Source(text, _path_of(uri))
    if len(text) > MAX_DOCUMENT_CHARS:
        message = (f"this document is too large for the language server ({len(text):,} "
                   f"characters; at most {MAX_DOCUMENT_CHARS:,}): run `tmpc check` on it")
        result = CheckResult(None, None, (
            Diagnostic("error", errors.LIMIT, message, Span(1, 1, 1, 1)),))
        return Analysis(version, text, result, None)
    try:
        result = check_source(source)
    except Exception as e:  # noqa: BLE001 - a checker fault becomes a visible report
        message = f"internal error in tmpc: {type(e).__name__}: {e} (please report)"
        result = CheckResult(None, None, (
            Diagnostic("error", errors.INTERNAL, message, Span(1, 1, 1, 1)),))
    index = build_index(result.tree, source) if result.tree is not None else None
    return Analysis(version, text, result, index)


def _path_of(uri: str) -> str:
    return to_fs_path(uri) or uri


# ---------------------------------------------------------------- positions (the one place)


def _range(span: Span, doc: TextDocument) -> types.Range:
    """A 1-based, code-point Span as an LSP range in the client's encoding. A position past
    the end of its line (an error "after the last token") is clamped to the line's end."""
    if span.line <= 0:
        return types.Range(types.Position(0, 0), types.Position(0, 0))
    lines = doc.lines

    def server_position(line: int, col: int) -> types.Position:
        if not lines:
            return types.Position(0, 0)
        row = min(max(line, 1), len(lines)) - 1
        text = lines[row].rstrip("\r\n")
        character = len(text) if line > len(lines) else min(max(col - 1, 0), len(text))
        return types.Position(row, character)

    server = types.Range(server_position(span.line, span.col),
                         server_position(span.end_line, span.end_col))
    return doc.range_to_client_units(server)  # type: ignore[arg-type]


def _cursor(position: types.Position, doc: TextDocument) -> tuple[int, int]:
    """An LSP position as a 1-based (line, col) in code points."""
    if position.line >= len(doc.lines):  # the empty line after a final newline
        return position.line + 1, 1
    pos = doc.position_from_client_units(types.Position(position.line, position.character))
    return pos.line + 1, pos.character + 1


def _word_at(text: str, span: Span) -> str:
    lines = text.split("\n")
    if not 1 <= span.line <= len(lines) or span.end_line != span.line:
        return ""
    return lines[span.line - 1][span.col - 1: span.end_col - 1]


def _diagnostic(d: Diagnostic, doc: TextDocument) -> types.Diagnostic:
    message = "\n".join([d.message, *(f"note: {n}" for n in d.notes)])
    return types.Diagnostic(range=_range(d.span, doc), message=message,
                            severity=_SEVERITY[d.severity], code=d.code, source="tmpc")


# ---------------------------------------------------------------- requests


def _reference(ls: TmpLanguageServer, uri: str, position: types.Position
               ) -> tuple[Reference | None, View | None]:
    """The identifier under the cursor and its view; from a stale index only when the text
    around both the identifier and its declaration is unchanged."""
    view = ls.view(uri)
    if view is None:
        return None, None
    doc = ls.workspace.get_text_document(uri)
    line, col = _cursor(position, doc)
    ref = view.index.reference_at(line, col)
    if ref is None or ref.symbol is None:
        return ref, view
    if view.stale:
        current = doc.source
        for span in (ref.span, ref.symbol.span):
            if span.line > 0 and _word_at(current, span) != _word_at(view.text, span):
                return None, view
    return ref, view


def hover(ls: TmpLanguageServer, params: types.HoverParams) -> types.Hover | None:
    uri = params.text_document.uri
    doc = ls.workspace.get_text_document(uri)
    ref, view = _reference(ls, uri, params.position)
    if ref is not None and ref.symbol is not None and view is not None:
        checked = None if view.stale else view.analysis.result.model
        return types.Hover(
            contents=types.MarkupContent(types.MarkupKind.Markdown, describe(ref.symbol, checked)),
            range=_range(ref.span, doc))
    if ref is not None:
        return None  # a name the spec does not declare: the diagnostics say so
    return _keyword_hover(doc, params.position)


def _keyword_hover(doc: TextDocument, position: types.Position) -> types.Hover | None:
    line, col = _cursor(position, doc)
    lines = doc.source.split("\n")
    if line > len(lines):
        return None
    text = lines[line - 1]
    code = re.sub(r'"[^"]*"', lambda m: " " * len(m.group(0)), text)
    comment = code.find("#")
    for m in _WORD.finditer(text):
        if m.start() <= col - 1 <= m.end() and (comment < 0 or m.start() < comment):
            meaning = KEYWORDS.get(m.group(0))
            if meaning is None:
                return None
            span = Span(line, m.start() + 1, line, m.end() + 1)
            return types.Hover(
                contents=types.MarkupContent(types.MarkupKind.Markdown,
                                             f"**{m.group(0)}** (keyword)\n\n{meaning}"),
                range=_range(span, doc))
    return None


def definition(ls: TmpLanguageServer, params: types.DefinitionParams) -> list[types.Location]:
    uri = params.text_document.uri
    ref, _ = _reference(ls, uri, params.position)
    if ref is None or ref.symbol is None or ref.symbol.span.line <= 0:
        return []
    doc = ls.workspace.get_text_document(uri)
    return [types.Location(uri=uri, range=_range(ref.symbol.span, doc))]


def references(ls: TmpLanguageServer, params: types.ReferenceParams) -> list[types.Location]:
    uri = params.text_document.uri
    ref, view = _reference(ls, uri, params.position)
    if ref is None or ref.symbol is None or view is None or view.stale:
        return []
    doc = ls.workspace.get_text_document(uri)
    declared = ref.symbol.span
    return [types.Location(uri=uri, range=_range(r.span, doc))
            for r in view.index.references_to(ref.symbol)
            if params.context.include_declaration or r.span != declared]


def document_symbols(ls: TmpLanguageServer,
                     params: types.DocumentSymbolParams) -> list[types.DocumentSymbol]:
    uri = params.text_document.uri
    view = ls.view(uri)
    if view is None:
        return []
    doc = ls.workspace.get_text_document(uri)

    def convert(sym: Symbol) -> types.DocumentSymbol:
        selection = _range(sym.span, doc)
        whole = _range(sym.decl_span, doc)
        if (whole.start.line, whole.start.character) > (selection.start.line,
                                                        selection.start.character):
            whole = selection  # the range must contain the selection range
        return types.DocumentSymbol(
            name=sym.name, kind=_SYMBOL_KIND[sym.kind], range=whole, selection_range=selection,
            detail=sym.detail, children=[convert(c) for c in sym.children])

    return [convert(s) for s in view.index.symbols]


def completion(ls: TmpLanguageServer, params: types.CompletionParams) -> types.CompletionList:
    uri = params.text_document.uri
    doc = ls.workspace.get_text_document(uri)
    line, col = _cursor(params.position, doc)
    ctx = context_at(doc.source, line, col)
    items = [types.CompletionItem(label=k, kind=types.CompletionItemKind.Keyword,
                                  detail="keyword", sort_text=f"2{k}")
             for k in dict.fromkeys(keywords_at(ctx))]
    view = ls.view(uri)
    if view is not None and wants_names(ctx):
        index = view.index
        if ctx.after_dot is not None:
            names = index.agent_fields(ctx.after_dot)
        elif ctx.after_question:
            names = [s for s in index.flat_symbols() if s.kind == "unknown"]
        else:
            names = index.names_in_scope(ctx.agent, ctx.action)
        keywords = {item.label for item in items}
        items.extend(
            types.CompletionItem(label=s.name, kind=_COMPLETION_KIND.get(s.kind),
                                 detail=s.detail, sort_text=f"1{s.name}")
            for s in names if s.name not in keywords)
    return types.CompletionList(is_incomplete=False, items=items)


def formatting(ls: TmpLanguageServer,
               params: types.DocumentFormattingParams) -> list[types.TextEdit]:
    uri = params.text_document.uri
    doc = ls.workspace.get_text_document(uri)
    formatted, _ = format_source(Source(doc.source, _path_of(uri)))
    if formatted is None or formatted == doc.source:
        return []  # a syntax error: the diagnostics show it
    lines = doc.lines
    if not lines or doc.source.endswith("\n"):
        end = types.Position(len(lines), 0)
    else:
        end = types.Position(len(lines) - 1, doc.position_codec.client_num_units(lines[-1]))
    return [types.TextEdit(range=types.Range(types.Position(0, 0), end), new_text=formatted)]


# ---------------------------------------------------------------- the server


def make_server() -> TmpLanguageServer:
    ls = TmpLanguageServer()

    @ls.feature(types.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: TmpLanguageServer, params: types.DidOpenTextDocumentParams) -> None:
        ls.cancel(params.text_document.uri)
        ls.publish(params.text_document.uri)

    @ls.feature(types.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: TmpLanguageServer, params: types.DidChangeTextDocumentParams) -> None:
        ls.publish_soon(params.text_document.uri)

    @ls.feature(types.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls: TmpLanguageServer, params: types.DidSaveTextDocumentParams) -> None:
        ls.cancel(params.text_document.uri)
        ls.publish(params.text_document.uri, explain=False)
        ls.explain(params.text_document.uri, core=True)

    @ls.feature(types.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: TmpLanguageServer, params: types.DidCloseTextDocumentParams) -> None:
        ls.forget(params.text_document.uri)

    ls.feature(types.TEXT_DOCUMENT_HOVER)(_open_only(hover, lambda: None))
    ls.feature(types.TEXT_DOCUMENT_DEFINITION)(_open_only(definition, list))
    ls.feature(types.TEXT_DOCUMENT_REFERENCES)(_open_only(references, list))
    ls.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)(_open_only(document_symbols, list))
    ls.feature(types.TEXT_DOCUMENT_COMPLETION,
               types.CompletionOptions(trigger_characters=[".", "?"]))(
        _open_only(completion, lambda: types.CompletionList(is_incomplete=False, items=[])))
    ls.feature(types.TEXT_DOCUMENT_FORMATTING)(_open_only(formatting, list, off_loop=True))
    return ls


def _open_only(handler: Callable[[TmpLanguageServer, Any], Any], empty: Callable[[], Any],
               *, off_loop: bool = False) -> Callable[[TmpLanguageServer, Any], Any]:
    """A request about a document the client has not opened gets the empty answer: pygls
    would read the URI from disk (which blocks forever on a FIFO), or fail. The answer is a
    coroutine: it waits for the document's analysis off the event loop (and with `off_loop`
    runs the whole handler there), so `$/cancelRequest` ends a long request at once with a
    RequestCancelled error (pygls cancels the request's task)."""

    async def answer(ls: TmpLanguageServer, params: Any) -> Any:
        uri = params.text_document.uri
        if unquote(uri) not in ls.workspace.text_documents:
            return empty()
        await asyncio.sleep(0)  # a cancel that came with the request is read first
        if off_loop:
            loop = asyncio.get_running_loop()
            return await loop.run_in_executor(ls.workers, handler, ls, params)
        running = ls.analysed(uri)
        if running is not None:
            await asyncio.shield(running)
        return handler(ls, params)

    answer.__name__ = handler.__name__
    answer.__doc__ = handler.__doc__
    return answer


def serve() -> None:
    """Speak LSP on stdin/stdout until the client says exit. Anything else that writes to
    file descriptor 1 (a native library's log, a stray print) is sent to stderr instead, so
    it cannot corrupt the protocol stream."""
    protocol_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    make_server().start_io(sys.stdin.buffer, protocol_out)
