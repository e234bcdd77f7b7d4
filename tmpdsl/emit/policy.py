"""A policy tree -> how the controller writes it: readable nested `if`/`match` code with
spec-level comments when small enough, an encoded node string (`tables.encode_tree`)
otherwise."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import field

from tmpdsl.emit.filters import WIDTH, py_comment
from tmpdsl.emit.tables import CellRuns, TableConst, chunk, encode_tree, table_const
from tmpdsl.game.game import Game
from tmpdsl.synth import policy as pol
from tmpdsl.tree import Record, Struct, record, struct

READABLE_TREE_SIZE = 160  # trees up to this many nodes are written as nested if/match code


@record
class CodeLine(Record):
    """One line of generated code: indentation, code, and an optional spec-level comment
    (written after the code when it fits, above it otherwise)."""

    indent: int
    code: str
    comment: str = ""
    comment_above: bool = False


@struct
class _TreeContext(Struct):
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
    equal to the default are dropped (what is printed is what is evaluated). A subtree
    shared by several parents (the ranked engine's product chains share their fallbacks) is
    simplified once and stays shared, so a DAG is never expanded into a tree."""
    done: dict[int, tuple[pol.Tree, pol.Tree]] = {}

    def go(t: pol.Tree) -> pol.Tree:
        hit = done.get(id(t))
        if hit is not None and hit[0] is t:
            return hit[1]
        match t:
            case pol.Branch(test=test, yes=y, no=n):
                y, n = go(y), go(n)
                out = y if y is n or y == n else pol.Branch(test, y, n)
            case pol.Switch(components=comps, cases=cases, default=d):
                d = go(d)
                kept = tuple((k, s) for k, s in ((k, go(s)) for k, s in cases) if s != d)
                out = pol.Switch(comps, kept, d) if kept else d
            case _:
                out = t
        done[id(t)] = (t, out)
        return out

    return go(tree)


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
            out.append(
                _line(
                    pad,
                    f"return {cond if a else _negate(cond)}",
                    ("test " if a else "test not ") + desc,
                )
            )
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
            subject = (
                f"s[{ctx.const[comps[0]]}]"
                if len(comps) == 1
                else "(" + ", ".join(f"s[{ctx.const[c]}]" for c in comps) + ")"
            )
            out.append(_line(pad, f"match {subject}:", "switch on " + names))
            for keys, sub in _group_cases(cases, pad + 4):
                patterns = [
                    str(k[0]) if len(k) == 1 else "(" + ", ".join(map(str, k)) + ")" for k in keys
                ]
                desc = " | ".join(
                    ", ".join(_label(ctx.game, c, v) for c, v in zip(comps, k)) for k in keys
                )
                out.append(_line(pad + 4, f"case {' | '.join(patterns)}:", "case " + desc))
                _render_tree(sub, pad + 8, ctx, out)
            out.append(CodeLine(pad + 4, "case _:"))
            _render_tree(d, pad + 8, ctx, out)
        case pol.Table(components=comps, entries=entries, default=d):
            name = f"_{ctx.prefix}_TABLE_{len(ctx.tables)}"
            ctx.tables.append(table_const(name, comps, entries, d, ctx.game))
            lookup = f"{name}.get({_key_code(comps, ctx)}, {d})"
            if ctx.is_region:
                out.append(CodeLine(pad, f"return {lookup} == 1"))
            else:
                out.append(CodeLine(pad, f"return {lookup}"))
        case _:
            raise TypeError(tree)


def _group_cases(
    cases: Sequence[tuple[tuple[int, ...], pol.Tree]], indent: int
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


def _tree_depth(tree: pol.Tree) -> int:
    match tree:
        case pol.Leaf() | pol.Table():
            return 1
        case pol.Branch(yes=y, no=n):
            return 1 + max(_tree_depth(y), _tree_depth(n))
        case pol.Switch(cases=cases, default=d):
            return 2 + max([_tree_depth(d)] + [_tree_depth(t) for _, t in cases])
    raise TypeError(tree)


@record
class TreeView(Record):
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


def tree_view(
    tree: pol.Tree,
    game: Game,
    const: Sequence[str],
    *,
    region: bool,
    readable_size: int = READABLE_TREE_SIZE,
    mode: int | None = None,
    cell_runs: CellRuns | None = None,
) -> TreeView:
    """How one tree is written; `mode` numbers the tree pair of one memory mode of a GR(1)
    policy (`_decide_3`, `_REGION_3_TREE`, ...); `cell_runs`: the encoded cell tests shared
    with the policy's other trees."""
    suffix = "" if mode is None else f"_{mode}"
    function = ("_in_region" if region else "_decide") + suffix
    prefix = ("REGION" if region else "DECIDE") + suffix
    tree = simplify(tree)
    if pol.tree_size(tree) <= readable_size and _tree_depth(tree) <= 10:
        ctx = _TreeContext(game, const, prefix, region)
        lines: list[CodeLine] = []
        _render_tree(tree, 4, ctx, lines)
        if all(len(ln.code) + ln.indent <= WIDTH for ln in lines):
            return TreeView(
                function,
                f"_{prefix}_TREE",
                True,
                tuple(lines),
                (),
                tuple(ctx.tables),
                tuple(ctx.cellsets),
                tuple(ctx.offsets),
            )
    return TreeView(
        function, f"_{prefix}_TREE", False, (), chunk(encode_tree(tree, game, cell_runs)), (), (), ()
    )
