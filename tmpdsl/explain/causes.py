"""Cheap causes of unrealizability, found before any game is solved (Game, Source -> causes).

The vacuity checks (`tmpdsl.game.vacuity`: no initial state, a cornered environment, a
requirement false at the start, a goal no state satisfies or out of the robot's reach) are
read as causes; to them this module adds what needs the robot alone, with no agent about:
the robot's own part (place, variables, outline state) searched from the start, honouring
every guard conjunct and every requirement conjunct that reads no agent (those that do are
taken as true, so each cause below holds whatever the agents do):

- `disconnected`: no path of the placement graph joins the start to a place of the goal
  (the components and their places);
- `energy`: the goal is reachable in the graph but the robot-only requirements (a battery
  `require power: always energy > emin`) or the variables' ranges stop every way there; the
  cheapest path (Dijkstra over the graph, each edge costing what the move takes from the
  variable) against the budget the start leaves;
- `outline`: the robot alone reaches the goal, but not along the outline;
- `no_cycle` (GR(1), no fairness assumption): the robot alone meets each recurrence goal,
  but no cycle of its moves (a strongly connected component of its reachable parts) meets
  them all: a battery that only runs down, a one-way road.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections import deque
from dataclasses import dataclass, field

from tmpdsl import model
from tmpdsl.explain.variants import tree_nodes
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import cyclic_components
from tmpdsl.game.game import Game, RobotMove, State
from tmpdsl.game.vacuity import check_vacuity, conjuncts, graph_components
from tmpdsl.source import Diagnostic, Source, Span

ROBOT_PARTS_CAP = 400_000  # largest robot part searched state by state

_AGENT_NODES = (model.AgentVar, model.AgentCell, model.AgentPos, model.BodyClear,
                model.SelfVar, model.SelfCell, model.SelfPos)

# vacuity codes read as causes, and the kind each one is
_VACUITY_KINDS = {
    "E0504": "no_initial_state",
    "E0505": "environment_cornered",
    "E0506": "requirement_false_initially",
    "E0507": "goal_unsatisfiable",
    "E0508": "goal_unreachable",
    "E0511": "fairness_unsatisfiable",
}


@dataclass(frozen=True)
class Cause:
    kind: str  # see the module docstring and _VACUITY_KINDS
    message: str
    spans: tuple[tuple[str, Span], ...]  # (statement, span) involved
    places: tuple[str, ...] = ()
    details: dict[str, object] = field(default_factory=dict, compare=False)


def reads_agents(expr: object) -> bool:
    return any(isinstance(n, _AGENT_NODES) for n in tree_nodes(expr))


def _robot_only(expr: model.Expr) -> list[model.Expr]:
    return [c for c in conjuncts(expr) if not reads_agents(c)]


# The robot-only conjuncts of the last games' move guards, each with whether it reads
# `adjacent` (every RobotAlone of a game walks the same guards: the open room has 251).
_recent_robot_guards: list[tuple[Game, list[list[tuple[model.Expr, bool]]]]] = []


def _robot_guards(game: Game) -> list[list[tuple[model.Expr, bool]]]:
    for seen, guards in _recent_robot_guards:
        if seen is game:
            return guards
    guards = [[(c, any(isinstance(n, model.Adjacent) for n in tree_nodes(c))) for c in _robot_only(m.guard)]
              for m in game.robot_moves]
    _recent_robot_guards[:] = [(game, guards)] + _recent_robot_guards[:1]
    return guards


class RobotAlone:
    """The robot's own part of the game with no agent about (agents' conjuncts read true)."""

    def __init__(self, game: Game, *, with_requirements: bool = True, with_outline: bool = True,
                 frozen: frozenset[int] = frozenset(), teleport: bool = False,
                 goal: model.Expr | None = None):
        self.game = game
        self.teleport = teleport  # moves may leave from any place (the graph's edges ignored)
        self.frozen = frozen  # components whose changes are ignored (a budget taken as endless)
        self.robot = [i for i, c in enumerate(game.components) if c.owner != "agent"]
        # Agents' values are never read here (their conjuncts are dropped): any will do.
        self.base = [0] * len(game.components)
        for comp, allowed in game.init_members:
            self.base[comp] = allowed[0] if allowed else 0
        for comp, idx in game.init_robot:
            self.base[comp] = idx
        # Per move, its robot-only guard conjuncts, but `adjacent(p)` of a named place as
        # that place, tested on the graph's edges directly (the reference looks the name up
        # among every place: a Python scan of 250 names per test in the open room).
        self.guards: list[list[model.Expr]] = []
        self.edges_to: list[list[int]] = []
        names = game.geometry.place_names
        for conjs in _robot_guards(game):
            kept, edges = [], []
            for c, adjacent in conjs:
                if teleport and adjacent:
                    continue
                if isinstance(c, model.Adjacent) and isinstance(c.place, model.PlaceLit) \
                        and c.place.name in names:
                    edges.append(names.index(c.place.name))
                else:
                    kept.append(c)
            self.guards.append(kept)
            self.edges_to.append(edges)
        self.requires = ([c for r in game.requires for c in _robot_only(r.body)]
                         if with_requirements else [])
        self.goal = _robot_only(game.goal if goal is None else goal)
        self.outline = game.outline if with_outline else None
        # Per move: whether `step` fails from every state (it writes an agent's component,
        # or a constant out of its domain), and its writes when each is a constant (a place:
        # `at := to`), resolved once (the search calls `step` for every part and move:
        # 63,000 times in the open room with two chefs at N = 16).
        robot = set(self.robot)
        self.never = [any(c not in robot for c, _ in mv.effects) for mv in game.robot_moves]
        self.effects = [[e for e in mv.effects if e[0] not in self.frozen] for mv in game.robot_moves]
        self.constant: list[tuple[tuple[int, int], ...] | None] = []
        for k, effects in enumerate(self.effects):
            if not all(isinstance(value, (model.Const, model.PlaceLit)) for _, value in effects):
                self.constant.append(None)
                continue
            into = list(self.base)
            try:
                self.never[k] |= not sem.apply_effects(game, effects, tuple(self.base), into)
            except sem.EvalError:
                self.never[k] = True
            self.constant.append(tuple((c, into[c]) for c, _ in effects))
        # per place, the moves that may leave it (the rest fail the edge test in `step`)
        adjacency = game.geometry.adjacency
        self.moves_from = [[k for k, mv in enumerate(game.robot_moves)
                            if teleport or mv.target_place is None or mv.target_place == p
                            or (p, mv.target_place) in adjacency]
                           for p in range(len(game.geometry.place_names))]

    def start(self) -> State:
        return tuple(self.base)

    def holds_all(self, exprs: list[model.Expr], state: State) -> bool:
        try:
            return all(sem.holds(self.game, e, state) for e in exprs)
        except sem.EvalError:
            return False

    def step(self, state: State, k: int) -> State | None:
        if self.never[k]:
            return None
        game, mv = self.game, self.game.robot_moves[k]
        if self.outline is not None and (state[self.outline.component], k) not in self.outline.delta:
            return None
        here = state[game.at]
        if not self.teleport and mv.target_place is not None and mv.target_place != here \
                and (here, mv.target_place) not in game.geometry.adjacency:
            return None
        if any((here, place) not in game.geometry.adjacency for place in self.edges_to[k]):
            return None
        if self.guards[k] and not self.holds_all(self.guards[k], state):
            return None
        nxt = list(state)
        writes = self.constant[k]
        if writes is not None:
            for comp, idx in writes:
                nxt[comp] = idx
        else:
            try:
                if not sem.apply_effects(game, self.effects[k], state, nxt):
                    return None
            except sem.EvalError:
                return None
        if self.outline is not None:
            nxt[self.outline.component] = self.outline.delta[(state[self.outline.component], k)]
        out = tuple(nxt)
        return out if not self.requires or self.holds_all(self.requires, out) else None

    def reaches_goal(self) -> bool | None:
        """Whether some sequence of robot moves reaches the goal (None: too large to search)."""
        if math.prod(self.game.components[c].size for c in self.robot) > ROBOT_PARTS_CAP:
            return None
        return bool(self.search_to_goal(first=True)[1])

    def reachable(self) -> dict[State, set[State]] | None:
        """Every robot part some sequence of robot moves reaches, goals set aside, with its
        successors (None: too large to search)."""
        if math.prod(self.game.components[c].size for c in self.robot) > ROBOT_PARTS_CAP:
            return None
        start = self.start()
        if not self.holds_all(self.requires, start):
            return {}
        edges: dict[State, set[State]] = {start: set()}
        queue = deque([start])
        while queue:
            s = queue.popleft()
            for k in self.moves_from[s[self.game.at]]:
                t = self.step(s, k)
                if t is None:
                    continue
                edges[s].add(t)
                if t not in edges:
                    edges[t] = set()
                    queue.append(t)
        return edges

    def goal_places(self) -> set[int] | None:
        """The places of the goal states some sequence of robot moves reaches (None: too
        large to search)."""
        if math.prod(self.game.components[c].size for c in self.robot) > ROBOT_PARTS_CAP:
            return None
        return self.search_to_goal()[1]

    def search_to_goal(self, first: bool = False) -> tuple[set[State], set[int]]:
        """The robot parts some sequence of robot moves reaches without passing a goal
        state (goal states included, not left), and the places of the goal states among them
        (`first`: the search stops at the first goal state, for a yes or no)."""
        start = self.start()
        if not self.holds_all(self.requires, start):
            return set(), set()
        seen = {start}
        queue = deque([start])
        found: set[int] = set()
        groups = self._blind_groups()
        grouped = {k for _, moves in groups for k in moves}
        expanded: list[set[State]] = [set() for _ in groups]
        while queue:
            s = queue.popleft()
            if self.holds_all(self.goal, s):
                found.add(s[self.game.at])
                if first:
                    break
                continue
            moves = [k for k in self.moves_from[s[self.game.at]] if k not in grouped]
            for (kept, group), done in zip(groups, expanded):
                key = tuple(s[c] for c in kept)
                if key not in done:  # else an earlier state with this key made the same successors
                    done.add(key)
                    moves += group
            for k in moves:
                t = self.step(s, k)
                if t is not None and t not in seen:
                    seen.add(t)
                    queue.append(t)
        return seen, found

    def _blind_groups(self) -> list[tuple[tuple[int, ...], list[int]]]:
        """Moves whose `step` reads only the components they do not write, grouped by what
        they write: (the components kept, the moves). Such a move (constant writes, no guard
        conjunct, no outline, tried from every place: teleporting, or no target place) gives
        the same successor from any two states that agree on the kept components, so a
        search need try it once per kept value (the open room: 250 places x 251 moves
        otherwise)."""
        if self.outline is not None:
            return []
        by_writes: dict[frozenset[int], list[int]] = {}
        for k, mv in enumerate(self.game.robot_moves):
            writes = self.constant[k]
            if self.never[k] or writes is None or self.guards[k] or self.edges_to[k] \
                    or not (self.teleport or mv.target_place is None):
                continue
            by_writes.setdefault(frozenset(c for c, _ in writes), []).append(k)
        n = len(self.game.components)
        return [(tuple(c for c in range(n) if c not in written), moves)
                for written, moves in by_writes.items()]


def _cheapest(game: Game, alone: RobotAlone, comp: int, goals: set[int]) -> tuple[float, list[int]] | None:
    """Dijkstra over the placement graph: the least total decrease of component `comp` over
    robot moves from the start place to a goal place (each move priced at its decrease from
    the variable's largest value, so a range's floor does not hide the cost)."""
    top = game.components[comp].size - 1
    cost_of: dict[tuple[int, int], float] = {}
    for k, mv in enumerate(game.robot_moves):
        if mv.target_place is None:
            continue
        for a, b in game.geometry.adjacency:
            if b != mv.target_place:
                continue
            s = list(alone.base)
            s[game.at], s[comp] = a, top
            nxt = list(s)
            try:
                sem.apply_effects(game, [e for e in mv.effects if e[0] == comp], tuple(s), nxt)
            except sem.EvalError:
                continue
            drop = _number(game.components[comp].labels[top]) - _number(game.components[comp].labels[nxt[comp]])
            if (a, b) not in cost_of or drop < cost_of[(a, b)]:
                cost_of[(a, b)] = drop
    start = alone.base[game.at]
    dist = {start: 0.0}
    prev: dict[int, int] = {}
    heap = [(0.0, start)]
    while heap:
        d, p = heapq.heappop(heap)
        if d > dist.get(p, math.inf):
            continue
        if p in goals:
            path = [p]
            while path[-1] in prev:
                path.append(prev[path[-1]])
            return d, path[::-1]
        for (a, b), c in cost_of.items():
            if a == p and d + c < dist.get(b, math.inf):
                dist[b], prev[b] = d + c, p
                heapq.heappush(heap, (d + c, b))
    return None


def _budget(game: Game, alone: RobotAlone, comp: int) -> float:
    """How much of `comp` the start leaves before a robot-only requirement or the range
    floor is hit: the start value minus the least value the requirements allow."""
    labels = game.components[comp].labels
    start_value = _number(labels[alone.base[comp]])
    allowed = []
    for i in range(len(labels)):
        s = list(alone.base)
        s[comp] = i
        if alone.holds_all(alone.requires, tuple(s)):
            allowed.append(_number(labels[i]))
    return start_value - min(allowed) if allowed else -math.inf


def _decreasing_vars(game: Game) -> list[int]:
    """Numeric robot variables that a move to another place changes (a battery, a budget)."""
    out = []
    for comp, c in enumerate(game.components):
        if c.owner != "robot" or comp == game.at or not c.labels or isinstance(c.labels[0], (bool, str)):
            continue
        if any(e[0] == comp for mv in game.robot_moves if mv.target_place is not None for e in mv.effects):
            out.append(comp)
    return out


def _number(label: object) -> float:
    assert isinstance(label, (int, float)), label  # _decreasing_vars keeps numeric variables only
    return float(label)


# The last few answers of `goal_places_anywhere`, by game (held, so its id stays its own)
# and goal: the trap and the environment's lasso ask the same game the same question.
_recent_goal_places: list[tuple[Game, model.Expr | None, frozenset[int]]] = []


def goal_places_anywhere(game: Game, goal: model.Expr | None = None) -> set[int]:
    """The places where the goal (`game.goal`, or `goal`) can first hold, the graph's edges,
    the requirements, the outline and the budgets set aside (empty when the robot's part is
    too large to search)."""
    wanted = game.goal if goal is None else goal
    for seen, seen_goal, places in _recent_goal_places:
        if seen is game and seen_goal == wanted:
            return set(places)
    found = RobotAlone(game, with_requirements=False, with_outline=False,
                       frozen=frozenset(_decreasing_vars(game)), teleport=True,
                       goal=goal).goal_places() or set()
    _recent_goal_places[:] = [(game, wanted, frozenset(found))] + _recent_goal_places[:3]
    return found


def robot_causes(game: Game) -> list[Cause]:
    """The causes that need the robot alone (see the module docstring)."""
    names = game.geometry.place_names
    goal = (f"goal `{game.goal_name}`", game.goal_span)
    alone = RobotAlone(game)
    if alone.reaches_goal() is not False:
        return []
    comps = graph_components(game)
    start = alone.base[game.at]
    budgets = frozenset(_decreasing_vars(game))
    goal_places = sorted(goal_places_anywhere(game))
    if goal_places and all(comps[p] != comps[start] for p in goal_places):
        mine = sorted(names[p] for p in range(len(names)) if comps[p] == comps[start])
        theirs = sorted({names[p] for p in goal_places})
        return [Cause(
            "disconnected",
            f"goal `{game.goal_name}` needs the robot at {', '.join(f'`{n}`' for n in theirs[:6])}, "
            f"but the placement graph joins no path from the start `{names[start]}` there: it has "
            f"{len(set(comps))} components and the start's holds only {len(mine)} places "
            f"({', '.join(mine[:8])}{', …' if len(mine) > 8 else ''})",
            (goal,), tuple(theirs), {"start_component": mine, "goal_places": theirs,
                                     "components": len(set(comps))})]
    free = RobotAlone(game, with_requirements=False, frozen=budgets).goal_places()
    if free:
        out = []
        for comp in sorted(budgets):
            found = _cheapest(game, alone, comp, free)
            budget = _budget(game, alone, comp)
            if found is None:
                continue
            cost, path = found
            if cost > budget + sem.EPS:
                var = game.components[comp].name
                reqs = [r for r in game.requires if any(
                    isinstance(n, model.RobotVar) for n in tree_nodes(r.body)) and not reads_agents(r.body)]
                spans = tuple((f"require `{r.name}`", r.span) for r in reqs) + (goal,)
                out.append(Cause(
                    "energy",
                    f"`{var}` is too small even with no agent about: the cheapest way to goal "
                    f"`{game.goal_name}` ({' → '.join(names[p] for p in path)}) costs {cost:g} "
                    f"and the start leaves {budget:g}",
                    spans, tuple(names[p] for p in path),
                    {"variable": var, "cost": cost, "budget": budget,
                     "path": [names[p] for p in path]}))
        if out:
            return out
        reqs = [r for r in game.requires if not reads_agents(r.body)]
        return [Cause("robot_requirements",
                      "with no agent about, the requirements that read only the robot stop "
                      f"every way to goal `{game.goal_name}`",
                      tuple((f"require `{r.name}`", r.span) for r in reqs) + (goal,))]
    if game.outline is not None and RobotAlone(game, with_outline=False).reaches_goal():
        return [Cause("outline",
                      f"no sequence of robot actions that follows outline `{game.outline.name}` "
                      f"reaches goal `{game.goal_name}`, even with no agent about",
                      ((f"outline `{game.outline.name}`", game.outline.span), goal))]
    return [Cause("goal_unreachable",
                  f"with no agent about, no sequence of robot actions reaches goal `{game.goal_name}` "
                  "(their `pre` conditions or the variables' ranges stop it)", (goal,))]


def goal_causes(game: Game) -> list[Cause]:
    """`robot_causes` of each goal alone (a GR(1) spec: every goal, reach or recurrence,
    must be reachable by the robot alone at least once), else of the game's one goal."""
    if not game.is_gr1:
        return robot_causes(game)
    objective = game.objective()
    reached = RobotAlone(game).reachable()  # one search for every goal
    out: list[Cause] = []
    for goal in (*objective.reach, *objective.recurrence):
        alone = RobotAlone(game, goal=goal.body)
        if reached is not None and any(alone.holds_all(alone.goal, s) for s in reached):
            continue  # the robot alone meets it: no cause (only goals it misses are diagnosed)
        out += robot_causes(dataclasses.replace(game, goal=goal.body, goal_name=goal.name,
                                                goal_span=goal.span))
    if not out and reached and objective.recurrence and not game.fairness:
        out += _no_cycle(game, reached, objective.recurrence)
    return out


def _no_cycle(game: Game, edges: dict[State, set[State]], recurrence: tuple[model.Goal, ...]) -> list[Cause]:
    """`no_cycle`: the robot alone meets each recurrence goal, but no cycle of its moves meets
    all of them again and again (a battery that only runs down, a one-way road). Only
    without fairness assumptions (an unfair environment would let the robot win)."""
    tests = [RobotAlone(game, goal=g.body) for g in recurrence]
    for component in cyclic_components(edges, edges):
        if all(any(t.holds_all(t.goal, s) for s in component) for t in tests):
            return []
    names = " and ".join(f"`{g.name}`" for g in recurrence)
    draining = [game.components[c].name for c in _decreasing_vars(game)
                if not any(_raises(game, mv, c) for mv in game.robot_moves)]
    why = (f": {', '.join(f'`{v}`' for v in draining)} only "
           f"{'decreases' if len(draining) == 1 else 'decrease'}") if draining else ""
    return [Cause("no_cycle",
                  f"with no agent about, the robot meets {names} but no cycle of its moves "
                  f"meets {'it' if len(recurrence) == 1 else 'them all'} again and again{why}",
                  tuple((f"goal `{g.name}`", g.span) for g in recurrence),
                  details={"goals": [g.name for g in recurrence], "draining": draining})]


def _raises(game: Game, move: RobotMove, comp: int) -> bool:
    """A robot move that may raise the variable (an effect on it that is not `x -= …`): the
    cause's wording only, never its verdict."""
    def lowers(expr: model.Expr) -> bool:
        if isinstance(expr, (model.Floor, model.FloorStep)):  # rounded into the variable
            return lowers(expr.operand)
        return isinstance(expr, model.Arith) and expr.op == "-"
    return any(c == comp and not lowers(expr) for c, expr in move.effects)


def cheap_causes(game: Game, source: Source | None) -> tuple[list[Cause], list[Diagnostic]]:
    """Every cheap cause, and the vacuity diagnostics they come from (the caller shows those)."""
    diags = check_vacuity(game, source)
    causes = [Cause(_VACUITY_KINDS[d.code], d.message, (("", d.span),))
              for d in diags if d.code in _VACUITY_KINDS and d.code != "E0508"]
    if not any(c.kind in ("no_initial_state", "goal_unsatisfiable") for c in causes):
        causes += goal_causes(game)
    return causes, diags
