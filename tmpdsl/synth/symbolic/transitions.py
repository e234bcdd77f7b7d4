"""The game's rules as BDDs (Game -> SymbolicGame): sets, the robot's moves, each member's step.

Everything follows `tmpdsl.game.semantics` (the concurrent round): the robot and every member
choose from the current state s, all effects read s, a member's action overwrites what the
robot's move wrote (members in order, the last writer wins), and successors that break
`assume always` are not possible answers.

- `step_parts`: the robot relation Rob(s, t) = OR over moves m of en_m(s) AND t = f_m(s) on
  every non-cell component (cells are the agents'), kept apart per effect: (t = f(s), OR of
  the en_m of the moves with that effect). en_m is the guard, every effect in range, a
  roadmap edge for `at := p`, and the outline's permission. `robot` is their union.
- `members`: per member, its grid step as one relation per axis (|cell - cell'| <= step, the
  next cell inside the grid) and its actions as (enabled(s), relation over the components it
  writes). The environment's answer is quantified one member at a time (see
  `fixpoint.cpre`), which is what keeps the cost with the structure of the game.
"""

from __future__ import annotations

import functools
from dataclasses import field

import numpy as np

from tmpdsl.game.game import Game
from tmpdsl.synth.symbolic.encoding import Encoding, Function, conjuncts
from tmpdsl.tree import Record, record


@record
class MemberAction(Record):
    enabled: Function  # over s: guard and effects in range
    writes: Function  # over (s, t of the written components): t_c == value(s)
    written_vars: tuple[str, ...]


@record
class MemberStep(Record):
    name: str
    axes: tuple[tuple[Function, tuple[str, ...]], ...]  # per cell axis: (window(s, t), t vars)
    actions: tuple[MemberAction, ...]
    idle: Function  # over s: no action enabled (the member keeps its variables)


@record
class RobotMoveBdd(Record):
    index: int
    enabled: Function
    relation: Function  # over (s, t of the non-cell components)


@record
class SymbolicGame(Record):
    enc: Encoding
    domain: Function  # every component in range (current variables)
    safe: Function  # requirements, inside the domain
    goal: Function
    invariant_next: Function  # `assume always` over the successor (next variables)
    initial: Function
    moves: tuple[RobotMoveBdd, ...]
    robot_vars: tuple[str, ...]  # next variables of the non-cell components
    members: tuple[MemberStep, ...]
    # The robot relation partitioned by effect: (relation, OR of the guards of the moves that
    # have it), in move order; Rob = OR of en AND relation over the parts (`robot`).
    step_parts: tuple[tuple[Function, Function], ...] = ()
    # Scratch space of the fixpoint layer (`fixpoint.Predecessors`, built on first use): the
    # last controllable predecessors, reused by the next one. Not part of the game's value.
    memo: dict[str, object] = field(default_factory=dict, compare=False, repr=False)

    @functools.cached_property
    def move_relations(self) -> tuple[Function, ...]:
        """en_m AND relation_m of each move, in move order (built on first use)."""
        return tuple(mv.enabled & mv.relation for mv in self.moves)

    @functools.cached_property
    def robot(self) -> Function:
        """Rob(s, t) = OR over moves of en_m AND relation_m (built on first use)."""
        out = self.enc.bdd.false
        for relation, enabled in self.step_parts:
            out |= enabled & relation
        return out


def _cell_window(enc: Encoding, comp: int, step: int) -> Function:
    size = enc.game.components[comp].size
    here = np.arange(size)
    near = np.abs(here[:, None] - here[None, :]) <= step
    return enc.table_bdd(near, [(comp, False), (comp, True)])


def build(game: Game, enc: Encoding | None = None) -> SymbolicGame:
    enc = enc if enc is not None else Encoding.of(game)
    vec = enc.vec
    n = len(game.components)
    cell_comps = {c for m in game.members if m.col is not None and m.row is not None
                  for c in (m.col, m.row)}
    noncell = [c for c in range(n) if c not in cell_comps]
    domain = enc.domain(range(n))
    safe = enc.expr_bdd(game.safety) & domain
    goal = enc.expr_bdd(game.goal) & domain
    invariant_next = enc.expr_bdd(game.env_invariant, primed=True)

    # Initial states: the robot's start, the members' allowed starts, 0 for the rest.
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    initial = enc.expr_bdd(game.initially) & enc.expr_bdd(game.env_invariant) & domain
    for c in range(n):
        if c in fixed:
            initial &= enc.value_cube(c, fixed[c])
        elif c in allowed:
            initial &= enc.values_bdd(c, allowed[c])
        else:
            initial &= enc.value_cube(c, 0)

    # Robot moves.
    equal = {c: enc.equal(c) for c in noncell}
    outline = game.outline
    at = game.at
    moves: list[RobotMoveBdd] = []
    parts: dict[Function, Function] = {}  # relation -> OR of the guards having it
    guards = enc.conjunctions([conjuncts(mv.guard) for mv in game.robot_moves])
    if any(comp in cell_comps for mv in game.robot_moves for comp, _ in mv.effects):
        raise ValueError("an effect writes an agent's cell")
    # Every move's effects at once: their tables are built in batches (see effect_relations).
    effect_bdds = iter(enc.effect_relations([e for mv in game.robot_moves for e in mv.effects]))
    # `at := p` needs a roadmap edge (or staying at p): the places it starts from, one
    # table per move, built in one batch.
    targets = [mv.target_place for mv in game.robot_moves if mv.target_place is not None]
    edges: dict[int, Function] = {}
    if targets:
        here = np.arange(game.components[at].size)
        starts = (here[None, :] == np.array(targets)[:, None]) | vec._adj[here][:, targets].T
        edges = dict(zip(targets, enc.tables_bdd(starts, [(at, False)])))
    for mi, mv in enumerate(game.robot_moves):
        en = guards[mi] & domain
        if mv.target_place is not None:
            en &= edges[mv.target_place]
        rel = enc.bdd.true
        written: set[int] = set()
        for comp, _ in mv.effects:
            ok, r = next(effect_bdds)
            en &= ok
            rel &= r
            written.add(comp)
        if outline is not None:
            q = outline.component
            size = game.components[q].size
            allowed_q = np.array([(qq, mi) in outline.delta for qq in range(size)])
            nxt = np.zeros((size, size), dtype=bool)
            for qq in range(size):
                if allowed_q[qq]:
                    nxt[qq, outline.delta[(qq, mi)]] = True
            en &= enc.table_bdd(allowed_q, [(q, False)])
            rel &= enc.table_bdd(nxt, [(q, False), (q, True)])
            written.add(q)
        if en == enc.bdd.false:
            continue
        for c in noncell:
            if c not in written:
                rel &= equal[c]
        moves.append(RobotMoveBdd(mi, en, rel))
        parts[rel] = parts.get(rel, enc.bdd.false) | en

    # Members.
    members: list[MemberStep] = []
    for mem in game.members:
        axes: list[tuple[Function, tuple[str, ...]]] = []
        if mem.col is not None and mem.row is not None:
            for comp in (mem.col, mem.row):
                if game.components[comp].size > 1:
                    axes.append((_cell_window(enc, comp, mem.step), tuple(enc.var_names(comp, True))))
        actions: list[MemberAction] = []
        any_enabled = enc.bdd.false
        for act in mem.actions:
            en = enc.expr_bdd(act.guard) & domain
            rel = enc.bdd.true
            comps: list[int] = []
            for comp, expr in act.effects:
                if comp in cell_comps:
                    raise ValueError("an agent's action writes a cell")
                ok, r = enc.effect_relation(comp, expr)
                en &= ok
                rel &= r
                comps.append(comp)
            any_enabled |= en
            if en != enc.bdd.false:
                actions.append(MemberAction(en, rel, tuple(enc.vars_of(sorted(set(comps)), True))))
        members.append(MemberStep(mem.name, tuple(axes), tuple(actions), ~any_enabled))
    return SymbolicGame(enc, domain, safe, goal, invariant_next, initial, tuple(moves),
                        tuple(enc.vars_of(noncell, True)), tuple(members),
                        tuple((rel, en) for rel, en in parts.items()))
