"""CEGIS on recurrence games: a policy per goal mode over one shared invariant
(Game -> CegisResult with a MemoryPolicy).

The rule (docs/cegis.md, "Recurrence goals"). For recurrence goals G_0 .. G_{n-1} the
policy pursues one goal at a time (its memory: the goal pursued) and is proven by one
invariant inv and, per mode i, Formula 1 with a well-founded `round_i` toward G_i: for every
s in inv with memory i, the move p_i(s) is enabled and every successor lies in inv; unless s
is in G_i, the DistanceToGoal level toward G_i drops. In G_i the memory switches to i+1, so
the move played there is mode i+1's. Every goal then recurs: between two switches the level
of the goal pursued drops at every step.

How it is searched, with the reach engine of this package (Formula 1, counterexamples,
generalization, unchanged) run once per mode:

- **A step flag.** Mode i runs on the game plus one robot component `cegis.stepped` that
  every robot move sets, with the goal `G_i and stepped`. A part with `stepped` false is
  where the mode is entered (the state where G_{i-1} held, or the start), so the mode's
  first move must leave it even when G_i holds there too (one goal, or overlapping goals):
  the goal counts only after a step (where G_i does not hold at the entry, the stepped
  copy is used: the same states and moves).
- **Where a mode starts.** Not only at the initial state: at the entry parts of the goal
  parts that the previous mode's level-decreasing moves reach from its own entries (a
  fixpoint on the rankings, `Modes.entries`), with the ranking `DistanceToGoal` toward
  `G_i and stepped` (`base.ModeScope`).
- **The shared invariant** is the greatest fixpoint over the modes' searches: the goal
  states of mode i count as reached only where mode i+1 can be entered (its inv at the
  stepped-false part); the others are removed from mode i's goal parts before its search
  (`ModeScope.goal_removed`, products of member sets, so the generalization reads them
  like any removed set). The modes are searched backwards, each with the latest search of
  the next, again while its goal removals change (compared exactly, as sets of agent states
  per part), at most `MAX_SEARCHES_PER_MODE` searches per mode.
- **The initial states** must lie in mode 0's inv (or mode 1's entry part, when the start
  is in G_0), checked with Z3 on that mode's search.
- **The policy** is a `MemoryPolicy` with one mode per goal: in mode i at a robot part of
  G_i, mode i+1's entry tree and region; elsewhere mode i's trees (stepped true).

What it takes: any number of `always eventually` goals whose bodies read only the robot
(its place and variables). What it refuses (a limit, exit 4, naming the construct and its
place in the spec): `eventually` goals beside recurrence or several of them, fairness
assumptions, and recurrence goals that read an agent. Like the reach engine it never says
"unrealizable": "gave_up" is no proof either way.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Component, Game
from tmpdsl.game.support import Supports
from tmpdsl.source import Span
from tmpdsl.synth import policy as pol
from tmpdsl.synth.cegis.base import GiveUp, ModeScope
from tmpdsl.synth.cegis.loop import Cegis, CegisResult, answer, run_engine
from tmpdsl.synth.cegis.rank import Part, distance_to_goal
from tmpdsl.synth.cegis.sets import Cube

STEPPED = "cegis.stepped"  # a name no spec variable can have (a dot)
MAX_SEARCHES_PER_MODE = 8  # searches of the shared invariant's fixpoint before giving up
JOINT_CAP = 1 << 22  # agent states per part compared explicitly between rounds


def _at(span: Span) -> str:
    return f"line {span.line}, column {span.col}"


def refusal(game: Game) -> str | None:
    """The limit message for `--engine cegis` on a GR(1) game it does not take, or None
    when it takes it (recurrence goals on the robot, nothing else)."""
    objective = game.objective()
    what = None
    if objective.fairness:
        assumption = objective.fairness[0]
        what = (f"assumption `{assumption.name}` ({_at(assumption.span)}) is "
                "`always eventually` (fairness)")
    elif objective.recurrence and objective.reach:
        goal = objective.reach[0]
        what = f"goal `{goal.name}` ({_at(goal.span)}) is an `eventually` goal beside recurrence"
    elif not objective.recurrence:
        second = objective.reach[1]
        what = f"goal `{second.name}` ({_at(second.span)}) is a second `eventually` goal"
    else:
        sup = Supports(game)
        agents = {i for i, c in enumerate(game.components) if c.owner == "agent"}
        for goal in objective.recurrence:
            if sup(goal.body) & agents:
                what = f"goal `{goal.name}` ({_at(goal.span)}) reads an agent"
                break
    if what is None:
        return None
    return ("the CEGIS engine takes GR(1) specs whose goals are all `always eventually` "
            "goals on the robot (no `eventually` goals beside them, no fairness): "
            f"{what}; use --engine exact, ranked or symbolic (or auto)")


def mode_game(game: Game, goal: model.Goal, start_stepped: bool) -> Game:
    """Mode `goal`'s reach game: the game plus the step flag (set by every robot move), with
    the goal `goal and stepped`; the start has the flag `start_stepped`."""
    index = len(game.components)
    flag = Component(STEPPED, (False, True), "robot")
    moves = tuple(dataclasses.replace(mv, effects=mv.effects + ((index, model.Const(True, model.BOOL)),))
                  for mv in game.robot_moves)
    body = model.BoolOp("and", goal.body, model.RobotVar(STEPPED, model.BOOL))
    return dataclasses.replace(
        game, components=game.components + (flag,), robot_moves=moves,
        init_robot=game.init_robot + ((index, int(start_stepped)),), goal=body,
        goal_name=goal.name, goal_span=goal.span, goals=(), fairness=())


class Modes:
    """The modes' games, rankings and searches, and the fixpoint over their goal removals."""

    def __init__(self, game: Game, generalize: bool, deadline: float | None,
                 progress: Callable[[dict[str, object]], None] | None, ran: list[Cegis]):
        self.game = game
        self.generalize = generalize
        self.deadline = deadline
        self.progress = progress
        self.goals = game.objective().recurrence
        n = len(self.goals)
        start = [0] * len(game.components)
        for comp, value in game.init_robot:
            start[comp] = value
        self.robot = tuple(i for i, c in enumerate(game.components) if c.owner != "agent")
        # The start in G_0 switches to mode 1 at once: that mode's entry part owns it.
        r0 = tuple(start[c] for c in self.robot)
        self.owner = 1 % n if self.goal_holds(0, r0) else 0
        entry = self.entry(self.owner, r0)
        self.games = [mode_game(game, g, i != self.owner or entry[-1] == 1)
                      for i, g in enumerate(self.goals)]
        self.start = entry
        t = time.perf_counter()
        self.rankings = [distance_to_goal(g) for g in self.games]
        self.starts = self.entries()
        self.rank_s = time.perf_counter() - t
        self.ran = ran  # every search started, for the counters
        self.runs: list[Cegis] = []

    def goal_holds(self, i: int, robot: Part) -> bool:
        """G_i at a robot part of the game (goals read the robot only)."""
        state = [0] * len(self.game.components)
        for c, v in zip(self.robot, robot):
            state[c] = v
        return sem.holds(self.game, self.goals[i].body, tuple(state))

    def entry(self, i: int, robot: Part) -> Part:
        """The part of mode i's game a play enters it in at a robot part of the game: not
        stepped where G_i holds (the goal counts after a step), else stepped (the same
        states and moves either way, so one copy)."""
        return robot + ((0,) if self.goal_holds(i, robot) else (1,))

    def entries(self) -> list[tuple[Part, ...]]:
        """Per mode, the parts a play enters it in: the start (for its owner), and the
        entry parts of mode i+1 at the goal parts that mode i's level-decreasing moves
        reach from its own entries (a fixpoint on the rankings alone); each search covers
        what those moves reach from its mode's entries."""
        n = len(self.goals)
        found: list[set[Part]] = [set() for _ in range(n)]
        found[self.owner].add(self.start)
        changed = True
        while changed:
            changed = False
            for i in range(n):
                rank = self.rankings[i]
                reached = {p for start in found[i] for p in rank.closure(start)}
                for part in sorted(reached & rank.goal_sure):
                    entry = self.entry((i + 1) % n, part[:-1])
                    if entry not in found[(i + 1) % n]:
                        found[(i + 1) % n].add(entry)
                        changed = True
        return [tuple(sorted(f)) for f in found]

    def search(self, i: int, removed: tuple[tuple[Part, tuple[Cube, ...]], ...]) -> Cegis:
        scope = ModeScope(self.rankings[i], self.starts[i], removed, i == self.owner)
        run_engine(self.games[i], self.generalize, self.deadline, self.progress, self.ran, scope)
        return self.ran[-1]

    def entry_removed(self, i: int, following: Cegis) -> tuple[tuple[Part, tuple[Cube, ...]], ...]:
        """Mode i's goal states where mode i+1 (its search `following`) cannot be entered:
        per goal part, the removed sets of the entry part (all of it when it is no case)."""
        rank = self.rankings[i]
        none = tuple(None for _ in self.game.members)
        out = []
        for part in sorted(rank.goal_sure):
            entry = self.entry((i + 1) % len(self.goals), part[:-1])
            if entry in following.cases:
                cubes = tuple(Cube(part, c.sets) for c in following.removed.get(entry, []))
            else:
                cubes = (Cube(part, none),)
            if cubes:
                out.append((part, cubes))
        return tuple(out)

    def allowed(self, run: Cegis, i: int, removed: tuple[tuple[Part, tuple[Cube, ...]], ...]
                ) -> dict[Part, bytes]:
        """Per goal part of mode i: the safe agent states (within the environment's
        invariant) not removed, exactly, as the bytes of a boolean array over the agents'
        components (the fixpoint's comparison; `run`: any mode's search, for its tables:
        the modes' games have the same components)."""
        comps = [c for k in range(len(run.members)) for c in run.mcomps[k]]
        shapes = [run.member_shape(k) for k in range(len(run.members))]
        joint = tuple(self.game.components[c].size for c in comps)
        if int(np.prod(joint)) > JOINT_CAP:
            raise GiveUp(f"the agents' joint state ({int(np.prod(joint)):,} values per robot "
                         "part) is too large to compare the shared invariant between searches")
        by_part = dict(removed)
        out = {}
        for part in sorted(self.rankings[i].goal_sure):
            base = run.part_state(part)
            arr = np.asarray(run.vz.tabulate(self.games[i].safety, base, comps), dtype=bool)
            arr = arr & np.asarray(run.vz.tabulate(self.games[i].env_invariant, base, comps), dtype=bool)
            arr = np.broadcast_to(arr, joint).copy()
            for cube in by_part.get(part, ()):
                hit = np.ones(joint, dtype=bool)
                offset = 0
                for k, sh in enumerate(shapes):
                    sets = cube.sets[k]
                    if sets is not None:
                        view = [1] * len(joint)
                        view[offset:offset + len(sh)] = sh
                        hit &= sets.reshape(view)
                    offset += len(sh)
                arr &= ~hit
            out[part] = arr.tobytes()
        return out

    def solve(self) -> None:
        """The fixpoint: every mode searched with the goal removals its successor mode
        implies, until they no longer change. Modes are visited backwards (mode i reads
        mode i+1), each with the latest search of the next, so a spec whose removals settle
        at once costs one search per mode and one more for the last."""
        n = len(self.goals)
        removed: list[tuple[tuple[Part, tuple[Cube, ...]], ...]] = [() for _ in range(n)]
        runs: list[Cegis | None] = [None] * n
        runs[n - 1] = self.search(n - 1, ())
        settled = 0  # modes in a row whose removals agree with the next mode's search
        i = n - 1
        while settled < n:
            i = (i - 1) % n
            following = runs[(i + 1) % n]
            assert following is not None
            new = self.entry_removed(i, following)
            current = runs[i]
            if current is not None and self.allowed(following, i, new) == self.allowed(following, i, removed[i]):
                settled += 1
                continue
            if len(self.ran) >= MAX_SEARCHES_PER_MODE * n:
                raise GiveUp(f"the shared invariant did not settle within {len(self.ran)} searches")
            removed[i] = new
            runs[i] = self.search(i, new)
            settled = 1
        self.runs = [r for r in runs if r is not None]

    def policy(self) -> pol.MemoryPolicy:
        """One mode per goal: at a part of G_i the next mode's entry trees, else mode i's."""
        n = len(self.goals)
        modes = []
        region_size = 0
        for i in range(n):
            run, following = self.runs[i], self.runs[(i + 1) % n]
            comps = run.rank.comps[:-1]
            decide_cases, region_cases = [], []
            # Mode i's robot parts, and the start's (in G_0, mode 0 hands over at once).
            keys = {p[:-1] for p in run.parts} | ({self.start[:-1]} if i == 0 else set())
            for key in sorted(keys):
                source, at = ((following, self.entry((i + 1) % n, key)) if self.goal_holds(i, key)
                              else (run, key + (1,)))
                if at not in source.parts:
                    continue
                region_cases.append((key, source.region_tree(at)))
                if at in source.cases:
                    decide_cases.append((key, source.to_policy_tree(source.trees[at], at)))
                if i == 0:
                    region_size += source.count_region(at)
            default = run.moves[0] if run.moves else 0
            modes.append(pol.MemoryMode(
                (0, i), pol.Switch(comps, tuple(sorted(decide_cases)), pol.Leaf(default)),
                pol.Switch(comps, tuple(sorted(region_cases)), pol.Leaf(0)), True))
        return pol.MemoryPolicy(tuple(modes), "cegis", (), tuple(g.name for g in self.goals),
                                True, region_size, self.stats())

    def stats(self) -> dict[str, object]:
        return {
            "modes": len(self.goals), "searches": len(self.ran),
            "rank_s": self.rank_s, "cases": sum(len(r.cases) for r in self.runs),
            "z3_checks": sum(e.z3_checks for e in self.ran),
            "per_mode": [r.stats() for r in self.runs]}


def synthesize_gr1(game: Game, *, generalize: bool = True, deadline: float | None = None,
                   progress: Callable[[dict[str, object]], None] | None = None) -> CegisResult:
    """CEGIS for a game whose goals are all `always eventually` goals on the robot (check
    `refusal` first). `deadline` is a `time.monotonic()` instant."""
    assert refusal(game) is None, refusal(game)
    ran: list[Cegis] = []

    def search() -> CegisResult:
        modes = Modes(game, generalize, deadline, progress, ran)
        modes.solve()
        outside = modes.runs[modes.owner].outside_start
        if outside is not None:
            raise GiveUp("no winning policy relative to the rankings: the initial state "
                         f"{game.state_mapping(outside[:-1])} is not in the shared invariant")
        return CegisResult("realizable", "a policy per goal mode wins from every initial state",
                           modes.policy(), sum(e.iterations for e in ran),
                           sum(e.candidates for e in ran), sum(e.counterexamples for e in ran),
                           modes.stats())

    return answer(search, ran)


__all__ = ["MAX_SEARCHES_PER_MODE", "STEPPED", "Modes", "mode_game", "refusal", "synthesize_gr1"]
