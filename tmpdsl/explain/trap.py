"""The trap in the spec's terms (Game, a solved losing game -> Trap): one shortest losing play
as a short numbered story, and for each agent member the cells it keeps to and the robot
places it blocks.

The play: from the engine's losing initial state, the robot makes its best effort (of its
enabled moves, one no answer of the environment can turn into a broken requirement, then one
after which it can stay safe forever when that is known, then the one whose place is fewest
graph edges from a goal place; failing that, the closest move), the
environment answers with its winning strategy (an answer that breaks a requirement, else one
that keeps the state outside the winning region, the one nearest the robot). The play ends
when a requirement breaks, the robot has no move, or a state repeats (a lasso).

A place is *blocked* in a round when the robot has a move to it that is closer to the goal
than where it is, and the environment has an answer to that move that breaks a requirement;
the member nearest that place in the answer is the one that blocks it. A member that blocks
nothing so is reported with the moves towards the goal it answers with a losing state.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.describe import describe_state, format_value
from tmpdsl.game.game import Game, State
from tmpdsl.game.vacuity import conjuncts
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.tree import Record, record

MAX_ROUNDS = 12
ANSWER_SCAN = 5000  # environment answers looked at per robot move
SAFETY_TABLE_CELLS = 4_000_000  # a safety conjunct reading more states than this: evaluated per state


class HoldsTest:
    """`semantics.holds(game, condition, ·)` by look-ups: each conjunct tabulated once
    over the components it reads (the play scans thousands of answers per move; at
    kitchen_blocked N = 40 the reference evaluation per answer — its safety and its `assume
    always` — was most of the trap's time). A conjunct the vectorizer cannot tabulate, or too
    large a table, is evaluated per state."""

    def __init__(self, game: Game, condition: model.Expr, vec: Vectorizer | None = None):
        self.game = game
        vec = vec if vec is not None else Vectorizer(game)
        n = len(game.components)
        self.tables: list[tuple[tuple[int, ...], np.ndarray]] = []
        self.rest: list[model.Expr] = []
        for expr in conjuncts(condition):
            try:
                arr = vec.boolean_table(expr)
            except sem.EvalError:
                arr = None
            if arr is None or arr.size > SAFETY_TABLE_CELLS:
                self.rest.append(expr)
                continue
            shape: tuple[int, ...] = arr.shape
            axes = tuple(i for i in range(n) if shape[i] > 1)
            self.tables.append((axes, np.ascontiguousarray(arr.reshape([shape[i] for i in axes]))))

    def __call__(self, state: State) -> bool:
        for axes, table in self.tables:
            if not table[tuple(state[i] for i in axes)]:
                return False
        return all(sem.holds(self.game, expr, state) for expr in self.rest)

    def holds_many(self, states: np.ndarray) -> np.ndarray | None:
        """The test at each row of a (states, components) index array at once; None when a
        conjunct has no table (the caller then asks state by state, in its own order)."""
        if self.rest:
            return None
        out = np.ones(len(states), dtype=bool)
        for axes, table in self.tables:
            out &= table[tuple(states[:, i] for i in axes)]
        return out


class SafetyTest(HoldsTest):
    """`semantics.is_safe` by look-ups (see `HoldsTest`)."""

    def __init__(self, game: Game, vec: Vectorizer | None = None):
        super().__init__(game, game.safety, vec)


class GuardTests:
    """The robot moves whose guard holds in a state, by each guard's `HoldsTest` (built on
    first use): a superset of `semantics.enabled_moves` in its order, the moves it leaves out
    failing `robot_step` too (the open room has 251 moves, each guard a body check the
    reference evaluates per state)."""

    def __init__(self, game: Game, vec: Vectorizer):
        self.game, self.vec = game, vec
        self.tests: list[HoldsTest] | None = None

    def maybe_enabled(self, state: State) -> list[int]:
        if self.tests is None:
            self.tests = [HoldsTest(self.game, m.guard, self.vec) for m in self.game.robot_moves]
        out = []
        for mi, test in enumerate(self.tests):
            try:
                held = test(state)
            except sem.EvalError:
                held = True  # `robot_step` decides (and raises where the reference does)
            if held:
                out.append(mi)
        return out


@record
class Round(Record):
    number: int
    state: State
    move: str | None  # the robot's move (None: the play ended in this round)
    answer: State | None
    text: str


@record
class Holding(Record):
    """What one agent member does in the trap."""

    member: str
    region: str | None
    cells: tuple[tuple[int, int], ...]  # cells it occupies along the play, in order of first visit
    blocks: tuple[tuple[str, tuple[str, ...]], ...]  # (robot place blocked, robot places it is blocked from)
    breaks: bool = True  # the blocks break a requirement (else: answered with a losing state)

    @property
    def text(self) -> str:
        where = f" of {self.region}" if self.region else ""
        cells = _cell_span(self.cells)
        if not self.blocks:
            return f"{self.member} keeps to cells {cells}{where}"
        blocked = ", ".join(f"`{p}`" for p, _ in self.blocks[:6])
        froms = sorted({f for _, fs in self.blocks for f in fs})
        at = " or ".join(f"`{f}`" for f in froms[:6])
        if self.breaks:
            return f"{self.member} keeps to cells {cells}{where} and blocks {blocked} whenever the robot is at {at}"
        return (f"{self.member} keeps to cells {cells}{where} and answers the robot's moves to "
                f"{blocked} with a losing state whenever it is at {at}")


@record
class Trap(Record):
    initial: str
    rounds: tuple[Round, ...]
    ending: str  # "requirement" | "stuck" | "lasso" | "long"
    holdings: tuple[Holding, ...]
    cycle_from: int | None = None  # a lasso: the round its cycle starts at
    goal: str | None = None  # the goal the play misses (GR(1) lassos)
    fair: tuple[str, ...] = ()  # the fairness assumptions the cycle meets (GR(1) lassos)
    checked: bool = False  # the lasso was replayed on the game's rules (GR(1) lassos)


def _cell_span(cells: tuple[tuple[int, int], ...]) -> str:
    if not cells:
        return "none"
    cols = [c for c, _ in cells]
    rows = [r for _, r in cells]
    lo, hi = (min(cols), min(rows)), (max(cols), max(rows))
    if lo == hi:
        return format_value(lo)
    return f"{format_value(lo)}–{format_value(hi)}"


def hops_to(game: Game, goals: set[int]) -> dict[int, int]:
    """Graph edges from each place to the nearest goal place."""
    dist = {g: 0 for g in goals}
    queue = deque(goals)
    nbrs: dict[int, list[int]] = {}
    for a, b in game.geometry.adjacency:
        nbrs.setdefault(a, []).append(b)
    while queue:
        p = queue.popleft()
        for q in nbrs.get(p, ()):
            if q not in dist:
                dist[q] = dist[p] + 1
                queue.append(q)
    return dist


def broken(game: Game, state: State) -> list[str]:
    out = []
    for req in game.requires:
        try:
            if not sem.holds(game, req.body, state):
                out.append(req.name)
        except sem.EvalError:
            continue
    return out


def broken_text(names: list[str]) -> str:
    listed = " and ".join(f"`{n}`" for n in names)
    return listed + (" are broken" if len(names) > 1 else " is broken")


def _member_xy(game: Game, state: State, k: int) -> tuple[float, float] | None:
    m = game.members[k]
    if m.col is None or m.row is None or m.region is None:
        return None
    return game.geometry.cell_xy(m.region, state[m.col], state[m.row])


def nearest_member(game: Game, state: State, place: int) -> int | None:
    px, py = game.geometry.place_xy[place]
    best, who = math.inf, None
    for k in range(len(game.members)):
        xy = _member_xy(game, state, k)
        if xy is not None and math.dist(xy, (px, py)) < best:
            best, who = math.dist(xy, (px, py)), k
    return who


def losing_play(game: Game, start: State, losing: Callable[[State], bool], goal_places: set[int],
                keeps_safe: Callable[[State], frozenset[int]] | None = None,
                answered_safely: Callable[[State], frozenset[int]] | None = None,
                vec: Vectorizer | None = None) -> Trap:
    """The story of one losing play from `start` (see the module docstring). `losing(s)`:
    s is outside the robot's winning region. `keeps_safe(s)`, when given, are the moves
    after which the robot can stay safe forever: the robot prefers them (so it walks into a
    broken requirement only where it must). `answered_safely(s)`, when given, are the moves
    no answer to which breaks a requirement: their answers are not scanned for one (the
    same play, found sooner). `vec`: the game's evaluator, when an engine made one (its
    tables of the requirements are then not computed again)."""
    hops = hops_to(game, goal_places)
    far = len(game.geometry.place_names) + 1
    vec = vec if vec is not None else Vectorizer(game)
    is_safe = SafetyTest(game, vec)
    admitted = HoldsTest(game, game.env_invariant, vec)  # the `assume always` filter of the answers
    guards = GuardTests(game, vec)
    rounds: list[Round] = []
    seen: dict[State, int] = {}
    cells: dict[int, list[tuple[int, int]]] = {k: [] for k in range(len(game.members))}
    blocks: dict[int, dict[str, set[str]]] = {k: {} for k in range(len(game.members))}
    keeps_losing: dict[int, dict[str, set[str]]] = {k: {} for k in range(len(game.members))}
    names = game.geometry.place_names
    state, ending = start, "long"
    cycle_from: int | None = None
    for number in range(1, MAX_ROUNDS + 1):
        for k, m in enumerate(game.members):
            if m.col is not None and m.row is not None:
                cell = (state[m.col], state[m.row])  # a cell's labels are its indices
                if cell not in cells[k]:
                    cells[k].append(cell)
        now_broken = broken(game, state)
        if now_broken:
            rounds.append(Round(number, state, None, None,
                                f"{describe_state(game, state, 'inline')}: "
                                + broken_text(now_broken)))
            ending = "requirement"
            break
        if state in seen:
            rounds.append(Round(number, state, None, None,
                                f"the state of round {seen[state]} again: the environment repeats "
                                f"its answers forever and `{game.goal_name}` never holds"))
            ending = "lasso"
            cycle_from = seen[state]
            break
        seen[state] = number
        here = state[game.at]
        options = []
        safe_now = keeps_safe(state) if keeps_safe is not None else frozenset()
        never_unsafe = answered_safely(state) if answered_safely is not None else frozenset()
        for mi in guards.maybe_enabled(state):
            half = sem.robot_step(game, state, mi)
            if half is None:
                continue  # not enabled (`semantics.enabled_moves` leaves it out)
            answer, unsafe = scan_answers(game, state, half, admitted, is_safe, losing,
                                          mi not in never_unsafe)
            if answer is None:
                continue  # a winning move (cannot happen outside the winning region)
            target = half[game.at]
            unsafe_later = keeps_safe is not None and mi not in safe_now
            options.append((unsafe, unsafe_later, hops.get(target, far), mi, answer, target))
            if target != here and hops.get(target, far) < hops.get(here, far):
                who = nearest_member(game, answer, target)
                if who is not None:
                    table = blocks if unsafe else keeps_losing
                    table[who].setdefault(names[target], set()).add(names[here])
        if not options:
            rounds.append(Round(number, state, None, None,
                                f"at `{names[here]}` the robot has no move and "
                                f"`{game.goal_name}` does not hold"))
            ending = "stuck"
            break
        options.sort(key=lambda o: (o[0], o[1], o[2], o[3]))
        lost_now, _, _, mi, answer, _ = options[0]
        label = game.robot_moves[mi].label
        moved = moves_text(game, state, answer)
        if lost_now:
            text = (f"at `{names[here]}` every move loses; the robot does {label}, {moved}: "
                    + broken_text(broken(game, answer)))
            rounds.append(Round(number, state, label, answer, text))
            ending = "requirement"
            break
        rounds.append(Round(number, state, label, answer, f"at `{names[here]}` the robot does {label}; {moved}"))
        state = answer
    holdings = tuple(
        Holding(m.name, m.region, tuple(cells[k]),
                tuple((p, tuple(sorted(fs))) for p, fs in sorted((blocks[k] or keeps_losing[k]).items())),
                bool(blocks[k]) or not keeps_losing[k])
        for k, m in enumerate(game.members))
    return Trap(describe_state(game, start, "inline"), tuple(rounds), ending, holdings, cycle_from)


def answer_rows(game: Game, state: State, robot_half: list[int]) -> np.ndarray | None:
    """Every environment answer to one robot half as a (answers, components) index array,
    in `semantics.env_successors`'s order and before its `assume always` filter (the
    product of the members' step windows, the first member's choice varying slowest, each
    window column by column); None when a member has actions (the reference enumeration
    writes their effects)."""
    if any(m.actions for m in game.members):
        return None
    windows = []
    for m in game.members:
        if m.col is None or m.row is None:
            continue  # one choice, which changes nothing
        c, r = state[m.col], state[m.row]
        cols = np.arange(max(0, c - m.step), min(game.components[m.col].size - 1, c + m.step) + 1)
        rows = np.arange(max(0, r - m.step), min(game.components[m.row].size - 1, r + m.step) + 1)
        windows.append((m.col, m.row, np.repeat(cols, len(rows)), np.tile(rows, len(cols))))
    counts = [len(w[2]) for w in windows]
    choice = np.indices(counts).reshape(len(windows), math.prod(counts))
    out = np.tile(np.asarray(robot_half, dtype=np.int64), (math.prod(counts), 1))
    for k, (col, row, cols_of, rows_of) in enumerate(windows):
        out[:, col] = cols_of[choice[k]]
        out[:, row] = rows_of[choice[k]]
    return out


def scan_answers(game: Game, state: State, half: list[int], admitted: HoldsTest,
                  is_safe: HoldsTest, losing: Callable[[State], bool], look_for_unsafe: bool
                  ) -> tuple[State | None, bool]:
    """The environment's answer to one robot move (None: none loses) and whether it breaks a
    requirement, as the scan of the answers in order finds it: the first unsafe answer
    unless a losing one came first and ANSWER_SCAN answers were looked at without an unsafe
    one, else the first losing answer; without `look_for_unsafe`, the first losing answer.
    The answers' tables evaluated at once where every conjunct has one (the same answer,
    found without a Python step per answer)."""
    rows = answer_rows(game, state, half)
    inside = admitted.holds_many(rows) if rows is not None else None
    safe = None
    if rows is not None and inside is not None:
        rows = rows[inside]
        safe = is_safe.holds_many(rows) if look_for_unsafe else np.ones(len(rows), dtype=bool)
    if rows is None or safe is None:
        return scan_answers_reference(game, state, half, admitted, is_safe, losing, look_for_unsafe)
    unsafe_at = np.flatnonzero(~safe)
    first_unsafe = int(unsafe_at[0]) if len(unsafe_at) else None
    if first_unsafe is not None and first_unsafe <= ANSWER_SCAN:
        return tuple(rows[first_unsafe].tolist()), True
    for i in range(len(rows) if first_unsafe is None else first_unsafe):
        t = tuple(rows[i].tolist())
        if losing(t):
            return t, False
    return (None, False) if first_unsafe is None else (tuple(rows[first_unsafe].tolist()), True)


def scan_answers_reference(game: Game, state: State, half: list[int], admitted: HoldsTest,
                    is_safe: HoldsTest, losing: Callable[[State], bool], look_for_unsafe: bool
                    ) -> tuple[State | None, bool]:
    """`scan_answers` by the reference enumeration, one answer at a time."""
    unsafe = losing_answer = None
    for n, t in enumerate(sem.env_successors(game, state, half, admitted)):
        if look_for_unsafe and not is_safe(t):
            unsafe = t
            break
        if losing_answer is None and losing(t):
            losing_answer = t
        if losing_answer is not None and (n >= ANSWER_SCAN or not look_for_unsafe):
            break
    return (unsafe, True) if unsafe is not None else (losing_answer, False)


def moves_text(game: Game, before: State, after: State) -> str:
    a, b = game.state_mapping(before), game.state_mapping(after)
    parts = []
    for m in game.members:
        keys = [m.name] + [game.components[c].name for c in m.vars]
        for key in keys:
            if key in b and a.get(key) != b[key]:
                parts.append(f"{key} → {format_value(b[key])}")
    return ", ".join(parts) if parts else "the agents stay"


def story(trap: Trap) -> list[str]:
    """The trap as short lines: the members' holdings, then the numbered play."""
    lines = []
    if trap.goal is not None and trap.ending == "lasso":
        fair = (f", meeting every fairness assumption ({', '.join(f'`{a}`' for a in trap.fair)})"
                if trap.fair else "")
        lines.append(f"the environment keeps `{trap.goal}` from holding with the cycle from round "
                     f"{trap.cycle_from}{fair}" + (" (replayed on the game's rules)" if trap.checked else ""))
    lines += [h.text for h in trap.holdings if h.cells or h.blocks]
    lines.append(f"a shortest losing play from {trap.initial}:" if trap.goal is None
                 else f"a losing play from {trap.initial}:")
    lines += [f"  {r.number}. {r.text}" for r in trap.rounds]
    return lines
