"""DistanceToGoal: the ranking behind the paper's well-founded `round` (Game -> Ranking).

What it is, exactly. A *robot part* is the robot's share of a state: its place, its
variables and the outline automaton's state (everything but the agents). The *relaxed
robot graph* has the robot parts as nodes and an edge r -(m)-> r' for every robot move m
that may be enabled at r for some agent state (atoms that read agents count as "maybe",
in three-valued logic), whose effects land in range, that the outline allows and that
follows a roadmap edge, where r' is the robot part m produces (robot effects must read
robot components only) and both r and r' may satisfy the requirements (requirement atoms
that read agents count as "maybe"; robot-only ones such as `energy > emin` are exact).
Goal parts are the nodes where the goal may hold. Every edge costs the pair
(length of the roadmap edge it takes, or 0 if the robot stays, 1 move), compared
lexicographically, so a move that keeps the place still costs something and no cost is
zero. `DistanceToGoal(r)` is the least cost of a path from r to a goal part (Dijkstra,
backwards); parts that cannot reach a goal part have no distance (infinite rank).

`level(r)` numbers the distinct distances 0, 1, 2, ... in increasing order (`top` for
the infinite ones), and `round = {(s, s') : level(s) > level(s')}` over the robot parts of
s and s'. It is well-founded because levels are naturals. Because the relaxation only adds
possibilities, an infinite rank is a real dead end: no play from there reaches the goal.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

from tmpdsl import model
from tmpdsl.game.game import Game, State
from tmpdsl.game.support import Supports
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.synth.cegis.terms import Unsupported

Part = tuple[int, ...]


@dataclass
class Ranking:
    comps: tuple[int, ...]  # robot components (at first, outline last if any)
    levels: dict[Part, int]  # finite levels only
    distance: dict[Part, tuple[float, int]]
    top: int
    edges: dict[Part, tuple[tuple[int, Part], ...]]  # relaxed moves (move, successor part)
    goal_maybe: frozenset[Part]
    goal_sure: frozenset[Part]
    maybe_safe: frozenset[Part]
    stats: dict[str, float] = field(default_factory=dict)

    def part(self, state: State) -> Part:
        return tuple(state[c] for c in self.comps)

    def level(self, part: Part) -> int:
        return self.levels.get(part, self.top)

    def decreasing(self, part: Part) -> tuple[tuple[int, Part], ...]:
        """Relaxed moves from `part` to a part of strictly smaller level, best first."""
        here = self.level(part)
        out = [(m, p2) for m, p2 in self.edges.get(part, ()) if self.level(p2) < here]
        out.sort(key=lambda mp: (self.level(mp[1]), mp[0]))
        return tuple(out)

    def closure(self, start: Part) -> list[Part]:
        """Robot parts reachable from `start` by rank-decreasing relaxed moves, in increasing
        level (then lexicographic) order."""
        seen = {start}
        todo = [start]
        while todo:
            p = todo.pop()
            if p in self.goal_sure:
                continue
            for _, p2 in self.decreasing(p):
                if p2 not in seen:
                    seen.add(p2)
                    todo.append(p2)
        return sorted(seen, key=lambda p: (self.level(p), p))


def _maybe(ev: Vectorizer, sup: Supports, agent_comps: frozenset[int], e: model.Expr,
           vals: list[int | np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(may be true, may be false) of e, atoms that read agents being unknown."""
    if not (sup(e) & agent_comps):
        v = np.asarray(ev.boolean_at(e, vals), dtype=bool)
        return v, ~v
    match e:
        case model.Not(operand=x):
            t, f = _maybe(ev, sup, agent_comps, x, vals)
            return f, t
        case model.BoolOp(op=op, left=l, right=r):
            lt, lf = _maybe(ev, sup, agent_comps, l, vals)
            rt, rf = _maybe(ev, sup, agent_comps, r, vals)
            if op == "and":
                return lt & rt, lf | rf
            if op == "or":
                return lt | rt, lf & rf
            return lf | rt, lt & rf
    return np.ones((), dtype=bool), np.ones((), dtype=bool)


def distance_to_goal(game: Game) -> Ranking:
    """The ranking of the module docstring."""
    ev = Vectorizer(game)
    sup = Supports(game)
    comps = tuple(i for i, c in enumerate(game.components) if c.owner != "agent")
    assert comps[0] == game.at
    agent_comps = frozenset(i for i, c in enumerate(game.components) if c.owner == "agent")
    rest = comps[1:]
    rest_shape = tuple(game.components[c].size for c in rest)
    rest_grid = [g.reshape(-1) for g in np.indices(rest_shape)] if rest else []
    count = int(np.prod(rest_shape)) if rest else 1
    n_places = game.components[game.at].size
    for mv in game.robot_moves:
        for comp, value in mv.effects:
            if sup(value) & agent_comps:
                raise Unsupported(f"the effect of {mv.label} on {game.components[comp].name} reads "
                                  "the agents' state")

    def vals_for(q: int) -> list[int | np.ndarray]:
        vals: list[int | np.ndarray] = [0] * len(game.components)
        vals[game.at] = q
        for c, g in zip(rest, rest_grid):
            vals[c] = g
        return vals

    def full(arr: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(arr, dtype=bool), (count,))

    outline = game.outline
    ol_pos = rest.index(outline.component) if outline is not None else None
    safe_maybe: dict[int, np.ndarray] = {}
    goal_t: dict[int, np.ndarray] = {}
    goal_f: dict[int, np.ndarray] = {}
    for q in range(n_places):
        vals = vals_for(q)
        safe_maybe[q] = full(_maybe(ev, sup, agent_comps, game.safety, vals)[0])
        t, f = _maybe(ev, sup, agent_comps, game.goal, vals)
        goal_t[q], goal_f[q] = full(t), full(f)

    rest_tuples: list[tuple[int, ...]] = (
        list(zip(*(g.tolist() for g in rest_grid))) if rest else [()])

    def part_of(q: int, k: int) -> Part:
        return (q,) + rest_tuples[k]

    edges: dict[Part, list[tuple[int, Part]]] = {}
    costs: dict[tuple[Part, int], tuple[float, int]] = {}
    adjacency = game.geometry.adjacency
    for q in range(n_places):
        vals = vals_for(q)
        src_ok = safe_maybe[q] & ~(goal_t[q] & ~goal_f[q])  # no moves out of a sure goal
        if not src_ok.any():
            continue
        for mi, mv in enumerate(game.robot_moves):
            target = q if mv.target_place is None else mv.target_place
            if target != q and (q, target) not in adjacency:
                continue
            ok = src_ok & full(_maybe(ev, sup, agent_comps, mv.guard, vals)[0])
            if not ok.any():
                continue
            nxt = [g.copy() for g in rest_grid]
            for comp, value in mv.effects:
                if comp == game.at or comp in agent_comps:
                    continue  # the robot's write to an agent's variable: not in the robot part
                idx, valid = ev.effect_at(comp, value, vals)
                ok = ok & full(valid)
                nxt[rest.index(comp)] = np.broadcast_to(idx, (count,)).copy()
            if outline is not None:
                assert ol_pos is not None
                table = np.full(game.components[outline.component].size, -1)
                for (oq, om), q2 in outline.delta.items():
                    if om == mi:
                        table[oq] = q2
                to = table[rest_grid[ol_pos]]
                ok = ok & (to >= 0)
                nxt[ol_pos] = np.maximum(to, 0)
            if not ok.any():
                continue
            length = game.geometry.edge_length.get((q, target), 0.0) if target != q else 0.0
            dst_ks = np.ravel_multi_index(nxt, rest_shape) if rest else np.zeros(count, dtype=int)
            ok = ok & safe_maybe[target][dst_ks]
            for k in np.flatnonzero(ok).tolist():
                src = (q,) + rest_tuples[k]
                dst = (target,) + rest_tuples[int(dst_ks[k])]
                edges.setdefault(src, []).append((mi, dst))
                costs[(src, mi)] = (float(length), 1)

    goal_maybe = set()
    goal_sure = set()
    maybe_safe = set()
    for q in range(n_places):
        for k in range(count):
            if not safe_maybe[q][k]:
                continue
            p = part_of(q, k)
            maybe_safe.add(p)
            if goal_t[q][k]:
                goal_maybe.add(p)
                if not goal_f[q][k]:
                    goal_sure.add(p)

    # Dijkstra backwards from the goal parts.
    preds: dict[Part, list[tuple[Part, tuple[float, int]]]] = {}
    for src, outs in edges.items():
        for mi, dst in outs:
            preds.setdefault(dst, []).append((src, costs[(src, mi)]))
    dist: dict[Part, tuple[float, int]] = {}
    heap: list[tuple[float, int, Part]] = [(0.0, 0, p) for p in sorted(goal_maybe)]
    heapq.heapify(heap)
    while heap:
        d, h, p = heapq.heappop(heap)
        if p in dist:
            continue
        dist[p] = (d, h)
        for src, (w, hops) in preds.get(p, ()):
            if src not in dist:
                heapq.heappush(heap, (d + w, h + hops, src))
    keys = sorted(set(dist.values()))
    index = {k: i for i, k in enumerate(keys)}
    levels = {p: index[d] for p, d in dist.items()}
    return Ranking(
        comps=comps, levels=levels, distance=dist, top=len(keys),
        edges={p: tuple(v) for p, v in edges.items()},
        goal_maybe=frozenset(goal_maybe), goal_sure=frozenset(goal_sure),
        maybe_safe=frozenset(maybe_safe),
    )


__all__ = ["Part", "Ranking", "distance_to_goal"]
