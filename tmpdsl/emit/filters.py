"""Text that reaches a generated file -> safe Python source: literals, identifiers, comments.

The ONE mechanism every emitter (the controller, the slugs and omega exports) uses for
text taken from a spec: names become string literals (`py_literal`), comments
(`py_comment`) or mangled identifiers (`mangle`, checked by `py_identifier`), never code,
so no spec can inject code into an emitted file. Literals are laid out the way
`ruff format` lays them out (double quotes, exploded collections with trailing commas,
lines of at most `WIDTH` characters).
"""

from __future__ import annotations

import keyword
import math
import re
from collections.abc import Sequence

WIDTH = 88  # ruff format's default line length


class Code(str):
    """Python source text that `py_literal` writes as is (already safe)."""


_SIMPLE_ESCAPES = {"\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _escape_char(ch: str, quote: str) -> str:
    if ch in _SIMPLE_ESCAPES:
        return _SIMPLE_ESCAPES[ch]
    if ch == quote:
        return "\\" + ch
    code = ord(ch)
    if 0x20 <= code < 0x7F:
        return ch
    if code <= 0xFF:
        return f"\\x{code:02x}"
    if code <= 0xFFFF:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def py_string(text: str) -> str:
    """A Python string literal as ruff format writes it: double quotes unless single quotes
    need fewer escapes; every non-printable or non-ASCII character escaped."""
    quote = "'" if text.count('"') > text.count("'") else '"'
    if text.isascii() and text.isprintable():  # the encoded tables: only \ and the quote
        return quote + text.replace("\\", "\\\\").replace(quote, "\\" + quote) + quote
    return quote + "".join(_escape_char(ch, quote) for ch in text) + quote


def py_float(x: float) -> str:
    if math.isnan(x):
        return 'float("nan")'
    if math.isinf(x):
        return 'float("inf")' if x > 0 else '-float("inf")'
    text = repr(float(x))
    return text.replace("e+", "e")


def flat_literal(value: object) -> str:
    if isinstance(value, Code):
        return str(value)
    if value is None or isinstance(value, bool):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return py_float(value)
    if isinstance(value, str):
        return py_string(value)
    if isinstance(value, tuple):
        if len(value) == 1:
            return f"({flat_literal(value[0])},)"
        return "(" + ", ".join(flat_literal(v) for v in value) + ")"
    if isinstance(value, list):
        return "[" + ", ".join(flat_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return (
            "{" + ", ".join(f"{flat_literal(k)}: {flat_literal(v)}" for k, v in value.items()) + "}"
        )
    raise TypeError(f"no Python literal for {type(value).__name__}")


class Joined(tuple[str, ...]):
    """Pieces of one long string (an encoded table): `py_literal` writes them on one line
    when a single piece fits, else one piece per line inside parentheses, implicitly
    concatenated (no commas)."""


def py_literal(
    value: object, indent: int = 0, lead: int = 0, trail: int = 0, explode: bool = False
) -> str:
    """A Python literal for `value` (None, bool, int, float, str, tuple, list, dict, Code,
    Joined).

    `indent` is the indentation of the line the literal starts on, `lead` the number of
    characters before it on that line and `trail` after it; a literal that does not fit in
    `WIDTH` is exploded one item per line with a trailing comma, as ruff format does.
    `explode` forces a top-level collection to be exploded (stable under ruff format
    because of the trailing comma)."""
    if isinstance(value, Joined):
        if len(value) == 1 and lead + len(py_string(value[0])) + trail <= WIDTH:
            return py_string(value[0])
        pad = " " * (indent + 4)
        return "\n".join(["(", *(pad + py_string(piece) for piece in value), " " * indent + ")"])
    flat = flat_literal(value)
    if isinstance(value, tuple) and len(value) == 1:
        explode = False  # `(x,)`: its comma is not a magic trailing comma
    if not explode and (lead + len(flat) + trail <= WIDTH or not _is_collection(value)):
        return flat
    if not value:  # an empty collection never needs exploding
        return flat
    assert isinstance(value, (tuple, list, dict))
    brackets = {tuple: "()", list: "[]", dict: "{}"}[type(value)]
    opener, closer = brackets[0], brackets[1]
    inner = indent + 4
    pad = " " * inner
    lines = [opener]
    if isinstance(value, dict):
        for k, v in value.items():
            key = flat_literal(k) + ": "
            lines.append(pad + key + py_literal(v, inner, inner + len(key), 1) + ",")
    else:
        for v in value:
            lines.append(pad + py_literal(v, inner, inner, 1) + ",")
    lines.append(" " * indent + closer)
    return "\n".join(lines)


def py_assignment(
    head: str, value: object, indent: int = 0, tail: str = "", explode: bool = False
) -> str:
    """`head` followed by `value`'s literal and `tail`, on a line indented by `indent`: the
    literal's layout is measured from the head, so templates never count columns."""
    return head + py_literal(value, indent, indent + len(head), len(tail), explode) + tail


def _is_collection(value: object) -> bool:
    return isinstance(value, (tuple, list, dict)) and not isinstance(value, Code)


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def py_identifier(name: str) -> str:
    """Pass a name that must be a Python identifier; refuse anything else (a guard in the
    template: identifiers are made by `mangle`, never taken from a spec as they are)."""
    if not _IDENTIFIER.match(name) or keyword.iskeyword(name) or keyword.issoftkeyword(name):
        raise ValueError(f"not a safe Python identifier: {name!r}")
    return name


def mangle(names: Sequence[str], prefix: str, limit: int = 20) -> list[str]:
    """Safe, distinct, upper-case identifiers for arbitrary names (`chef[0].col` ->
    `I_CHEF_0_COL`), truncated to `limit` characters of the name; clashes get a suffix."""
    out: list[str] = []
    taken: set[str] = set()
    for name in names:
        base = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").upper()[:limit] or "X"
        ident = prefix + base
        k = 2
        while ident in taken:
            ident = f"{prefix}{base}_{k}"
            k += 1
        taken.add(ident)
        out.append(ident)
    return out


def py_comment(text: str) -> str:
    """Text safe inside a `#` comment: printable ASCII only (no line breaks, no bidi
    controls), and no `#` that could start a tool directive (`# noqa`, `# type:`)."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch == "#" or not 0x20 <= code < 0x7F:
            out.append(f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}")
        else:
            out.append(ch)
    return "".join(out)
