"""Set-based closed-loop verification: exhaustive, vectorized over the agents' cells.

The same check as `tmpdsl.verify.states.verify_controller` (every play of the controller against
every environment, from every initial state, stays safe and reaches the goal), but the
closed loop's states are kept as sets rather than one by one: states are grouped by their
robot part r (the robot's components and the outline state), and for each r a numpy bool
array over the agents' joint cell space holds the states reached so far. The controller
stays a black box: its `decide` is called once on every reached non-goal state.

- Forward: from θ (the `initially` and `always` tables over the agents' cells), each newly
  reached state gets its move from `decide`; the move's enabledness (guard, effects in
  their domains, roadmap adjacency, outline) is read from vectorized tables; the robot
  half r' = δ(r, m) per state; the environment's successors of a set are its box dilation
  (each member moves at most `step` columns and rows, clipped at the grid's edges) ∩ the
  `always` invariant at r'. Every reached state must satisfy `require`; goal states end
  the play and are not expanded.
- Liveness: the closed-loop attractor to the goal over the reached states (a state is
  marked when all its successors are goal states or marked: the complement of the dilation
  of the unmarked successors). A reached state unmarked at the fixpoint has a play that
  never reaches the goal (the closed loop is finite, so it goes round a cycle).
- A failure is shown as a play from an initial state (breadth-first, so a shortest one to
  the failing state; for a cycle, continued through unmarked states until it repeats).

Applies to games whose agent members all move on a grid and have no variables or actions;
`applicable` says so, and the caller falls back to the state-by-state check otherwise.
"""

from __future__ import annotations

import itertools
import math
import time
import types
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

import numpy as np

from tmpdsl.game.game import Game, State
from tmpdsl.game.grid import window_filter
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.verify.common import Checker, Failure, Step, Verdict, action_key

RobotPart = tuple[int, ...]


def applicable(game: Game) -> bool:
    """Whether the set-based check handles this game (agents on grids, no agent variables
    or actions, at least one agent)."""
    if not game.members:
        return False
    return all(m.col is not None and m.row is not None and not m.vars and not m.actions
               for m in game.members)


class SetTables:
    """The vectorized tables of a game for the set-based checks (this module's and
    `tmpdsl.verify.gr1_sets`'): expressions, invariants and robot successors at a robot
    part, over the agents' joint cells, and the environment's dilation."""

    def __init__(self, game: Game, module: types.ModuleType, check_step: bool):
        self.game = game
        self.checker = Checker(game, module, check_step)
        self.vec = Vectorizer(game)
        comps = game.components
        self.robot_comps = [i for i, c in enumerate(comps) if c.owner != "agent"]
        self.agent_comps = [i for i, c in enumerate(comps) if c.owner == "agent"]
        self.agent_axis = {c: k for k, c in enumerate(self.agent_comps)}
        self.shape = tuple(comps[c].size for c in self.agent_comps)
        # The dilation of a member's move: (agent axis, step) per grid axis.
        self.windows = []
        for m in game.members:
            assert m.col is not None and m.row is not None
            self.windows.append((self.agent_axis[m.col], m.step))
            self.windows.append((self.agent_axis[m.row], m.step))
        self._tables: dict[tuple[int, RobotPart], np.ndarray] = {}
        self._inv: dict[RobotPart, np.ndarray] = {}
        self._succ: dict[tuple[RobotPart, int], tuple[np.ndarray, list[RobotPart]]] = {}
        # Moves and robot parts fit in int16 on every spec here: halves the per-state arrays.
        robot_parts = math.prod(comps[c].size for c in self.robot_comps)
        self.small = np.int16 if max(len(game.robot_moves), robot_parts) < 2**15 else np.int32
        self.labels = [comps[c].labels for c in self.agent_comps]
        self.members_axes = [(m.name, self.agent_axis[m.col], self.agent_axis[m.row])  # type: ignore[index]
                             for m in game.members]
        self.robot_names = [comps[c].name for c in self.robot_comps]

    # ------------------------------------------------------------ tables at a robot part

    def at_part(self, arr: np.ndarray, r: RobotPart) -> np.ndarray:
        """A broadcastable table over the whole state space, restricted to robot part r:
        an array of the agents' shape."""
        idx: list[slice | int] = [slice(None)] * arr.ndim
        for c, v in zip(self.robot_comps, r):
            idx[c] = v if arr.shape[c] > 1 else 0
        sub = arr[tuple(idx)]
        return np.broadcast_to(sub, self.shape)

    def table(self, expr: object, r: RobotPart) -> np.ndarray:
        return self.at_part(self.vec.boolean(expr), r)  # type: ignore[arg-type]

    def invariant(self, r: RobotPart) -> np.ndarray:
        t = self._inv.get(r)
        if t is None:
            t = np.ascontiguousarray(self.table(self.game.env_invariant, r))
            self._inv[r] = t
        return t

    def full_state(self, r: RobotPart, agent: tuple[int, ...]) -> State:
        s = [0] * len(self.game.components)
        for c, v in zip(self.robot_comps, r):
            s[c] = v
        for c, v in zip(self.agent_comps, agent):
            s[c] = v
        return tuple(s)

    def dilate(self, x: np.ndarray) -> np.ndarray:
        for axis, step in self.windows:
            x = window_filter(x, axis, step, np.logical_or, False)
        return x

    def robot_successors(self, r: RobotPart, move: int) -> tuple[np.ndarray, list[RobotPart]]:
        key = (r, move)
        if key not in self._succ:
            self._succ[key] = self._robot_successors(r, move)
        return self._succ[key]

    def _robot_successors(self, r: RobotPart, move: int) -> tuple[np.ndarray, list[RobotPart]]:
        """For move m at robot part r: an int array over the agents' shape giving, per
        state, the index into the returned list of robot parts r' (-1: m is disabled)."""
        game = self.game
        mv = game.robot_moves[move]
        disabled = np.full(self.shape, -1, dtype=self.small)
        if game.outline is not None and (r[self.robot_comps.index(game.outline.component)], move) \
                not in game.outline.delta:
            return disabled, []
        here = r[self.robot_comps.index(game.at)]
        if mv.target_place is not None and mv.target_place != here \
                and (here, mv.target_place) not in game.geometry.adjacency:
            return disabled, []
        ok = self.table(mv.guard, r).copy()
        new_parts: list[np.ndarray] = [np.broadcast_to(np.int64(v), self.shape) for v in r]
        for comp, expr in mv.effects:
            idx, valid = self.vec.effect(comp, expr)
            ok &= self.at_part(valid, r)
            new_parts[self.robot_comps.index(comp)] = self.at_part(idx, r)
        if game.outline is not None:
            k = self.robot_comps.index(game.outline.component)
            new_parts[k] = np.broadcast_to(np.int64(game.outline.delta[(r[k], move)]), self.shape)
        if not ok.any():
            return disabled, []
        parts = [np.broadcast_to(p, self.shape) for p in new_parts]
        if all(p.strides == (0,) * len(self.shape) for p in parts):  # r' reads no agent
            out = np.where(ok, 0, -1).astype(self.small)
            return out, [tuple(int(p.flat[0]) for p in parts)]
        sizes = [self.game.components[c].size for c in self.robot_comps]
        code = np.zeros(self.shape, dtype=np.int64)
        for p, n in zip(parts, sizes):
            code = code * n + p
        uniq, inverse = np.unique(code[ok], return_inverse=True)
        out = disabled.copy()
        out[ok] = inverse.reshape(-1)
        decoded = []
        for u in uniq.tolist():
            vals = []
            for n in reversed(sizes):
                vals.append(u % n)
                u //= n
            decoded.append(tuple(reversed(vals)))
        return out, decoded


@dataclass
class _Part:
    """The reached closed-loop states with one robot part, as arrays over the agents' cells."""

    reached: np.ndarray  # bool: reached from an initial state
    layer: np.ndarray  # BFS round at which each state was reached (-1: not reached)
    chosen: np.ndarray  # the move decided (-1: none / goal / not yet)
    target: np.ndarray  # index into `successors` of the successor's robot part
    goal: np.ndarray  # bool: the goal holds
    successors: list[RobotPart] = field(default_factory=list)


class _ClosedLoop:
    """The closed loop explored so far, robot part by robot part, and how to replay the play
    that reaches any of its states (for a failure's counterexample)."""

    def __init__(self, S: SetTables, t0: float):
        self.S = S
        self.t0 = t0
        self.parts: dict[RobotPart, _Part] = {}
        self.count = 0  # states reached
        self.initial = 0  # initial states

    def part(self, r: RobotPart) -> _Part:
        """The arrays of robot part r (created empty on first use)."""
        p = self.parts.get(r)
        if p is None:
            S, shape = self.S, self.S.shape
            p = self.parts[r] = _Part(
                reached=np.zeros(shape, dtype=bool),
                layer=np.full(shape, -1, dtype=np.int32),
                chosen=np.full(shape, -1, dtype=S.small),
                target=np.full(shape, -1, dtype=S.small),
                goal=np.ascontiguousarray(S.table(S.game.goal, r)))
        return p

    def result(self, status: str, failure: Failure | None = None, message: str = "",
               play: tuple[Step, ...] = ()) -> Verdict:
        return Verdict(status, self.count, self.initial, failure, message, play,  # type: ignore[arg-type]
                       time.monotonic() - self.t0,
                       {"step_checked": self.S.checker.check_step, "method": "set-based",
                        "robot_parts": len(self.parts)})

    def agent_of(self, flat: int) -> tuple[int, ...]:
        return tuple(int(v) for v in np.unravel_index(flat, self.S.shape))

    def path_to(self, r: RobotPart, a: tuple[int, ...]) -> list[tuple[RobotPart, tuple[int, ...]]]:
        """A shortest play prefix from an initial state to (r, a), by BFS rounds."""
        S = self.S
        out = [(r, a)]
        k = int(self.parts[r].layer[a])
        while k > 0:
            cur_r, cur_a = out[-1]
            window = np.zeros(S.shape, dtype=bool)
            window[cur_a] = True
            window = S.dilate(window)
            found = None
            for pr, prev in self.parts.items():
                if cur_r not in prev.successors:
                    continue
                ti = prev.successors.index(cur_r)
                cand = window & (prev.layer == k - 1) & (prev.target == ti) & (prev.chosen >= 0)
                hits = np.flatnonzero(cand)
                if hits.size:
                    found = (pr, self.agent_of(int(hits[0])))
                    break
            if found is None:  # cannot happen: every reached state has a parent
                break
            out.append(found)
            k -= 1
        out.reverse()
        return out

    def as_play(self, states: list[tuple[RobotPart, tuple[int, ...]]], last_move: int | None
                ) -> tuple[Step, ...]:
        steps = []
        for i, (r, a) in enumerate(states):
            mv = int(self.parts[r].chosen[a]) if i < len(states) - 1 else last_move
            steps.append(Step(self.S.full_state(r, a), None if mv is None or mv < 0 else mv))
        return tuple(steps)

    def failed_at(self, failure: Failure, message: str, r: RobotPart, a: tuple[int, ...],
                  last_move: int | None) -> Verdict:
        return self.result("failed", failure, message, self.as_play(self.path_to(r, a), last_move))


def verify_sets(game: Game, module: types.ModuleType, *, deadline: float | None = None,
                check_step: bool = True, max_states: int | None = None,
                progress: Callable[[int], None] | None = None,
                step_every_state: bool = True) -> Verdict:
    """The set-based exhaustive closed-loop check (see the module doc). The game must be
    `applicable`. `step_every_state=False` checks `step()` tracking once per (robot part,
    move, successor robot part) instead of at every state (about 2.5 times faster on the
    kitchen)."""
    assert applicable(game)
    loop = _ClosedLoop(SetTables(game, module, check_step), time.monotonic())
    frontier = _initial_frontier(loop)
    verdict = _explore(loop, frontier, deadline=deadline, max_states=max_states,
                       progress=progress, step_every_state=step_every_state)
    if verdict is None:
        verdict = _check_liveness(loop, deadline)
    return verdict if verdict is not None else loop.result("verified")


def initial_cells(S: SetTables) -> dict[RobotPart, np.ndarray]:
    """θ per robot part: robot components fixed (or the choices `init_members` allows),
    agents' allowed cells, the initial condition and the invariant (only the robot parts
    with an initial state)."""
    game, shape = S.game, S.shape
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    robot_choices = [(fixed[c],) if c in fixed else tuple(allowed.get(c, (0,))) for c in S.robot_comps]
    agent_allowed = np.ones(shape, dtype=bool)
    for c in S.agent_comps:
        if c in fixed:
            vals: tuple[int, ...] = (fixed[c],)
        elif c in allowed:
            vals = tuple(allowed[c])
        else:
            vals = (0,)
        mask = np.zeros(game.components[c].size, dtype=bool)
        mask[list(vals)] = True
        sh = [1] * len(shape)
        sh[S.agent_axis[c]] = len(mask)
        agent_allowed = agent_allowed & mask.reshape(sh)
    out: dict[RobotPart, np.ndarray] = {}
    for choice in itertools.product(*robot_choices):
        r = tuple(int(v) for v in choice)
        x = agent_allowed & S.table(game.initially, r) & S.invariant(r)
        if x.any():
            out[r] = x
    return out


def _initial_frontier(loop: _ClosedLoop) -> dict[RobotPart, np.ndarray]:
    """θ (`initial_cells`), recorded as reached in round 0."""
    frontier: dict[RobotPart, np.ndarray] = {}
    for r, x in initial_cells(loop.S).items():
        p = loop.part(r)
        p.reached |= x
        p.layer[x] = 0
        frontier[r] = x.copy()
        n = int(x.sum())
        loop.initial += n
        loop.count += n
    return frontier


def _explore(loop: _ClosedLoop, frontier: dict[RobotPart, np.ndarray], *, deadline: float | None,
             max_states: int | None, progress: Callable[[int], None] | None,
             step_every_state: bool) -> Verdict | None:
    """Forward reachability, round by round: every reached state is safe and the controller
    plays an enabled move there (and tracks it); a failure's verdict, else None."""
    S = loop.S
    game, checker = S.game, S.checker
    round_no = 0
    while frontier:
        round_no += 1
        nxt: dict[RobotPart, np.ndarray] = {}
        for r, new in frontier.items():
            here = loop.parts[r]
            bad = new & ~S.table(game.safety, r)
            if bad.any():
                return loop.failed_at("unsafe", "a requirement is violated", r,
                                      loop.agent_of(int(np.flatnonzero(bad)[0])), None)
            flats = np.flatnonzero(new & ~here.goal)
            if flats.size == 0:
                continue
            base = {name: game.components[c].labels[v] for name, c, v in zip(S.robot_names, S.robot_comps, r)}
            coords = np.unravel_index(flats, S.shape)
            decided = _decide(loop, r, coords, flats.size, base)
            if isinstance(decided, Verdict):
                return decided
            moves = decided
            here.chosen[coords] = moves
            for mv in np.unique(moves).tolist():
                sel = moves == mv
                sub = tuple(c[sel] for c in coords)
                tgt, parts = S.robot_successors(r, mv)
                tsub = tgt[sub]
                if (tsub < 0).any():
                    j = int(np.flatnonzero(tsub < 0)[0])
                    return loop.failed_at("disabled", f"the controller plays {game.robot_moves[mv].label}, "
                                          "which is not enabled here", r, tuple(int(c[j]) for c in sub), mv)
                # Robot parts r' as indices into here.successors.
                remap = []
                for p in parts:
                    if p not in here.successors:
                        here.successors.append(p)
                    remap.append(here.successors.index(p))
                glob = np.array(remap, dtype=S.small)[tsub]
                here.target[sub] = glob
                for ti in np.unique(glob).tolist():
                    rp = here.successors[ti]
                    pick = glob == ti
                    src = np.zeros(S.shape, dtype=bool)
                    src[tuple(c[pick] for c in sub)] = True
                    if checker.check_step:
                        bad_at = step_mismatch(S, r, mv, rp, [c[pick] for c in sub], base,
                                                every_state=step_every_state)
                        if bad_at is not None:
                            state = S.full_state(r, bad_at)
                            problem = checker.check_tracking(state, game.state_mapping(state), mv)
                            if problem:
                                return loop.failed_at("tracking", problem, r, bad_at, mv)
                    succ = S.dilate(src) & S.invariant(rp)
                    there = loop.part(rp)
                    fresh = succ & ~there.reached
                    if fresh.any():
                        there.reached |= fresh
                        there.layer[fresh] = round_no
                        loop.count += int(fresh.sum())
                        if rp in nxt:
                            nxt[rp] |= fresh
                        else:
                            nxt[rp] = fresh
            if progress is not None:
                progress(loop.count)
            if max_states is not None and loop.count > max_states:
                return loop.result("limit", None, f"the closed loop has more than {max_states:,} states, "
                                   "the set-based check's budget")
            if deadline is not None and time.monotonic() > deadline:
                return loop.result("limit", None, "the time limit was reached")
        frontier = nxt
    return None


def _decide(loop: _ClosedLoop, r: RobotPart, coords: tuple[np.ndarray, ...], n: int,
            base: dict[str, object]) -> np.ndarray | Verdict:
    """The controller's move at each of the n given states of robot part r (agent
    coordinates), or the verdict of the first state where it fails."""
    S = loop.S
    checker = S.checker
    cols = [coords[k].tolist() for k in range(len(S.shape))]
    moves = np.empty(n, dtype=S.small)
    decide = checker.controller.decide
    outside = checker.outside
    cache: dict[object, int] = {}
    for i in range(moves.size):
        a = tuple(col[i] for col in cols)
        mapping = dict(base)
        for name, ca, ra in S.members_axes:
            mapping[name] = (S.labels[ca][a[ca]], S.labels[ra][a[ra]])
        failure: Failure | None = None
        try:
            action = decide(mapping)
        except MemoryError:
            raise  # the memory budget, not the controller's fault
        except Exception as e:  # noqa: BLE001 - a controller's fault is a verdict
            if outside is not None and isinstance(e, outside):
                failure, message = "outside", "the controller says the state is outside its winning region"
            else:
                failure, message = "error", f"decide raised {type(e).__name__}: {e}"
            action = None
        else:
            if action is None:
                failure, message = "no_action", "the controller plays nothing, but the goal does not hold"
        if failure is None:
            key = action_key(action)
            mv = cache.get(key) if key is not None else None
            if mv is None:
                mv = checker.moves.get(key) if key is not None else None
                if mv is None:
                    failure = "unknown_action"
                    message = f"the controller plays {action!r}, not a robot action of the spec"
                else:
                    cache[key] = mv
        if failure is not None:
            return loop.failed_at(failure, message, r, a, None)
        assert mv is not None  # no failure means a move was found
        moves[i] = mv
    return moves


def _check_liveness(loop: _ClosedLoop, deadline: float | None) -> Verdict | None:
    """Every reached state reaches the goal: the attractor of the goal states within the
    closed loop covers it; else a play round a cycle (its verdict)."""
    S, parts = loop.S, loop.parts
    good = {r: p.reached & p.goal for r, p in parts.items()}
    expanded = {r: p.reached & ~p.goal for r, p in parts.items()}
    changed = True
    while changed:
        changed = False
        for r, p in parts.items():
            pending = expanded[r] & ~good[r]
            if not pending.any():
                continue
            for ti, rp in enumerate(p.successors):
                here = pending & (p.target == ti)
                if not here.any():
                    continue
                bad_succ = parts[rp].reached & ~good[rp]
                ok = here & ~S.dilate(bad_succ) if bad_succ.any() else here
                if ok.any():
                    good[r] |= ok
                    changed = True
            if deadline is not None and time.monotonic() > deadline:
                return loop.result("limit", None, "the time limit was reached")
    for r, p in parts.items():
        left = p.reached & ~good[r]
        if not left.any():
            continue
        # The earliest-reached unmarked state: its BFS path runs through unmarked states
        # (a marked state's successors are all marked or goal); continue until a repeat.
        flats = np.flatnonzero(left)
        a = loop.agent_of(int(flats[np.argmin(p.layer.reshape(-1)[flats])]))
        states = loop.path_to(r, a)
        seen = {s: i for i, s in enumerate(states)}
        cur = states[-1]
        limit = loop.count + 1
        while len(states) <= limit:
            cr, ca = cur
            rp = parts[cr].successors[int(parts[cr].target[ca])]
            window = np.zeros(S.shape, dtype=bool)
            window[ca] = True
            cand = S.dilate(window) & S.invariant(rp) & parts[rp].reached & ~good[rp]
            cur = (rp, loop.agent_of(int(np.flatnonzero(cand)[0])))
            states.append(cur)
            if cur in seen:
                break
            seen[cur] = len(states) - 1
        last = parts[cur[0]].chosen[cur[1]]
        return loop.result("failed", "loop", "the play can go round a cycle and never reach the goal",
                           loop.as_play(states, int(last) if last >= 0 else None))
    return None


def step_mismatch(S: SetTables, r: RobotPart, move: int, rp: RobotPart, coords: list[np.ndarray],
                  base: dict[str, object], *, every_state: bool, memory: Hashable = None,
                  next_memory: Hashable = None) -> tuple[int, ...] | None:
    """The first of the given states (agent coordinates) where `Controller(robot).step(obs)`
    (resumed with `memory` for a controller with memory) does not play `move`, does not
    track the robot part `rp` or does not remember `next_memory`, or None. The first state
    is always handed to `Checker.check_tracking` (which also handles modules that cannot
    start from a given state); the others are compared here, quickly."""
    checker = S.checker
    game = S.game
    first = tuple(int(c[0]) for c in coords)
    state = S.full_state(r, first)
    if checker.check_tracking(state, game.state_mapping(state), move, memory, next_memory):
        return first
    if not every_state or not checker.check_step:
        return None
    names = [n for n in S.robot_names if n in base]
    robot = {n: base[n] for n in names}
    want_key = (game.robot_moves[move].action, tuple(sorted(game.robot_moves[move].args)))
    want = {name: game.components[c].labels[v] for name, c, v in zip(S.robot_names, S.robot_comps, rp)}
    want = {n: want[n] for n in names}
    ctl_class = checker.controller
    has_memory = checker.has_memory
    cols = [c.tolist() for c in coords]
    for i in range(1, len(cols[0])):
        a = tuple(col[i] for col in cols)
        obs = {name: (S.labels[ca][a[ca]], S.labels[ra][a[ra]]) for name, ca, ra in S.members_axes}
        try:
            ctl = ctl_class(dict(robot))
            if has_memory:
                ctl.memory = memory
            action = ctl.step(obs)
            tracked = ctl.state
        except MemoryError:
            raise  # the memory budget, not the controller's fault
        except Exception:  # noqa: BLE001 - reported by check_tracking
            return a
        if action_key(action) != want_key or any(tracked.get(n) != want[n] for n in names):
            return a
        if has_memory and ctl.memory != next_memory:
            return a
    return None


def closed_loop_bound(game: Game) -> int:
    """An upper bound on the closed loop's states (the game's state count)."""
    return math.prod(game.shape)


__all__ = ["RobotPart", "SetTables", "applicable", "closed_loop_bound", "initial_cells", "step_mismatch",
           "verify_sets"]
