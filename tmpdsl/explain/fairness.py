"""The fairness candidate (a lasso of the environment's strategy -> checked assumptions): an
`assume NAME: always eventually E` that the environment's winning cycle breaks, and that makes
the spec realizable once added, re-decided by the complete engine on the spec with it.

Candidates are read off the cycle, for each agent member: a region of the workspace its cell
stays in on the whole cycle gives `always eventually not (chef[1] in pass_mid)` ("the chef
leaves the pass"); a region it never enters gives `always eventually chef[1] in corner`, and
for an agent array the whole agent (`chef in corner`: every member at once); an agent's
boolean variable constant on the cycle gives the other value. The agent's own moving region
is never a candidate (it never leaves it). Each one is kept only when the cycle breaks it on
the lowered spec (E false in every state of the cycle), and suggested only when the engine
decides the spec with it realizable (and not vacuous).
"""

from __future__ import annotations

from dataclasses import dataclass

from tmpdsl.explain.variants import Oracle
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State

MAX_TRIES = 6  # candidate assumptions decided by the engine


@dataclass(frozen=True)
class FairnessRepair:
    name: str
    expression: str
    realizable: bool  # decided by the engine on the spec with the assumption added

    @property
    def statement(self) -> str:
        return f"assume {self.name}: always eventually {self.expression}"

    @property
    def text(self) -> str:
        return f"realizable with `{self.statement}` added (the environment's cycle breaks it)"


def _ident(name: str) -> str:
    return name.replace("[", "").replace("]", "").replace(".", "_")


def _in(game: Game, k: int, state: State, region: str) -> bool:
    """Member k's cell centre lies in the region (how `member in region` reads it)."""
    m = game.members[k]
    if m.col is None or m.row is None or m.region is None:
        return False
    return game.geometry.regions[region].contains(*game.geometry.cell_xy(m.region, state[m.col], state[m.row]))


def _reachable(game: Game, k: int, region: str) -> bool:
    """Some cell of member k's grid has its centre in the region (else `in region` is a
    fairness assumption no state satisfies)."""
    m = game.members[k]
    if m.region is None:
        return False
    cols, rows = game.geometry.region_cells[m.region]
    rect = game.geometry.regions[region]
    return any(rect.contains(*game.geometry.cell_xy(m.region, c, r)) for c in range(cols) for r in range(rows))


def candidates(game: Game, cycle: tuple[State, ...]) -> list[tuple[str, str]]:
    """(name, expression) of the assumptions the cycle may break, leaving first."""
    leaves: list[tuple[str, str]] = []
    visits: list[tuple[str, str]] = []
    whole: list[tuple[str, str]] = []
    flips: list[tuple[str, str]] = []
    regions = game.geometry.regions
    by_agent: dict[str, list[int]] = {}
    for k, m in enumerate(game.members):
        by_agent.setdefault(m.agent, []).append(k)
        for comp in m.vars:
            c = game.components[comp]
            values = {s[comp] for s in cycle}
            if len(values) == 1 and isinstance(c.labels[0], bool):
                now = bool(c.labels[next(iter(values))])
                var = c.name
                flips.append((f"{_ident(var)}_{'off' if now else 'on'}", var if not now else f"not {var}"))
        if m.col is None or m.row is None or m.region is None:
            continue
        inside = {r: [_in(game, k, s, r) for s in cycle] for r in sorted(regions)
                  if r != m.region and _reachable(game, k, r)}
        for r, marks in inside.items():
            if all(marks):
                leaves.append((f"{_ident(m.name)}_leaves_{r}", f"not ({m.name} in {r})"))
            elif not any(marks):
                visits.append((f"{_ident(m.name)}_visits_{r}", f"{m.name} in {r}"))
    for agent, ks in by_agent.items():
        if len(ks) < 2 or any(game.members[k].region is None for k in ks):
            continue
        for r in sorted(regions):
            if r == game.members[ks[0]].region:
                continue
            if _reachable(game, ks[0], r) and all(not all(_in(game, k, s, r) for k in ks) for s in cycle):
                whole.append((f"{agent}_visit_{r}", f"{agent} in {r}"))
    return leaves + whole + visits + flips


def fairness_repairs(oracle: Oracle, game: Game, cycle: tuple[State, ...],
                     tries: int = MAX_TRIES) -> tuple[list[FairnessRepair], int]:
    """The checked fairness candidates, and how many were decided."""
    taken = {a.name for a in game.assumes} | {a.name for a in game.fairness}
    found: list[FairnessRepair] = []
    tried = 0
    for name, expr in candidates(game, cycle):
        if tried >= tries or oracle.out_of_time():
            break
        while name in taken:
            name += "_"
        verdict, added = oracle.decide_text(f"assume {name}: always eventually {expr}\n")
        tried += 1
        if verdict != "realizable" or added is None or not added.fairness:
            continue
        body = next((a.body for a in added.fairness if a.name == name), None)
        if body is None or any(sem.holds(added, body, s) for s in cycle):
            continue  # the cycle does not break it on the lowered spec: not this cycle's repair
        found.append(FairnessRepair(name, expr, True))
        break  # the nearest one is enough
    return found, tried
