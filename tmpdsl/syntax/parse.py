"""Parse .tmp text into the AST: `parse(Source) -> (ast.Spec | None, [Diagnostic])`.

Lark's LALR parser (grammar/tmp.lark, basic lexer) is fed token by token through a layout
pass that decides which new lines end statements; a Transformer then builds
`tmpdsl.syntax.ast` nodes, each with its Span. Syntax errors become Diagnostics worded for
spec authors (see `tmpdsl.syntax.messages`); `parse` never raises. After an error the
statement holding it (inside a block) or else its whole declaration is blanked out and the
text parsed again, so one run reports several independent errors, positions unchanged.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
import os
import re
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

# lark imports `interegular` (an optional dependency of its) whenever it is installed, only to
# check terminals for collisions while building a lexer: 50 ms of every start-up, which
# the cached parser never needs. Hide it while lark loads; `build_parser(strict=True)`, the
# grammar's own test, turns the check back on.
if "lark" not in sys.modules and "interegular" not in sys.modules:
    sys.modules["interegular"] = None  # type: ignore[assignment]  # makes the import fail
    try:
        import lark.lexer  # noqa: F401 - imported for its side effect: lark loaded
    finally:
        del sys.modules["interegular"]

from lark import Lark, Token, Tree, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken, VisitError
from lark.lexer import BasicLexer, LexerThread
from lark.visitors import Transformer_NonRecursive

from tmpdsl import errors
from tmpdsl.resources import data_dir
from tmpdsl.source import NO_SPAN, Diagnostic, Source, Span
from tmpdsl.syntax import ast
from tmpdsl.syntax.messages import KEYWORDS, describe_unexpected
from tmpdsl.tree import Struct, struct

MAX_ERRORS = 20
# Limits that keep every later stage's recursion bounded (E0105, E0311; docs/limits.md).
MAX_NESTING = 200  # levels of ( and [
MAX_STATEMENT_TOKENS = 10_000  # tokens between two statement ends (or in a declaration)
MAX_MAGNITUDE = 10**15  # of any number literal (reals still hold integers exactly)

# ---------------------------------------------------------------- building the parser


def grammar_text() -> str:
    return (data_dir("grammar") / "tmp.lark").read_text(encoding="utf-8")


def _cache_file(text: str) -> str | bool:
    """A cache file in the user's cache directory, or False when that is not writable.

    The grammar's hash and lark's version in the name pick the entry, so checkouts with
    different grammars (or lark versions) never load each other's parser.
    """
    import lark

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    directory = Path(base) / "tmpc"
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    if not os.access(directory, os.W_OK):
        return False
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    return str(directory / f"grammar-{digest}-lark{lark.__version__}.cache")


def build_parser(*, strict: bool = False, cache: bool = True) -> Lark:
    """The LALR parser of grammar/tmp.lark (strict=True turns any conflict into an error).

    With `cache`, the built parser is kept in the user's cache directory (`_cache_file`):
    building it takes about a second, loading it a few milliseconds. The cache is only an
    optimisation: an unreadable, corrupt or unwritable cache never fails a parse, and it is
    written whole or not at all (a temporary file renamed over it), so processes sharing it
    never read half a file.
    """
    if strict:
        _check_collisions()
    text = grammar_text()
    path = _cache_file(text) if cache and not strict else False
    if isinstance(path, str):
        # missing or damaged (a disk error, another lark's file): build it again
        with contextlib.suppress(Exception), open(path, "rb") as f:
            return Lark.load(f)
    parser = Lark(text, parser="lalr", lexer="basic", propagate_positions=True,
                  maybe_placeholders=True, strict=strict)
    if isinstance(path, str):
        _save_atomically(parser, path)
    return parser


def _save_atomically(parser: Lark, path: str) -> None:
    import tempfile

    directory = os.path.dirname(path)
    try:
        with tempfile.NamedTemporaryFile("wb", dir=directory, prefix=".grammar-",
                                         delete=False) as f:
            temporary = f.name
            parser.save(f)
        os.replace(temporary, path)
    except Exception:  # noqa: BLE001 - a cache we cannot write is no error of the parse
        with contextlib.suppress(OSError, UnboundLocalError):
            os.unlink(temporary)


def _check_collisions() -> None:
    """Give lark back the `interegular` that the import above hid (strict mode needs it)."""
    import interegular
    import lark.lexer

    lark.lexer.interegular = interegular  # type: ignore[attr-defined]
    lark.lexer.has_interegular = True


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    return build_parser()


@functools.lru_cache(maxsize=1)
def _lexer(parser: Lark) -> BasicLexer:
    """The parser's lexer, made once: `Lark.lex` builds a new one (terminal regexps and all)
    on every call when the parser was built for LALR, i.e. at every parse and every
    error-recovery re-parse."""
    return BasicLexer(parser.lexer_conf)


def _tokens(parser: Lark, text: str) -> Iterator[Token]:
    """What `parser.lex(text)` yields (the grammar has no post-lexer), from `_lexer`."""
    tokens: Iterator[Token] = LexerThread.from_text(_lexer(parser), text).lex(None)
    return tokens


# ---------------------------------------------------------------- layout: which new lines end statements

# Tokens that can begin a statement: a new line before any other token continues the line.
STATEMENT_STARTS = frozenset({
    "PARAM", "TYPE", "WORKSPACE", "ROBOT", "AGENT", "OUTLINE", "GOAL", "REQUIRE", "ASSUME",
    "BOUNDS", "REGION", "OBSTACLE", "BODY", "ROADMAP", "PLACE", "LINK", "START", "VAR",
    "ACTION", "MOVES", "PRE", "EFF", "NAME", "AT",
})
# Tokens after which a new line continues the statement (binary operators, commas, openers).
CONTINUES_AFTER = frozenset({
    "IMPLIES", "OR", "AND", "NOT", "EQEQ", "NOTEQ", "LESS", "LESSEQ", "MORE", "MOREEQ", "IN",
    "PLUS", "MINUS", "STAR", "SLASH", "COMMA", "DOTDOT", "DOT", "DASHDASH", "ASSIGN",
    "PLUSEQ", "MINUSEQ", "EQUAL", "COLON", "PIPE", "LBRACE", "LPAR", "LSQB",
})
# So does every keyword that needs something after it (`eventually`, `disc`, `step`, ...).
CONTINUES_AFTER |= KEYWORDS - {"AT", "TRUE", "FALSE", "NONE", "BOOL", "PLACE"}
# In an outline `*` and `+` are postfix repetitions, so they can end a line.
_OUTLINE_POSTFIX = frozenset({"STAR", "PLUS"})
SEPARATORS = frozenset({"_NL", "_SEMI"})
_CELLS_SIZE = r"x([0-9]+)"  # the patterns here are compiled on first use (re's cache)


class LayoutError(Exception):
    """A problem found while grouping tokens (a malformed number)."""

    def __init__(self, diagnostic: Diagnostic, offset: int):
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic
        self.offset = offset


def token_span(tok: Token) -> Span:
    return Span(tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


class _Pushback:
    """A token iterator with a one-token pushback, for the layout pass's lookahead."""

    def __init__(self, tokens: Iterator[Token]):
        self._tokens = tokens
        self._back: list[Token] = []

    def next(self) -> Token | None:
        if self._back:
            return self._back.pop()
        return next(self._tokens, None)

    def push(self, tok: Token) -> None:
        self._back.append(tok)


def _split_number(tok: Token, stream: _Pushback, prev: Token | None) -> list[Token]:
    """Tokens for a NUMBER: itself, or `4`, `x`, `4` for `cells 4x4`; `2abc` is an error."""
    follower = stream.next()
    if follower is None:
        return [tok]
    glued = follower.start_pos == tok.end_pos and str(follower)[:1].isalpha()
    if not glued:
        stream.push(follower)
        return [tok]
    size = re.fullmatch(_CELLS_SIZE, str(follower))
    if prev is not None and prev.type == "CELLS" and size:
        if not size.group(1):
            stream.push(follower)
            return [tok]
        start, line, col = follower.start_pos or 0, follower.line or 0, follower.column or 0
        x_tok = Token("NAME", "x", start, line, col, line, col + 1, start + 1)
        rows = Token("NUMBER", size.group(1), start + 1, line, col + 1,
                     follower.end_line, follower.end_column, follower.end_pos)
        return [tok, x_tok, rows]
    text = str(tok) + str(follower)
    span = Span(tok.line or 0, tok.column or 0, follower.end_line or 0, follower.end_column or 0)
    raise LayoutError(
        Diagnostic("error", errors.BAD_NUMBER, f"malformed number '{text}'", span),
        tok.start_pos or 0,
    )


def _too_deep(tok: Token, message: str) -> LayoutError:
    return LayoutError(Diagnostic("error", errors.TOO_DEEP, message, token_span(tok)),
                       tok.start_pos or 0)


def _check_literal(tok: Token) -> None:
    """A number literal is finite and at most MAX_MAGNITUDE (checked before `int()`, which
    refuses over 4,300 digits, and `float()`, which gives inf past 1e308)."""
    text = str(tok)
    digits = text.lstrip("0")
    big = (len(digits) > 16 if text.isdigit()
           else not math.isfinite(float(text)) or abs(float(text)) > MAX_MAGNITUDE)
    if big or (text.isdigit() and int(digits or "0") > MAX_MAGNITUDE):
        shown = text if len(text) <= 24 else f"{text[:12]}...{text[-6:]} ({len(text)} characters)"
        raise LayoutError(Diagnostic("error", errors.NUMBER_RANGE,
                                     f"number {shown} is too large: numbers are at most 10^15",
                                     token_span(tok)), tok.start_pos or 0)


def layout(tokens: Iterator[Token]) -> Iterator[Token]:
    """Drop the new lines that do not end a statement and merge runs of separators.

    A new line is a statement end only outside ( ) and [ ], after a token that can end a
    statement (not an operator, a comma or a keyword that needs an operand), and before a
    token that can start one. Brackets nested past MAX_NESTING, statements longer than
    MAX_STATEMENT_TOKENS and number literals past MAX_MAGNITUDE stop here (LayoutError), so
    no later stage recurses without bound.
    """
    stream = _Pushback(tokens)
    depth = 0
    run = 0  # tokens since the last statement end
    prev: Token | None = None
    pending: Token | None = None
    in_outline = False
    while (tok := stream.next()) is not None:
        kind = tok.type
        run += 1
        if run > MAX_STATEMENT_TOKENS:
            raise _too_deep(tok, f"statement too long: more than {MAX_STATEMENT_TOKENS:,} "
                                 "tokens; split it (a param per part, several requires)")
        if kind == "_NL":
            if depth > 0 or prev is None or prev.type in SEPARATORS:
                continue
            if prev.type in CONTINUES_AFTER and not (in_outline and prev.type in _OUTLINE_POSTFIX):
                continue
            pending = pending or tok
            continue
        if pending is not None:
            if kind in STATEMENT_STARTS:
                yield pending
                prev = pending
                in_outline = False
                run = 1
            pending = None
        if kind == "_SEMI":
            if prev is None or prev.type in SEPARATORS or prev.type == "LBRACE":
                continue
            if depth == 0:
                in_outline = False
                run = 0
        elif kind in ("LBRACE", "RBRACE"):
            run = 0
        elif kind in ("LPAR", "LSQB"):
            depth += 1
            if depth > MAX_NESTING:
                raise _too_deep(tok, f"brackets nested too deeply: more than {MAX_NESTING} "
                                     "levels of ( and [")
        elif kind in ("RPAR", "RSQB"):
            depth = max(0, depth - 1)
        elif kind == "OUTLINE":
            in_outline = True
        elif kind == "NUMBER":
            _check_literal(tok)
            *first, tok = _split_number(tok, stream, prev)
            yield from first
        yield tok
        prev = tok


# ---------------------------------------------------------------- comments


def scan_comments(text: str) -> tuple[ast.Comment, ...]:
    """Every `# ...` comment outside strings, with its span (strings never span lines)."""
    found: list[ast.Comment] = []
    for lineno, line in enumerate(text.split("\n"), start=1):
        if "#" not in line:
            continue
        in_string = False
        i = 0
        while i < len(line):
            ch = line[i]
            if in_string:
                if ch == "\\":
                    i += 2
                    continue
                if ch == '"':
                    in_string = False
            elif ch == '"':
                in_string = True
            elif ch == "#":
                body = line[i:].rstrip()
                found.append(ast.Comment(body, Span(lineno, i + 1, lineno, i + 1 + len(body))))
                break
            i += 1
    return tuple(found)


# ---------------------------------------------------------------- tree -> AST


def _meta_span(meta: Any) -> Span:
    if getattr(meta, "empty", True):
        return NO_SPAN
    return Span(meta.line, meta.column, meta.end_line, meta.end_column)


def _number(text: str) -> int | float:
    if text.isdigit():
        return int(text)
    return float(text)


def _unquote(tok: Token) -> str:
    body = str(tok)[1:-1]
    return re.sub(r"\\(.)", lambda m: {"n": "\n", "t": "\t"}.get(m.group(1), m.group(1)), body)


@struct
class _EffStart(Struct):
    first: ast.Assign
    span: Span


@v_args(meta=True)
class _Builder(Transformer_NonRecursive):  # type: ignore[type-arg]
    """Lark parse tree -> `ast` nodes. Problems the grammar cannot express go to `problems`."""

    def __init__(self) -> None:
        super().__init__(visit_tokens=False)
        self.problems: list[Diagnostic] = []

    def _problem(self, message: str, span: Span) -> None:
        self.problems.append(Diagnostic("error", errors.SYNTAX, message, span))

    # -- top level
    def start(self, meta: Any, decls: list[Any]) -> ast.Spec:
        return ast.Spec(tuple(decls), _meta_span(meta))

    def name(self, meta: Any, ch: list[Token]) -> ast.Name:
        return ast.Name(str(ch[0]), token_span(ch[0]))

    def param_decl(self, meta: Any, ch: list[Any]) -> ast.ParamDecl:
        return ast.ParamDecl(ch[0], ch[1], _meta_span(meta))

    def type_decl(self, meta: Any, ch: list[Any]) -> ast.TypeDecl:
        return ast.TypeDecl(ch[0], ch[1], _meta_span(meta))

    # -- workspace
    def workspace(self, meta: Any, ch: list[Any]) -> ast.Workspace:
        return ast.Workspace(tuple(ch), _meta_span(meta))

    def bounds(self, meta: Any, ch: list[Any]) -> ast.Bounds:
        return ast.Bounds(ch[0], _meta_span(meta))

    def region(self, meta: Any, ch: list[Any]) -> ast.RegionDecl:
        return ast.RegionDecl(ch[0], ch[1], ch[2], _meta_span(meta))

    def cells(self, meta: Any, ch: list[Any]) -> tuple[ast.Expr, ast.Expr]:
        cols, cross, rows = ch
        if str(cross) != "x":
            self._problem(
                f"expected 'x' between the column and row counts, found name '{cross}'",
                token_span(cross),
            )
        return (cols, rows)

    def obstacle(self, meta: Any, ch: list[Any]) -> ast.ObstacleDecl:
        return ast.ObstacleDecl(ch[0], ch[1], ch[2], _meta_span(meta))

    def rect(self, meta: Any, ch: list[Any]) -> ast.Rect:
        return ast.Rect(ch[0], ch[1], _meta_span(meta))

    def point(self, meta: Any, ch: list[Any]) -> ast.Point:
        return ast.Point(ch[0], ch[1], _meta_span(meta))

    # -- robot
    def robot(self, meta: Any, ch: list[Any]) -> ast.RobotDecl:
        return ast.RobotDecl(ch[0], tuple(ch[1:]), _meta_span(meta))

    def body_disc(self, meta: Any, ch: list[Any]) -> ast.BodyDisc:
        return ast.BodyDisc(ch[0], _meta_span(meta))

    def body_urdf(self, meta: Any, ch: list[Token]) -> ast.BodyUrdf:
        return ast.BodyUrdf(_unquote(ch[0]), _meta_span(meta))

    def roadmap_prm(self, meta: Any, ch: list[Any]) -> ast.RoadmapPrm:
        return ast.RoadmapPrm(ch[0], ch[1], ch[2], _meta_span(meta), range=ch[3])

    def roadmap_grid(self, meta: Any, ch: list[Any]) -> ast.RoadmapGrid:
        return ast.RoadmapGrid(ch[0], ch[1], _meta_span(meta))

    def roadmap_none(self, meta: Any, ch: list[Any]) -> ast.RoadmapNone:
        return ast.RoadmapNone(_meta_span(meta))

    def connect(self, meta: Any, ch: list[Any]) -> ast.Expr:
        return ch[0]  # type: ignore[no-any-return]

    def reach(self, meta: Any, ch: list[Any]) -> ast.Expr:
        return ch[0]  # type: ignore[no-any-return]

    def place(self, meta: Any, ch: list[Any]) -> ast.PlaceDecl:
        return ast.PlaceDecl(ch[0], ch[1], ch[2], _meta_span(meta))

    def link(self, meta: Any, ch: list[Any]) -> ast.LinkDecl:
        return ast.LinkDecl(ch[0], ch[1], _meta_span(meta))

    def start_place(self, meta: Any, ch: list[Any]) -> ast.StartPlace:
        return ast.StartPlace(ch[0], _meta_span(meta))

    def var_decl(self, meta: Any, ch: list[Any]) -> ast.VarDecl:
        return ast.VarDecl(ch[0], ch[1], ch[2], _meta_span(meta))

    def action(self, meta: Any, ch: list[Any]) -> ast.ActionDecl:
        name, params, *items = ch
        body: list[ast.ActionItem] = []
        effect: list[ast.Assign] = []
        effect_span: Span | None = None

        def close() -> None:
            nonlocal effect, effect_span
            if effect_span is not None:
                body.append(ast.Eff(tuple(effect), effect_span.merge(effect[-1].span)))
            effect, effect_span = [], None

        for item in items:
            if isinstance(item, ast.Pre):
                close()
                body.append(item)
            elif isinstance(item, _EffStart):
                close()
                effect, effect_span = [item.first], item.span
            elif effect_span is None:
                self._problem("an assignment in an action needs 'eff' before it", item.span)
            else:
                effect.append(item)
        close()
        return ast.ActionDecl(name, params or (), tuple(body), _meta_span(meta))

    def params(self, meta: Any, ch: list[Any]) -> tuple[ast.ActionParam, ...]:
        return tuple(c for c in ch if c is not None)

    def action_param(self, meta: Any, ch: list[Any]) -> ast.ActionParam:
        return ast.ActionParam(ch[0], ch[1], _meta_span(meta))

    def pre(self, meta: Any, ch: list[Any]) -> ast.Pre:
        return ast.Pre(ch[0], _meta_span(meta))

    def eff(self, meta: Any, ch: list[Any]) -> _EffStart:
        return _EffStart(ch[0], _meta_span(meta))

    def assign(self, meta: Any, ch: list[Any]) -> ast.Assign:
        return ast.Assign(ch[0], ch[1], ch[2], _meta_span(meta))

    def assign_op(self, meta: Any, ch: list[Token]) -> str:
        return str(ch[0])

    # -- types
    def bool_type(self, meta: Any, ch: list[Any]) -> ast.BoolType:
        return ast.BoolType(_meta_span(meta))

    def range_type(self, meta: Any, ch: list[Any]) -> ast.RangeType:
        return ast.RangeType(ch[0], ch[1], _meta_span(meta), ch[2] if len(ch) > 2 else None)

    def enum_type(self, meta: Any, ch: list[Any]) -> ast.EnumType:
        return ast.EnumType(tuple(ch), _meta_span(meta))

    def named_type(self, meta: Any, ch: list[Any]) -> ast.NamedType:
        return ast.NamedType(ch[0], _meta_span(meta))

    def place_type(self, meta: Any, ch: list[Any]) -> ast.NamedType:
        span = _meta_span(meta)
        return ast.NamedType(ast.Name("place", span), span)

    # -- agents
    def agent(self, meta: Any, ch: list[Any]) -> ast.AgentDecl:
        return ast.AgentDecl(ch[0], ch[1], tuple(ch[2:]), _meta_span(meta))

    def moves(self, meta: Any, ch: list[Any]) -> ast.Moves:
        return ast.Moves(ch[0], ch[1], _meta_span(meta))

    def start_in(self, meta: Any, ch: list[Any]) -> ast.StartIn:
        return ast.StartIn(ch[0], _meta_span(meta))

    def start_at(self, meta: Any, ch: list[Any]) -> ast.StartAt:
        return ast.StartAt(ch[0], ch[1], _meta_span(meta))

    # -- task
    def outline(self, meta: Any, ch: list[Any]) -> ast.OutlineDecl:
        return ast.OutlineDecl(ch[0], ch[1], _meta_span(meta))

    def oalt(self, meta: Any, ch: list[Any]) -> ast.OAlt:
        return ast.OAlt(tuple(ch), _meta_span(meta))

    def oseq(self, meta: Any, ch: list[Any]) -> ast.OSeq:
        return ast.OSeq(tuple(ch), _meta_span(meta))

    def orepeat(self, meta: Any, ch: list[Any]) -> ast.ORepeat:
        return ast.ORepeat(ch[0], ch[1], _meta_span(meta))

    def repeat_op(self, meta: Any, ch: list[Token]) -> str:
        return str(ch[0])

    def oaction_bare(self, meta: Any, ch: list[Any]) -> ast.OAction:
        return ast.OAction(ch[0], None, _meta_span(meta))

    def oaction_args(self, meta: Any, ch: list[Any]) -> ast.OAction:
        return ast.OAction(ch[0], tuple(c for c in ch[1:] if c is not None), _meta_span(meta))

    def unknown(self, meta: Any, ch: list[Token]) -> ast.Unknown:
        return ast.Unknown(str(ch[0]), _meta_span(meta))

    def goal_eventually(self, meta: Any, ch: list[Any]) -> ast.GoalDecl:
        return ast.GoalDecl(ch[0], "eventually", ch[1], _meta_span(meta))

    def goal_recurrence(self, meta: Any, ch: list[Any]) -> ast.GoalDecl:
        return ast.GoalDecl(ch[0], "always eventually", ch[1], _meta_span(meta))

    def require(self, meta: Any, ch: list[Any]) -> ast.RequireDecl:
        return ast.RequireDecl(ch[0], ch[1], _meta_span(meta))

    def assume_initially(self, meta: Any, ch: list[Any]) -> ast.AssumeDecl:
        return ast.AssumeDecl(ch[0], "initially", ch[1], _meta_span(meta))

    def assume_always(self, meta: Any, ch: list[Any]) -> ast.AssumeDecl:
        return ast.AssumeDecl(ch[0], "always", ch[1], _meta_span(meta))

    def assume_fairness(self, meta: Any, ch: list[Any]) -> ast.AssumeDecl:
        return ast.AssumeDecl(ch[0], "always eventually", ch[1], _meta_span(meta))

    # -- expressions
    def binary(self, meta: Any, ch: list[Any]) -> ast.Binary:
        left, op, right = ch
        return ast.Binary(str(op), left, right, _meta_span(meta))  # type: ignore[arg-type]

    comp_op = add_op = mul_op = assign_op

    def unary(self, meta: Any, ch: list[Any]) -> ast.Unary:
        return ast.Unary("not", ch[1], _meta_span(meta))

    def neg(self, meta: Any, ch: list[Any]) -> ast.Expr:
        operand = ch[1]
        span = _meta_span(meta)
        # `-2` is one literal; `-(2)` and `- -2` stay a unary minus (so printing is exact).
        if (
            isinstance(operand, ast.Number)
            and not operand.text.startswith("-")
            and (operand.span.end_line, operand.span.end_col) == (span.end_line, span.end_col)
        ):
            return ast.Number(-operand.value, "-" + operand.text, span)
        return ast.Unary("-", operand, span)

    def in_region(self, meta: Any, ch: list[Any]) -> ast.InRegion:
        return ast.InRegion(ch[0], ch[1], _meta_span(meta))

    def attr(self, meta: Any, ch: list[Any]) -> ast.Attr:
        return ast.Attr(ch[0], str(ch[1]), _meta_span(meta), token_span(ch[1]))

    def index(self, meta: Any, ch: list[Any]) -> ast.Index:
        return ast.Index(ch[0], ch[1], _meta_span(meta))

    def call(self, meta: Any, ch: list[Any]) -> ast.Call:
        func = ch[0]
        args = tuple(c for c in ch[1:] if c is not None)
        return ast.Call(str(func), args, _meta_span(meta), token_span(func))

    def paren(self, meta: Any, ch: list[Any]) -> ast.Expr:
        inner = next(c for c in ch if not isinstance(c, Token))
        if isinstance(inner, (ast.Binary, ast.InRegion)):  # for `tmpc fmt`; the same tree
            return replace(inner, parenthesized=True)
        return inner  # type: ignore[no-any-return]

    def at_name(self, meta: Any, ch: list[Any]) -> ast.Name:
        return ast.Name("at", _meta_span(meta))

    def number(self, meta: Any, ch: list[Token]) -> ast.Number:
        text = str(ch[0])
        return ast.Number(_number(text), text, token_span(ch[0]))

    def true(self, meta: Any, ch: list[Any]) -> ast.Bool:
        return ast.Bool(True, _meta_span(meta))

    def false(self, meta: Any, ch: list[Any]) -> ast.Bool:
        return ast.Bool(False, _meta_span(meta))


# ---------------------------------------------------------------- driving the parser


class _Failure(Exception):
    """A syntax error at `offset`; `statement_start` is set when the error lies in a
    statement inside a block, so recovery can skip just that statement."""

    def __init__(self, diagnostic: Diagnostic, offset: int, statement_start: int | None = None):
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic
        self.offset = offset
        self.statement_start = statement_start


def _parse_tree(parser: Lark, text: str) -> Tree[Token]:
    """Feed the laid-out tokens to the LALR parser; a syntax error raises `_Failure`."""
    interactive = parser.parse_interactive()
    prev: Token | None = None
    open_braces: list[Token] = []
    statement_start = 0  # where the statement being read began (after `;`, a new line, `{`)
    tokens = layout(_tokens(parser, text))
    try:
        for tok in tokens:
            try:
                interactive.feed_token(tok)
            except UnexpectedToken as e:
                diag = describe_unexpected(tok, _accepts(interactive, e), prev, open_braces)
                inside = bool(open_braces) and tok.type not in _NO_STATEMENT_RECOVERY
                raise _Failure(diag, tok.start_pos or 0,
                               statement_start if inside else None) from None
            if tok.type == "LBRACE":
                open_braces.append(tok)
            elif tok.type == "RBRACE" and open_braces:
                open_braces.pop()
            if tok.type in ("_NL", "_SEMI", "LBRACE", "RBRACE"):
                statement_start = tok.end_pos or 0
            prev = tok
        try:
            tree: Tree[Token] = interactive.feed_eof(prev)  # lark leaves it unannotated
            return tree
        except UnexpectedToken as e:
            end = Token("$END", "", len(text))
            diag = describe_unexpected(end, _accepts(interactive, e), prev, open_braces)
            raise _Failure(diag, len(text)) from None
    except UnexpectedCharacters as e:
        raise _Failure(_bad_character(e, text), e.pos_in_stream or 0) from None
    except LayoutError as e:
        raise _Failure(e.diagnostic, e.offset) from None


# Where a block was probably left open: skip the whole declaration instead of a statement.
_NO_STATEMENT_RECOVERY = frozenset({
    "RBRACE", "PARAM", "TYPE", "WORKSPACE", "ROBOT", "AGENT", "OUTLINE", "GOAL", "REQUIRE",
    "ASSUME",
})


def _accepts(interactive: Any, e: UnexpectedToken) -> set[str]:
    try:
        accepts = set(interactive.accepts())
    except UnexpectedInput:
        accepts = set()
    return accepts or set(e.expected)


def _bad_character(e: UnexpectedCharacters, text: str) -> Diagnostic:
    pos = e.pos_in_stream or 0
    ch = text[pos] if pos < len(text) else ""
    span = Span.point(e.line, e.column)
    if ch == '"':
        line_end = text.find("\n", pos)
        line_end = len(text) if line_end < 0 else line_end
        span = Span(e.line, e.column, e.line, e.column + len(text[pos:line_end].rstrip()))
        return Diagnostic("error", errors.BAD_STRING, "unterminated string", span,
                          ("a string ends with '\"' on the same line",))
    shown = ch if ch.isprintable() else repr(ch)[1:-1]
    hint = _CHARACTER_HINTS.get(text[pos:pos + 2]) or _CHARACTER_HINTS.get(ch)
    quoted = f'"{shown}"' if shown == "'" else f"'{shown}'"
    return Diagnostic("error", errors.SYNTAX, f"unexpected character {quoted}", span,
                      (hint,) if hint else ())


# What an author used to other languages probably meant.
_CHARACTER_HINTS = {
    "&&": "write 'and'", "&": "write 'and'", "!": "write 'not' (or '!=' to compare)",
    "'": 'strings are written "..."', "%": "there is no '%' operator",
}


_DECL_START = r"^[ \t]*(param|type|workspace|robot|agent|outline|goal|require|assume)\b"


def _blank_declaration(text: str, offset: int) -> str | None:
    """The text with the declaration holding `offset` blanked out (newlines kept), or None.

    Declarations are found by their keyword at the start of a line, which holds even when the
    error is a missing '}' (the next declaration's keyword is where the parser stopped).
    """
    starts = [m.start(1) for m in re.finditer(_DECL_START, text, re.MULTILINE)]
    before = [s for s in starts if s < offset]
    begin = before[-1] if before else 0
    if offset in starts:
        end = offset
    else:
        after = [s for s in starts if s > offset]
        end = after[0] if after else len(text)
    if end <= begin:
        return None
    blanked = re.sub(r"[^\n]", " ", text[begin:end])
    return text[:begin] + blanked + text[end:]


def _statement_end(text: str, start: int, offset: int) -> int | None:
    """Where the statement that began at `start` and holds `offset` ends: the first `;`, new
    line or unmatched `}` past `offset` outside brackets; None if the brackets never close."""
    depth = braces = 0
    i = start
    while i < len(text):
        ch = text[i]
        if ch == '"':
            close = text.find('"', i + 1)
            i = close if close >= 0 else len(text)
        elif ch == "#":
            i = text.find("\n", i)
            if i < 0:
                return len(text) if depth == braces == 0 else None
            continue
        elif ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif ch == "{":
            braces += 1
        elif ch == "}":
            if braces == 0:
                return i if i >= offset and depth == 0 else None
            braces -= 1
        elif ch in ";\n" and depth <= 0 and braces == 0 and i >= offset:
            return i
        i += 1
    return len(text) if depth == braces == 0 else None


def _blank_statement(text: str, start: int, offset: int) -> str | None:
    """The text with the statement holding `offset` blanked out, or None when its end is
    unclear (then the whole declaration is skipped)."""
    end = _statement_end(text, start, offset)
    if end is None or not text[start:end].strip():
        return None
    return text[:start] + re.sub(r"[^\n]", " ", text[start:end]) + text[end:]


def _declaration_starts(text: str) -> list[int]:
    """Where each top-level declaration's line begins (the keyword heuristic of
    `_blank_declaration`)."""
    return [m.start() for m in re.finditer(_DECL_START, text, re.MULTILINE)]


def _recover(parser: Lark, text: str, first: _Failure, diagnostics: list[Diagnostic]) -> None:
    """Collect further syntax errors after `first` without re-parsing the whole file per
    error: the declaration that failed is re-parsed alone (its bad statement blanked, as
    before), then every later declaration alone, each padded with new lines so that line
    and column numbers stay those of the file."""
    starts = _declaration_starts(text)
    bounds = list(zip([0, *starts], [*starts, len(text)], strict=True))
    holding = max((i for i, (b, _) in enumerate(bounds) if b < first.offset or b == 0),
                  default=0)
    failure: _Failure | None = first
    for index in range(holding, len(bounds)):
        begin, end = bounds[index]
        chunk = "\n" * text.count("\n", 0, begin) + text[begin:end]
        pad = len(chunk) - (end - begin)
        if failure is None:  # a later declaration: parse it alone first
            if not text[begin:end].strip():
                continue
            try:
                _parse_tree(parser, chunk)
                continue
            except _Failure as f:
                failure = f
        else:  # the failing declaration: its offsets are the file's; move them into `chunk`
            failure.offset = failure.offset - begin + pad
            if failure.statement_start is not None:
                failure.statement_start = max(pad, failure.statement_start - begin + pad)
        last_offset = -1
        while failure is not None and len(diagnostics) < MAX_ERRORS:
            if failure.offset <= last_offset:
                break
            diagnostics.append(failure.diagnostic)
            last_offset = failure.offset
            blanked = None
            if failure.statement_start is not None:
                blanked = _blank_statement(chunk, failure.statement_start, failure.offset)
            if blanked is None:
                break  # the rest of this declaration is skipped
            chunk = blanked
            try:
                _parse_tree(parser, chunk)
                failure = None
            except _Failure as f:
                failure = f
        failure = None
        if len(diagnostics) >= MAX_ERRORS:
            return


def parse(source: Source) -> tuple[ast.Spec | None, list[Diagnostic]]:
    """Parse a spec. Returns the AST (None when there are syntax errors) and the diagnostics."""
    parser = _parser()
    text = source.text
    if text.startswith("\ufeff"):  # a byte-order mark: blank it, keeping every column
        text = " " + text[1:]
    diagnostics: list[Diagnostic] = []
    tree: Tree[Token] | None = None
    try:
        tree = _parse_tree(parser, text)
    except _Failure as failure:
        _recover(parser, text, failure, diagnostics)
    if tree is None:
        return None, diagnostics
    builder = _Builder()
    try:
        spec = builder.transform(tree)
    except VisitError as e:  # a bug in a builder method: report it as itself
        raise e.orig_exc from None
    diagnostics.extend(builder.problems)
    if diagnostics:
        return None, sorted(diagnostics, key=lambda d: (d.span.line, d.span.col))
    return ast.Spec(spec.decls, spec.span, scan_comments(source.text)), []

