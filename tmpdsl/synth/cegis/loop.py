"""The CEGIS loop: cases settled in waves, one query per wave (Game -> CegisResult).

Cases are verified in waves (every case whose successors are settled), so every
successor's part of inv is final when a case is verified, and each case is settled once. A
final check runs Formula 1 for the whole policy and the final inv in one query and checks
that inv contains every initial state; only then is the answer "realizable".
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Literal

import z3

from tmpdsl.game.game import Game
from tmpdsl.synth import policy as pol
from tmpdsl.synth.cegis.base import GiveUp, ModeScope, Recheck
from tmpdsl.synth.cegis.enumeration import Enumeration
from tmpdsl.synth.cegis.rank import Part, distance_to_goal
from tmpdsl.synth.cegis.sets import conjuncts
from tmpdsl.synth.cegis.terms import Unsupported, as_bool
from tmpdsl.synth.cegis.trees import PolicyTrees


@dataclass
class CegisResult:
    status: Literal["realizable", "gave_up"]
    reason: str
    policy: pol.Policy | pol.MemoryPolicy | None  # MemoryPolicy: a recurrence game (`gr1`)
    iterations: int
    candidates: int
    counterexamples: int
    stats: dict[str, object] = field(default_factory=dict)


class Cegis(Enumeration, PolicyTrees):
    def setup(self) -> None:
        g = self.game
        stepped = [c.name for c in g.components if c.labels and isinstance(c.labels[0], float)]
        if stepped:  # real arithmetic on a grid: neither the ranking nor Z3's Ints take it
            raise Unsupported(f"{stepped[0]} is a real variable with a `step`")
        t = time.perf_counter()
        self.rank = distance_to_goal(g) if self.scope is None else self.scope.ranking
        self.times["rank"] += time.perf_counter() - t
        fixed = dict(g.init_robot)
        self.start: Part = tuple(fixed.get(c, 0) for c in self.rank.comps)
        if self.scope is not None:
            # A goal mode: inv covers every part a play may enter the mode in.
            parts = {p for start in self.scope.starts for p in self.rank.closure(start)}
            self.parts = sorted(parts, key=lambda p: (self.rank.level(p), p))
        elif self.rank.level(self.start) >= self.rank.top and self.start not in self.rank.goal_sure:
            raise GiveUp("the goal cannot be reached from the start even ignoring the agents "
                          "(infinite DistanceToGoal)")
        else:
            self.parts = self.rank.closure(self.start)
        self.cases = [p for p in self.parts if p not in self.rank.goal_sure and self.rank.decreasing(p)]
        self.dead = [p for p in self.parts if p not in self.rank.goal_sure and not self.rank.decreasing(p)]
        self.options = {p: [m for m, _ in self.rank.decreasing(p)] for p in self.cases}
        self.successor = {(p, m): p2 for p in self.cases for m, p2 in self.rank.decreasing(p)}
        self.factored = self._factored()
        t = time.perf_counter()
        self.encode()
        self.times["encode"] += time.perf_counter() - t

    def _factored(self) -> bool:
        """Agents move independently: each agent action reads and writes its own member
        (and the robot), each `assume always` conjunct reads at most one member."""
        robot = frozenset(i for i, c in enumerate(self.game.components) if c.owner != "agent")
        for mv in self.game.robot_moves:
            if any(comp not in robot for comp, _ in mv.effects):
                return False  # the robot writes an agent's variable
        for k, mem in enumerate(self.members):
            own = frozenset(self.mcomps[k]) | robot
            for act in mem.actions:
                if not self.sup(act.guard) <= own:
                    return False
                for comp, value in act.effects:
                    if comp not in mem.vars or not self.sup(value) <= own:
                        return False
        for c in conjuncts(self.game.env_invariant):
            if len(self.members_of(c)) > 1:
                return False
        return True

    def run(self) -> CegisResult:
        self.setup()
        self.removed = {}
        self.wrong = {}
        self.trees = {}
        self.tests = {}
        self.pol_lit = {}
        self.case_state = {}
        for part, cubes in self.preset_removals():
            self.removed[part] = list(cubes)
            self.finalize(part)
        case_set = set(self.cases)
        settled: set[Part] = set()
        pending = list(self.cases)
        while pending:
            self.check_time()
            # A wave: the cases whose successors are all settled (their inv is final).
            wave = [p for p in pending
                    if all(self.successor[(p, o)] in settled or self.successor[(p, o)] not in case_set
                           for o in self.options[p])]
            assert wave, "the level-decreasing moves form a cycle"
            self.solve_wave(wave)
            self.waves += 1
            settled.update(wave)
            pending = [p for p in pending if p not in settled]
            if self.progress is not None:
                self.progress({"case": len(settled), "cases": len(self.cases),
                               "waves": self.waves, "iterations": self.iterations})
        t = time.perf_counter()
        self.final_check()
        self.times["final_check"] += time.perf_counter() - t
        t = time.perf_counter()
        policy = self.build_policy()
        self.times["policy"] += time.perf_counter() - t
        return CegisResult("realizable", "a policy wins from every initial state", policy,
                           self.iterations, self.candidates, self.counterexamples, self.stats())

    def solve_wave(self, wave: list[Part]) -> None:
        """Settle cases whose successors are settled: one candidate per case, verified
        together (one query for the wave), refined case by case on counterexamples."""
        for part in wave:
            self.case_state[part] = ([], {}, {})
            self.wrong[part] = []
            self.tests[part] = []
        need = list(wave)
        while True:
            for part in need:
                self.use(part)
                t = time.perf_counter()
                tree = self.generate_consistent(part, self.options[part])
                self.times["generate"] += time.perf_counter() - t
                self.candidates += 1
                lit = z3.Bool(f"pol.{self.candidates}")
                self.solver.add(z3.Implies(lit, z3.Implies(
                    self.case_lit[part], as_bool(self.tree_formula(tree, self.tests[part])))))
                self.pol_lit[part] = lit
                self.trees[part] = tree
            self.iterations += 1
            self.queries += 1
            which = z3.Bool(f"wave.{self.queries}")
            self.solver.add(z3.Implies(which, z3.Or([self.case_lit[p] for p in wave])))
            m = self.check([self.main, which] + [self.pol_lit[p] for p in wave])
            if m is None:
                for part in wave:
                    self.finalize(part)
                return
            self.counterexamples += 1
            t = time.perf_counter()
            s = self.S.decode(m)
            part = self.rank.part(s)
            assert part in wave, "counterexample outside the wave"
            self.use(part)
            move = next(mi for mi, v in self.mv.items() if z3.is_true(m.eval(v, model_completion=True)))
            assert self.eval_tree(self.trees[part], part, s) == move, "policy encoding disagrees with the tree"
            if s in self.wrong_at:
                raise AssertionError("the verifier returned a known counterexample again")
            self.points.append(s)
            self.wrong_at[s] = self.wrong_moves(part, s)
            self.is_removed[s] = any(self.in_cube(c, s) for c in self.removed.get(part, []))
            self.learn(part, s, move, m)
            self.times["generalize"] += time.perf_counter() - t
            need = [part]


def run_engine(game: Game, generalize: bool, deadline: float | None,
               progress: Callable[[dict[str, object]], None] | None,
               ran: list[Cegis], scope: ModeScope | None = None) -> CegisResult:
    """One search, again with the general solver when the finite-domain one is undecided;
    each engine started is appended to `ran` (the last one holds the answer, or the
    counters when it raises GiveUp or Unsupported)."""
    with fresh_z3_context():
        ran.append(Cegis(game, generalize, deadline, progress, scope))
        try:
            return ran[-1].run()
        except Recheck as e:
            ran.append(Cegis(game, generalize, deadline, progress, scope))
            ran[-1].logic = ""
            result = ran[-1].run()
            result.stats["rechecked"] = str(e)
            return result


@contextmanager
def fresh_z3_context() -> Iterator[None]:
    """Z3's default context, for one search, a new one. Z3's answers depend on its terms'
    ids, which depend on every term the process made before: a search in a fresh context
    answers the same whatever ran before it in the process (several goal modes, the editor,
    tests), not only from one process to the next. Nothing of the search's Z3 state is
    used after it (its results are plain data)."""
    saved = z3.z3._main_ctx
    z3.z3._main_ctx = z3.Context()
    try:
        yield
    finally:
        z3.z3._main_ctx = saved


def synthesize(game: Game, *, generalize: bool = True, deadline: float | None = None,
               progress: Callable[[dict[str, object]], None] | None = None) -> CegisResult:
    """CEGIS for a liveness game. `deadline` is a `time.monotonic()` instant."""
    ran: list[Cegis] = []
    return answer(lambda: run_engine(game, generalize, deadline, progress, ran), ran)


def answer(search: Callable[[], CegisResult], ran: list[Cegis]) -> CegisResult:
    """The search's result, or "gave up" (GiveUp, Unsupported) with the counters of the
    engines it ran (`ran`); its total time in the stats."""
    start = time.perf_counter()
    try:
        result = search()
    except (GiveUp, Unsupported) as e:
        reason = str(e) if isinstance(e, GiveUp) else f"unsupported by the symbolic encoding: {e}"
        result = CegisResult("gave_up", reason, None, sum(e.iterations for e in ran),
                             sum(e.candidates for e in ran), sum(e.counterexamples for e in ran),
                             ran[-1].stats() if ran else {})
    result.stats["total"] = time.perf_counter() - start
    return result


__all__ = ["Cegis", "CegisResult", "answer", "run_engine", "synthesize"]
