"""Set-based closed-loop verification of a controller against a GR(1) objective.

The check of `tmpdsl.verify.gr1` (every play of the controller, with its memory, against
every environment: safety everywhere, an enabled action wherever the play goes on, no
reachable cycle fair for the environment that misses a goal), with the closed loop kept
as sets like `tmpdsl.verify.sets`: the reached states are grouped by their *key* (the
robot part r, the controller's memory, the reach goals met so far), each key a numpy bool
array over the agents' joint cells. The controller stays a black box: `decide(state,
memory)` is called once on every reached state where the play goes on; states with the
same next robot part and next memory move together, and their successors (the agents'
box dilation ∩ the `assume always` invariant) are split by the reach goals they meet.

Liveness is Emerson-Lei over those sets, with EX (a successor in the set) the dilation of
the set at each successor key: for each goal g, Z = νZ. ¬g ∧ ∧ⱼ EX E[Z U (Z ∧ Aⱼ)] (with no
fairness assumption, νZ. ¬g ∧ EX Z) over the reached states; a state of Z has a play that
is fair for the environment and never meets g again. On finite plays (reach goals only),
g is "every reach goal met", whose states end the play. A failure is a lasso: a shortest
stem from an initial state to the earliest-reached state of Z, then rounds inside Z
through a state of every assumption until a round starts where an earlier one did.

Applies where `tmpdsl.verify.sets.applicable` does (agents on grids, without variables or
actions); `verify_gr1` (state by state) takes every other game.
"""

from __future__ import annotations

import time
import types
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

import numpy as np

from tmpdsl.game.game import Game, State
from tmpdsl.verify.common import Failure, Step, Verdict, action_key, describe_memory
from tmpdsl.verify.sets import RobotPart, SetTables, initial_cells, step_mismatch

Key = tuple[RobotPart, Hashable, int]  # robot part, the controller's memory, reach flags
Half = tuple[RobotPart, Hashable]  # the robot part and the memory a move leads to
Node = tuple[Key, tuple[int, ...]]  # a key and the agents' cells
Sets = dict[Key, np.ndarray]


@dataclass
class _KeyArrays:
    reached: np.ndarray  # bool
    layer: np.ndarray  # BFS round at which each state was reached (-1: not reached)
    chosen: np.ndarray  # the move decided (-1: none, the play ended, or not reached)
    target: np.ndarray  # index into `halves` of where the move leads (-1: none)
    halves: list[Half] = field(default_factory=list)


class _Failed(Exception):
    def __init__(self, verdict: Verdict):
        self.verdict = verdict


class _Gr1Loop:
    def __init__(self, game: Game, module: types.ModuleType, check_step: bool,
                 step_every_state: bool, deadline: float | None, max_states: int | None,
                 progress: Callable[[int], None] | None):
        self.t0 = time.monotonic()
        self.S = SetTables(game, module, check_step)
        self.game = game
        self.checker = self.S.checker
        self.objective = game.objective()
        self.full = (1 << self.objective.flag_count) - 1
        self.step_every_state = step_every_state
        self.deadline = deadline
        self.max_states = max_states
        self.progress = progress
        self.keys: dict[Key, _KeyArrays] = {}
        self.by_half: dict[Half, list[Key]] = {}  # the keys sharing a robot part and memory
        self.count = 0
        self.initial = 0
        self._codes: dict[RobotPart, np.ndarray] = {}
        self._targets: dict[tuple[Key, int], np.ndarray] = {}

    # ---------------------------------------------------------------- bookkeeping

    def codes(self, r: RobotPart) -> np.ndarray:
        """The bits of the reach goals holding at robot part r, per agents' cells."""
        c = self._codes.get(r)
        if c is None:
            c = np.zeros(self.S.shape, dtype=np.int64)
            for i, g in enumerate(self.objective.reach):
                c = c | (self.S.table(g.body, r).astype(np.int64) << i)
            self._codes[r] = c
        return c

    def node(self, key: Key) -> _KeyArrays:
        k = self.keys.get(key)
        if k is None:
            shape, small = self.S.shape, self.S.small
            k = self.keys[key] = _KeyArrays(
                np.zeros(shape, dtype=bool), np.full(shape, -1, dtype=np.int32),
                np.full(shape, -1, dtype=small), np.full(shape, -1, dtype=np.int32))
            self.by_half.setdefault((key[0], key[1]), []).append(key)
        return k

    def split_by_flags(self, rp: RobotPart, flags: int, cells: np.ndarray
                       ) -> list[tuple[int, np.ndarray]]:
        """`cells` at robot part rp grouped by the reach flags after them."""
        if not self.objective.reach:
            return [(flags, cells)]
        after = flags | self.codes(rp)
        return [(int(f), cells & (after == f)) for f in np.unique(after[cells]).tolist()]

    def target_mask(self, key: Key, hi: int) -> np.ndarray:
        m = self._targets.get((key, hi))
        if m is None:
            m = self._targets[(key, hi)] = self.keys[key].target == hi
        return m

    def result(self, status: str, failure: Failure | None = None, message: str = "",
               play: tuple[Step, ...] = (), extra: dict[str, object] | None = None) -> Verdict:
        details: dict[str, object] = {"step_checked": self.checker.check_step,
                                      "method": "set-based", "memory": self.checker.has_memory,
                                      "keys": len(self.keys)}
        details.update(extra or {})
        return Verdict(status, self.count, self.initial, failure, message, play,  # type: ignore[arg-type]
                       time.monotonic() - self.t0, details)

    def over_time(self) -> bool:
        return self.deadline is not None and time.monotonic() > self.deadline

    def agent_of(self, flat: int) -> tuple[int, ...]:
        return tuple(int(v) for v in np.unravel_index(flat, self.S.shape))

    def point(self, a: tuple[int, ...]) -> np.ndarray:
        window = np.zeros(self.S.shape, dtype=bool)
        window[a] = True
        return self.S.dilate(window)

    # ---------------------------------------------------------------- plays

    def path_to(self, node: Node) -> list[Node]:
        """A shortest play prefix from an initial state to `node`, by BFS rounds."""
        out = [node]
        key, a = node
        k = int(self.keys[key].layer[a])
        while k > 0:
            (rp, memory, flags), a = out[-1]
            window = self.point(a)
            code = int(self.codes(rp)[a]) if self.objective.reach else 0
            found = None
            for prev_key in self.by_half_sources((rp, memory)):
                if prev_key[2] | code != flags:
                    continue
                prev = self.keys[prev_key]
                hi = prev.halves.index((rp, memory))
                cand = window & (prev.layer == k - 1) & (prev.target == hi) & (prev.chosen >= 0)
                hits = np.flatnonzero(cand)
                if hits.size:
                    found = (prev_key, self.agent_of(int(hits[0])))
                    break
            assert found is not None, "every reached state has a parent one round earlier"
            out.append(found)
            k -= 1
        out.reverse()
        return out

    def by_half_sources(self, half: Half) -> list[Key]:
        """The keys with a move leading to `half`, in the order they were created."""
        return [key for key, arrays in self.keys.items() if half in arrays.halves]

    def successors(self, node: Node, within: Sets) -> list[Node]:
        """The closed loop's successors of `node` inside `within`."""
        key, a = node
        arrays = self.keys[key]
        hi = int(arrays.target[a])
        if hi < 0:
            return []
        rp, memory = arrays.halves[hi]
        window = self.point(a)
        after = key[2] | self.codes(rp) if self.objective.reach else None
        out: list[Node] = []
        for k2 in self.by_half.get((rp, memory), []):
            z = within.get(k2)
            if z is None:
                continue
            cand = window & z if after is None else window & z & (after == k2[2])
            out.extend((k2, self.agent_of(int(i))) for i in np.flatnonzero(cand))
        return out

    def as_play(self, nodes: list[Node], last_move: int | None = None) -> tuple[Step, ...]:
        steps = []
        for i, (key, a) in enumerate(nodes):
            mv = int(self.keys[key].chosen[a])
            if i == len(nodes) - 1 and last_move is not None:
                mv = last_move
            memory = describe_memory(self.game, key[1]) if self.checker.has_memory else None
            steps.append(Step(self.S.full_state(key[0], a), None if mv < 0 else mv, memory))
        return tuple(steps)

    def fail(self, failure: Failure, message: str, node: Node, move: int | None = None) -> _Failed:
        return _Failed(self.result("failed", failure, message,
                                   self.as_play(self.path_to(node), move)))

    # ---------------------------------------------------------------- forward

    def explore(self) -> None:
        S = self.S
        frontier: Sets = {}
        memory0 = self.checker.initial_memory
        for r, cells in initial_cells(S).items():
            for flags, sub in self.split_by_flags(r, 0, cells):
                key = (r, memory0, flags)
                arrays = self.node(key)
                arrays.reached |= sub
                arrays.layer[sub] = 0
                frontier[key] = sub.copy()
                n = int(sub.sum())
                self.initial += n
                self.count += n
        round_no = 0
        while frontier:
            round_no += 1
            nxt: Sets = {}
            for key, new in frontier.items():
                self.expand(key, new, round_no, nxt)
                if self.progress is not None:
                    self.progress(self.count)
                if self.max_states is not None and self.count > self.max_states:
                    raise _Failed(self.result(
                        "limit", None, f"the closed loop has more than {self.max_states:,} "
                        "states, the set-based check's budget"))
                if self.over_time():
                    raise _Failed(self.result("limit", None, "the time limit was reached"))
            frontier = nxt

    def expand(self, key: Key, new: np.ndarray, round_no: int, nxt: Sets) -> None:
        S, game = self.S, self.game
        r, _, flags = key
        arrays = self.keys[key]
        bad = new & ~S.table(game.safety, r)
        if bad.any():
            node = (key, self.agent_of(int(np.flatnonzero(bad)[0])))
            raise self.fail("unsafe", self.unsafe_message(S.full_state(r, node[1])), node)
        if not self.objective.infinite and flags == self.full:
            return  # the play ends: every reach goal has held
        flats = np.flatnonzero(new)
        coords = np.unravel_index(flats, S.shape)
        moves, next_index, memories = self.decide(key, coords, flats.size)
        arrays.chosen[coords] = moves
        groups = np.unique(np.stack([moves.astype(np.int64), next_index]), axis=1)
        for mv, mi in groups.T.tolist():
            sel = (moves == mv) & (next_index == mi)
            sub = tuple(c[sel] for c in coords)
            next_memory = memories[mi]
            tgt, parts = S.robot_successors(r, mv)
            tsub = tgt[sub]
            if (tsub < 0).any():
                j = int(np.flatnonzero(tsub < 0)[0])
                raise self.fail("disabled", f"the controller plays {game.robot_moves[mv].label}, "
                                "which is not enabled here", (key, tuple(int(c[j]) for c in sub)), mv)
            for ti in np.unique(tsub).tolist():
                rp = parts[ti]
                half = (rp, next_memory)
                if half not in arrays.halves:
                    arrays.halves.append(half)
                hi = arrays.halves.index(half)
                pick = tsub == ti
                cells = [c[pick] for c in sub]
                arrays.target[tuple(cells)] = hi
                if self.checker.check_step:
                    self.check_tracking(key, mv, rp, next_memory, cells)
                src = np.zeros(S.shape, dtype=bool)
                src[tuple(cells)] = True
                succ = S.dilate(src) & S.invariant(rp)
                for f2, part in self.split_by_flags(rp, flags, succ):
                    key2 = (rp, next_memory, f2)
                    there = self.node(key2)
                    fresh = part & ~there.reached
                    if fresh.any():
                        there.reached |= fresh
                        there.layer[fresh] = round_no
                        self.count += int(fresh.sum())
                        if key2 in nxt:
                            nxt[key2] |= fresh
                        else:
                            nxt[key2] = fresh

    def unsafe_message(self, state: State) -> str:
        from tmpdsl.game import semantics

        broken = [q.name for q in self.game.requires if not semantics.holds(self.game, q.body, state)]
        if not broken:
            return "a requirement is violated"
        return (f"requirement {broken[0]} is violated" if len(broken) == 1 else
                f"requirements {', '.join(broken)} are violated")

    def decide(self, key: Key, coords: tuple[np.ndarray, ...], n: int
               ) -> tuple[np.ndarray, np.ndarray, list[Hashable]]:
        """The controller's move and next memory (an index into the returned list) at each
        of the n given states of `key`; raises the verdict of the first failing state."""
        S, checker = self.S, self.checker
        r, memory, _ = key
        base = {name: self.game.components[c].labels[v]
                for name, c, v in zip(S.robot_names, S.robot_comps, r)}
        cols = [coords[k].tolist() for k in range(len(S.shape))]
        moves = np.empty(n, dtype=S.small)
        next_index = np.empty(n, dtype=np.int64)
        memories: list[Hashable] = []
        memory_index: dict[Hashable, int] = {}
        decide = checker.controller.decide
        outside = checker.outside
        cache: dict[object, int] = {}
        for i in range(n):
            a = tuple(col[i] for col in cols)
            mapping = dict(base)
            for name, ca, ra in S.members_axes:
                mapping[name] = (S.labels[ca][a[ca]], S.labels[ra][a[ra]])
            try:
                answer = decide(mapping, memory) if checker.has_memory else decide(mapping)
            except MemoryError:
                raise  # the memory budget, not the controller's fault
            except Exception as e:  # noqa: BLE001 - a controller's fault is a verdict
                if outside is not None and isinstance(e, outside):
                    raise self.fail("outside", "the controller says the state is outside its "
                                    "winning region", (key, a)) from None
                raise self.fail("error", f"decide raised {type(e).__name__}: {e}", (key, a)) from None
            action, next_memory = answer, None
            if checker.has_memory:
                if not (isinstance(answer, tuple) and len(answer) == 2):
                    raise self.fail("error", f"decide(state, memory) returned {answer!r}, not "
                                    "(action, next_memory)", (key, a))
                action, next_memory = answer
            if action is None:
                raise self.fail("no_action", "the controller plays nothing, but the play goes on",
                                (key, a))
            k = action_key(action)
            mv = cache.get(k) if k is not None else None
            if mv is None:
                mv = checker.moves.get(k) if k is not None else None
                if mv is None:
                    raise self.fail("unknown_action", f"the controller plays {action!r}, not a "
                                    "robot action of the spec", (key, a))
                cache[k] = mv
            try:
                mi = memory_index.get(next_memory)
            except TypeError:
                raise self.fail("error", f"the next memory {next_memory!r} is not hashable",
                                (key, a)) from None
            if mi is None:
                mi = memory_index[next_memory] = len(memories)
                memories.append(next_memory)
            moves[i] = mv
            next_index[i] = mi
        return moves, next_index, memories

    def check_tracking(self, key: Key, move: int, rp: RobotPart, next_memory: Hashable,
                       cells: list[np.ndarray]) -> None:
        """`Controller(robot).step(observation)`, resumed with the key's memory, plays `move`,
        tracks robot part rp and remembers `next_memory`: at the first of the given states,
        or at each where `step_every_state` (`tmpdsl.verify.sets.step_mismatch`)."""
        S, game = self.S, self.game
        r, memory, _ = key
        base = {name: game.components[c].labels[v]
                for name, c, v in zip(S.robot_names, S.robot_comps, r)}
        bad = step_mismatch(S, r, move, rp, cells, base, every_state=self.step_every_state,
                            memory=memory, next_memory=next_memory)
        if bad is None:
            return
        state = S.full_state(r, bad)
        problem = self.checker.check_tracking(state, game.state_mapping(state), move, memory,
                                              next_memory)
        if problem:
            raise self.fail("tracking", problem, (key, bad), move)

    # ---------------------------------------------------------------- liveness

    def ex(self, y: Sets) -> Sets:
        """The reached states with a successor in y."""
        out: Sets = {}
        for key, arrays in self.keys.items():
            acc = None
            for hi, (rp, memory) in enumerate(arrays.halves):
                hit = None
                after = key[2] | self.codes(rp) if self.objective.reach else None
                for k2 in self.by_half.get((rp, memory), []):
                    z = y.get(k2)
                    if z is None or not z.any():
                        continue
                    part = z if after is None else z & (after == k2[2])
                    hit = part if hit is None else hit | part
                if hit is None or not hit.any():
                    continue
                here = self.target_mask(key, hi) & self.S.dilate(hit)
                acc = here if acc is None else acc | here
            if acc is not None and acc.any():
                out[key] = acc
        return out

    def fair_eg(self, avoid: Sets, fair: list[Sets]) -> Sets:
        """νZ. avoid ∧ ∧ⱼ EX E[Z U (Z ∧ Aⱼ)] (νZ. avoid ∧ EX Z without assumptions)."""
        z = {k: v for k, v in avoid.items() if v.any()}
        while z:
            if self.over_time():
                raise _Failed(self.result("limit", None, "the time limit was reached"))
            z_next = z
            for a in fair or [z]:  # no assumption: E[Z U Z] is Z
                t = _and(z, a)
                y = t
                while True:
                    y_next = _or(t, _and(z, self.ex(y)))
                    if _equal(y_next, y):
                        break
                    y = y_next
                z_next = _and(z_next, self.ex(y))
            if _equal(z_next, z):
                return z
            z = z_next
        return z

    def check_liveness(self) -> None:
        S, objective = self.S, self.objective
        goals: list[tuple[str | None, Callable[[Key], np.ndarray]]] = []
        for g in objective.recurrence:
            goals.append((g.name, lambda key, body=g.body: S.table(body, key[0])))  # type: ignore[misc]
        if objective.reach or not objective.infinite:
            goals.append((None, lambda key: np.full(S.shape, key[2] == self.full)))
        fair = [{key: arrays.reached & S.table(a.body, key[0]) for key, arrays in self.keys.items()}
                for a in objective.fairness]
        for name, holds in goals:
            avoid = {key: arrays.reached & ~holds(key) for key, arrays in self.keys.items()}
            z = self.fair_eg(avoid, fair)
            if z:
                raise _Failed(self.lasso(z, fair, name))

    def lasso(self, z: Sets, fair: list[Sets], name: str | None) -> Verdict:
        """A stem to the earliest-reached state of z, then rounds in z through every
        assumption until a round starts where an earlier one did."""
        candidates = []
        for n, (key, cells) in enumerate(z.items()):
            flats = np.flatnonzero(cells)
            layers = self.keys[key].layer.reshape(-1)[flats]
            best = int(np.argmin(layers))
            candidates.append((int(layers[best]), n, int(flats[best])))
        _, n, flat = min(candidates)
        first: Node = (list(z)[n], self.agent_of(flat))
        targets = [_and(z, a) for a in fair] or [z]
        walk = [first]
        round_starts = {first: 0}
        while True:
            for target in targets:
                walk += self.steps_to(walk[-1], target, z)
            if walk[-1] in round_starts:
                break
            round_starts[walk[-1]] = len(walk) - 1
        begin = round_starts[walk[-1]]
        stem = self.path_to(first) + walk[1:begin + 1]
        cycle = walk[begin:-1]
        play = self.as_play(stem + cycle[1:])
        flags = cycle[0][0][2]
        missed = name if name is not None else ", ".join(
            g.name for i, g in enumerate(self.objective.reach) if not flags >> i & 1)
        if not self.objective.infinite:
            message = f"a play goes round a cycle and never meets goal {missed}"
        elif fair:
            message = f"a play fair for the environment misses goal {missed} forever"
        else:
            message = f"a play misses goal {missed} forever"
        return self.result("failed", "loop", message, play,
                           {"cycle_start": len(stem) - 1, "goal": missed})

    def steps_to(self, node: Node, target: Sets, within: Sets) -> list[Node]:
        """A shortest path (at least one step) from node to a state of target inside within."""
        prev: dict[Node, Node] = {}
        frontier = [node]
        while frontier:
            nxt = []
            for v in frontier:
                for w in self.successors(v, within):
                    if w in prev:
                        continue
                    prev[w] = v
                    key, a = w
                    if key in target and target[key][a]:
                        path = [w]
                        while prev[path[-1]] != node:
                            path.append(prev[path[-1]])
                        return list(reversed(path))
                    nxt.append(w)
            frontier = nxt
        raise AssertionError("a state of the fair set has a path to every assumption in it")


def _and(x: Sets, y: Sets) -> Sets:
    out = {}
    for k, v in x.items():
        w = y.get(k)
        if w is not None:
            both = v & w
            if both.any():
                out[k] = both
    return out


def _or(x: Sets, y: Sets) -> Sets:
    out = dict(x)
    for k, v in y.items():
        out[k] = out[k] | v if k in out else v
    return out


def _equal(x: Sets, y: Sets) -> bool:
    keys = {k for k, v in x.items() if v.any()} | {k for k, v in y.items() if v.any()}
    return all(k in x and k in y and np.array_equal(x[k], y[k]) for k in keys)


def verify_gr1_sets(game: Game, module: types.ModuleType, *, deadline: float | None = None,
                    check_step: bool = True, max_states: int | None = None,
                    progress: Callable[[int], None] | None = None,
                    step_every_state: bool = True) -> Verdict:
    """The set-based GR(1) check (see the module doc). The game must be
    `tmpdsl.verify.sets.applicable`."""
    loop = _Gr1Loop(game, module, check_step, step_every_state, deadline, max_states, progress)
    try:
        loop.explore()
        loop.check_liveness()
    except _Failed as failed:
        return failed.verdict
    return loop.result("verified")


__all__ = ["verify_gr1_sets"]
