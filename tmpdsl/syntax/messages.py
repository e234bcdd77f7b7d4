"""Syntax-error wording: an unexpected token and what the parser accepts -> a Diagnostic.

Terminal names (`RBRACE`, `_NL`, `EVENTUALLY`) never reach users: they become words
("'}'", "a new line", "'eventually'"), and large accepted sets become one phrase
("an expression", "a robot member (body, roadmap, ...)").
"""

from __future__ import annotations

from lark import Token

from tmpdsl import errors
from tmpdsl.source import Diagnostic, Span

PUNCTUATION = {
    "LPAR": "(", "RPAR": ")", "LSQB": "[", "RSQB": "]", "LBRACE": "{", "RBRACE": "}",
    "COMMA": ",", "COLON": ":", "DOTDOT": "..", "DOT": ".", "DASHDASH": "--", "ASSIGN": ":=",
    "PLUSEQ": "+=", "MINUSEQ": "-=", "EQEQ": "==", "NOTEQ": "!=", "LESSEQ": "<=",
    "MOREEQ": ">=", "LESS": "<", "MORE": ">", "EQUAL": "=", "PLUS": "+", "MINUS": "-",
    "STAR": "*", "SLASH": "/", "PIPE": "|", "QMARK": "?", "_SEMI": ";",
}
KEYWORDS = frozenset({
    "PARAM", "TYPE", "WORKSPACE", "BOUNDS", "REGION", "RECT", "CELLS", "OBSTACLE", "BOX",
    "HEIGHT", "ROBOT", "BODY", "DISC", "URDF", "ROADMAP", "PRM", "SEED", "CONNECT", "GRID",
    "NONE", "PLACE", "FACING", "LINK", "START", "VAR", "BOOL", "ACTION", "PRE", "EFF", "AGENT",
    "MOVES", "IN", "STEP", "AT", "OUTLINE", "GOAL", "EVENTUALLY", "ALWAYS", "REQUIRE",
    "ASSUME", "INITIALLY", "IMPLIES", "OR", "AND", "NOT", "TRUE", "FALSE",
})
WORDS = {"NAME": "a name", "NUMBER": "a number", "STRING": 'a string ("...")',
         "_NL": "a new line", "$END": "the end of the file"}

EXPRESSION_STARTS = frozenset({"NAME", "NUMBER", "LPAR", "MINUS", "NOT", "TRUE", "FALSE", "AT"})
OPERATORS = frozenset({
    "IMPLIES", "OR", "AND", "EQEQ", "NOTEQ", "LESS", "LESSEQ", "MORE", "MOREEQ", "IN", "PLUS",
    "MINUS", "STAR", "SLASH", "DOT", "LSQB", "LPAR",
})
COMPARISONS = frozenset({"EQEQ", "NOTEQ", "LESS", "LESSEQ", "MORE", "MOREEQ"})
# (terminals that identify the context, terminals the phrase stands for, the phrase)
GROUPS: tuple[tuple[frozenset[str], frozenset[str], str], ...] = (
    (frozenset({"PARAM", "ROBOT", "GOAL"}),
     frozenset({"PARAM", "TYPE", "WORKSPACE", "ROBOT", "AGENT", "OUTLINE", "GOAL", "REQUIRE",
                "ASSUME"}),
     "a declaration (param, type, workspace, robot, agent, outline, goal, require, assume)"),
    (frozenset({"ROADMAP", "LINK"}),
     frozenset({"BODY", "ROADMAP", "PLACE", "LINK", "START", "VAR", "ACTION"}),
     "a robot member (body, roadmap, place, link, start, var, action)"),
    (frozenset({"MOVES", "BODY"}),
     frozenset({"BODY", "MOVES", "START", "VAR", "ACTION"}),
     "an agent member (body, moves, start, var, action)"),
    (frozenset({"BOUNDS", "REGION", "OBSTACLE"}),
     frozenset({"BOUNDS", "REGION", "OBSTACLE"}),
     "a workspace item (bounds, region, obstacle)"),
    (frozenset({"PRE", "EFF"}),
     frozenset({"PRE", "EFF"}) | EXPRESSION_STARTS,
     "'pre', 'eff', an assignment"),
    (frozenset({"BOOL", "LBRACE"}),
     frozenset({"BOOL", "LBRACE", "PLACE"}) | EXPRESSION_STARTS,
     "a type (bool, LO..HI, {a, b}, place or a type name)"),
    (frozenset({"NUMBER", "NAME", "LPAR"}),
     EXPRESSION_STARTS,
     "an expression"),
)
# The order in which expected words are listed.
_ORDER = ("NAME", "NUMBER", "STRING")


def terminal_word(kind: str) -> str:
    """How a terminal is named in a message: "'}'", "'eventually'", "a name"."""
    if kind in WORDS:
        return WORDS[kind]
    if kind in PUNCTUATION:
        return f"'{PUNCTUATION[kind]}'"
    return f"'{kind.lower()}'"


def token_phrase(tok: Token) -> str:
    """The token that was found: "name 'foo'", "keyword 'goal'", "'}'", "the end of the line"."""
    kind = tok.type
    text = str(tok)
    if len(text) > 24:
        text = text[:21] + "..."
    if kind == "NAME":
        return f"name '{text}'"
    if kind in KEYWORDS:
        return f"keyword '{text}'"
    if kind == "NUMBER":
        return f"number '{text}'"
    if kind == "STRING":
        return f"string {text}"
    if kind == "_NL":
        return "the end of the line"
    if kind == "$END":
        return "the end of the file"
    return terminal_word(kind)


def expected_phrase(accepts: set[str]) -> str:
    """'expected' words for a set of acceptable terminals, grouped and ordered."""
    remaining = set(accepts) - {"$END"}
    words: list[str] = []
    for marker, members, phrase in GROUPS:
        if marker <= remaining:
            words.append(phrase)
            remaining -= members
    # After a complete expression every operator could follow: those are not worth listing.
    if {"PLUS", "STAR"} <= remaining and (words or remaining - OPERATORS):
        remaining -= OPERATORS
    if {"_NL", "_SEMI"} <= remaining:
        remaining -= {"_NL", "_SEMI"}
        words.append("';' or a new line")
    rank = {k: i for i, k in enumerate(_ORDER)}
    ordered = sorted(remaining, key=lambda k: (rank.get(k, len(rank)), terminal_word(k)))
    words.extend(terminal_word(k) for k in ordered)
    if not words:
        return "nothing more"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _after(prev: Token) -> Span:
    """A one-column span just after a token (where a missing token belongs)."""
    line = prev.end_line or prev.line or 1
    col = prev.end_column or prev.column or 1
    return Span(line, col, line, col + 1)


def _wants_a_name(tok: Token, accepts: set[str]) -> bool:
    """A keyword where a name (not an expression) belongs: worth saying it is reserved."""
    return tok.type in KEYWORDS and "NAME" in accepts and "NUMBER" not in accepts


def _is_separator(tok: Token | None) -> bool:
    return tok is None or tok.type in ("_NL", "_SEMI", "LBRACE")


def describe_unexpected(
    tok: Token, accepts: set[str], prev: Token | None, open_braces: list[Token]
) -> Diagnostic:
    """The diagnostic for finding `tok` where the parser accepts only `accepts`.

    `prev` is the token before it (None at the start) and `open_braces` the '{' not yet closed.
    """
    at_end = tok.type == "$END"
    code = errors.UNEXPECTED_EOF if at_end else errors.SYNTAX
    found_span = _after(prev) if at_end and prev is not None else (
        Span(tok.line or 1, tok.column or 1, tok.end_line or 1, tok.end_column or 2)
    )
    notes: tuple[str, ...] = ()

    # A block left open: the parser stops at the next declaration or at the end.
    if "RBRACE" in accepts and open_braces and (at_end or tok.type in GROUPS[0][1]):
        opener = open_braces[-1]
        what = f"'}}' to close the block opened on line {opener.line}"
        if at_end:
            return Diagnostic("error", code, f"unexpected end of file, expected {what}",
                              found_span)
        return Diagnostic("error", code, f"expected {what}, found {token_phrase(tok)}",
                          found_span)

    if tok.type == "RBRACE" and not open_braces:
        return Diagnostic("error", code, "unexpected '}': no block is open here", found_span)
    if tok.type == "EQUAL" and "EQEQ" in accepts:
        return Diagnostic("error", code, "unexpected '=': use '==' to compare", found_span)
    if tok.type == "EQUAL" and "ASSIGN" in accepts:
        return Diagnostic("error", code, "unexpected '=': use ':=' to assign", found_span)
    if tok.type == "ASSIGN" and "EQEQ" in accepts:
        return Diagnostic("error", code, "unexpected ':=': use '==' to compare", found_span)
    if tok.type == "PIPE" and "OR" in accepts:
        return Diagnostic("error", code, "unexpected '|': write 'or'", found_span)

    if tok.type in COMPARISONS and prev is not None and "_NL" in accepts:
        return Diagnostic("error", code, f"unexpected {token_phrase(tok)}: comparisons do not "
                          "chain (write 'a < b and b < c')", found_span)

    expected = expected_phrase(accepts)
    if prev is not None and not _is_separator(prev):
        after = f"'{prev!s}'" if prev.type != "STRING" else str(prev)
        ends_here = "_NL" in accepts or "_SEMI" in accepts
        on_later_line = at_end or tok.type == "_NL" or (tok.line or 0) > (prev.end_line or 0)
        if ends_here and not on_later_line and {"COMMA", "PIPE"} <= accepts:
            return Diagnostic("error", errors.SYNTAX,
                              f"expected ',' (then), '|' (or) or the end of the outline after "
                              f"{after}", _after(prev), (f"found {token_phrase(tok)}",))
        if ends_here and not on_later_line:
            # Two statements on one line, or a statement that goes on too long.
            return Diagnostic("error", errors.SYNTAX,
                              f"expected ';' or a new line after {after}", _after(prev),
                              (f"found {token_phrase(tok)}",))
        if ends_here and tok.type not in ("$END", "_NL"):
            # The statement was complete; the next line starts with a token no statement
            # can start with.
            return Diagnostic("error", code, f"unexpected {token_phrase(tok)}", found_span)
        if on_later_line:
            message = f"expected {expected} after {after}"
            if at_end:
                message = f"unexpected end of file, {message}"
            return Diagnostic("error", code, message, _after(prev))
        if _wants_a_name(tok, accepts):
            notes = (f"'{tok}' is a reserved word",)
        return Diagnostic("error", code,
                          f"expected {expected} after {after}, found {token_phrase(tok)}",
                          found_span, notes)
    if at_end:
        return Diagnostic("error", code, f"unexpected end of file, expected {expected}",
                          found_span)
    if _wants_a_name(tok, accepts):
        notes = (f"'{tok}' is a reserved word",)
    return Diagnostic("error", code, f"unexpected {token_phrase(tok)}, expected {expected}",
                      found_span, notes)
