"""The canonical text of a spec: `format_spec(ast.Spec) -> str` (what `tmpc fmt` prints).

Layout: one statement per line, two-space indentation inside `{ }` blocks, a blank line
around workspace/robot/agent blocks, the author's single blank lines kept elsewhere,
parentheses only where precedence needs them, numbers in their source spelling. An action
whose body fits on one line is printed `{ pre ...; eff ... }`, otherwise one clause per line.

Comments are not part of the tree's meaning, but `parse` keeps them on `Spec.comments` with
their positions, and this printer puts each one back: a comment on its own line before the
statement that follows it, a comment at the end of a line after that line's statement. A
tree built without source positions simply has no comments.

`parse(format_spec(t)) == t` for every tree the parser produces, and format_spec is
idempotent on its own output.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import NoReturn

from tmpdsl.source import Span
from tmpdsl.syntax import ast

INDENT = "  "
MAX_INLINE = 100

# ---------------------------------------------------------------- expressions

# Lowest to highest, as in grammar/tmp.lark.
_BINARY_PREC = {
    "implies": 1, "or": 2, "and": 3,
    "==": 5, "!=": 5, "<": 5, "<=": 5, ">": 5, ">=": 5,
    "+": 7, "-": 7, "*": 8, "/": 8,
}
_NOT, _COMPARE, _IN, _SUM, _UNARY, _POSTFIX, _ATOM = 4, 5, 6, 7, 9, 10, 11


def _unreachable(node: object) -> NoReturn:
    raise TypeError(f"the printer does not know {type(node).__name__}")


def number_text(num: ast.Number) -> str:
    """The number's source spelling when it has one that matches its value."""
    if num.text:
        try:
            if float(num.text) == float(num.value):
                return num.text
        except ValueError:
            pass
    if isinstance(num.value, bool):
        return str(int(num.value))
    return str(num.value) if isinstance(num.value, int) else repr(num.value)


def _precedence(e: ast.Expr) -> int:
    if isinstance(e, ast.Binary):
        return _BINARY_PREC[e.op]
    if isinstance(e, ast.Unary):
        return _NOT if e.op == "not" else _UNARY
    if isinstance(e, ast.InRegion):
        return _IN
    if isinstance(e, ast.Number):
        return _UNARY if number_text(e).startswith("-") else _ATOM
    if isinstance(e, (ast.Index, ast.Attr, ast.Call)):
        return _POSTFIX
    return _ATOM


def format_expr(e: ast.Expr, min_prec: int = 0) -> str:
    """An expression, parenthesized if its precedence is below `min_prec`."""
    text = _expr(e)
    return f"({text})" if _precedence(e) < min_prec else text


# Operators whose mix reads better with the parentheses a user wrote, though precedence
# makes them unnecessary: `(a and b) or c`, `a + (b * c)`.
_MIXED_READING = ({"implies", "or", "and"}, {"+", "-", "*", "/"})


def _operand(e: ast.Expr, min_prec: int, parent_op: str) -> str:
    """An operand of `parent_op`: parenthesized where precedence needs it, and where the
    user parenthesized a different operator of the same family (kept for reading)."""
    if isinstance(e, ast.Binary) and e.parenthesized and e.op != parent_op and any(
            {e.op, parent_op} <= family for family in _MIXED_READING):
        return f"({_expr(e)})"
    return format_expr(e, min_prec)


def _expr(e: ast.Expr) -> str:
    if isinstance(e, ast.Name):
        return e.ident
    if isinstance(e, ast.Bool):
        return "true" if e.value else "false"
    if isinstance(e, ast.Number):
        return number_text(e)
    if isinstance(e, ast.Binary):
        p = _BINARY_PREC[e.op]
        if e.op == "implies":  # right-associative
            left, right = _operand(e.left, p + 1, e.op), _operand(e.right, p, e.op)
        elif p == _COMPARE:  # non-associative
            left, right = _operand(e.left, p + 1, e.op), _operand(e.right, p + 1, e.op)
        else:
            left, right = _operand(e.left, p, e.op), _operand(e.right, p + 1, e.op)
        return f"{left} {e.op} {right}"
    if isinstance(e, ast.Unary):
        if e.op == "not":
            # `not (x in r)`, `not (a == b)`: kept as written, `not x in r` misleads
            kept = isinstance(e.operand, (ast.Binary, ast.InRegion)) and \
                e.operand.parenthesized and _precedence(e.operand) > _NOT
            return "not " + (f"({_expr(e.operand)})" if kept else format_expr(e.operand, _NOT))
        operand = _expr(e.operand)
        # `-(2)` keeps a unary minus on a literal apart from the literal `-2`; `-(-x)`
        # keeps two minus signs from reading as `--`.
        if (_precedence(e.operand) < _UNARY or isinstance(e.operand, ast.Number)
                or operand.startswith("-")):
            operand = f"({operand})"
        return "-" + operand
    if isinstance(e, ast.InRegion):
        return f"{format_expr(e.subject, _SUM)} in {e.region.ident}"
    if isinstance(e, ast.Attr):
        return f"{format_expr(e.base, _POSTFIX)}.{e.attr}"
    if isinstance(e, ast.Index):
        return f"{e.base.ident}[{format_expr(e.index)}]"
    if isinstance(e, ast.Call):
        return f"{e.func}({', '.join(format_expr(a) for a in e.args)})"
    _unreachable(e)


# ---------------------------------------------------------------- shared pieces


def _point(p: ast.Point) -> str:
    return f"({format_expr(p.x)}, {format_expr(p.y)})"


def _rect(r: ast.Rect) -> str:
    return f"{_point(r.lo)} .. {_point(r.hi)}"


def _enum(t: ast.EnumType) -> str:
    return "{" + ", ".join(v.ident for v in t.values) + "}"


def format_type(t: ast.TypeExpr) -> str:
    if isinstance(t, ast.BoolType):
        return "bool"
    if isinstance(t, ast.RangeType):
        step = "" if t.step is None else f" step {format_expr(t.step, _SUM)}"
        return f"{format_expr(t.lo, _SUM)}..{format_expr(t.hi, _SUM)}{step}"
    if isinstance(t, ast.EnumType):
        return _enum(t)
    if isinstance(t, ast.NamedType):
        return t.name.ident
    _unreachable(t)


def _quote(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + escaped.replace("\n", "\\n").replace("\t", "\\t") + '"'


def _assign(a: ast.Assign) -> str:
    return f"{format_expr(a.target, _POSTFIX)} {a.op} {format_expr(a.value)}"


# ---------------------------------------------------------------- outlines

_ALT, _SEQ, _REPEAT, _OATOM = 1, 2, 3, 4


def _regex_prec(r: ast.Regex) -> int:
    if isinstance(r, ast.OAlt):
        return _ALT
    if isinstance(r, ast.OSeq):
        return _SEQ
    if isinstance(r, ast.ORepeat):
        return _REPEAT
    return _OATOM


def format_regex(r: ast.Regex, min_prec: int = 0) -> str:
    text = _regex(r)
    return f"({text})" if _regex_prec(r) < min_prec else text


def _regex(r: ast.Regex) -> str:
    if isinstance(r, ast.OAlt):
        return " | ".join(format_regex(i, _ALT + 1) for i in r.items)
    if isinstance(r, ast.OSeq):
        return ", ".join(format_regex(i, _SEQ + 1) for i in r.items)
    if isinstance(r, ast.ORepeat):
        return format_regex(r.body, _REPEAT) + r.op
    if isinstance(r, ast.OAction):
        if r.args is None:
            return r.name.ident
        args = ", ".join(f"?{a.name}" if isinstance(a, ast.Unknown) else format_expr(a)
                         for a in r.args)
        return f"{r.name.ident}({args})"
    _unreachable(r)


# ---------------------------------------------------------------- one-line statements


def _line(item: object) -> str:
    """The text of a statement that always fits on one line."""
    if isinstance(item, ast.ParamDecl):
        return f"param {item.name.ident} = {format_expr(item.value)}"
    if isinstance(item, ast.TypeDecl):
        return f"type {item.name.ident} = {_enum(item.values)}"
    if isinstance(item, ast.Bounds):
        return f"bounds {_rect(item.rect)}"
    if isinstance(item, ast.RegionDecl):
        text = f"region {item.name.ident} = rect {_rect(item.rect)}"
        if item.cells is not None:
            cols, rows = item.cells
            text += f" cells {format_expr(cols, _SUM)} x {format_expr(rows, _SUM)}"
        return text
    if isinstance(item, ast.ObstacleDecl):
        text = f"obstacle {item.name.ident} = box {_rect(item.rect)}"
        return text + (f" height {format_expr(item.height)}" if item.height is not None else "")
    if isinstance(item, ast.BodyDisc):
        return f"body disc {format_expr(item.radius)}"
    if isinstance(item, ast.BodyUrdf):
        return f"body urdf {_quote(item.path)}"
    if isinstance(item, ast.RoadmapPrm):
        text = f"roadmap prm {format_expr(item.count)} seed {format_expr(item.seed)}"
        text += _connect(item.connect)
        return text + (f" range {format_expr(item.range)}" if item.range is not None else "")
    if isinstance(item, ast.RoadmapGrid):
        return f"roadmap grid {format_expr(item.size)}" + _connect(item.connect)
    if isinstance(item, ast.RoadmapNone):
        return "roadmap none"
    if isinstance(item, ast.PlaceDecl):
        text = f"place {item.name.ident} = {_point(item.point)}"
        return text + (f" facing {format_expr(item.facing)}" if item.facing is not None else "")
    if isinstance(item, ast.LinkDecl):
        return f"link {item.a.ident} -- {item.b.ident}"
    if isinstance(item, ast.StartPlace):
        return f"start {item.place.ident}"
    if isinstance(item, ast.StartIn):
        return f"start in {item.region.ident}"
    if isinstance(item, ast.StartAt):
        return f"start at ({format_expr(item.col)}, {format_expr(item.row)})"
    if isinstance(item, ast.Moves):
        return f"moves in {item.region.ident} step {format_expr(item.step)}"
    if isinstance(item, ast.VarDecl):
        text = f"var {item.name.ident}: {format_type(item.type)}"
        return text + (f" = {format_expr(item.init)}" if item.init is not None else "")
    if isinstance(item, ast.OutlineDecl):
        return f"outline {item.name.ident} = {format_regex(item.regex)}"
    if isinstance(item, ast.GoalDecl):
        return f"goal {item.name.ident}: {item.kind} {format_expr(item.body)}"
    if isinstance(item, ast.RequireDecl):
        return f"require {item.name.ident}: always {format_expr(item.body)}"
    if isinstance(item, ast.AssumeDecl):
        return f"assume {item.name.ident}: {item.kind} {format_expr(item.body)}"
    if isinstance(item, ast.Pre):
        return f"pre {format_expr(item.condition)}"
    if isinstance(item, ast.Eff):
        return "eff " + "; ".join(_assign(a) for a in item.assigns)
    _unreachable(item)


def _connect(connect: ast.Expr | None) -> str:
    return f" connect {format_expr(connect)}" if connect is not None else ""


def _action_header(action: ast.ActionDecl) -> str:
    text = f"action {action.name.ident}"
    if action.params:
        params = ", ".join(f"{p.name.ident}: {format_type(p.type)}" for p in action.params)
        text += f"({params})"
    return text


def _action_inline(action: ast.ActionDecl) -> str:
    if not action.body:
        return _action_header(action) + " { }"
    return _action_header(action) + " { " + "; ".join(_line(i) for i in action.body) + " }"


# ---------------------------------------------------------------- layout with comments

_BLOCKS = (ast.Workspace, ast.RobotDecl, ast.AgentDecl)


class _Printer:
    """Emits lines, putting each pending comment back before or after the statements."""

    def __init__(self, comments: Sequence[ast.Comment]):
        self.pending = sorted(comments, key=lambda c: (c.span.line, c.span.col))
        self.out: list[str] = []
        self.last_line = 0  # the last source line printed (0: none yet, or no positions)
        self.fresh = True  # nothing printed yet in the current block

    # -- comments and blank lines
    def _blank(self) -> None:
        if self.out and self.out[-1] != "":
            self.out.append("")

    def _gap_to(self, line: int) -> None:
        """A blank line when the source had one before `line` (never first in a block)."""
        if not self.fresh and self.last_line > 0 and line > self.last_line + 1:
            self._blank()

    def _leading(self, line: int, indent: str) -> None:
        """Print the comments that come before source line `line`, on their own lines."""
        self._own_lines(line, indent)
        if line > 0:
            self._gap_to(line)

    def _trailing(self, first: int, last: int) -> list[ast.Comment]:
        taken = []
        while self.pending and first <= self.pending[0].span.line <= last:
            taken.append(self.pending.pop(0))
        return taken

    def has_comments_within(self, first: int, last: int) -> bool:
        return any(first <= c.span.line <= last for c in self.pending)

    # -- statements
    def statement(self, text: str, span: Span, indent: str, next_line: int = 0) -> None:
        self._leading(span.line, indent)
        last = span.end_line - 1 if next_line and next_line == span.end_line else span.end_line
        comments = self._trailing(span.line, last) if span.line > 0 else []
        line = indent + text
        if comments:
            line += "  " + comments[0].text
        self.out.append(line)
        self.out.extend(indent + c.text for c in comments[1:])
        if span.line > 0:
            self.last_line = max(self.last_line, span.end_line)
        self.fresh = False

    def block(self, header: str, span: Span, indent: str, children: Sequence[object],
              child: Callable[[object, str, int], None], next_line: int = 0) -> None:
        """`header {`, the children one level deeper, `}`: comments kept in place."""
        first_child = _line_of(children[0]) if children else 0
        inner_comments = span.line > 0 and self.has_comments_within(span.line, span.end_line - 1)
        if not children and not inner_comments:
            self.statement(header + " { }", span, indent, next_line)
            return
        self._leading(span.line, indent)
        header_comments = []
        if span.line > 0 and (not children or first_child > span.line):
            header_comments = self._trailing(span.line, span.line)
        self.out.append(indent + header + " {" + "".join("  " + c.text for c in header_comments))
        if span.line > 0:
            self.last_line = span.line
        self.fresh = True
        inner = indent + INDENT
        for i, item in enumerate(children):
            following = _line_of(children[i + 1]) if i + 1 < len(children) else span.end_line
            child(item, inner, following)
        if span.line > 0:
            self._own_lines(span.end_line, inner)
        comments = self._trailing(span.end_line, span.end_line) if span.line > 0 else []
        self.out.append(indent + "}" + ("  " + comments[0].text if comments else ""))
        self.out.extend(indent + c.text for c in comments[1:])
        if span.line > 0:
            self.last_line = span.end_line
        self.fresh = False

    def _own_lines(self, before: int, indent: str) -> None:
        """Print the comments before source line `before` (no blank line after them)."""
        while self.pending and self.pending[0].span.line < before:
            comment = self.pending.pop(0)
            self._gap_to(comment.span.line)
            self.out.append(indent + comment.text)
            self.last_line = comment.span.line
            self.fresh = False

    # -- items
    def decl(self, item: object, indent: str, next_line: int) -> None:
        if isinstance(item, ast.Workspace):
            self.block("workspace", item.span, indent, item.items, self.simple, next_line)
        elif isinstance(item, ast.RobotDecl):
            self.block(f"robot {item.name.ident}", item.span, indent, item.items, self.member,
                       next_line)
        elif isinstance(item, ast.AgentDecl):
            header = f"agent {item.name.ident}"
            if item.count is not None:
                header += f"[{format_expr(item.count)}]"
            self.block(header, item.span, indent, item.items, self.member, next_line)
        else:
            self.simple(item, indent, next_line)

    def simple(self, item: object, indent: str, next_line: int) -> None:
        self.statement(_line(item), _span_of(item), indent, next_line)

    def member(self, item: object, indent: str, next_line: int) -> None:
        if isinstance(item, ast.ActionDecl):
            self.action(item, indent, next_line)
        else:
            self.simple(item, indent, next_line)

    def action(self, action: ast.ActionDecl, indent: str, next_line: int) -> None:
        span = action.span
        inline = _action_inline(action)
        commented = span.line > 0 and self.has_comments_within(span.line, span.end_line - 1)
        if not commented and len(indent + inline) <= MAX_INLINE:
            self.statement(inline, span, indent, next_line)
            return
        clauses: list[tuple[str, Span]] = []
        for item in action.body:
            if isinstance(item, ast.Pre):
                clauses.append((_line(item), item.span))
                continue
            for i, assign in enumerate(item.assigns):
                if i == 0:
                    start = item.span
                    clause_span = Span(start.line, start.col, assign.span.end_line,
                                       assign.span.end_col)
                    clauses.append(("eff " + _assign(assign), clause_span))
                else:
                    clauses.append(("    " + _assign(assign), assign.span))

        def clause(entry: object, inner: str, following: int) -> None:
            assert isinstance(entry, tuple)
            self.statement(entry[0], entry[1], inner, following)

        self.block(_action_header(action), span, indent, clauses, clause, next_line)


def _span_of(item: object) -> Span:
    if isinstance(item, tuple):
        return item[1]  # type: ignore[no-any-return]
    return item.span  # type: ignore[attr-defined,no-any-return]


def _line_of(item: object) -> int:
    return _span_of(item).line


@contextmanager
def _room_for_deep_expressions() -> Iterator[None]:
    """Long operator chains (`a1 + a2 + ... + a2000`) nest as deep as they are long."""
    old = sys.getrecursionlimit()
    # From 3.11 Python-to-Python calls use no C stack, so a high limit is safe.
    wanted = 50_000 if sys.version_info >= (3, 11) else 8_000
    if old < wanted:
        sys.setrecursionlimit(wanted)
    try:
        yield
    finally:
        sys.setrecursionlimit(old)


def format_spec(tree: ast.Spec) -> str:
    """The canonical text of a spec, comments included (see the module docstring)."""
    with _room_for_deep_expressions():
        return _format_spec(tree)


def _format_spec(tree: ast.Spec) -> str:
    printer = _Printer(tree.comments)
    decls = tree.decls
    for i, decl in enumerate(decls):
        if i > 0 and (isinstance(decl, _BLOCKS) or isinstance(decls[i - 1], _BLOCKS)):
            printer._blank()
        following = _line_of(decls[i + 1]) if i + 1 < len(decls) else 0
        printer.decl(decl, "", following)
    printer._own_lines(10**9, "")
    text = "\n".join(printer.out)
    return text + "\n" if text else ""
