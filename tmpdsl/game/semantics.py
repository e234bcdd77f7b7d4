"""The reference semantics of a `Game`: a slow, direct interpreter of LANGUAGE.md's rules.

Every engine (exact, CEGIS), `verify` and `simulate` must agree with these functions; the
tests cross-check them on many small games. Nothing here is meant to be fast.

This evaluator stays independent of `tmpdsl.game.vectorize` on purpose: it is the scalar
reference the vectorized evaluator (and through it every engine) is tested against, state by
state, so it must share no evaluation code with it; only the language's constants
(`model.EPS`) are common.

Rules implemented (LANGUAGE.md "Semantics"):
- a robot move is enabled when its guard holds, every effect lands inside its component's
  domain, an `at := p` with p != at follows a roadmap edge, and the outline allows it;
- each agent member picks, independently, a cell at most `step` columns and rows away
  inside its region (staying included) and one of its enabled actions (none enabled, or
  none declared: it only moves, or stays as it is);
- all effects read the old state and apply at once; environment successors that break an
  `assume always` invariant are not possible moves of the environment (if none is left,
  the environment has broken its assumptions and the robot wins the play);
- requirements hold in every state up to and including the first goal state; a non-goal
  state with no enabled robot move is lost for the robot;
- GR(1) objectives (several goals, recurrence, fairness: `solve_gr1`) over the product with
  one memory flag per reach goal; on infinite plays every state is checked and a state
  with no enabled robot move is lost.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Iterator

from tmpdsl import model
from tmpdsl.exhaustive import assert_never
from tmpdsl.game.game import Game, State
from tmpdsl.tree import Record, record


class EvalError(Exception):
    """An expression that cannot be evaluated in a state (a bug upstream, or an agent
    without a position used in `distance`)."""


# ---------------------------------------------------------------- expressions


def _component_value(game: Game, name: str, state: State) -> object:
    i = game.component_index[name]
    return game.components[i].labels[state[i]]


def _position_rect(game: Game, pos: model.Position, state: State) -> tuple[float, float, float, float]:
    """A position as an axis-aligned rectangle (a point is a degenerate one)."""
    geo = game.geometry
    if isinstance(pos, model.RobotPos):
        x, y = geo.place_xy[state[game.at]]
        return (x, y, x, y)
    if isinstance(pos, model.AgentPos):
        member = model.member_name(pos.agent, pos.index)
        if member not in geo.member_region:
            raise EvalError(f"{member} has no position (it does not move on a region grid)")
        col = _component_value(game, f"{member}.col", state)
        row = _component_value(game, f"{member}.row", state)
        x, y = geo.cell_xy(geo.member_region[member], int(col), int(row))  # type: ignore[call-overload]
        return (x, y, x, y)
    if isinstance(pos, model.PlacePos):
        name = eval_expr(game, pos.place, state)
        x, y = geo.place_xy[geo.place_names.index(str(name))]
        return (x, y, x, y)
    if isinstance(pos, model.RegionArea):
        r = geo.regions[pos.name]
        return (r.x0, r.y0, r.x1, r.y1)
    raise EvalError(f"position {pos!r} is not grounded")


def _rect_distance(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    dx = max(b[0] - a[2], a[0] - b[2], 0.0)
    dy = max(b[1] - a[3], a[1] - b[3], 0.0)
    return math.hypot(dx, dy)


_COMPARE = {
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
}

# Comparisons of reals (distances, lengths) tolerate rounding in the last bits (model.EPS),
# so that `distance(...) >= 1.0` means the same to every engine and to the emitted controller.
EPS = model.EPS


def compare(op: str, a: object, b: object) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        fa, fb = float(a), float(b)  # type: ignore[arg-type]
        if op == "==":
            return abs(fa - fb) <= EPS
        if op == "!=":
            return abs(fa - fb) > EPS
        if op == "<":
            return fa < fb - EPS
        if op == "<=":
            return fa <= fb + EPS
        if op == ">":
            return fa > fb + EPS
        return fa >= fb - EPS
    return bool(_COMPARE[op](a, b))


def eval_expr(game: Game, expr: model.Expr, state: State) -> object:
    """The spec-level value of a grounded expression in a state."""
    match expr:
        case model.Const(value=v):
            return v
        case model.PlaceLit(name=n):
            return n
        case model.At():
            return game.geometry.place_names[state[game.at]]
        case model.RobotVar(name=n):
            return _component_value(game, n, state)
        case model.AgentVar(agent=a, index=i, name=n):
            return _component_value(game, f"{model.member_name(a, i)}.{n}", state)
        case model.AgentCell(agent=a, index=i, axis=ax):
            return _component_value(game, f"{model.member_name(a, i)}.{ax}", state)
        case model.Not(operand=e):
            return not eval_expr(game, e, state)
        case model.BoolOp(op=bool_op, left=l, right=r):
            # One case per operator inside: mypy does not narrow a class pattern's literals.
            match bool_op:
                case "and":
                    return bool(eval_expr(game, l, state)) and bool(eval_expr(game, r, state))
                case "or":
                    return bool(eval_expr(game, l, state)) or bool(eval_expr(game, r, state))
                case "implies":
                    return (not eval_expr(game, l, state)) or bool(eval_expr(game, r, state))
                case _:
                    assert_never(bool_op)
        case model.Compare(op=op, left=l, right=r):
            return compare(op, eval_expr(game, l, state), eval_expr(game, r, state))
        case model.Arith(op=op, left=l, right=r):
            x = eval_expr(game, l, state)
            y = eval_expr(game, r, state)
            if op == "+":
                return x + y  # type: ignore[operator]
            if op == "-":
                return x - y  # type: ignore[operator]
            if op == "*":
                return x * y  # type: ignore[operator]
            return x / y  # type: ignore[operator]
        case model.Neg(operand=e):
            return -eval_expr(game, e, state)  # type: ignore[operator]
        case model.Floor(operand=e):
            value = eval_expr(game, e, state)
            if isinstance(value, float) and math.isinf(value):
                return value
            return math.floor(value + EPS)  # type: ignore[operator]
        case model.FloorStep(operand=e, lo=lo, step=step, count=count):
            v = float(eval_expr(game, e, state))  # type: ignore[arg-type]
            k = expr.index(v) if math.isfinite(v) else -1
            return model.step_value(lo, step, k) if 0 <= k < count else math.inf
        case model.InRegion(subject=s, region=reg):
            x0, y0, _, _ = _position_rect(game, s, state)
            return game.geometry.regions[reg].contains(x0, y0)
        case model.Distance(a=a, b=b):
            return _rect_distance(_position_rect(game, a, state), _position_rect(game, b, state))
        case model.Adjacent(place=p):
            target = game.geometry.place_names.index(str(eval_expr(game, p, state)))
            return (state[game.at], target) in game.geometry.adjacency
        case model.BodyClear(agent=a, index=i, table=name):
            col = game.component_index[f"{model.member_name(a, i)}.col"]
            row = game.component_index[f"{model.member_name(a, i)}.row"]
            return bool(game.geometry.cell_tables[name][state[game.at], state[col], state[row]])
        case model.Length(place=p):
            target = game.geometry.place_names.index(str(eval_expr(game, p, state)))
            if target == state[game.at]:
                return 0.0
            return game.geometry.edge_length.get((state[game.at], target), math.inf)
        case model.SelfVar() | model.SelfCell() | model.ArgRef():
            raise EvalError(f"cannot evaluate {type(expr).__name__} in a game (not grounded?)")
        case _:
            assert_never(expr)


def holds(game: Game, expr: model.Expr, state: State) -> bool:
    return bool(eval_expr(game, expr, state))


def _value_index(game: Game, comp: int, value: object) -> int | None:
    """The index of a spec-level value in a component's domain, or None if outside it."""
    labels = game.components[comp].labels
    if isinstance(labels[0], float):  # a stepped variable: values are its grid's floats
        return game.components[comp].index_of.get(value) if isinstance(value, float) else None
    if isinstance(value, float):
        if not value.is_integer():
            return None
        value = int(value)
    if isinstance(value, bool) != isinstance(labels[0], bool):
        return None
    return game.components[comp].index_of.get(value)


# ---------------------------------------------------------------- moves


def apply_effects(game: Game, effects: Iterable[tuple[int, model.Expr]], state: State,
                  into: list[int]) -> bool:
    """Write effects (read from `state`) into `into`; False if one leaves its domain."""
    for comp, value_expr in effects:
        idx = _value_index(game, comp, eval_expr(game, value_expr, state))
        if idx is None:
            return False
        into[comp] = idx
    return True


def robot_step(game: Game, state: State, move: int) -> list[int] | None:
    """The robot's half of the successor (robot components and outline), or None if the
    move is not enabled in `state`."""
    m = game.robot_moves[move]
    if game.outline is not None:
        q = state[game.outline.component]
        if (q, move) not in game.outline.delta:
            return None
    if not holds(game, m.guard, state):
        return None
    here = state[game.at]
    if (m.target_place is not None and m.target_place != here
            and (here, m.target_place) not in game.geometry.adjacency):
        return None
    nxt = list(state)
    if not apply_effects(game, m.effects, state, nxt):
        return None
    if game.outline is not None:
        nxt[game.outline.component] = game.outline.delta[(state[game.outline.component], move)]
    return nxt


def enabled_moves(game: Game, state: State) -> list[int]:
    """Γr(s): indices of the robot moves enabled in `state`, in a fixed order."""
    return [i for i in range(len(game.robot_moves)) if robot_step(game, state, i) is not None]


def member_options(game: Game, state: State, member_index: int) -> list[tuple[tuple[int, int] | None, int | None]]:
    member = game.members[member_index]
    if member.col is not None and member.row is not None:
        c, r = state[member.col], state[member.row]
        cols = game.components[member.col].size
        rows = game.components[member.row].size
        s = member.step
        cells: list[tuple[int, int] | None] = [
            (cc, rr)
            for cc in range(max(0, c - s), min(cols - 1, c + s) + 1)
            for rr in range(max(0, r - s), min(rows - 1, r + s) + 1)
        ]
    else:
        cells = [None]
    actions: list[int | None] = []
    for k, act in enumerate(member.actions):
        if holds(game, act.guard, state) and apply_effects(game, act.effects, state, list(state)):
            actions.append(k)
    if not actions:
        actions = [None]
    return [(cell, a) for cell in cells for a in actions]


def env_successors(game: Game, state: State, robot_half: list[int],
                   admitted: Callable[[State], bool] | None = None) -> Iterator[State]:
    """Every successor for one robot choice: the product of the members' choices, filtered
    by the `assume always` invariant (`admitted`, when given, is that test: a faster
    evaluation of the same invariant)."""
    options = [member_options(game, state, k) for k in range(len(game.members))]
    for choice in itertools.product(*options):
        nxt = list(robot_half)
        for member, (cell, action) in zip(game.members, choice):
            if cell is not None:
                assert member.col is not None and member.row is not None
                nxt[member.col], nxt[member.row] = cell
            if action is not None:
                apply_effects(game, member.actions[action].effects, state, nxt)
        succ = tuple(nxt)
        if admitted(succ) if admitted is not None else holds(game, game.env_invariant, succ):
            yield succ


def successors(game: Game, state: State, move: int) -> list[State]:
    """δ(s, ·, move) over every environment move; [] if the move is not enabled."""
    half = robot_step(game, state, move)
    if half is None:
        return []
    return list(env_successors(game, state, half))


def is_safe(game: Game, state: State) -> bool:
    return holds(game, game.safety, state)


def is_goal(game: Game, state: State) -> bool:
    return holds(game, game.goal, state)


def initial_states(game: Game) -> list[State]:
    """θ: every initial state (robot start, agents' starts, `initially` and `always`
    assumptions), in lexicographic order."""
    choices: list[tuple[int, ...]] = []
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    for i, comp in enumerate(game.components):
        if i in fixed:
            choices.append((fixed[i],))
        elif i in allowed:
            choices.append(allowed[i])
        else:
            choices.append((0,))
    out = []
    for st in itertools.product(*choices):
        if holds(game, game.initially, st) and holds(game, game.env_invariant, st):
            out.append(tuple(st))
    return out


def all_states(game: Game) -> Iterator[State]:
    return itertools.product(*(range(c.size) for c in game.components))


def solve_explicit(game: Game, states: Iterable[State] | None = None) -> dict[State, int]:
    """The reference solver: the robot's attractor to safe goal states, as a map from each
    winning state to its rank (0 = a safe goal state; rank k = wins within k rounds).
    Enumerates every state: for tests on small games only."""
    universe = list(states) if states is not None else list(all_states(game))
    rank: dict[State, int] = {}
    safe = {s: is_safe(game, s) for s in universe}
    pending = []
    for s in universe:
        if safe[s] and is_goal(game, s):
            rank[s] = 0
        elif safe[s]:
            pending.append(s)
    succ_cache = {s: [successors(game, s, m) for m in enabled_moves(game, s)] for s in pending}
    k = 0
    while True:
        k += 1
        added = []
        for s in pending:
            for succs in succ_cache[s]:
                if all(t in rank and rank[t] < k for t in succs):
                    added.append(s)
                    break
        if not added:
            return rank
        for s in added:
            rank[s] = k
        pending = [s for s in pending if s not in rank]


# ---------------------------------------------------------------- GR(1) objectives

# A state of the product with the reach goals' memory flags: (game state, bit i set when
# reach goal i has held in some state so far, this one included).
FlaggedState = tuple[State, int]


def reach_flags(game: Game, state: State) -> int:
    """The bits of the reach goals whose body holds in `state`."""
    bits = 0
    for i, goal in enumerate(game.objective().reach):
        if holds(game, goal.body, state):
            bits |= 1 << i
    return bits


@record
class Gr1Solution(Record):
    """The reference GR(1) verdict: the winning product states and, per recurrence goal of
    `goal_sets` (the spec's recurrence goals, then "every flag set" when there are reach
    goals on infinite plays), the μY iterates of the last round of νZ (ranks toward it)."""

    winning: frozenset[FlaggedState]
    ranks: tuple[tuple[frozenset[FlaggedState], ...], ...]

    def wins(self, game: Game, state: State) -> bool:
        """An initial-like state (its flags are the goals holding in it) is winning."""
        return (state, reach_flags(game, state)) in self.winning


def solve_gr1(game: Game, states: Iterable[State] | None = None) -> Gr1Solution:
    """The reference solver of a game's whole objective (`Game.objective()`), straight from
    the definitions over the product with the reach flags: every state safe, and

    - finite plays (no recurrence, no fairness): μY. (all flags ∧ safe) ∨ (safe ∧ Cpre Y);
    - infinite plays: Z = νZ. ∧ᵢ μY. ∨ⱼ νX. (Gᵢ ∧ Cpre Z) ∨ Cpre Y ∨ (¬Aⱼ ∧ Cpre X) over
      safe states, Gᵢ the recurrence goals (and "all flags set" when there are reach goals),
      Aⱼ the fairness assumptions (`true` when there are none), each νX from every state.

    Cpre is the concurrent one of this module: some enabled robot move whose every allowed
    environment answer lands in the set (no answer at all: the environment broke its
    assumptions, the robot wins). Enumerates the whole product: small games only."""
    objective = game.objective()
    universe = list(states) if states is not None else list(all_states(game))
    full = (1 << objective.flag_count) - 1
    state_flags = {s: reach_flags(game, s) for s in universe}
    safe_states = [s for s in universe if is_safe(game, s)]
    nodes: list[FlaggedState] = [(s, f) for s in safe_states for f in range(full + 1)
                                 if f & state_flags[s] == state_flags[s]]
    moves: dict[FlaggedState, list[list[FlaggedState]]] = {}

    def flags_of(t: State) -> int:
        if t not in state_flags:
            state_flags[t] = reach_flags(game, t)
        return state_flags[t]
    succ_cache: dict[State, list[list[State]]] = {}
    for s, f in nodes:
        if s not in succ_cache:
            succ_cache[s] = [successors(game, s, m) for m in enabled_moves(game, s)]
        moves[(s, f)] = [[(t, f | flags_of(t)) for t in succ]
                         for succ in succ_cache[s]]
    node_set = frozenset(nodes)

    def cpre(target: frozenset[FlaggedState]) -> frozenset[FlaggedState]:
        return frozenset(n for n in nodes
                         if any(all(t in target for t in succ) for succ in moves[n]))

    all_flags = frozenset(n for n in nodes if n[1] == full)
    if not objective.infinite:
        layer: frozenset[FlaggedState] = frozenset()
        layers = [layer]
        while True:
            grown = all_flags | cpre(layer)
            if grown == layer:
                return Gr1Solution(layer, (tuple(layers),))
            layer = grown
            layers.append(layer)

    goal_sets = [frozenset(n for n in nodes if holds(game, g.body, n[0]))
                 for g in objective.recurrence]
    if objective.reach:
        goal_sets.append(all_flags)
    fairness = [frozenset(n for n in nodes if holds(game, a.body, n[0]))
                for a in objective.fairness] or [node_set]
    z = node_set
    while True:
        ranks = []
        z_next = node_set
        for goal in goal_sets:
            to_goal = goal & cpre(z)
            y: frozenset[FlaggedState] = frozenset()
            iterates = [y]
            while True:
                reach = to_goal | cpre(y)
                y_next: frozenset[FlaggedState] = frozenset()
                for assumption in fairness:
                    x = node_set
                    while True:
                        x_next = reach | ((node_set - assumption) & cpre(x))
                        if x_next == x:
                            break
                        x = x_next
                    y_next |= x
                if y_next == y:
                    break
                y = y_next
                iterates.append(y)
            ranks.append(tuple(iterates))
            z_next &= y
        if z_next == z:
            return Gr1Solution(z, tuple(ranks))
        z = z_next
