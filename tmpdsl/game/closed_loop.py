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
A failure comes with the losing lasso (a prefix and a cycle of states). Slow and explicit:
for tests and `verify` on small games.

`reference_strategy(game, solution)` plays the winning region of `semantics.solve_gr1`
with memory (reach flags, the recurrence goal pursued): the classic GR(1) strategy, ranked
per goal by (the μY iterate, the least fairness index j of the νX it sits in).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any, cast

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State

Memory = Hashable
Decide = Callable[[State, Memory], "tuple[int, Memory] | None"]
Node = tuple[State, Memory, int]  # game state, policy memory, reach flags so far


@dataclass(frozen=True)
class Verdict:
    wins: bool
    reason: str = ""
    prefix: tuple[State, ...] = ()
    cycle: tuple[State, ...] = ()  # empty for a failure that is not a lasso
    goal: str | None = None  # the goal the cycle misses
    explored: int = field(default=0, compare=False)


def check_closed_loop(game: Game, decide: Decide, initial_memory: Memory) -> Verdict:
    objective = game.objective()
    full = (1 << objective.flag_count) - 1
    infinite = objective.infinite
    edges: dict[Node, list[Node]] = {}
    parent: dict[Node, Node | None] = {}
    stack: list[Node] = []
    for s in sem.initial_states(game):
        n = (s, initial_memory, sem.reach_flags(game, s))
        if n not in parent:
            parent[n] = None
            stack.append(n)

    def path_to(n: Node) -> tuple[State, ...]:
        out: list[State] = []
        cur: Node | None = n
        while cur is not None:
            out.append(cur[0])
            cur = parent[cur]
        return tuple(reversed(out))

    while stack:
        n = stack.pop()
        state, memory, flags = n
        if not sem.is_safe(game, state):
            return Verdict(False, "a requirement is broken", path_to(n), explored=len(parent))
        if not infinite and flags == full:
            edges[n] = []  # the play ends: every reach goal has held
            continue
        choice = decide(state, memory)
        if choice is None:
            return Verdict(False, "the policy has no move", path_to(n), explored=len(parent))
        move, next_memory = choice
        if move not in sem.enabled_moves(game, state):
            return Verdict(False, f"the policy's move {game.robot_moves[move].label} is not "
                           "enabled", path_to(n), explored=len(parent))
        succ = []
        for t in sem.successors(game, state, move):
            m = (t, next_memory, flags | sem.reach_flags(game, t))
            succ.append(m)
            if m not in parent:
                parent[m] = n
                stack.append(m)
        edges[n] = succ
    nodes = list(edges)
    if not infinite:
        for component in _components(nodes, edges, lambda n: n[2] != full):
            cycle = _fair_cycle(component, edges, [])
            return Verdict(False, "a play never meets every goal", path_to(cycle[0]),
                           tuple(c[0] for c in cycle), explored=len(nodes))
        return Verdict(True, explored=len(nodes))
    goals: list[tuple[str, Callable[[Node], bool]]] = [
        (g.name, _holds_in(game, g.body)) for g in objective.recurrence]
    if objective.reach:
        names = ", ".join(g.name for g in objective.reach)
        goals.append((names, lambda n: n[2] == full))
    fair = [_holds_in(game, a.body) for a in objective.fairness]
    for name, met in goals:
        for component in _components(nodes, edges, _negated(met)):
            if all(any(f(n) for n in component) for f in fair):
                cycle = _fair_cycle(component, edges, fair)
                return Verdict(False, f"a play fair for the environment misses goal {name} "
                               "forever", path_to(cycle[0]), tuple(c[0] for c in cycle),
                               name, explored=len(nodes))
    return Verdict(True, explored=len(nodes))


def _holds_in(game: Game, expr: model.Expr) -> Callable[[tuple[Any, ...]], bool]:
    """A test on a node (closed-loop or flagged) by its game state, the first item."""
    return lambda n: sem.holds(game, expr, n[0])


def _negated(test: Callable[[Node], bool]) -> Callable[[Node], bool]:
    return lambda n: not test(n)


def _components(nodes: list[Node], edges: dict[Node, list[Node]],
                keep: Callable[[Node], bool]) -> list[list[Node]]:
    """The strongly connected components with a cycle of the subgraph of nodes kept
    (Tarjan, iterative)."""
    kept = {n for n in nodes if keep(n)}
    index: dict[Node, int] = {}
    low: dict[Node, int] = {}
    on_stack: set[Node] = set()
    stack: list[Node] = []
    out: list[list[Node]] = []
    for root in nodes:
        if root not in kept or root in index:
            continue
        work = [(root, 0)]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, i = work[-1]
            succ = [w for w in edges[v] if w in kept]
            if i < len(succ):
                work[-1] = (v, i + 1)
                w = succ[i]
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in edges[v]:
                    out.append(comp)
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
