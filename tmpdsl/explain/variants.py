"""Modified specs and one cached engine verdict per modification (the oracle of the core and
of the repairs).

A *variant* is the checked AST with some statements left out and some numeric literals
replaced; it is re-checked against the same source (spans stay valid), lowered onto the
placement graph (built once per distinct workspace and robot), and decided by the complete
engines of `tmpdsl.synth` (`auto`: ranked, exact or symbolic; "unrealizable" is always a
decision of a complete engine).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from tmpdsl.limits import LimitExceeded
from tmpdsl.source import Source, Span
from tmpdsl.syntax import ast

if TYPE_CHECKING:
    from tmpdsl import model
    from tmpdsl.game.game import Game
    from tmpdsl.motion.graph import PlacementGraph

VACUOUS_CODES = frozenset({"E0504", "E0505", "E0507", "E0511"})
Verdict = Literal["realizable", "unrealizable", "spec_error", "limit"]


@dataclass(frozen=True)
class Statement:
    """A statement the core may leave out: a requirement, a goal, an agent or the outline
    (or, as a repair's home only, an `assume initially`)."""

    kind: str  # "require" | "goal" | "agent" | "outline" (| "assume": repairs only)
    name: str
    span: Span
    decl_index: int  # its position in `ast.Spec.decls`

    @property
    def label(self) -> str:
        return f"{self.kind} `{self.name}`"


def span_key(span: Span) -> tuple[int, int, int, int]:
    return (span.line, span.col, span.end_line, span.end_col)


def candidates(tree: ast.Spec) -> list[Statement]:
    """The statements of the spec a core is made of, in source order. Goals are candidates
    only when there are several (a spec needs one); assumptions never are: leaving one out
    only helps the environment, so no minimal core needs one."""
    out: list[Statement] = []
    goals = [d for d in tree.decls if isinstance(d, ast.GoalDecl)]
    for i, d in enumerate(tree.decls):
        if isinstance(d, ast.RequireDecl):
            out.append(Statement("require", d.name.ident, d.span, i))
        elif isinstance(d, ast.GoalDecl) and len(goals) > 1:
            out.append(Statement("goal", d.name.ident, d.span, i))
        elif isinstance(d, ast.AgentDecl):
            out.append(Statement("agent", d.name.ident, d.span, i))
        elif isinstance(d, ast.OutlineDecl):
            out.append(Statement("outline", d.name.ident, d.span, i))
    return out


def tree_nodes(node: object) -> Iterator[object]:
    """Every node of an AST or model subtree (dataclasses and tuples of them), `node` first;
    the one walker of this package."""
    stack = [node]
    while stack:
        n = stack.pop()
        yield n
        if isinstance(n, tuple):
            stack.extend(reversed(n))
        elif dataclasses.is_dataclass(n) and not isinstance(n, type):
            stack.extend(reversed([getattr(n, f.name) for f in dataclasses.fields(n)]))


def names_in(node: object) -> set[str]:
    """Every identifier a subtree mentions."""
    return {n.ident for n in tree_nodes(node) if isinstance(n, ast.Name)}


def replace_numbers(node: object, values: dict[tuple[int, int, int, int], float]) -> object:
    """`node` with each expression whose span is a key of `values` (a numeric literal, or a
    param's whole value) replaced by that number."""
    if not values:
        return node
    span = getattr(node, "span", None)
    if isinstance(span, Span) and span_key(span) in values and _is_expression(node):
        v = values[span_key(span)]
        return ast.Number(value=v, text=_number_text(v), span=span)
    if isinstance(node, ast.Number):
        return node
    if isinstance(node, tuple):
        return tuple(replace_numbers(c, values) for c in node)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        changes = {}
        for f in dataclasses.fields(node):
            old = getattr(node, f.name)
            if isinstance(old, tuple) or dataclasses.is_dataclass(old):
                new = replace_numbers(old, values)
                if new is not old:
                    changes[f.name] = new
        return dataclasses.replace(node, **changes) if changes else node
    return node


_EXPRESSIONS = (ast.Name, ast.Index, ast.Attr, ast.Number, ast.Unary, ast.Binary, ast.Call)


def _is_expression(node: object) -> bool:
    """A numeric literal, or a param's value, that a number may replace (never a statement)."""
    return isinstance(node, _EXPRESSIONS)


def _number_text(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:g}"


# Below this many states the exact engine's verdict (its fixpoint, no extraction) is the
# quicker one, above it the symbolic engine's with its early exit (CPU, kitchen_blocked:
# 235,872 states exact 0.27 s, symbolic 0.39 s; 1,820,000 states exact 0.84 s, symbolic
# 0.49 s). Lower than `synth.AUTO_EXACT_STATES`, which also counts the policy's extraction.
VERDICT_EXACT_STATES = 600_000


def engine_verdict(game: Game, deadline: float | None) -> Verdict:
    """A complete engine's verdict alone (no policy, no explanation: the core and the repairs
    need only the answer). Small games: the exact engine's fixpoint without extraction;
    larger ones: the symbolic engine, stopping as soon as every initial state is won, after
    the ranked engine (a fast "realizable" where the game has its shape) on games beyond
    the exact engine's reach; GR(1) games: the symbolic GR(1) engine."""
    from tmpdsl.synth import AUTO_EXACT_STATES, exact, ranked, symbolic
    from tmpdsl.synth.symbolic.gr1 import solve_gr1

    try:
        if game.is_gr1:
            return "realizable" if solve_gr1(game, deadline=deadline).realizable else "unrealizable"
        if game.state_count <= VERDICT_EXACT_STATES and exact.estimate_bytes(game) <= 0.8 * exact.available_memory():
            return "realizable" if exact.solve(game, deadline=deadline, extract=False).realizable else "unrealizable"
        if game.state_count > AUTO_EXACT_STATES and ranked.synthesize(game, deadline=deadline).status == "realizable":
            return "realizable"
        return "realizable" if symbolic.solve(game, deadline=deadline, early_exit=True).realizable else "unrealizable"
    except LimitExceeded:
        return "limit"
    except (MemoryError, ValueError):  # numpy refusing a too-large array: undecided
        return "limit"


class Oracle:
    """Engine verdicts of variants, cached by (statements kept, numbers replaced)."""

    def __init__(self, source: Source, tree: ast.Spec, overrides: list[tuple[str, str]],
                 statements: list[Statement], deadline: float | None = None,
                 cancel: threading.Event | None = None):
        self.source = source
        self.tree = tree
        self.overrides = overrides
        self.statements = statements
        self.deadline = deadline
        self.cancel = cancel  # set by a newer request (the language server): stop asking
        self.cache: dict[tuple[frozenset[int], tuple[tuple[tuple[int, int, int, int], float], ...]], Verdict] = {}
        self._graphs: dict[str, PlacementGraph] = {}
        self.calls = 0
        self.undecided = False  # some verdict was a limit: minimality is not shown
        self.max_states: int | None = None  # variants larger than this are not decided
        self.everything = frozenset(range(len(statements)))
        # Numbers inside `assume initially` statements: changing them changes only the
        # initial states, never the game's moves, so the spec's own winning region decides.
        self.initially_numbers = {span_key(n.span) for d in tree.decls
                                  if isinstance(d, ast.AssumeDecl) and d.kind == "initially"
                                  for n in tree_nodes(d) if isinstance(n, ast.Number)}
        # Set once the spec is solved: a variant's game that differs from the spec's only in
        # its initial states -> its verdict (None: decide it with the engine).
        self.initial_verdict: Callable[[Game], Verdict | None] | None = None

    def out_of_time(self) -> bool:
        if self.cancel is not None and self.cancel.is_set():
            return True
        return self.deadline is not None and time.monotonic() >= self.deadline

    def variant(self, kept: frozenset[int], numbers: dict[tuple[int, int, int, int], float]) -> ast.Spec:
        """The AST with the candidates not in `kept` left out, and with them every other
        requirement, goal or assumption naming a left-out agent (it has no meaning without it)."""
        dropped = {s.decl_index for k, s in enumerate(self.statements) if k not in kept}
        gone_agents = {s.name for k, s in enumerate(self.statements) if k not in kept and s.kind == "agent"}
        decls: list[ast.Decl] = []
        for i, d in enumerate(self.tree.decls):
            if i in dropped:
                continue
            if gone_agents and isinstance(d, (ast.RequireDecl, ast.AssumeDecl, ast.GoalDecl, ast.OutlineDecl)) \
                    and names_in(d.body if not isinstance(d, ast.OutlineDecl) else d.regex) & gone_agents:
                continue
            decls.append(replace_numbers(d, numbers))  # type: ignore[arg-type]
        return dataclasses.replace(self.tree, decls=tuple(decls))

    def verdict(self, kept: frozenset[int], numbers: dict[tuple[int, int, int, int], float] | None = None) -> Verdict:
        numbers = numbers or {}
        key = (kept, tuple(sorted(numbers.items())))
        if key not in self.cache:
            if self.out_of_time():
                self.undecided = True
                return "limit"
            initial_only = (kept == self.everything and bool(numbers)
                            and all(k in self.initially_numbers for k in numbers))
            self.cache[key] = self.decide(self.variant(kept, numbers), self.source, initial_only)[0]
            if self.cache[key] == "limit":
                self.undecided = True
        return self.cache[key]

    def decide(self, tree: ast.Spec, source: Source, initial_only: bool = False) -> tuple[Verdict, Game | None]:
        """The complete engines' verdict on a spec (a variant of this one, or `source`'s own
        tree with a statement added), and its lowered game. `initial_only`: the variant
        differs from the spec only in numbers of `assume initially` statements, so
        `initial_verdict` may decide it from the spec's solved game."""
        from tmpdsl.check import check
        from tmpdsl.game.lower import lay_out_state, lower
        from tmpdsl.game.vacuity import check_vacuity
        from tmpdsl.source import CompileError

        self.calls += 1
        spec, _ = check(tree, source, self.overrides)
        if spec is None:
            return "spec_error", None
        graph = self._graph(spec)
        if self.max_states is not None and self.max_states < math.prod(
                c.size for c in lay_out_state(spec, tuple(n.name for n in graph.nodes)).components):
            return "limit", None  # too large to decide here: not lowered (the agents' bodies cost)
        try:
            game = lower(spec, graph)
        except CompileError:
            return "spec_error", None
        codes = {d.code for d in check_vacuity(game, source) if d.severity == "error"}
        # A vacuous variant (no initial state, a cornered environment, a goal no state
        # satisfies, an unsatisfiable fairness assumption) decides nothing; a requirement
        # false at the start or a goal out of the robot's reach is unrealizable.
        if codes & VACUOUS_CODES:
            return "spec_error", game
        if codes:
            return "unrealizable", game
        if initial_only and self.initial_verdict is not None:
            known = self.initial_verdict(game)
            if known is not None:
                return known, game
        at = None if self.deadline is None else time.monotonic() + max(0.05, self.deadline - time.monotonic())
        return engine_verdict(game, at), game

    def decide_text(self, text: str) -> tuple[Verdict, Game | None]:
        """The verdict on the spec with `text` appended (a statement added: its own spans
        follow the spec's, whose spans are unchanged)."""
        from tmpdsl.syntax.parse import parse

        source = Source(self.source.text.rstrip("\n") + "\n" + text, self.source.path)
        tree, _ = parse(source)
        if tree is None:
            self.calls += 1
            return "spec_error", None
        return self.decide(tree, source)

    def share_graph(self, spec: model.Spec, graph: PlacementGraph) -> None:
        """Use `graph` (the spec's own, already built) for every variant with the same
        workspace and robot: one graph object, so the lowering's per-graph tables are reused."""
        self._graphs.setdefault(self._graph_key(spec), graph)

    @staticmethod
    def _graph_key(spec: model.Spec) -> str:
        return repr((spec.workspace, spec.robot))

    def _graph(self, spec: model.Spec) -> PlacementGraph:
        from tmpdsl.motion.roadmap import build_placement_graph

        key = self._graph_key(spec)
        if key not in self._graphs:
            self._graphs[key] = build_placement_graph(spec)
        return self._graphs[key]
