"""Vacuity checks on a lowered game (Game, Source -> diagnostics), run before synthesis.

A synthesis tool is trusted only if "realizable" never holds vacuously. These checks find,
cheaply and from the game alone, specs whose verdict would mean nothing or that cannot be
what their author meant, and point at the statements that cause it:

- no initial state: the agents' starts and the `assume … initially` / `assume always`
  bodies exclude every state (error, at the assumptions);
- the environment cornered (Spectra's *well-separation*): a state the agents can reach,
  whatever the robot does, in which no move of theirs keeps the `assume always` bodies. The
  semantics hands such plays to the robot, so a policy could win by breaking the
  environment rather than by doing the task (error, at the assumptions, with the state),
  unless the assumption's line carries the pragma `# tmpc: allow deadlock`;
- a requirement false in every initial state, a goal no state satisfies (errors);
- a goal only the robot's unreachable parts satisfy: the places of the start's component
  of the placement graph (and the robot's variables) never reach it (error);
- a robot action never enabled where the robot can be (warning);
- a real-valued cost (`energy -= 0.5 * length(to)`) that can be smaller than one unit of
  its integer variable: rounded down, it costs a whole unit (warning).

Every check is exact on what it decides: where a shape is too large to decide in a
fraction of a second (a group of coupled agents over millions of states) it says nothing.
Conjunctions are split into conjuncts and grouped by the agent components they read, so
`distance(pr2, chef) >= 2` over two chefs is two small tables, not one product.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from tmpdsl import errors, model
from tmpdsl.game import semantics
from tmpdsl.game.bodies import box_dilate
from tmpdsl.game.game import AgentMember, Game, Outline, State
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.source import Diagnostic, Source, Span

PRAGMA_ALLOW_DEADLOCK = "tmpc: allow deadlock"
TABLE_CAP = 20_000_000  # largest product of component sizes one group is tabulated over
GROUP_STATES_CAP = 200_000  # largest agent group explored state by state
ROBOT_PARTS_CAP = 2_000_000  # largest robot part (place x variables x outline) explored


def conjuncts(expr: model.Expr) -> list[model.Expr]:
    if isinstance(expr, model.BoolOp) and expr.op == "and":
        return conjuncts(expr.left) + conjuncts(expr.right)
    if isinstance(expr, model.Const) and expr.value is True:
        return []
    return [expr]


@dataclass(frozen=True)
class _Conjunct:
    expr: model.Expr
    origin: str  # "assume NAME", "require NAME", "goal NAME"
    span: Span


class _Tables:
    """Conjuncts as bool arrays over the game's components (length 1 where not read)."""

    def __init__(self, game: Game, vectorizer: Vectorizer | None = None):
        self.game = game
        self.vec = vectorizer if vectorizer is not None else Vectorizer(game)
        self.robot_comps = frozenset(i for i, c in enumerate(game.components) if c.owner != "agent")

    def table(self, expr: model.Expr) -> np.ndarray:
        return self.vec.boolean_table(expr)

    @staticmethod
    def reads(arr: np.ndarray) -> frozenset[int]:
        return frozenset(i for i, n in enumerate(arr.shape) if n > 1)


def _restrict(arr: np.ndarray, choices: dict[int, Sequence[int]]) -> np.ndarray:
    """`arr` with each axis c in `choices` cut down to those indices (kept as an axis)."""
    for comp, idx in choices.items():
        if arr.shape[comp] > 1:
            arr = np.take(arr, np.asarray(idx, dtype=np.int64), axis=comp)
    return arr


def _groups(items: list[tuple[object, frozenset[int]]], always_together: Iterable[frozenset[int]] = ()
            ) -> list[tuple[list[object], frozenset[int]]]:
    """Union of items that share a component: independent sub-problems."""
    parent: dict[int, int] = {}

    def find(c: int) -> int:
        while parent.setdefault(c, c) != c:
            parent[c] = parent[parent[c]]
            c = parent[c]
        return c

    for comps in [c for _, c in items] + list(always_together):
        ordered = sorted(comps)
        for a, b in zip(ordered, ordered[1:]):
            parent[find(a)] = find(b)
    by_root: dict[int, tuple[list[object], set[int]]] = {}
    constant: list[object] = []
    for item, comps in items:
        if not comps:
            constant.append(item)
            continue
        root = find(min(comps))
        entry = by_root.setdefault(root, ([], set()))
        entry[0].append(item)
        entry[1].update(comps)
    out = [(its, frozenset(cs)) for _, (its, cs) in sorted(by_root.items())]
    if constant:
        out.insert(0, (constant, frozenset()))
    return out


def _satisfiable(arrays: list[np.ndarray]) -> bool | None:
    """Whether the conjunction of broadcastable bool arrays holds somewhere (None: too big)."""
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    if math.prod(shape) > TABLE_CAP:
        return None
    out = np.ones(shape, dtype=bool)
    for a in arrays:
        out &= a
        if not out.any():
            return False
    return True


def _unsatisfiable_groups(tables: _Tables, items: list[_Conjunct], choices: dict[int, Sequence[int]]
                          ) -> list[list[_Conjunct]]:
    """Groups of conjuncts that no state within `choices` satisfies together."""
    arrays = {id(c): _restrict(tables.table(c.expr), choices) for c in items}
    grouped = _groups([(c, tables.reads(arrays[id(c)])) for c in items])
    out = []
    for group, _comps in grouped:
        members = [c for c in group if isinstance(c, _Conjunct)]
        if _satisfiable([arrays[id(c)] for c in members]) is False:
            out.append(members)
    return out


def _minimal_origins(tables: _Tables, group: list[_Conjunct], choices: dict[int, Sequence[int]]) -> list[_Conjunct]:
    """The statements of an unsatisfiable group, or one of them if it is unsatisfiable alone."""
    by_origin: dict[str, list[_Conjunct]] = {}
    for c in group:
        by_origin.setdefault(c.origin, []).append(c)
    for origin, cs in by_origin.items():
        if _satisfiable([_restrict(tables.table(c.expr), choices) for c in cs]) is False:
            return [cs[0]]
    return [cs[0] for cs in by_origin.values()]


# ---------------------------------------------------------------- initial states


def _initial_choices(game: Game) -> dict[int, Sequence[int]]:
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    out: dict[int, Sequence[int]] = {}
    for i in range(len(game.components)):
        if i in fixed:
            out[i] = (fixed[i],)
        elif i in allowed:
            out[i] = tuple(allowed[i])
        else:
            out[i] = (0,)
    return out


def _assume_conjuncts(game: Game, kinds: tuple[str, ...]) -> list[_Conjunct]:
    return [_Conjunct(_at_start(game, c), f"assume `{a.name}`", a.span)
            for a in game.assumes if a.kind in kinds for c in conjuncts(a.body)]


def _at_start(game: Game, expr: model.Expr) -> model.Expr:
    """`expr` with the robot's place fixed at its start (initial states only): the same truth
    there, and its tables no longer span every place (distance tables over all places x
    cells are most of this module's cost otherwise)."""
    from tmpdsl.game.lower import substitute

    start = model.PlaceLit(game.geometry.place_names[dict(game.init_robot)[game.at]])

    def rewrite(node: object) -> object | None:
        if isinstance(node, model.RobotPos):
            return model.PlacePos(start, span=node.span)
        if isinstance(node, model.At):
            return start
        return None

    return substitute(expr, rewrite)  # type: ignore[arg-type]


def _initial_checks(game: Game, tables: _Tables, diags: list[Diagnostic]) -> bool:
    """Errors for an empty set of initial states; True when it is not empty (as far as known)."""
    choices = _initial_choices(game)
    init = _assume_conjuncts(game, ("initially", "always"))
    ok = True
    for group in _unsatisfiable_groups(tables, init, choices):
        culprits = _minimal_origins(tables, group, choices)
        names = " and ".join(c.origin for c in culprits)
        for c in culprits:
            diags.append(Diagnostic(
                "error", errors.NO_INITIAL_STATE,
                f"no initial state satisfies {names} (with the robot's start and the agents' "
                "starts): every verdict would hold vacuously", c.span,
                ("the initial states are the robot's start with every agent start allowed by "
                 "`start` and the assumptions",)))
        ok = False
    if not ok:
        return False
    for req in game.requires:
        items = init + [_Conjunct(_at_start(game, c), f"require `{req.name}`", req.span)
                        for c in conjuncts(req.body)]
        if _unsatisfiable_groups(tables, items, choices):
            diags.append(Diagnostic(
                "error", errors.REQUIREMENT_NEVER_INITIAL,
                f"requirement `{req.name}` is false in every initial state, so no play can "
                "satisfy it", req.span))
    return True


# ---------------------------------------------------------------- goals


def _goals(game: Game) -> tuple[model.Goal, ...]:
    """Every goal in spec order (a single-goal game keeps its one goal in `game.goal`)."""
    return game.goals or game.objective().reach


def _goal_checks(game: Game, tables: _Tables, diags: list[Diagnostic]) -> list[model.Goal]:
    """E0507 for each goal (reach or recurrence) no state satisfies, and E0511 for each
    fairness assumption no state satisfies (every play would be unfair: won vacuously).
    Each goal is judged alone: GR(1) goals need not hold at the same time. Returns the
    goals that some state satisfies."""
    satisfiable = []
    for goal in _goals(game):
        items = [_Conjunct(c, f"goal `{goal.name}`", goal.span) for c in conjuncts(goal.body)]
        if _unsatisfiable_groups(tables, items, {}):
            diags.append(Diagnostic("error", errors.GOAL_UNSATISFIABLE,
                                    f"no state satisfies goal `{goal.name}`", goal.span))
        else:
            satisfiable.append(goal)
    for fair in game.fairness:
        items = [_Conjunct(c, f"assume `{fair.name}`", fair.span) for c in conjuncts(fair.body)]
        if _unsatisfiable_groups(tables, items, {}):
            diags.append(Diagnostic(
                "error", errors.FAIRNESS_UNSATISFIABLE,
                f"no state satisfies assumption `{fair.name}`: every play would be unfair, so "
                "the robot would win every play vacuously", fair.span))
    return satisfiable


# ---------------------------------------------------------------- the environment


def _allowed_deadlock(source: Source | None, span: Span) -> bool:
    if source is None:
        return False
    return any(PRAGMA_ALLOW_DEADLOCK in source.line_text(line)
               for line in range(span.line, span.end_line + 1))


def _reads_of(tables: _Tables, exprs: Iterable[model.Expr]) -> frozenset[int]:
    out: set[int] = set()
    for e in exprs:
        out |= tables.reads(tables.table(e))
    return frozenset(out)


def _environment_checks(game: Game, tables: _Tables, source: Source | None,
                        diags: list[Diagnostic]) -> None:
    """Deadlocks of the environment in the states the agents can reach whatever the robot
    does. Decided when the agents' part evolves on its own (their guards, effects and the
    `assume always` bodies read no robot state, and no robot effect writes theirs)."""
    always = [a for a in game.assumes if a.kind == "always" and not _allowed_deadlock(source, a.span)]
    if not always or not game.members:
        return
    robot = tables.robot_comps
    agent_exprs = [e for m in game.members for act in m.actions
                   for e in (act.guard, *(v for _, v in act.effects))]
    if _reads_of(tables, agent_exprs) & robot:
        return
    inv = [_Conjunct(c, f"assume `{a.name}`", a.span)
           for a in game.assumes if a.kind == "always" for c in conjuncts(a.body)]
    inv_arrays = {id(c): tables.table(c.expr) for c in inv}
    if any(tables.reads(a) & robot for a in inv_arrays.values()):
        return
    if any(comp not in robot for m in game.robot_moves for comp, _ in m.effects):
        return
    choices = _initial_choices(game)
    init = _assume_conjuncts(game, ("initially",))
    init_arrays = {id(c): _restrict(tables.table(c.expr), {k: v for k, v in choices.items() if k in robot})
                   for c in init}
    member_comps: list[frozenset[int]] = []
    for m in game.members:
        own = set(m.vars)
        if m.col is not None and m.row is not None:
            own |= {m.col, m.row}
        member_comps.append(frozenset(own))
    coupling: list[frozenset[int]] = []  # a member's own components, and what its actions read, move together
    for m, comps in zip(game.members, member_comps):
        reads = _reads_of(tables, [e for act in m.actions for e in (act.guard, *(v for _, v in act.effects))])
        coupling.append(comps | reads)
    items: list[tuple[object, frozenset[int]]] = [(c, tables.reads(inv_arrays[id(c)])) for c in inv]
    items += [(c, tables.reads(init_arrays[id(c)])) for c in init]
    items += [(k, comps) for k, comps in enumerate(member_comps)]
    for group, comps in _groups(items, coupling):
        if not comps:
            continue
        k_members = [k for k in group if isinstance(k, int)]
        g_inv = [c for c in group if isinstance(c, _Conjunct) and id(c) in inv_arrays]
        if not g_inv:
            continue
        g_init = [c for c in group if isinstance(c, _Conjunct) and id(c) in init_arrays]
        found = _group_deadlock(game, tables, sorted(comps), k_members,
                                [inv_arrays[id(c)] for c in g_inv], [init_arrays[id(c)] for c in g_init],
                                choices)
        if found is None:
            continue
        described = _describe(game, found, k_members)
        origins = list(dict.fromkeys((c.origin, c.span) for c in g_inv))
        names = " and ".join(o for o, _ in origins)
        for _origin, span in origins:
            diags.append(Diagnostic(
                "error", errors.ENVIRONMENT_CORNERED,
                f"the environment can reach a state in which no move of it satisfies {names} "
                f"({described}): a policy could win there by cornering the environment, so "
                "the spec is vacuous", span,
                ("the agents reach it whatever the robot does; weaken the assumption, or, if "
                 f"plays that end this way are intended, add `# {PRAGMA_ALLOW_DEADLOCK}` to "
                 "the assumption's line",)))


def _group_deadlock(game: Game, tables: _Tables, comps: list[int], k_members: list[int],
                    inv: list[np.ndarray], init: list[np.ndarray], choices: dict[int, Sequence[int]]
                    ) -> State | None:
    """A reachable state of one group of members with no move that keeps the invariant."""
    sizes = [game.components[c].size for c in comps]
    if math.prod(sizes) > GROUP_STATES_CAP:
        return None
    shape_all = [1] * len(game.components)
    for c, n in zip(comps, sizes):
        shape_all[c] = n

    def squeeze(arr: np.ndarray) -> np.ndarray:
        full = np.broadcast_to(arr, np.broadcast_shapes(arr.shape, tuple(shape_all)))
        index = tuple(slice(None) if i in comps else 0 for i in range(len(game.components)))
        return np.asarray(full[index])

    ok = np.ones(sizes, dtype=bool)
    for a in inv:
        ok &= squeeze(a)
    start = ok.copy()
    for a in init:
        start &= squeeze(a)
    start &= _allowed_mask(shape_all, comps, choices)
    base = [choices[i][0] for i in range(len(game.components))]
    if len(k_members) == 1 and _only_moves(game, k_members[0], comps):
        return _grid_deadlock(game, game.members[k_members[0]], comps, ok, start, base)
    frontier = [tuple(int(v) for v in idx) for idx in zip(*np.nonzero(start))]
    seen = set(frontier)
    while frontier:
        nxt_frontier = []
        for local in frontier:
            state = list(base)
            for c, v in zip(comps, local):
                state[c] = v
            succs = _successors(game, tuple(state), k_members, comps, ok)
            if not succs:
                return tuple(state)
            for s in succs:
                if s not in seen:
                    seen.add(s)
                    nxt_frontier.append(s)
        frontier = nxt_frontier
    return None


def _only_moves(game: Game, k: int, comps: list[int]) -> bool:
    member = game.members[k]
    return (not member.actions and member.col is not None and member.row is not None
            and comps == sorted((member.col, member.row)))


def _grid_deadlock(game: Game, member: AgentMember, comps: list[int], ok: np.ndarray, start: np.ndarray,
                   base: list[int]) -> State | None:
    """`_group_deadlock` for a member that only moves: reachability by box dilation."""
    if comps != [member.col, member.row]:
        ok, start = ok.T, start.T  # local axes in (col, row) order
    reach = start.copy()
    while True:
        grown = reach | (box_dilate(reach, member.step) & ok)
        if (grown == reach).all():
            break
        reach = grown
    stuck = reach & ~box_dilate(ok, member.step)
    if not stuck.any():
        return None
    col, row = (int(v) for v in np.argwhere(stuck)[0])
    state = list(base)
    assert member.col is not None and member.row is not None  # _only_moves: a grid member
    state[member.col], state[member.row] = col, row
    return tuple(state)


def _allowed_mask(shape_all: list[int], comps: list[int], choices: dict[int, Sequence[int]]) -> np.ndarray:
    mask = np.zeros([shape_all[c] for c in comps], dtype=bool)
    mask[np.ix_(*[np.asarray(choices[c]) for c in comps])] = True
    return mask


def _successors(game: Game, state: State, k_members: list[int], comps: list[int],
                ok: np.ndarray) -> list[tuple[int, ...]]:
    options = [semantics.member_options(game, state, k) for k in k_members]
    out = []
    for choice in itertools.product(*options):
        nxt = list(state)
        for k, (cell, action) in zip(k_members, choice):
            member = game.members[k]
            if cell is not None:
                assert member.col is not None and member.row is not None
                nxt[member.col], nxt[member.row] = cell
            if action is not None:
                semantics.apply_effects(game, member.actions[action].effects, state, nxt)
        local = tuple(nxt[c] for c in comps)
        if ok[local]:
            out.append(local)
    return out


def _describe(game: Game, state: State, k_members: list[int]) -> str:
    mapping = game.state_mapping(state)
    parts = []
    for k in k_members:
        m = game.members[k]
        if m.name in mapping:
            parts.append(f"{m.name} at {mapping[m.name]}")
        for c in m.vars:
            parts.append(f"{game.components[c].name} = {mapping[game.components[c].name]}")
    return ", ".join(parts)


# ---------------------------------------------------------------- the robot


def _robot_checks(game: Game, tables: _Tables, graph_components: Sequence[int] | None,
                  diags: list[Diagnostic], goals: Sequence[model.Goal]) -> None:
    """Where the robot's own part (place, variables, outline) can go, over-approximated by
    reading every guard conjunct that mentions an agent as true: actions never enabled there
    (warning) and a goal out of its reach (error)."""
    robot = sorted(tables.robot_comps)
    sizes = [game.components[c].size for c in robot]
    if math.prod(sizes) > ROBOT_PARTS_CAP:
        return
    n = len(game.components)

    agent_axes = [i for i in range(n) if i not in tables.robot_comps]
    index = tuple(slice(None) if i in tables.robot_comps else 0 for i in range(n))

    def robot_only(arr: np.ndarray) -> np.ndarray | None:
        """`arr` over the robot's components (length 1 where it does not read one, as
        `arr`; it broadcasts against the parts), None if it reads an agent's."""
        arr = arr.reshape((1,) * (n - arr.ndim) + arr.shape)
        if any(arr.shape[i] > 1 for i in agent_axes):
            return None
        return np.asarray(arr[index])

    shape = tuple(sizes)
    adjacent_to = tables.vec.adjacency
    enabled: list[np.ndarray] = []
    targets: list[list[tuple[int, np.ndarray, np.ndarray]]] = []
    for mv in game.robot_moves:
        mask = np.ones(shape, dtype=bool)
        for c in conjuncts(mv.guard):
            if isinstance(c, model.BodyClear):
                continue  # reads an agent's cell: taken as satisfiable (and costly to tabulate)
            arr = robot_only(tables.table(c))
            if arr is not None:
                mask &= arr
        if mv.target_place is not None:
            adj = adjacent_to[:, mv.target_place].copy()
            adj[mv.target_place] = True
            mask &= adj.reshape([-1 if c == game.at else 1 for c in robot])
        effs = []
        for comp, value in mv.effects:
            if comp not in tables.robot_comps:
                return  # the robot writes an agent's variable: its part is not its own
            idx, valid = tables.vec.effect(comp, value)
            ri, rv = robot_only(np.asarray(idx)), robot_only(np.asarray(valid))
            if ri is None or rv is None:
                return  # an effect that reads the agents: the robot's part is not its own
            mask &= rv
            effs.append((robot.index(comp), np.broadcast_to(ri, shape), np.broadcast_to(rv, shape)))
        enabled.append(mask)
        targets.append(effs)
    outline = game.outline
    start = tuple(dict(game.init_robot).get(c, 0) for c in robot)
    reached = _robot_reach(shape, start, enabled, targets, robot, outline)
    if reached is None:
        return  # more moves x parts than the check explores
    seen, guard_seen, move_seen = reached
    by_action: dict[str, list[int]] = {}
    for k, mv in enumerate(game.robot_moves):
        by_action.setdefault(mv.action, []).append(k)
    for action, ks in by_action.items():
        if not any(move_seen[k] for k in ks):
            mv = game.robot_moves[ks[0]]
            why = (f"the outline `{outline.name}` never allows it" if outline is not None
                   and any(guard_seen[k] for k in ks) else
                   "its `pre` or its effects' ranges exclude every state the robot can reach "
                   "from its start along the placement graph")
            diags.append(Diagnostic(
                "warning", errors.ACTION_NEVER_ENABLED,
                f"action `{action}` is never enabled: {why}", mv.span))
    for goal in goals:
        _goal_reachable(game, tables, robot_only, seen, robot, shape, graph_components, goal, diags)


# Largest number of (robot part, enabled move) pairs `_robot_reach` holds as edges.
ROBOT_EDGES_CAP = 40_000_000


def _robot_reach(shape: tuple[int, ...], start: tuple[int, ...], enabled: list[np.ndarray],
                 targets: list[list[tuple[int, np.ndarray, np.ndarray]]], robot: list[int],
                 outline: Outline | None
                 ) -> tuple[np.ndarray, list[bool], list[bool]] | None:
    """The robot parts reachable from `start` (a bool array of `shape`), and per move
    whether it is enabled in a reached part (its guard) and whether it is taken there (the
    outline allows it too). Breadth-first over an edge list made with one numpy step per
    move (a Python step per part and move was 0.2-0.5 s of the vacuity check at N = 40).
    None when the edges would be more than ROBOT_EDGES_CAP."""
    size = math.prod(shape)
    sources: list[np.ndarray] = []  # per move: the parts where its guard holds
    taken: list[np.ndarray] = []  # per move: those where the outline allows it too
    heads: list[np.ndarray] = []  # per move: the part it leads to from each of `taken`
    total = 0
    q_pos = robot.index(outline.component) if outline is not None else -1
    q_size = shape[q_pos] if outline is not None else 0
    for k, mask in enumerate(enabled):
        src = np.flatnonzero(mask)
        total += src.size
        if total > ROBOT_EDGES_CAP:
            return None
        moved = src
        if outline is not None:
            allowed = np.zeros(q_size, dtype=bool)
            then = np.zeros(q_size, dtype=np.int64)
            for q in range(q_size):
                if (q, k) in outline.delta:
                    allowed[q], then[q] = True, outline.delta[(q, k)]
            moved = src[allowed[np.unravel_index(src, shape)[q_pos]]]
        at = tuple(np.unravel_index(moved, shape))  # the parts it is taken from
        new = list(at)
        if outline is not None:
            new[q_pos] = then[at[q_pos]]
        for pos, idx, _ in targets[k]:
            new[pos] = idx[at]
        sources.append(src)
        taken.append(moved)
        heads.append(np.ravel_multi_index(tuple(new), shape))
    tails = np.concatenate(taken) if taken else np.zeros(0, dtype=np.int64)
    ends = np.concatenate(heads) if heads else np.zeros(0, dtype=np.int64)
    order = np.argsort(tails, kind="stable")
    tails, ends = tails[order], ends[order]
    first = np.searchsorted(tails, np.arange(size + 1))  # part p's edges: first[p]:first[p+1]
    seen = np.zeros(size, dtype=bool)
    slot = np.zeros(size, dtype=np.int64)  # scratch: which copy of a part is kept
    frontier = np.array([np.ravel_multi_index(start, shape)], dtype=np.int64)
    seen[frontier] = True
    while frontier.size:
        lo, hi = first[frontier], first[frontier + 1]
        counts = hi - lo
        if not counts.sum():
            break
        # Every edge index lo[i] .. hi[i]-1 of the frontier's parts, in one array.
        steps = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        nxt = ends[np.repeat(lo, counts) + steps]
        nxt = nxt[~seen[nxt]]
        slot[nxt] = np.arange(nxt.size)  # one copy of each part (no sort)
        nxt = nxt[slot[nxt] == np.arange(nxt.size)]
        seen[nxt] = True
        frontier = nxt
    guard_seen = [bool(seen[src].any()) for src in sources]
    move_seen = [bool(seen[src].any()) for src in taken]
    return seen.reshape(shape), guard_seen, move_seen


def _goal_reachable(game: Game, tables: _Tables, robot_only: Callable[[np.ndarray], np.ndarray | None],
                    seen: np.ndarray, robot: list[int], shape: tuple[int, ...],
                    graph_components: Sequence[int] | None, goal: model.Goal,
                    diags: list[Diagnostic]) -> None:
    """E0508 when `goal` holds only in robot parts the robot never reaches from its start."""
    goal_parts = np.ones(shape, dtype=bool)
    for c in conjuncts(goal.body):
        arr = robot_only(tables.table(c))
        if arr is not None:
            goal_parts &= arr
    if goal_parts.any() and not (goal_parts & seen).any():
        notes = []
        at_axis = robot.index(game.at)
        goal_places = np.nonzero(goal_parts.any(axis=tuple(i for i in range(len(robot)) if i != at_axis)))[0]
        if graph_components is not None:
            start_comp = graph_components[dict(game.init_robot)[game.at]]
            names = [game.geometry.place_names[p] for p in goal_places.tolist()
                     if graph_components[p] != start_comp][:5]
            if names and all(graph_components[p] != start_comp for p in goal_places.tolist()):
                notes.append("the placement graph joins no path from the start "
                             f"`{game.geometry.place_names[dict(game.init_robot)[game.at]]}` to "
                             + ", ".join(f"`{n}`" for n in names)
                             + ": it has several components (a roadmap too sparse, or a "
                               "`range` too short?)")
        if not notes:
            notes.append("the robot's actions never lead from its start to such a state (the "
                         "variables' ranges, e.g. an energy budget, or the `pre` conditions "
                         "stop it first)")
        diags.append(Diagnostic(
            "error", errors.GOAL_UNREACHABLE,
            f"goal `{goal.name}` holds only where the robot can never be, whatever the "
            "agents do", goal.span, tuple(notes)))


def graph_components(game: Game) -> list[int]:
    """The connected component of each place of the placement graph."""
    n = len(game.geometry.place_names)
    comp = list(range(n))

    def find(a: int) -> int:
        while comp[a] != a:
            comp[a] = comp[comp[a]]
            a = comp[a]
        return a

    for a, b in sorted(game.geometry.adjacency):
        comp[find(a)] = find(b)
    return [find(a) for a in range(n)]


# ---------------------------------------------------------------- costs


def _cost_checks(game: Game, tables: _Tables, diags: list[Diagnostic]) -> None:
    """A real change of an integer variable that can be below one unit is rounded down."""
    seen: set[tuple[int, int, int, int]] = set()
    for mv in game.robot_moves:
        for comp, value in mv.effects:
            if not isinstance(value, (model.Floor, model.FloorStep)):
                continue
            unit = value.step if isinstance(value, model.FloorStep) else 1.0
            span = value.span
            key = (span.line, span.col, span.end_line, span.end_col)
            if key in seen:
                continue
            new = np.asarray(tables.vec.value(value.operand).arr, dtype=np.float64)
            old = np.asarray(tables.vec.component_value(comp).arr, dtype=np.float64)
            with np.errstate(invalid="ignore"):
                change = np.abs(new - old)
            small = np.isfinite(change) & (change > semantics.EPS) & (change < unit - semantics.EPS)
            if small.any():
                seen.add(key)
                name = game.components[comp].name
                low = float(change[small].min())
                what = "one unit" if unit == 1.0 else f"its step {unit:g}"
                diags.append(Diagnostic(
                    "warning", errors.COST_BELOW_UNIT,
                    f"this changes `{name}` by as little as {low:.3g}, less than {what}: the new "
                    f"value is rounded down, so each such change costs a whole "
                    f"{'unit' if unit == 1.0 else 'step'}",
                    span, (f"declare a finer resolution, e.g. `var {name}: LO..HI step 0.1`, or "
                           "scale the cost",)))


# ---------------------------------------------------------------- entry point


def check_vacuity(game: Game, source: Source | None = None, *,
                  vectorizer: Vectorizer | None = None) -> list[Diagnostic]:
    """Every vacuity diagnostic of a lowered game (errors and warnings), in source order.
    `vectorizer`: the game's evaluator, when the compile hands the same one to synthesis
    (the guards' and requirements' tables are then computed once)."""
    tables = _Tables(game, vectorizer)
    diags: list[Diagnostic] = []
    has_initial = _initial_checks(game, tables, diags)
    goals = _goal_checks(game, tables, diags)
    if has_initial:
        _environment_checks(game, tables, source, diags)
    _robot_checks(game, tables, graph_components(game), diags, goals)
    _cost_checks(game, tables, diags)
    # One assumption's conjuncts share its span and name: when several are unsatisfiable on
    # their own, each would repeat the same diagnostic.
    unique = list(dict.fromkeys(diags))
    unique.sort(key=lambda d: (d.span.line, d.span.col))
    return unique


__all__ = ["PRAGMA_ALLOW_DEADLOCK", "check_vacuity", "conjuncts", "graph_components"]
