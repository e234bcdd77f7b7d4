"""Policy + game + placement graph + spec -> the text of a standalone controller module.

Every decision is made here, in Python: which policy trees are written as readable nested
`if`/`match` code and which as compact encoded tables, how each robot move's effects are
computed, what the header says. The result is a flat, sorted view model that
`codegen/controller.py.j2` only formats. Spec names never become code: they reach the
module as string literals (`py_literal`), comments (`py_comment`) or mangled identifiers
(`py_identifier`), so no spec can inject code into a controller.

The emitted code is laid out the way `ruff format` lays it out (double quotes, exploded
collections with trailing commas, lines of at most `WIDTH` characters), so generated files
pass `ruff check`, `ruff format --check` and `mypy --strict` unchanged.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import jinja2

from tmpdsl import __version__, model
from tmpdsl.emit.filters import (
    WIDTH,
    Code,
    flat_literal,
    mangle,
    py_comment,
    py_float,
    py_identifier,
    py_literal,
    py_string,
)
from tmpdsl.game.game import Game
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.resources import data_dir
from tmpdsl.synth import policy as pol

READABLE_TREE_SIZE = 160  # trees up to this many nodes are written as nested if/match code
SMALL_TABLE = 24  # tables up to this many entries are written as dict literals
CHUNK = 72  # characters per line of an encoded table string
LITERAL_EDGES = 40  # roadmaps with more edges are stored as an encoded string


# ---------------------------------------------------------------- spec-level text


def _member(agent: str, index: int | None) -> str:
    return agent if index is None else f"{agent}[{index}]"


def _position_text(p: model.Position, robot: str) -> str:
    match p:
        case model.RobotPos():
            return robot
        case model.AgentPos(agent=a, index=i):
            return _member(a, i)
        case model.SelfPos():
            return "self"
        case model.PlacePos(place=e):
            return expr_text(e, robot)
        case model.RegionArea(name=n):
            return n
    raise TypeError(p)


_PREC = {"implies": 1, "or": 2, "and": 3, "not": 4, "cmp": 5, "+": 6, "-": 6, "*": 7, "/": 7}


def expr_text(e: model.Expr, robot: str = "robot", parent: int = 0) -> str:
    """A grounded expression in the spec's own syntax (for headers and explanations)."""

    def wrap(text: str, prec: int) -> str:
        return f"({text})" if prec < parent else text

    match e:
        case model.Const(value=v):
            if isinstance(v, bool):
                return "true" if v else "false"
            return str(v)
        case model.PlaceLit(name=n):
            return n
        case model.At():
            return "at"
        case model.RobotVar(name=n) | model.SelfVar(name=n):
            return n
        case model.AgentVar(agent=a, index=i, name=n):
            return f"{_member(a, i)}.{n}"
        case model.AgentCell(agent=a, index=i, axis=ax):
            return f"{_member(a, i)}.{ax}"
        case model.SelfCell(axis=ax):
            return f"self.{ax}"
        case model.ArgRef(name=n):
            return n
        case model.Not(operand=x):
            return wrap("not " + expr_text(x, robot, _PREC["not"]), _PREC["not"])
        case model.BoolOp(op=op, left=l, right=r):
            p = _PREC[op]
            return wrap(f"{expr_text(l, robot, p)} {op} {expr_text(r, robot, p + 1)}", p)
        case model.Compare(op=op, left=l, right=r):
            p = _PREC["cmp"]
            return wrap(f"{expr_text(l, robot, p + 1)} {op} {expr_text(r, robot, p + 1)}", p)
        case model.Arith(op=op, left=l, right=r):
            p = _PREC[op]
            return wrap(f"{expr_text(l, robot, p)} {op} {expr_text(r, robot, p + 1)}", p)
        case model.Neg(operand=x):
            return "-" + expr_text(x, robot, 9)
        case model.Floor(operand=x):
            return expr_text(x, robot, parent)
        case model.InRegion(subject=s, region=reg):
            return wrap(f"{_position_text(s, robot)} in {reg}", _PREC["cmp"])
        case model.Distance(a=a, b=b):
            return f"distance({_position_text(a, robot)}, {_position_text(b, robot)})"
        case model.Adjacent(place=x):
            return f"adjacent({expr_text(x, robot)})"
        case model.Length(place=x):
            return f"length({expr_text(x, robot)})"
    raise TypeError(e)


# ---------------------------------------------------------------- expressions -> Python


Kind = str  # "bool" | "int" | "real" | "str"


@dataclass
class _Lines:
    """Statements of a function body being generated (already indented)."""

    indent: int
    lines: list[str] = field(default_factory=list)
    temps: int = 0

    def temp(self) -> str:
        self.temps += 1
        return f"t{self.temps}"


class ExprCompiler:
    """Grounded `model.Expr` -> a Python expression over the index state `s`, standard
    library only; long expressions are split into temporaries so no line exceeds WIDTH."""

    def __init__(self, game: Game, const_names: Sequence[str]):
        self.game = game
        self.const = const_names
        self.place_index = {n: i for i, n in enumerate(game.geometry.place_names)}
        # Regions are referred to by their index in the module's sorted _REGIONS.
        self.region_index = {n: i for i, n in enumerate(sorted(game.geometry.regions))}

    def _slot(self, comp: int) -> str:
        return f"s[{self.const[comp]}]"

    def _component(self, name: str) -> int:
        return self.game.component_index[name]

    def kind(self, e: model.Expr) -> Kind:
        match e:
            case model.Const(value=v):
                if isinstance(v, bool):
                    return "bool"
                if isinstance(v, int):
                    return "int"
                if isinstance(v, float):
                    return "real"
                return "str"
            case model.PlaceLit() | model.At():
                return "str"
            case model.RobotVar(name=n):
                return self._label_kind(self._component(n))
            case model.AgentVar(agent=a, index=i, name=n):
                return self._label_kind(self._component(f"{_member(a, i)}.{n}"))
            case model.AgentCell() | model.Floor():
                return "int"
            case model.Not() | model.BoolOp() | model.Compare() | model.InRegion() | \
                    model.Adjacent():
                return "bool"
            case model.Arith(op=op, left=l, right=r):
                if op == "/" or "real" in (self.kind(l), self.kind(r)):
                    return "real"
                return "int"
            case model.Neg(operand=x):
                return self.kind(x)
            case model.Distance() | model.Length():
                return "real"
        raise TypeError(f"cannot compile {type(e).__name__} (not grounded?)")

    def _label_kind(self, comp: int) -> Kind:
        labels = self.game.components[comp].labels
        if isinstance(labels[0], bool):
            return "bool"
        if isinstance(labels[0], int):
            return "int"
        return "str"

    def _var(self, comp: int) -> str:
        kind = self._label_kind(comp)
        slot = self._slot(comp)
        if kind == "bool":
            return f"({slot} == 1)"
        if kind == "int":
            lo = self.game.components[comp].labels[0]
            assert isinstance(lo, int)
            if lo == 0:
                return slot
            return f"({slot} {'+' if lo > 0 else '-'} {abs(lo)})"
        if comp == self.game.at:
            return f"_PLACE_NAMES[{slot}]"
        return f"_LABELS[{self.const[comp]}][{slot}]"

    def place_index_code(self, e: model.Expr) -> str:
        if isinstance(e, model.PlaceLit):
            return str(self.place_index[e.name])
        if isinstance(e, model.At):
            return self._slot(self.game.at)
        raise TypeError(f"a place expression the controller cannot compute: {e!r}")

    def _position(self, p: model.Position) -> str:
        match p:
            case model.RobotPos():
                return f"_PLACE_RECTS[{self._slot(self.game.at)}]"
            case model.AgentPos(agent=a, index=i):
                member = _member(a, i)
                region = self.game.geometry.member_region[member]
                col = self._slot(self._component(f"{member}.col"))
                row = self._slot(self._component(f"{member}.row"))
                return f"_cell_rect({self.region_index[region]}, {col}, {row})"
            case model.PlacePos(place=e):
                return f"_PLACE_RECTS[{self.place_index_code(e)}]"
            case model.RegionArea(name=n):
                return f"_region_rect({self.region_index[n]})"
        raise TypeError(f"position {p!r} is not grounded")

    def _label_slot(self, e: model.Expr) -> tuple[str, int] | None:
        """(code of the index slot, component) for a place or enum valued reference."""
        if isinstance(e, model.At):
            return self._slot(self.game.at), self.game.at
        if isinstance(e, (model.RobotVar, model.AgentVar)):
            name = e.name if isinstance(e, model.RobotVar) else f"{_member(e.agent, e.index)}.{e.name}"
            comp = self._component(name)
            if self._label_kind(comp) == "str":
                return self._slot(comp), comp
        return None

    def _label_compare(self, l: model.Expr, r: model.Expr) -> tuple[str, int | None] | None:
        """A place/enum reference compared with a constant: compare indices, so no spec
        string appears in the code. (slot, index of the constant or None if absent)."""
        for ref, const in ((l, r), (r, l)):
            slot = self._label_slot(ref)
            if slot is None:
                continue
            if isinstance(const, model.PlaceLit):
                value: object = const.name
            elif isinstance(const, model.Const) and isinstance(const.value, str):
                value = const.value
            else:
                continue
            labels = self.game.components[slot[1]].labels
            return slot[0], labels.index(value) if value in labels else None
        return None

    def _children(self, e: model.Expr) -> list[model.Expr]:
        match e:
            case model.Not(operand=x) | model.Neg(operand=x) | model.Floor(operand=x):
                return [x]
            case model.BoolOp(left=l, right=r) | model.Compare(left=l, right=r) | \
                    model.Arith(left=l, right=r):
                return [l, r]
        return []

    def code(self, e: model.Expr, out: _Lines | None = None, hoisted: dict[int, str] | None = None
             ) -> str:
        """Python text for `e`; compound children are parenthesized. With `out`, children
        whose text is too long are assigned to temporaries first."""
        hoisted = hoisted if hoisted is not None else {}
        if id(e) in hoisted:
            return hoisted[id(e)]

        def sub(x: model.Expr) -> str:
            text = self.code(x, out, hoisted)
            if out is not None and len(text) > WIDTH - out.indent - 12 and id(x) not in hoisted:
                name = out.temp()
                out.lines.append(" " * out.indent + f"{name} = {_strip_parens(text)}")
                hoisted[id(x)] = name
                return name
            return text

        match e:
            case model.Const(value=v):
                return flat_literal(v)
            case model.PlaceLit(name=n):
                return py_string(n)
            case model.At():
                return f"_PLACE_NAMES[{self._slot(self.game.at)}]"
            case model.RobotVar(name=n):
                return self._var(self._component(n))
            case model.AgentVar(agent=a, index=i, name=n):
                return self._var(self._component(f"{_member(a, i)}.{n}"))
            case model.AgentCell(agent=a, index=i, axis=ax):
                return self._slot(self._component(f"{_member(a, i)}.{ax}"))
            case model.Not(operand=x):
                return f"(not {sub(x)})"
            case model.BoolOp(op="implies", left=l, right=r):
                return f"((not {sub(l)}) or {sub(r)})"
            case model.BoolOp(op=op, left=l, right=r):
                return f"({sub(l)} {op} {sub(r)})"
            case model.Compare(op="==" | "!=" as op, left=l, right=r) if \
                    self._label_compare(l, r) is not None:
                slot, index = self._label_compare(l, r)  # type: ignore[misc]
                if index is None:  # a value outside the domain: never equal
                    return "False" if op == "==" else "True"
                return f"({slot} {op} {index})"
            case model.Compare(op=op, left=l, right=r):
                if "real" in (self.kind(l), self.kind(r)):
                    fn = {"==": "_eq", "!=": "_ne", "<": "_lt", "<=": "_le", ">": "_gt",
                          ">=": "_ge"}[op]
                    return f"{fn}({_strip_parens(sub(l))}, {_strip_parens(sub(r))})"
                return f"({sub(l)} {op} {sub(r)})"
            case model.Arith(op=op, left=l, right=r):
                return f"({sub(l)} {op} {sub(r)})"
            case model.Neg(operand=x):
                return f"(-{sub(x)})"
            case model.Floor(operand=x):
                return f"_floor({_strip_parens(sub(x))})"
            case model.InRegion(subject=p, region=reg):
                return f"_inside({self._position(p)}, {self.region_index[reg]})"
            case model.Distance(a=a, b=b):
                return f"_distance({self._position(a)}, {self._position(b)})"
            case model.Adjacent(place=x):
                return f"(({self._slot(self.game.at)}, {self.place_index_code(x)}) in _ADJACENT)"
            case model.Length(place=x):
                return f"_length({self._slot(self.game.at)}, {self.place_index_code(x)})"
        raise TypeError(f"cannot compile {type(e).__name__} (not grounded?)")

    def assign(self, target: str, e: model.Expr, out: _Lines, wrap: str = "{}") -> None:
        """`target = wrap(e)` as one or more statements."""
        text = wrap.format(_strip_parens(self.code(e)))
        if out.indent + len(target) + 3 + len(text) <= WIDTH:
            out.lines.append(" " * out.indent + f"{target} = {text}")
            return
        if wrap != "{}":
            name = out.temp()
            self.assign(name, e, out)
            out.lines.append(" " * out.indent + f"{target} = {wrap.format(name)}")
            return
        hoisted: dict[int, str] = {}
        for child in self._children(e):
            name = out.temp()
            child_text = _strip_parens(self.code(child, out, hoisted))
            out.lines.append(" " * out.indent + f"{name} = {child_text}")
            hoisted[id(child)] = name
        text = wrap.format(_strip_parens(self.code(e, out, hoisted)))
        out.lines.append(" " * out.indent + f"{target} = {text}")


def _strip_parens(text: str) -> str:
    """Drop one pair of parentheses around a whole expression (ruff removes them on the
    right-hand side of an assignment)."""
    if not (text.startswith("(") and text.endswith(")")):
        return text
    depth = 0
    for i, ch in enumerate(text):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0 and i != len(text) - 1:
                return text
    inner = text[1:-1]
    if inner.endswith(",") or not inner:
        return text
    return inner


# ---------------------------------------------------------------- policy trees


@dataclass(frozen=True)
class CodeLine:
    """One line of generated code: indentation, code, and an optional spec-level comment
    (written after the code when it fits, above it otherwise)."""

    indent: int
    code: str
    comment: str = ""
    comment_above: bool = False


@dataclass(frozen=True)
class TableConst:
    """A module-level table a tree refers to: a small dict literal or an encoded run table."""

    name: str
    components: tuple[int, ...]
    entries: tuple[tuple[tuple[int, ...], int], ...]  # small tables only
    runs: tuple[str, ...]  # encoded lines (large tables only)
    default: int


@dataclass
class _TreeContext:
    game: Game
    const: Sequence[str]
    prefix: str  # "DECIDE" / "REGION"
    is_region: bool
    tables: list[TableConst] = field(default_factory=list)
    cellsets: list[tuple[str, tuple[tuple[int, int], ...]]] = field(default_factory=list)
    offsets: list[tuple[str, tuple[int, ...]]] = field(default_factory=list)


def _label(game: Game, comp: int, value: int) -> str:
    c = game.components[comp]
    v = c.labels[value]
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _test_code(t: pol.Test, ctx: _TreeContext) -> tuple[str, str]:
    """(Python condition, spec-level description) of a test."""
    g, k = ctx.game, ctx.const
    match t:
        case pol.Eq(component=c, value=v):
            return f"s[{k[c]}] == {v}", f"{g.components[c].name} == {_label(g, c, v)}"
        case pol.Le(component=c, value=v):
            return f"s[{k[c]}] <= {v}", f"{g.components[c].name} <= {_label(g, c, v)}"
        case pol.RelLe(component=c, base=b, offset=off, bound=bound):
            name = f"_{ctx.prefix}_OFFSET_{len(ctx.offsets)}"
            ctx.offsets.append((name, off))
            desc = f"{g.components[c].name} - offset[{g.components[b].name}] <= {bound}"
            return f"s[{k[c]}] - {name}[s[{k[b]}]] <= {bound}", desc
        case pol.InCells(col=c, row=r, cells=cells):
            name = f"_{ctx.prefix}_CELLS_{len(ctx.cellsets)}"
            ctx.cellsets.append((name, tuple(sorted(cells))))
            member = g.components[c].member or g.components[c].name
            return f"(s[{k[c]}], s[{k[r]}]) in {name}", f"{member} in {len(cells)} cells"
    raise TypeError(t)


def simplify(tree: pol.Tree) -> pol.Tree:
    """The same function with fewer nodes: branches with equal arms collapse, switch cases
    equal to the default are dropped (what is printed is what is evaluated)."""
    match tree:
        case pol.Branch(test=t, yes=y, no=n):
            y, n = simplify(y), simplify(n)
            return y if y == n else pol.Branch(t, y, n)
        case pol.Switch(components=comps, cases=cases, default=d):
            d = simplify(d)
            kept = tuple((k, s) for k, s in ((k, simplify(s)) for k, s in cases) if s != d)
            return pol.Switch(comps, kept, d) if kept else d
    return tree


_NEGATED = {"==": "!=", "<=": ">", " in ": " not in "}


def _negate(cond: str) -> str:
    for op, neg in _NEGATED.items():
        if op in cond and cond.count(op) == 1:
            return cond.replace(op, neg)
    return f"not ({cond})"


def _leaf(value: int, ctx: _TreeContext) -> tuple[str, str]:
    if ctx.is_region:
        return ("return True", "") if value else ("return False", "")
    return f"return {value}", "play " + ctx.game.robot_moves[value].label


def _key_code(comps: Sequence[int], ctx: _TreeContext) -> str:
    parts = [f"s[{ctx.const[c]}]" for c in comps]
    return f"({parts[0]},)" if len(parts) == 1 else "(" + ", ".join(parts) + ")"


def _render_tree(tree: pol.Tree, indent: int, ctx: _TreeContext, out: list[CodeLine]) -> None:
    pad = indent
    match tree:
        case pol.Leaf(value=v):
            code, comment = _leaf(v, ctx)
            out.append(_line(pad, code, comment))
        case pol.Branch(test=t, yes=pol.Leaf(value=a), no=pol.Leaf()) if ctx.is_region:
            # yes and no differ (simplified), so the region is the test or its negation
            cond, desc = _test_code(t, ctx)
            out.append(_line(pad, f"return {cond if a else _negate(cond)}",
                             ("test " if a else "test not ") + desc))
        case pol.Branch(test=t, yes=y, no=n):
            # An if/elif chain; consecutive arms with the same body share one condition.
            arms: list[tuple[list[tuple[str, str]], pol.Tree]] = []
            while True:
                test = _test_code(t, ctx)
                if arms and arms[-1][1] == y:
                    arms[-1][0].append(test)
                else:
                    arms.append(([test], y))
                if not isinstance(n, pol.Branch):
                    break
                t, y, n = n.test, n.yes, n.no
            last = None  # region trees: `elif c: return True / else: return False` -> `return c`
            if ctx.is_region and isinstance(n, pol.Leaf) and isinstance(arms[-1][1], pol.Leaf):
                last = arms.pop()
            for k, (tests, body) in enumerate(arms):
                cond = " or ".join(c for c, _ in tests)
                desc = " or ".join(d for _, d in tests)
                out.append(_line(pad, f"{'if' if k == 0 else 'elif'} {cond}:", "test " + desc))
                _render_tree(body, pad + 4, ctx, out)
            if last is not None:
                tests, body = last
                cond = " or ".join(c for c, _ in tests)
                desc = " or ".join(d for _, d in tests)
                assert isinstance(body, pol.Leaf)
                if body.value:
                    code = f"return {cond}"
                else:
                    code = f"return not ({cond})" if len(tests) > 1 else f"return {_negate(cond)}"
                out.append(_line(pad, code, ("test " if body.value else "test not ") + desc))
                return
            out.append(CodeLine(pad, "else:"))
            _render_tree(n, pad + 4, ctx, out)
        case pol.Switch(components=comps, cases=cases, default=d):
            names = ", ".join(ctx.game.components[c].name for c in comps)
            subject = (f"s[{ctx.const[comps[0]]}]" if len(comps) == 1
                       else "(" + ", ".join(f"s[{ctx.const[c]}]" for c in comps) + ")")
            out.append(_line(pad, f"match {subject}:", "switch on " + names))
            for keys, sub in _group_cases(cases, pad + 4):
                patterns = [str(k[0]) if len(k) == 1 else "(" + ", ".join(map(str, k)) + ")"
                            for k in keys]
                desc = " | ".join(", ".join(_label(ctx.game, c, v) for c, v in zip(comps, k))
                                  for k in keys)
                out.append(_line(pad + 4, f"case {' | '.join(patterns)}:", "case " + desc))
                _render_tree(sub, pad + 8, ctx, out)
            out.append(CodeLine(pad + 4, "case _:"))
            _render_tree(d, pad + 8, ctx, out)
        case pol.Table(components=comps, entries=entries, default=d):
            name = f"_{ctx.prefix}_TABLE_{len(ctx.tables)}"
            ctx.tables.append(_table_const(name, comps, entries, d, ctx.game))
            lookup = f"{name}.get({_key_code(comps, ctx)}, {d})"
            if ctx.is_region:
                out.append(CodeLine(pad, f"return {lookup} == 1"))
            else:
                out.append(CodeLine(pad, f"return {lookup}"))
        case _:
            raise TypeError(tree)


def _group_cases(cases: Sequence[tuple[tuple[int, ...], pol.Tree]], indent: int
                 ) -> list[tuple[list[tuple[int, ...]], pol.Tree]]:
    """Cases with equal subtrees share one `case a | b | c:` (as many keys as fit on a
    line), in the order of their first key."""
    groups: dict[pol.Tree, list[tuple[int, ...]]] = {}
    for key, sub in cases:
        groups.setdefault(sub, []).append(key)
    out: list[tuple[list[tuple[int, ...]], pol.Tree]] = []
    for sub, keys in groups.items():
        line: list[tuple[int, ...]] = []
        width = indent + len("case :")
        for key in keys:
            text = len(", ".join(map(str, key))) + (2 if len(key) > 1 else 0) + 3
            if line and width + text > WIDTH:
                out.append((line, sub))
                line, width = [], indent + len("case :")
            line.append(key)
            width += text
        out.append((line, sub))
    out.sort(key=lambda group: group[0][0])
    return out


COMMENT_LIMIT = 100  # longer spec-level descriptions are cut


def _line(indent: int, code: str, comment: str = "") -> CodeLine:
    if not comment:
        return CodeLine(indent, code)
    if len(comment) > COMMENT_LIMIT:
        comment = comment[: COMMENT_LIMIT - 3] + "..."
    fits = indent + len(code) + 4 + len(py_comment(comment)) <= WIDTH
    return CodeLine(indent, code, comment, comment_above=not fits)


def _dense_key(key: Sequence[int], sizes: Sequence[int]) -> int:
    k = 0
    for v, n in zip(key, sizes):
        k = k * n + v
    return k


def encode_runs(entries: Iterable[tuple[tuple[int, ...], int]], sizes: Sequence[int]) -> str:
    """Entries of a table over components of the given sizes as runs of consecutive dense
    keys with one value: `gap length value` triples (gap from the previous run's end)."""
    dense = sorted((_dense_key(k, sizes), v) for k, v in entries)
    runs: list[list[int]] = []
    for key, value in dense:
        if runs and runs[-1][0] + runs[-1][1] == key and runs[-1][2] == value:
            runs[-1][1] += 1
        else:
            runs.append([key, 1, value])
    tokens = []
    end = 0
    for start, length, value in runs:
        tokens.append(f"{start - end} {length} {value}")
        end = start + length
    return " ".join(tokens)


def chunk(text: str, width: int = CHUNK) -> tuple[str, ...]:
    """Split an encoded string into literal-sized pieces (implicitly concatenated)."""
    if len(text) <= WIDTH - 6:  # fits as one literal on one (indented) line
        return (text,)
    return tuple(text[i:i + width] for i in range(0, len(text), width))


def _table_const(name: str, comps: tuple[int, ...], entries: Sequence[tuple[tuple[int, ...], int]],
                 default: int, game: Game) -> TableConst:
    if len(entries) <= SMALL_TABLE:
        return TableConst(name, comps, tuple(sorted(entries)), (), default)
    sizes = [game.components[c].size for c in comps]
    return TableConst(name, comps, (), chunk(encode_runs(entries, sizes)), default)


def _encode_tree(tree: pol.Tree, game: Game) -> str:
    """A whole tree as `;`-separated nodes of integers, read by the module's `_Tree`:
    0 v | 1 c v yes no (==) | 2 c v yes no (<=) | 3 c b k yes no offsets... (relative) |
    4 c r yes no runs... (cells) | 5 default m comps... runs... (switch to nodes) |
    6 default m comps... runs... (table of values)."""
    nodes: list[str] = []

    def add(t: pol.Tree) -> int:
        index = len(nodes)
        nodes.append("")
        match t:
            case pol.Leaf(value=v):
                nodes[index] = f"0 {v}"
            case pol.Branch(test=test, yes=y, no=n):
                yes, no = add(y), add(n)
                match test:
                    case pol.Eq(component=c, value=v):
                        nodes[index] = f"1 {c} {v} {yes} {no}"
                    case pol.Le(component=c, value=v):
                        nodes[index] = f"2 {c} {v} {yes} {no}"
                    case pol.RelLe(component=c, base=b, offset=off, bound=k):
                        nodes[index] = f"3 {c} {b} {k} {yes} {no} " + " ".join(map(str, off))
                    case pol.InCells(col=c, row=r, cells=cells):
                        # The cells as runs over col * rows + row (a region of the grid
                        # is a few runs per column, not a list of every cell).
                        sizes = [game.components[c].size, game.components[r].size]
                        runs = encode_runs(((cell, 1) for cell in cells), sizes)
                        nodes[index] = f"4 {c} {r} {yes} {no} {runs}".rstrip()
                    case _:
                        raise TypeError(test)
            case pol.Switch(components=comps, cases=cases, default=d):
                children = [(key, add(sub)) for key, sub in cases]
                default = add(d)
                sizes = [game.components[c].size for c in comps]
                head = f"5 {default} {len(comps)} " + " ".join(map(str, comps))
                nodes[index] = (head + " " + encode_runs(children, sizes)).rstrip()
            case pol.Table(components=comps, entries=entries, default=d):
                sizes = [game.components[c].size for c in comps]
                head = f"6 {d} {len(comps)} " + " ".join(map(str, comps))
                nodes[index] = (head + " " + encode_runs(entries, sizes)).rstrip()
            case _:
                raise TypeError(t)
        return index

    add(tree)
    return ";".join(nodes)


def _tree_depth(tree: pol.Tree) -> int:
    match tree:
        case pol.Leaf() | pol.Table():
            return 1
        case pol.Branch(yes=y, no=n):
            return 1 + max(_tree_depth(y), _tree_depth(n))
        case pol.Switch(cases=cases, default=d):
            return 2 + max([_tree_depth(d)] + [_tree_depth(t) for _, t in cases])
    raise TypeError(tree)


@dataclass(frozen=True)
class TreeView:
    """How one policy tree is written: readable code lines, or an encoded node string."""

    function: str  # "_decide" / "_in_region"
    const: str  # the module constant holding an encoded tree ("_DECIDE_TREE")
    readable: bool
    lines: tuple[CodeLine, ...]
    encoded: tuple[str, ...]
    tables: tuple[TableConst, ...]
    cellsets: tuple[tuple[str, tuple[tuple[int, int], ...]], ...]
    offsets: tuple[tuple[str, tuple[int, ...]], ...]

    @property
    def has_consts(self) -> bool:
        return not self.readable or bool(self.tables or self.cellsets or self.offsets)


def tree_view(tree: pol.Tree, game: Game, const: Sequence[str], *, region: bool,
              readable_size: int = READABLE_TREE_SIZE) -> TreeView:
    function = "_in_region" if region else "_decide"
    prefix = "REGION" if region else "DECIDE"
    tree = simplify(tree)
    if pol.tree_size(tree) <= readable_size and _tree_depth(tree) <= 10:
        ctx = _TreeContext(game, const, prefix, region)
        lines: list[CodeLine] = []
        _render_tree(tree, 4, ctx, lines)
        if all(len(ln.code) + ln.indent <= WIDTH for ln in lines):
            return TreeView(function, f"_{prefix}_TREE", True, tuple(lines), (),
                            tuple(ctx.tables), tuple(ctx.cellsets), tuple(ctx.offsets))
    return TreeView(function, f"_{prefix}_TREE", False, (), chunk(_encode_tree(tree, game)),
                    (), (), ())


# ---------------------------------------------------------------- the view model


@dataclass(frozen=True)
class ComponentView:
    index: int
    name: str
    const: str  # the module's index constant, e.g. I_ENERGY
    kind: str  # "place" | "bool" | "range" | "labels"
    domain: object  # the domain as a literal (Code for ranges and places)
    owner: str


@dataclass(frozen=True)
class MoveView:
    index: int
    label: str
    action: str
    args: tuple[tuple[str, object], ...]
    target: int  # place index moved to, -1 when the robot stays
    effect_lines: tuple[str, ...]  # statements writing the robot half into `n`


@dataclass(frozen=True)
class ControllerView:
    """Everything the template prints, decided and sorted."""

    generator: str
    spec_name: str
    spec_path: str
    spec_sha256: str
    goal: str
    requirements: tuple[str, ...]
    assumptions: tuple[str, ...]
    agents: tuple[str, ...]
    engine: str
    region_size: int
    state_count: int
    places: tuple[tuple[str, tuple[float, ...]], ...]
    edges: tuple[tuple[str, str, float, tuple[tuple[float, ...], ...]], ...]  # if few
    edge_data: tuple[str, ...]  # the edges encoded (when there are many)
    regions: tuple[tuple[str, tuple[float, float, float, float], tuple[int, int]], ...]
    components: tuple[ComponentView, ...]
    robot_components: tuple[int, ...]
    cells: tuple[tuple[str, int, int], ...]  # (member, col component, row component)
    moves: tuple[MoveView, ...]
    outline: tuple[tuple[tuple[int, int], int], ...]
    has_outline: bool
    outline_component: int
    goal_lines: tuple[str, ...]
    decide: TreeView
    region: TreeView
    uses_runs: bool
    uses_trees: bool
    at_const: str
    component_table: tuple[tuple[str, object], ...]
    move_table: tuple[tuple[str, tuple[tuple[str, object], ...], int], ...]
    initial: tuple[int, ...]  # the robot's start (agent components 0)


def _domain(game: Game, comp: int) -> tuple[str, object]:
    c = game.components[comp]
    if comp == game.at:
        return "place", Code("_PLACE_NAMES")
    first = c.labels[0]
    if isinstance(first, bool):
        return "bool", Code("(False, True)")
    if isinstance(first, int) and all(isinstance(v, int) and v == first + i
                                      for i, v in enumerate(c.labels)):
        if first == 0:
            return "range", Code(f"range({c.size})")
        return "range", Code(f"range({first}, {first + c.size})")
    return "labels", tuple(c.labels)


def _effect_lines(game: Game, move_index: int, compiler: ExprCompiler,
                  const: Sequence[str]) -> tuple[str, ...]:
    move = game.robot_moves[move_index]
    out = _Lines(indent=12)
    for comp, value in move.effects:
        target = f"n[{const[comp]}]"
        if comp == game.at:
            if isinstance(value, model.PlaceLit):
                out.lines.append(" " * 12 + f"{target} = {compiler.place_index[value.name]}")
            continue
        kind, _ = _domain(game, comp)
        if kind == "bool" and isinstance(value, model.Const):
            out.lines.append(" " * 12 + f"{target} = {1 if value.value else 0}")
        elif kind == "bool":
            compiler.assign(target, value, out, wrap="1 if {} else 0")
        elif kind == "labels" and isinstance(value, model.Const) and \
                value.value in game.components[comp].labels:
            index = game.components[comp].labels.index(value.value)
            out.lines.append(" " * 12 + f"{target} = {index}")
        elif kind == "range":
            compiler.assign(target, value, out, wrap=f"_range_index({const[comp]}, {{}})")
        else:
            compiler.assign(target, value, out, wrap=f"_label_index({const[comp]}, {{}})")
    return tuple(out.lines)


def build_view(game: Game, policy: pol.Policy, graph: PlacementGraph, spec: model.Spec, *,
               readable_size: int = READABLE_TREE_SIZE) -> ControllerView:
    """Decide everything the controller module contains."""
    const = mangle([c.name for c in game.components], "I_")
    compiler = ExprCompiler(game, const)
    robot = spec.robot.name

    components = []
    for i, c in enumerate(game.components):
        kind, domain = _domain(game, i)
        components.append(ComponentView(i, c.name, const[i], kind, domain, c.owner))

    moves = tuple(
        MoveView(i, m.label, m.action, m.args,
                 -1 if m.target_place is None else m.target_place,
                 _effect_lines(game, i, compiler, const))
        for i, m in enumerate(game.robot_moves)
    )

    edges = tuple(
        (graph.nodes[e.a].name, graph.nodes[e.b].name, float(e.length),
         tuple(tuple(float(v) for v in c) for c in e.path))
        for e in sorted(graph.edges, key=lambda e: (e.a, e.b))
    )
    goal_out = _Lines(indent=4)
    goal_wrap = "{}" if compiler.kind(game.goal) == "bool" else "bool({})"
    compiler.assign("goal", game.goal, goal_out, wrap=goal_wrap)

    cells = tuple(
        (m.name, m.col, m.row) for m in game.members if m.col is not None and m.row is not None
    )
    agents = []
    for a in spec.agents:
        what = f"{a.name}[{a.count}]" if a.count is not None else a.name
        if a.moves is not None:
            what += f" moves in {a.moves.region} step {a.moves.step}"
        if a.actions:
            what += " actions " + ", ".join(act.name for act in a.actions)
        agents.append(what)

    decide = tree_view(policy.decide, game, const, region=False, readable_size=readable_size)
    region = tree_view(policy.region, game, const, region=True, readable_size=readable_size)
    uses_runs = any(t.runs for t in decide.tables + region.tables)

    outline: tuple[tuple[tuple[int, int], int], ...] = ()
    if game.outline is not None:
        outline = tuple(sorted(game.outline.delta.items()))

    return ControllerView(
        generator=f"tmpc {__version__}",
        spec_name=spec.name,
        spec_path=spec.source_path,
        spec_sha256=spec.source_sha256,
        goal=f"{game.goal_name}: eventually {expr_text(game.goal, robot)}",
        requirements=tuple(f"{r.name}: always {expr_text(r.body, robot)}" for r in spec.requires),
        assumptions=tuple(f"{a.name}: {a.kind} {expr_text(a.body, robot)}" for a in spec.assumes),
        agents=tuple(agents),
        engine=policy.engine,
        region_size=policy.region_size,
        state_count=game.state_count,
        places=tuple((n.name, tuple(float(v) for v in n.pose)) for n in graph.nodes),
        edges=edges if len(edges) <= LITERAL_EDGES else (),
        edge_data=chunk(encode_edges(graph)) if len(edges) > LITERAL_EDGES else (),
        regions=tuple(
            (name, (r.x0, r.y0, r.x1, r.y1), game.geometry.region_cells.get(name, (1, 1)))
            for name, r in sorted(game.geometry.regions.items())
        ),
        components=tuple(components),
        robot_components=tuple(i for i, c in enumerate(game.components)
                               if c.owner in ("robot", "outline")),
        cells=cells,
        moves=moves,
        outline=outline,
        has_outline=game.outline is not None,
        outline_component=game.outline.component if game.outline is not None else -1,
        goal_lines=tuple(goal_out.lines),
        decide=decide,
        region=region,
        uses_runs=uses_runs,
        uses_trees=not (decide.readable and region.readable),
        at_const=const[game.at],
        component_table=tuple((c.name, c.domain) for c in components),
        move_table=tuple((m.action, m.args, m.target) for m in moves),
        initial=_initial_robot(game),
    )


def encode_edges(graph: PlacementGraph) -> str:
    """Roadmap edges as `;`-separated records `a b length k dof v1 v2 ...` (node indices,
    the k configurations of the motion, `dof` numbers each; floats as `repr` writes them,
    so they read back exactly)."""
    records = []
    for e in sorted(graph.edges, key=lambda e: (e.a, e.b)):
        dof = len(e.path[0]) if e.path else 0
        values = " ".join(py_float(float(v)) for c in e.path for v in c)
        records.append(f"{e.a} {e.b} {py_float(float(e.length))} {len(e.path)} {dof} {values}".rstrip())
    return ";".join(records)


def _initial_robot(game: Game) -> tuple[int, ...]:
    state = [0] * len(game.components)
    for comp, value in game.init_robot:
        state[comp] = value
    return tuple(state)


# ---------------------------------------------------------------- rendering


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(data_dir("codegen"))),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["lit"] = py_literal
    env.filters["ident"] = py_identifier
    env.filters["comment"] = py_comment
    return env


def render(view: ControllerView) -> str:
    """Format a view model with `codegen/controller.py.j2`."""
    return _environment().get_template("controller.py.j2").render(v=view)


def emit(game: Game, policy: pol.Policy, graph: PlacementGraph, spec: model.Spec, *,
         readable_size: int = READABLE_TREE_SIZE) -> str:
    """The controller module's text: byte-identical for identical inputs."""
    return render(build_view(game, policy, graph, spec, readable_size=readable_size))


def source_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
