"""Reference closed-loop checks of GR(1) objectives, and a reference memoryful strategy.

`check_closed_loop(game, decide, initial_memory)` explores every play of a policy with
memory (`decide(state, memory) -> (move, next_memory)`, the emitted controller's contract)
against every environment, and says whether the policy wins the game's objective
(`Game.objective()`): every reached state safe, a move of the policy enabled wherever a
play goes on, and

- finite plays (no recurrence, no fairness): every play reaches a state where every reach
  goal has held (no cycle before, no dead end);
- infinite plays: no reachable cycle that is fair for the environment (it meets every
  fairness assumption) and misses a goal (a recurrence goal, or "every reach goal held").

The reach flags are tracked here, from the states, independently of the policy's memory.
A failure comes with the losing lasso (a prefix and a cycle of states, with the policy's
moves and memory along it). Explicit, node by node (with a node budget and a deadline): the
engines' tests, and `tmpc verify`'s state-by-state check of GR(1) controllers
(`tmpdsl.verify.gr1`, which reports a controller's own faults by raising `PolicyFault`).

`reference_strategy(game, solution)` plays the winning region of `semantics.solve_gr1`
with memory (reach flags, the recurrence goal pursued): the classic GR(1) strategy, ranked
per goal by (the μY iterate, the least fairness index j of the νX it sits in).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State

Memory = Hashable
Decide = Callable[[State, Memory], "tuple[int, Memory] | None"]
T = TypeVar("T", bound=Hashable)
Node = tuple[State, Memory, int]  # game state, policy memory, reach flags so far


class PolicyFault(Exception):
    """Raised by a `decide` handed to `check_closed_loop` for a fault of the policy in a
    state that is not a wrong move (`verify`'s adapter of a controller module: it raised,
    answered something that is not a robot action, mis-tracked its state): the verdict
    names `kind`, `message` and the move it played there, if any."""

    def __init__(self, kind: str, message: str, move: int | None = None):
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.move = move


class ClosedLoopLimit(Exception):
    """The closed loop grew past `max_nodes` or the deadline passed: no verdict."""

    def __init__(self, message: str, explored: int):
        super().__init__(message)
        self.message = message
        self.explored = explored


@dataclass(frozen=True)
class Verdict:
    """`wins`, or why not: `failure` ("unsafe", "no_move", "disabled", "loop", or a
    `PolicyFault`'s kind), the play from an initial state to the failing node (`prefix`,
    its last state the failing one) and, for a lasso, the `cycle` repeated from the last
    state of `prefix` on (`cycle[0] == prefix[-1]`) and the goal or goals it misses.
    `moves` and `memories` give, for each state of `prefix` then of `cycle[1:]`, the
    policy's move there (None where it has none) and its memory on arrival; the last
    state's move leads back to `cycle[0]`."""

    wins: bool
    reason: str = ""
    prefix: tuple[State, ...] = ()
    cycle: tuple[State, ...] = ()  # empty for a failure that is not a lasso
    goal: str | None = None  # the goal the cycle misses
    explored: int = field(default=0, compare=False)
    failure: str | None = field(default=None, compare=False)
    moves: tuple[int | None, ...] = field(default=(), compare=False)
    memories: tuple[Memory, ...] = field(default=(), compare=False)


def check_closed_loop(game: Game, decide: Decide, initial_memory: Memory, *,
                      max_nodes: int | None = None, deadline: float | None = None,
                      progress: Callable[[int], None] | None = None) -> Verdict:
    """The closed loop of `decide` from every initial state (see the module doc). Past
    `max_nodes` closed-loop nodes (state, memory, flags) or the `deadline`
    (`time.monotonic()`) it raises `ClosedLoopLimit`; `progress(nodes)` is called every
    1,000 nodes. `decide` may raise `PolicyFault` to report a fault of its own."""
    objective = game.objective()
    full = (1 << objective.flag_count) - 1
    infinite = objective.infinite
    edges: dict[Node, list[Node]] = {}
    parent: dict[Node, Node | None] = {}
    chosen: dict[Node, int] = {}
    stack: list[Node] = []
    for s in sem.initial_states(game):
        n = (s, initial_memory, sem.reach_flags(game, s))
        if n not in parent:
            parent[n] = None
            stack.append(n)

    def path_to(n: Node) -> list[Node]:
        out: list[Node] = []
        cur: Node | None = n
        while cur is not None:
            out.append(cur)
            cur = parent[cur]
        return list(reversed(out))

    def failed(reason: str, failure: str, n: Node, move: int | None = None) -> Verdict:
        path = path_to(n)
        return Verdict(False, reason, tuple(p[0] for p in path), explored=len(parent),
                       failure=failure,
                       moves=tuple(chosen.get(p) for p in path[:-1]) + (move,),
                       memories=tuple(p[1] for p in path))

    while stack:
        n = stack.pop()
        state, memory, flags = n
        if not sem.is_safe(game, state):
            return failed("a requirement is broken", "unsafe", n)
        if not infinite and flags == full:
            edges[n] = []  # the play ends: every reach goal has held
            continue
        try:
            choice = decide(state, memory)
        except PolicyFault as fault:
            return failed(fault.message, fault.kind, n, fault.move)
        if choice is None:
            return failed("the policy has no move", "no_move", n)
        move, next_memory = choice
        if move not in sem.enabled_moves(game, state):
            return failed(f"the policy's move {game.robot_moves[move].label} is not "
                          "enabled", "disabled", n, move)
        chosen[n] = move
        succ = []
        for t in sem.successors(game, state, move):
            m = (t, next_memory, flags | sem.reach_flags(game, t))
            succ.append(m)
            if m not in parent:
                parent[m] = n
                stack.append(m)
                if len(parent) % 1000 == 0:
                    if progress is not None:
                        progress(len(parent))
                    if deadline is not None and time.monotonic() > deadline:
                        raise ClosedLoopLimit("the time limit was reached", len(parent))
                if max_nodes is not None and len(parent) > max_nodes:
                    raise ClosedLoopLimit(f"the closed loop has more than {max_nodes:,} states, "
                                          "the exhaustive check's budget", len(parent))
        edges[n] = succ
    nodes = list(edges)

    def lasso(reason: str, cycle: list[Node], goal: str | None) -> Verdict:
        stem = path_to(cycle[0])
        path = stem + cycle[1:]
        return Verdict(False, reason, tuple(p[0] for p in stem), tuple(c[0] for c in cycle),
                       goal, explored=len(nodes), failure="loop",
                       moves=tuple(chosen.get(p) for p in path),
                       memories=tuple(p[1] for p in path))

    def missing_reach(n: Node) -> str:
        return ", ".join(g.name for i, g in enumerate(objective.reach) if not n[2] >> i & 1)

    if not infinite:
        for component in cyclic_components(nodes, edges, lambda n: n[2] != full):
            cycle = _fair_cycle(component, edges, [])
            names = missing_reach(cycle[0])
            return lasso(f"a play goes round a cycle and never meets goal {names}",
                         cycle, names)
        return Verdict(True, explored=len(nodes))
    goals: list[tuple[str | None, Callable[[Node], bool]]] = [
        (g.name, _holds_in(game, g.body)) for g in objective.recurrence]
    if objective.reach:
        goals.append((None, lambda n: n[2] == full))  # named by the flags the cycle lacks
    fair = [_holds_in(game, a.body) for a in objective.fairness]
    for name, met in goals:
        for component in cyclic_components(nodes, edges, _negated(met)):
            if all(any(f(n) for n in component) for f in fair):
                cycle = _fair_cycle(component, edges, fair)
                missed = name if name is not None else missing_reach(cycle[0])
                how = "a play fair for the environment" if fair else "a play"
                return lasso(f"{how} misses goal {missed} forever", cycle, missed)
    return Verdict(True, explored=len(nodes))


def _holds_in(game: Game, expr: model.Expr) -> Callable[[tuple[Any, ...]], bool]:
    """A test on a node (closed-loop or flagged) by its game state, the first item."""
    return lambda n: sem.holds(game, expr, n[0])


def _negated(test: Callable[[Node], bool]) -> Callable[[Node], bool]:
    return lambda n: not test(n)


def cyclic_components(nodes: Iterable[T], edges: Mapping[T, Iterable[T]],
                      keep: Callable[[T], bool] = lambda _: True) -> list[list[T]]:
    """The strongly connected components that hold a cycle, of the subgraph of the nodes
    kept (Tarjan, iterative: plays and robot graphs are too deep for recursion). Roots are
    taken in `nodes` order and successors in `edges` order, so the result is deterministic."""
    order = list(nodes)
    kept = {n for n in order if keep(n)}
    index: dict[T, int] = {}
    low: dict[T, int] = {}
    on_stack: set[T] = set()
    stack: list[T] = []
    out: list[list[T]] = []
    for root in order:
        if root not in kept or root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, successors = work[-1]
            w = next((w for w in successors if w in kept), None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(edges[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1 or v in edges[v]:
                    out.append(component)
    return out


def _path(start: Node, goal: Callable[[Node], bool], edges: dict[Node, list[Node]],
          within: set[Node]) -> list[Node]:
    """A shortest path from start (excluded) to a node meeting goal, inside `within`."""
    prev: dict[Node, Node] = {}
    frontier = [start]
    seen: set[Node] = set()  # start may be the goal itself (closing the cycle)
    while frontier:
        nxt = []
        for v in frontier:
            for w in edges[v]:
                if w in within and w not in seen:
                    seen.add(w)
                    prev[w] = v
                    if goal(w):
                        out = [w]
                        node = w
                        while prev[node] != start:
                            node = prev[node]
                            out.append(node)
                        return list(reversed(out))
                    nxt.append(w)
        frontier = nxt
    raise AssertionError("no path inside a strongly connected component")


def _fair_cycle(component: list[Node], edges: dict[Node, list[Node]],
                fair: list[Callable[[Node], bool]]) -> list[Node]:
    """A cycle inside the component through a node of every fairness assumption."""
    within = set(component)
    start = component[0]
    cycle = [start]
    for f in fair:
        if not f(cycle[-1]):
            cycle += _path(cycle[-1], f, edges, within)
    cycle += _path(cycle[-1], lambda n: n == start, edges, within)[:-1]
    return cycle


def reference_strategy(game: Game, solution: sem.Gr1Solution | None = None
                       ) -> tuple[Decide, Memory]:
    """A winning policy with memory (flags so far, goal pursued) for the states won in
    `solution` (default: `solve_gr1(game)`), and its initial memory. Outside the region it
    returns None."""
    sol = solution if solution is not None else sem.solve_gr1(game)
    objective = game.objective()
    full = (1 << objective.flag_count) - 1
    winning = sol.winning
    goal_sets: list[Callable[[sem.FlaggedState], bool]] = [
        _holds_in(game, g.body) for g in objective.recurrence]
    if objective.reach:
        goal_sets.append(lambda n: n[1] == full)
    fair = [frozenset(n for n in winning if sem.holds(game, a.body, n[0]))
            for a in objective.fairness]

    def moves_of(n: sem.FlaggedState) -> list[tuple[int, list[sem.FlaggedState]]]:
        s, f = n
        return [(m, [(t, f | sem.reach_flags(game, t)) for t in sem.successors(game, s, m)])
                for m in sem.enabled_moves(game, s)]

    def into(n: sem.FlaggedState, target: frozenset[sem.FlaggedState]) -> int | None:
        return next((m for m, succ in moves_of(n) if all(t in target for t in succ)), None)

    def rank(layers: tuple[frozenset[sem.FlaggedState], ...], n: sem.FlaggedState) -> int:
        return next(k for k, layer in enumerate(layers) if n in layer)

    x_cache: dict[tuple[int, int, int], frozenset[sem.FlaggedState]] = {}

    def unfair_set(i: int, k: int, j: int) -> frozenset[sem.FlaggedState]:
        """νX. (goal_i ∧ Cpre Z) ∨ Cpre Y_i^{k-1} ∨ (¬A_j ∧ Cpre X), over the region."""
        if (i, k, j) not in x_cache:
            below = sol.ranks[i][k - 1]
            reach = frozenset(n for n in winning if (goal_sets[i](n) and into(n, winning) is not None)
                              or into(n, below) is not None)
            x = winning
            while True:
                x_next = reach | frozenset(n for n in winning - fair[j] if into(n, x) is not None)
                if x_next == x:
                    break
                x = x_next
            x_cache[(i, k, j)] = x
        return x_cache[(i, k, j)]

    def decide(state: State, memory: Memory) -> tuple[int, Memory] | None:
        flags_before, mode = cast("tuple[int, int]", memory)
        n = (state, flags_before | sem.reach_flags(game, state))
        if n not in winning:
            return None
        if not objective.infinite:
            if n[1] == full:
                return None  # the play is over: every reach goal has held
            k = rank(sol.ranks[0], n)  # k >= 1: layer 0 is empty
            move = into(n, sol.ranks[0][k - 1])
            assert move is not None
            return move, (n[1], 0)
        if goal_sets[mode](n):
            move = into(n, winning)
            assert move is not None
            return move, (n[1], (mode + 1) % len(goal_sets))
        k = rank(sol.ranks[mode], n)
        move = into(n, sol.ranks[mode][k - 1])
        if move is None:
            j = next(j for j in range(len(fair)) if n in unfair_set(mode, k, j))
            move = into(n, unfair_set(mode, k, j))
        assert move is not None
        return move, (n[1], mode)

    return decide, (0, 0)
