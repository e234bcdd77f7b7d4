"""What every phase of the CEGIS search reads and updates (the search's shared state).

`CegisBase` holds the game, the ranking's cases, inv's removed sets, the known wrong moves,
each case's tests and counterexample points, and the counters the stats report. The phases
build on it in layers, each module importing only the ones below: `encoding` (Formula 1 in
Z3), `generalization` (from a counterexample to a set of states), `enumeration` (candidate
trees), `trees` (the final policy), and `loop` (the waves of cases, `synthesize`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import z3

from tmpdsl import model
from tmpdsl.game.game import Game, State
from tmpdsl.game.support import Supports
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.synth.cegis.rank import Part, Ranking
from tmpdsl.synth.cegis.sets import Cube
from tmpdsl.synth.cegis.terms import Encoder, StateVars, member_components

SOLVER_LOGIC = "QF_FD"  # finite domains: Z3 bit-blasts to its SAT core (bounded Ints only)

Tree = tuple[Any, ...]  # ("leaf", move) | ("br", test index, yes, no)


@dataclass(frozen=True)
class ModeScope:
    """One goal mode of a recurrence game (`gr1`): the search runs on `ranking` (given, not
    computed), over the robot parts reachable by level-decreasing moves from every part in
    `starts` (not only the initial one), with the goal states of `goal_removed` (per goal
    part: products of member sets) outside inv from the start; the initial states are no
    reason to give up: the mode that owns them (`owns_start`) records one outside inv, or
    None, in `outside_start` for the driver."""

    ranking: Ranking
    starts: tuple[Part, ...]
    goal_removed: tuple[tuple[Part, tuple[Cube, ...]], ...]
    owns_start: bool


class GiveUp(Exception):
    """No policy relative to the ranking, a bound reached, or Z3 undecided: `reason`."""


class Recheck(Exception):
    """The finite-domain solver could not decide a query: run again with the general one."""


class CegisBase:
    # Set by `loop.Cegis.setup` from the ranking.
    rank: Ranking
    start: Part
    parts: list[Part]
    cases: list[Part]
    dead: list[Part]
    options: dict[Part, list[int]]
    successor: dict[tuple[Part, int], Part]
    factored: bool
    # Set by `encoding.Encoding.encode`: the solver and the literals of Formula 1.
    solver: z3.Solver
    enc: Encoder
    S: StateVars
    T: StateVars
    places: list[int]
    moves: list[int]
    mv: dict[int, z3.BoolRef]
    safe_S: z3.BoolRef
    goal_S: z3.BoolRef
    safe_T: z3.BoolRef
    goal_T: z3.BoolRef
    en: dict[int, z3.BoolRef]
    main: z3.BoolRef
    dis: z3.BoolRef
    out_T: z3.BoolRef
    rem_T: dict[Part, z3.BoolRef]
    case_lit: dict[Part, z3.BoolRef]
    # Set by `loop.Cegis.run`: inv, wrong moves and candidates per case.
    removed: dict[Part, list[Cube]]
    wrong: dict[Part, list[tuple[Cube, int]]]
    trees: dict[Part, Tree]
    tests: dict[Part, list[tuple[int, np.ndarray]]]
    pol_lit: dict[Part, z3.BoolRef]
    case_state: dict[Part, tuple[list[State], dict[State, set[int]], dict[State, bool]]]
    # The current case's counterexample bookkeeping (`use`).
    points: list[State]
    wrong_at: dict[State, set[int]]
    is_removed: dict[State, bool]

    def __init__(self, game: Game, generalize: bool, deadline: float | None,
                 progress: Callable[[dict[str, object]], None] | None,
                 scope: ModeScope | None = None):
        self.game = game
        self.scope = scope
        self.outside_start: State | None = None  # a goal mode's initial state outside inv
        self.generalize = generalize
        self.deadline = deadline
        self.progress = progress
        self.vz = Vectorizer(game)
        self.sup = Supports(game)
        self.members = game.members
        self.mcomps = [member_components(m) for m in game.members]
        self.agent_comps = frozenset(i for i, c in enumerate(game.components) if c.owner == "agent")
        self.iterations = 0
        self.candidates = 0
        self.counterexamples = 0
        self.z3_checks = 0
        self.times = {"rank": 0.0, "encode": 0.0, "generate": 0.0, "verify": 0.0, "generalize": 0.0,
                      "final_check": 0.0, "policy": 0.0}
        self.greedy_cases = 0
        self.missed = 0  # counterexamples outside the exact generalization (should stay 0)
        self.complete: dict[tuple[Part, int], bool] = {}
        self._safe_cache: dict[Part, list[np.ndarray] | None] = {}
        self.inner = 0  # counterexamples found by the generator's own consistency check
        self.induced_cases = 0  # candidates induced from the generalized sets
        self.logic = SOLVER_LOGIC
        self.waves = 0
        self.queries = 0
        self.test_index: dict[Part, dict[tuple[int, bytes], int]] = {}
        self._tab_cache: dict[tuple[object, ...], tuple[object, np.ndarray]] = {}

    # -- helpers on states

    def local(self, state: State, k: int) -> tuple[int, ...]:
        return tuple(state[c] for c in self.mcomps[k])

    def member_shape(self, k: int) -> tuple[int, ...]:
        return tuple(self.game.components[c].size for c in self.mcomps[k])

    def point_set(self, state: State, k: int) -> np.ndarray:
        arr = np.zeros(self.member_shape(k), dtype=bool)
        arr[self.local(state, k)] = True
        return arr

    def in_cube(self, cube: Cube, state: State) -> bool:
        if cube.point is not None:
            return state == cube.point
        if self.rank.part(state) != cube.part:
            return False
        return all(s is None or bool(s[self.local(state, k)]) for k, s in enumerate(cube.sets))

    def tab(self, e: model.Expr, base: State | list[int], comps: tuple[int, ...]) -> np.ndarray:
        """`tabulate`, cached on the components of `base` that e reads (read-only result)."""
        rest = tuple(sorted(self.sup(e) - set(comps)))
        key = (id(e), tuple(base[c] for c in rest), comps)
        hit = self._tab_cache.get(key)
        if hit is None or hit[0] is not e:
            arr = self.vz.tabulate(e, base, comps)
            arr.setflags(write=False)
            hit = self._tab_cache[key] = (e, arr)
        return hit[1]

    def members_of(self, e: model.Expr) -> list[int]:
        sup = self.sup(e)
        return [k for k, comps in enumerate(self.mcomps) if sup & set(comps)]

    def check_time(self) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise GiveUp("time limit reached")

    def part_state(self, part: Part) -> State:
        st = [0] * len(self.game.components)
        for c, v in zip(self.rank.comps, part):
            st[c] = v
        return tuple(st)

    def add_test(self, part: Part, k: int, arr: np.ndarray | None) -> int | None:
        """Record a member-set test for this case (once); its index."""
        if arr is None or arr.all() or not arr.any():
            return None
        index = self.test_index.setdefault(part, {})
        key = (k, arr.tobytes())
        hit = index.get(key)
        if hit is None:
            hit = index[key] = len(self.tests[part])
            self.tests[part].append((k, arr))
        return hit

    def wrong_moves(self, part: Part, s: State) -> set[int]:
        out = set()
        for cube, m in self.wrong[part]:
            if m not in out and self.in_cube(cube, s):
                out.add(m)
        return out

    def eval_tree(self, tree: Tree, part: Part, s: State) -> int:
        tests = self.tests[part]
        while tree[0] != "leaf":
            member, arr = tests[tree[1]]
            tree = tree[2] if arr[self.local(s, member)] else tree[3]
        move: int = tree[1]  # a leaf holds its move
        return move

    def preset_removals(self) -> list[tuple[Part, tuple[Cube, ...]]]:
        """The goal states outside inv from the start (a goal mode's scope), on parts of
        the search."""
        if self.scope is None:
            return []
        parts = set(self.parts)
        return [(p, cubes) for p, cubes in self.scope.goal_removed if p in parts]

    def use(self, part: Part) -> None:
        """Switch the per-case counterexample bookkeeping to `part`."""
        self.points, self.wrong_at, self.is_removed = self.case_state[part]

    def stats(self) -> dict[str, object]:
        return {
            "time": dict(self.times),
            "cases": len(getattr(self, "cases", [])),
            "removed_sets": sum(len(v) for v in getattr(self, "removed", {}).values()),
            "wrong_sets": sum(len(v) for v in getattr(self, "wrong", {}).values()),
            "z3_checks": self.z3_checks,
            "greedy_cases": self.greedy_cases,
            "missed_by_generalization": self.missed,
            "generator_counterexamples": self.inner,
            "induced_candidates": self.induced_cases,
            "waves": self.waves,
            "generalize": self.generalize,
            "factored": getattr(self, "factored", None),
            "tables": getattr(getattr(self, "enc", None), "table_count", 0),
        }


__all__ = ["SOLVER_LOGIC", "CegisBase", "GiveUp", "ModeScope", "Recheck", "Tree"]
