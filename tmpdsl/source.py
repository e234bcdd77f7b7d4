"""Source text, spans and diagnostics: the values every stage reports problems with.

Spans are 1-based, `end_col` exclusive, on a single `Source`. Diagnostics are plain
values collected in a `Diagnostics` sink; renderers (`render_pretty`, `render_json`)
turn them into text for the CLI and the language server alike.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import field
from pathlib import Path
from typing import Literal

from tmpdsl.tree import Record, Struct, record, struct

Severity = Literal["error", "warning", "note"]


@record
class Span(Record):
    """A region of one source file: 1-based line and column; end column exclusive."""

    line: int
    col: int
    end_line: int
    end_col: int

    @staticmethod
    def point(line: int, col: int) -> Span:
        return Span(line, col, line, col + 1)

    def merge(self, other: Span) -> Span:
        start = min((self.line, self.col), (other.line, other.col))
        end = max((self.end_line, self.end_col), (other.end_line, other.end_col))
        return Span(start[0], start[1], end[0], end[1])


# A span for things that come from no source text (command-line overrides, defaults).
NO_SPAN = Span(0, 0, 0, 0)


@record
class Source(Record):
    """The text of a spec and the name it is reported under."""

    text: str
    path: str = "<input>"

    @staticmethod
    def from_file(path: str | Path) -> Source:
        p = Path(path)
        return Source(p.read_text(encoding="utf-8"), str(path))

    @property
    def directory(self) -> Path:
        return Path(self.path).resolve().parent if self.path != "<input>" else Path.cwd()

    def line_text(self, line: int) -> str:
        """Line `line` (1-based) as the lexer counts lines: split at "\\n" only."""
        begin = 0
        for _ in range(line - 1):
            begin = self.text.find("\n", begin) + 1
            if begin == 0:
                return ""
        end = self.text.find("\n", begin)
        return self.text[begin:] if end < 0 else self.text[begin:end]

    def offset(self, line: int, col: int) -> int:
        """Character offset of a 1-based (line, col)."""
        pos = 0
        for _ in range(line - 1):
            nl = self.text.find("\n", pos)
            if nl < 0:
                return len(self.text)
            pos = nl + 1
        return pos + col - 1


@record
class Diagnostic(Record):
    """One problem found in a spec, with a stable code (see `tmpdsl.errors`)."""

    severity: Severity
    code: str
    message: str
    span: Span
    notes: tuple[str, ...] = ()


@struct
class Diagnostics(Struct):
    """A sink that stages append to; stages never print."""

    items: list[Diagnostic] = field(default_factory=list)

    def error(self, code: str, message: str, span: Span, *notes: str) -> None:
        self.items.append(Diagnostic("error", code, message, span, tuple(notes)))

    def warning(self, code: str, message: str, span: Span, *notes: str) -> None:
        self.items.append(Diagnostic("warning", code, message, span, tuple(notes)))

    def extend(self, diags: Iterable[Diagnostic]) -> None:
        self.items.extend(diags)

    @property
    def has_errors(self) -> bool:
        return any(d.severity == "error" for d in self.items)

    def sorted(self) -> list[Diagnostic]:
        """Errors in source order; ties keep the order they were found in."""
        indexed = list(enumerate(self.items))
        indexed.sort(key=lambda p: (p[1].span.line, p[1].span.col, p[0]))
        return [d for _, d in indexed]

    def __iter__(self) -> Iterator[Diagnostic]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)


class CompileError(Exception):
    """Raised by a stage that cannot go on; carries the diagnostics gathered so far."""

    def __init__(self, diagnostics: Iterable[Diagnostic]):
        self.diagnostics = list(diagnostics)
        first = self.diagnostics[0].message if self.diagnostics else "compilation failed"
        super().__init__(first)


# Bidirectional controls (Trojan Source) and other format characters shown escaped.
_BIDI = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
ECHO_WIDTH = 240  # characters of a source line echoed around a span


def terminal_safe(text: str, keep_tabs: bool = False) -> str:
    """`text` with control, bidirectional, format and line-separator characters escaped
    (`\\u202e`), so echoing a spec's text or file name cannot rewrite the terminal."""
    return "".join(_shown(ch, keep_tabs) for ch in text)


def _shown(ch: str, keep_tabs: bool) -> str:
    if ch == "\t" and keep_tabs:
        return ch
    code = ord(ch)
    if code < 0x20 or 0x7F <= code < 0xA0 or ch in _BIDI or ch in "\u2028\u2029\ufeff" or \
            0x200B <= code <= 0x200D:
        return f"\\u{code:04x}"
    return ch


def render_pretty(diag: Diagnostic, source: Source) -> str:
    """`file:line:col: error: message`, the source line, and a caret under the span. Echoed
    text is escaped (`terminal_safe`) and a long line is cut to a window around the span."""
    span = diag.span
    path = terminal_safe(source.path)
    message = terminal_safe(diag.message)
    notes = [f"  note: {terminal_safe(n)}" for n in diag.notes]
    # `error[E0202]`, as rustc and ruff show codes: the code to look up or to search for
    severity = f"{diag.severity}[{terminal_safe(diag.code)}]" if diag.code else diag.severity
    if span.line <= 0:
        return "\n".join([f"{path}: {severity}: {message}", *notes])
    head = f"{path}:{span.line}:{span.col}: {severity}: {message}"
    text = source.line_text(span.line).rstrip("\n")
    end_col = span.end_col if span.end_line == span.line else len(text) + 1
    width = max(1, min(end_col, len(text) + 1) - span.col)
    start = 0 if len(text) <= ECHO_WIDTH else max(0, span.col - 1 - ECHO_WIDTH // 3)
    stop = min(len(text), start + ECHO_WIDTH)
    before = [_shown(ch, True) for ch in text[start: span.col - 1]]
    marked = "".join(_shown(ch, True) for ch in text[span.col - 1: span.col - 1 + width])
    shown = ("..." if start else "") + "".join(before) + \
        "".join(_shown(ch, True) for ch in text[span.col - 1: stop]) + \
        ("..." if stop < len(text) else "")
    gutter = f"{span.line:>4} | "
    prefix = ("   " if start else "") + "".join(
        "\t" if piece == "\t" else " " * len(piece) for piece in before)
    caret = " " * (len(gutter) - 2) + "| " + prefix + "^" + "~" * (max(1, len(marked)) - 1)
    return "\n".join([head, gutter + shown, caret, *notes])


def render_json(diag: Diagnostic, source: Source) -> str:
    """One machine-readable record per diagnostic (a line of JSON), for editors."""
    span = diag.span
    record = {
        "file": source.path,
        "line": span.line,
        "col": span.col,
        "end_line": span.end_line,
        "end_col": span.end_col,
        "severity": diag.severity,
        "code": diag.code,
        "message": diag.message,
    }
    if diag.notes:
        record["notes"] = list(diag.notes)
    import json  # only for --format json: not a cost of every start-up

    return json.dumps(record, sort_keys=False)
