"""The paper's synthesizer: candidate generation, Formula-1 verification, generalization
(Game -> CegisResult).

Wang et al., ICAPS 2016, "Policy Synthesis", as implemented here:

- **Ranking and round.** `round = {(s, s') : level(s) > level(s')}` with `level` the
  DistanceToGoal of `tmpdsl.synth.rank` over the robot part of a state. A non-goal state
  can only be kept by a move that lowers the level, so the policy is a multi-way `if` on the
  robot part (`Switch`) whose cases are the robot parts reachable from the start by
  level-decreasing moves; each case is a tree of the grammar
  `p(s) -> Γr(s)[i] | if test(s) then p(s) else p(s)` over tests on the agents.
- **inv** starts as Σ restricted to safe states whose robot part is one of those cases
  (other robot parts cannot occur while the level decreases); it loses the states (sets of
  states, when generalizing) from which every level-decreasing move is wrong.
- **Candidate generation** (per case; the sizes add up, so the smallest policy is the
  union of the smallest case trees): bottom-up enumeration by size with pruning by
  observational equivalence on the case's counterexample states (Udupa et al. 2013), a
  tree being consistent when at every counterexample it picks a move not known to be wrong
  there. Tests are the agent sets the counterexamples produced (`InCells` on a member's
  cells, `Eq` on its variables). A consistent candidate is also checked, without the
  solver, against the generalized sets; a few such rounds, then (or past an enumeration
  budget) a tree is induced from the sets (consistent, not necessarily smallest); the
  stats say how often.
- **Verification**: Formula 1 in Z3 (`tmpdsl.game.symbolic`), one persistent solver,
  `check(assumptions)` only: is there s in inv, not a goal, and an environment move such
  that p(s) is not enabled, or δ(s, ae, p(s)) leaves inv, or the level does not drop? Cases
  are verified in waves (every case whose successors are settled, one query per wave), so
  every successor's part of inv is final when a case is verified, and each case is settled
  once.
- **Generalization** of a counterexample (s, ae) for move m: the successor s' leaves inv
  because some agents stand in a failing relation to the robot's next pose (a requirement
  conjunct or an already removed set, read per member). Every state with the same robot part
  from which those agents can put themselves in the same relation in one round (the exact
  one-step preimage of that member set under the member's moves: relative pose, distance
  and orientation, to the robot's next place), whatever the other agents do, has m wrong as
  well. On a case's first counterexample this is done for every failure of every candidate
  move, and a state with no move left removes the case's whole losing set (a canonical
  union of products). The generalization is exact, so with or without it the verdicts
  agree; it needs the
  agents to move independently (assumptions and agent actions read one member each), else
  it falls back to the single state. `generalize=False` keeps single states throughout.
- A final check runs Formula 1 for the whole policy and the final inv in one query and
  checks that inv contains every initial state; only then is the answer "realizable".

The answer is never "unrealizable": "gave_up" means no policy relative to the ranking (an
initial state left inv), a size or time bound, or an unsupported construct (`reason`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import z3

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State
from tmpdsl.game.symbolic import (
    And,
    Encoder,
    Not,
    NpEval,
    Or,
    StateVars,
    Supports,
    Unsupported,
    member_components,
    tabulate,
)
from tmpdsl.synth import policy as pol
from tmpdsl.synth.rank import Part, Ranking, distance_to_goal

SOLVER_LOGIC = "QF_FD"  # finite domains: Z3 bit-blasts to its SAT core (bounded Ints only)
ENUM_BUDGET = 3_000  # trees built per enumeration before the greedy induction takes over
ENUM_MAX_SIZE = 15
ENUM_MAX_POINTS = 12  # beyond these, the greedy induction builds the tree directly
ENUM_MAX_TESTS = 32
LOSING_CAP = 4_000  # products in an exact losing set before falling back to one per state
CONSISTENCY_ROUNDS = 3  # solver-free counterexample rounds before inducing from the sets


@dataclass
class CegisResult:
    status: Literal["realizable", "gave_up"]
    reason: str
    policy: pol.Policy | None
    iterations: int
    candidates: int
    counterexamples: int
    stats: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Cube:
    """The states with robot part `part` whose member k's local state lies in `sets[k]`
    (None: anywhere)."""

    part: Part
    sets: tuple[np.ndarray | None, ...]
    point: State | None = None  # set when the cube is the single state `point`


class _GiveUp(Exception):
    pass


class _Recheck(Exception):
    """The finite-domain solver could not decide a query: run again with the general one."""


def _conjuncts(e: model.Expr) -> list[model.Expr]:
    if isinstance(e, model.BoolOp) and e.op == "and":
        return _conjuncts(e.left) + _conjuncts(e.right)
    return [e]


def _dilate(arr: np.ndarray, step: int, axes: tuple[int, ...]) -> np.ndarray:
    """Cells within `step` along each of `axes` of a True cell (Chebyshev dilation)."""
    out = arr.copy()
    for ax in axes:
        cur = out
        acc = cur.copy()
        n = cur.shape[ax]
        for d in range(1, step + 1):
            if d >= n:
                break
            lo = [slice(None)] * cur.ndim
            hi = [slice(None)] * cur.ndim
            lo[ax], hi[ax] = slice(0, n - d), slice(d, n)
            acc[tuple(lo)] |= cur[tuple(hi)]
            acc[tuple(hi)] |= cur[tuple(lo)]
        out = acc
    return out


def _intersect(a: list[np.ndarray | None], b: list[np.ndarray | None] | tuple[np.ndarray | None, ...]
               ) -> list[np.ndarray | None] | None:
    out: list[np.ndarray | None] = []
    for x, y in zip(a, b):
        if x is None:
            out.append(y)
        elif y is None:
            out.append(x)
        else:
            z = x & y
            if not z.any():
                return None
            out.append(z)
    return out


def _compact(pieces: list[list[np.ndarray | None]]) -> list[list[np.ndarray | None]]:
    """The same union of products with fewer products: merge products that agree on every
    member but one, drop duplicates and (for short lists) products inside another."""
    if not pieces:
        return pieces
    n = len(pieces[0])
    if n == 1:
        if any(p[0] is None for p in pieces):
            return [[None]]
        return [[np.logical_or.reduce([p[0] for p in pieces if p[0] is not None])]]
    if n == 2:
        return _canonical_pair(pieces)

    def key_without(p: list[np.ndarray | None], k: int) -> tuple[object, ...]:
        return tuple(("*",) if j == k else (None if a is None else a.tobytes()) for j, a in enumerate(p))

    uniq: dict[tuple[object, ...], list[np.ndarray | None]] = {}
    for p in pieces:
        uniq.setdefault(key_without(p, -1), p)
    pieces = list(uniq.values())
    changed = True
    while changed and len(pieces) > 1:
        changed = False
        for k in range(n):
            groups: dict[tuple[object, ...], list[list[np.ndarray | None]]] = {}
            for p in pieces:
                groups.setdefault(key_without(p, k), []).append(p)
            if len(groups) == len(pieces):
                continue
            merged_list = []
            for g in groups.values():
                if len(g) == 1:
                    merged_list.append(g[0])
                    continue
                merged = list(g[0])
                if any(p[k] is None for p in g):
                    merged[k] = None
                else:
                    union = np.logical_or.reduce([x for x in (p[k] for p in g) if x is not None])
                    merged[k] = None if union.all() else union
                merged_list.append(merged)
            pieces = merged_list
            changed = True
    if len(pieces) <= 48:
        pieces = [p for i, p in enumerate(pieces)
                  if not any(j != i and _subset(p, q) and (not _subset(q, p) or j < i)
                             for j, q in enumerate(pieces))]
    return pieces


def _canonical_pair(pieces: list[list[np.ndarray | None]]) -> list[list[np.ndarray | None]]:
    """A union of products over two members in canonical form: group the first (or the
    second, whichever gives fewer products) member's states by the set of the other
    member's states they pair with."""
    shapes: list[tuple[int, ...] | None] = []
    for k in range(2):
        shape = next((x.shape for x in (p[k] for p in pieces) if x is not None), None)
        shapes.append(shape)
    best: list[list[np.ndarray | None]] | None = None
    for k in (0, 1):
        o = 1 - k
        if shapes[k] is None or shapes[o] is None:
            # One member is unrestricted in every product: a single product suffices.
            other = [p[o] for p in pieces]
            if shapes[k] is None:
                if any(x is None for x in other):
                    out_o = None
                else:
                    out_o = np.logical_or.reduce(other)  # type: ignore[arg-type]
                res: list[np.ndarray | None] = [None, None]
                res[o] = out_o
                return [res]
            continue
        size_k, size_o = math.prod(shapes[k]), math.prod(shapes[o])  # type: ignore[arg-type]
        a = np.array([np.ones(size_k, dtype=np.bool_) if x is None else x.reshape(-1)
                      for x in (p[k] for p in pieces)])
        b = np.array([np.ones(size_o, dtype=np.bool_) if x is None else x.reshape(-1)
                      for x in (p[o] for p in pieces)])
        # Member-k states grouped by the products containing them, then by the member-o
        # states they pair with.
        signatures = np.ascontiguousarray(np.packbits(a, axis=0).T)
        width = signatures.shape[1]
        keys = signatures.view(np.dtype((np.void, width))).ravel()
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        by_slice: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        for g, state in enumerate(first.tolist()):
            inside = np.flatnonzero(a[:, state])
            if inside.size == 0:
                continue
            row = np.logical_or.reduce(b[inside], axis=0)
            key = row.tobytes()
            group = inverse == g
            if key in by_slice:
                by_slice[key][1][group] = True
            else:
                by_slice[key] = (row, group.copy())
        out: list[list[np.ndarray | None]] = []
        for row, flat in by_slice.values():
            mask = flat.reshape(shapes[k])
            res2: list[np.ndarray | None] = [None, None]
            res2[k] = None if mask.all() else mask
            res2[o] = None if row.all() else row.reshape(shapes[o])
            out.append(res2)
        if best is None or len(out) < len(best):
            best = out
    assert best is not None
    return best


def _subset(a: list[np.ndarray | None], b: list[np.ndarray | None]) -> bool:
    for x, y in zip(a, b):
        if y is None:
            continue
        if x is None:
            if not y.all():
                return False
        elif (x & ~y).any():
            return False
    return True


# ---------------------------------------------------------------- the synthesizer


class _Cegis:
    def __init__(self, game: Game, generalize: bool, deadline: float | None,
                 progress: Callable[[dict[str, object]], None] | None):
        self.game = game
        self.generalize = generalize
        self.deadline = deadline
        self.progress = progress
        self.ev = NpEval(game)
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
            arr = tabulate(self.ev, e, base, comps)
            arr.setflags(write=False)
            hit = self._tab_cache[key] = (e, arr)
        return hit[1]

    def members_of(self, e: model.Expr) -> list[int]:
        sup = self.sup(e)
        return [k for k, comps in enumerate(self.mcomps) if sup & set(comps)]

    def _check_time(self) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise _GiveUp("time limit reached")

    # -- set-up

    def setup(self) -> None:
        g = self.game
        t = time.perf_counter()
        self.rank: Ranking = distance_to_goal(g)
        self.times["rank"] += time.perf_counter() - t
        fixed = dict(g.init_robot)
        self.start: Part = tuple(fixed.get(c, 0) for c in self.rank.comps)
        if self.rank.level(self.start) >= self.rank.top and self.start not in self.rank.goal_sure:
            raise _GiveUp("the goal cannot be reached from the start even ignoring the agents "
                          "(infinite DistanceToGoal)")
        self.parts = self.rank.closure(self.start)
        self.cases = [p for p in self.parts if p not in self.rank.goal_sure and self.rank.decreasing(p)]
        self.dead = [p for p in self.parts if p not in self.rank.goal_sure and not self.rank.decreasing(p)]
        self.options = {p: [m for m, _ in self.rank.decreasing(p)] for p in self.cases}
        self.successor = {(p, m): p2 for p in self.cases for m, p2 in self.rank.decreasing(p)}
        self.factored = self._factored()
        t = time.perf_counter()
        self._encode()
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
        for c in _conjuncts(self.game.env_invariant):
            if len(self.members_of(c)) > 1:
                return False
        return True

    # -- the Z3 encoding

    def _encode(self) -> None:
        g = self.game
        z3.set_param("smt.random_seed", 0)
        z3.set_param("sat.random_seed", 0)
        s = self.solver = z3.SolverFor(self.logic) if self.logic else z3.Solver()
        enc = self.enc = Encoder(g, s)
        S = self.S = StateVars(g, "s")
        T = self.T = StateVars(g, "t")
        for c in S.domain() + T.domain():
            s.add(c)
        places = self.places = sorted({p[0] for p in self.parts})
        robot_rest = self.rank.comps[1:]

        def robot_eq(sv: StateVars, part: Part) -> object:
            return And([sv.at[part[0]]] + [sv.lit(c, v) for c, v in zip(robot_rest, part[1:])])

        self.robot_eq = robot_eq
        self.moves = sorted({m for ms in self.options.values() for m in ms})
        self.mv = {m: z3.Bool(f"mv.{m}") for m in self.moves}
        if self.moves:
            s.add(z3.PbEq([(v, 1) for v in self.mv.values()], 1))

        def define(name: str, formula: object) -> z3.BoolRef:
            lit = z3.Bool(name)
            s.add(lit == _z(formula))
            return lit

        self.safe_S = define("safe.s", enc.bool_expr(g.safety, S, None, places))
        self.goal_S = define("goal.s", enc.bool_expr(g.goal, S, None, places))
        self.safe_T = define("safe.t", enc.bool_expr(g.safety, T, None, places))
        self.goal_T = define("goal.t", enc.bool_expr(g.goal, T, None, places))
        envinv_T = enc.bool_expr(g.env_invariant, T, None, places)

        # Robot moves: enabled-ness and effects, split by place.
        en_terms: dict[int, list[object]] = {m: [] for m in self.moves}
        trans: list[object] = []
        pairs = sorted({(p[0], m) for p in self.cases for m in self.options[p]})
        robot_writes: dict[int, list[tuple[z3.BoolRef, z3.ExprRef]]] = {}
        outline = g.outline
        for q, m in pairs:
            mv = g.robot_moves[m]
            conds: list[object] = []
            post: list[object] = []
            if outline is not None:
                ol = outline.component
                allowed = [(oq, q2) for (oq, om), q2 in sorted(outline.delta.items()) if om == m]
                conds.append(S.in_values(ol, [oq for oq, _ in allowed]))
                post.append(And([z3.Implies(S.lit(ol, oq), T.lit(ol, q2)) for oq, q2 in allowed]))
            conds.append(enc.bool_expr(mv.guard, S, q, places))
            target = q if mv.target_place is None else mv.target_place
            written = {g.at}
            for comp, value in mv.effects:
                if comp == g.at:
                    continue
                written.add(comp)
                v = enc.num_expr(value, S, q, places)
                kind = S.kind[comp]
                if g.components[comp].owner == "agent":
                    # Written by the robot, unless the agent's own action overrides it
                    # (effects apply robot first, agents second): see the environment.
                    if isinstance(v, str):
                        labels = g.components[comp].labels
                        v = labels.index(v) if v in labels else None
                    if isinstance(v, float):
                        v = int(v) if v.is_integer() else None
                    if v is None:
                        conds.append(False)
                        continue
                    zv = enc._z3(v)
                    if kind != "bool":
                        lo, hi = T.value_bounds(comp)
                        conds.append(z3.And(zv >= lo, zv <= hi))
                    robot_writes.setdefault(comp, []).append((z3.And(S.at[q], self.mv[m]), zv))
                    continue
                if kind == "bool":
                    if isinstance(v, bool):
                        post.append(T.lit(comp, 1 if v else 0))
                    else:
                        post.append(T.var[comp] == v)
                else:
                    if isinstance(v, str):
                        labels = g.components[comp].labels
                        if v not in labels:
                            conds.append(False)
                            continue
                        v = labels.index(v)
                    if isinstance(v, float):
                        if not v.is_integer():
                            conds.append(False)
                            continue
                        v = int(v)
                    zv = enc._z3(v)
                    lo, hi = T.value_bounds(comp)
                    conds.append(z3.And(zv >= lo, zv <= hi))
                    post.append(T.var[comp] == zv)
            if outline is not None:
                written.add(outline.component)
            for comp in robot_rest:
                if comp not in written:
                    post.append(T.var[comp] == S.var[comp])
            post.append(T.at[target])
            en = And(conds)
            en_terms[m].append(And([S.at[q], en]))
            trans.append(z3.Implies(z3.And(S.at[q], self.mv[m]), _z(And(post))))
        self.en = {m: define(f"en.{m}", Or(en_terms[m])) for m in self.moves}

        # Environment moves.
        env: list[object] = []
        writers: dict[int, list[tuple[z3.BoolRef, object]]] = {}
        for k, mem in enumerate(self.members):
            if mem.col is not None and mem.row is not None:
                for c in (mem.col, mem.row):
                    size = g.components[c].size
                    for v in range(size):
                        near = range(max(0, v - mem.step), min(size - 1, v + mem.step) + 1)
                        env.append(z3.Implies(S.lit(c, v), _z(T.in_values(c, near))))
            if mem.actions:
                act = z3.Int(f"act.{mem.name}")
                s.add(act >= -1)
                s.add(act <= len(mem.actions) - 1)
                valids = []
                for a, action in enumerate(mem.actions):
                    ok: list[object] = [enc.bool_expr(action.guard, S, None, places)]
                    chosen = act == a
                    for comp, value in action.effects:
                        v = enc.num_expr(value, S, None, places, default=S.var[comp])
                        if S.kind[comp] == "bool":
                            val = _z(v) if not isinstance(v, bool) else z3.BoolVal(v)
                        else:
                            if isinstance(v, str):
                                labels = g.components[comp].labels
                                v = labels.index(v) if v in labels else -10**9
                            val = enc._z3(v)
                            lo, hi = S.value_bounds(comp)
                            ok.append(z3.And(val >= lo, val <= hi))
                        writers.setdefault(comp, []).append((chosen, val))
                    valid = define(f"valid.{mem.name}.{a}", And(ok))
                    valids.append(valid)
                    env.append(z3.Implies(chosen, valid))
                env.append(z3.Implies(act == -1, z3.And([z3.Not(v) for v in valids])))
        for k, mem in enumerate(self.members):
            for comp in mem.vars:
                if not writers.get(comp) and not robot_writes.get(comp):
                    env.append(T.same(S, comp))
                    continue
                nxt_val: z3.ExprRef = S.var[comp]
                for chosen, v in robot_writes.get(comp, []):
                    nxt_val = z3.If(chosen, v, nxt_val)
                for chosen, v in writers.get(comp, []):
                    nxt_val = z3.If(chosen, v, nxt_val)
                env.append(T.var[comp] == nxt_val)
        env.append(envinv_T)

        # Levels of the robot parts (round).
        top = self.rank.top
        by_place: dict[int, list[Part]] = {}
        for p in self.parts:
            by_place.setdefault(p[0], []).append(p)

        def level_term(sv: StateVars) -> z3.ArithRef:
            out: z3.ArithRef = z3.IntVal(top)
            for q in reversed(places):
                inner: z3.ArithRef = z3.IntVal(top)
                for p in by_place[q]:
                    cond = And([sv.lit(c, v) for c, v in zip(robot_rest, p[1:])])
                    lv = z3.IntVal(self.rank.level(p))
                    inner = lv if cond is True else z3.If(_z(cond), lv, inner)
                out = z3.If(sv.at[q], inner, out)
            return out

        lvl_S, lvl_T = z3.Int("lvl.s"), z3.Int("lvl.t")
        s.add(lvl_S == level_term(S), lvl_T == level_term(T))
        for lv in (lvl_S, lvl_T):
            s.add(lv >= 0, lv <= top)

        # Formula 1, negated, under the literal `main`.
        self.main = z3.Bool("main")
        self.dis = z3.Bool("dis")
        self.out_T = z3.Bool("out.t")
        stepped = [z3.Implies(mv, self.en[m]) for m, mv in self.mv.items()] + [_z(x) for x in trans + env]
        s.add(z3.Implies(z3.Not(self.dis), z3.And(stepped) if stepped else z3.BoolVal(True)))
        disabled = Or([z3.And(mv, z3.Not(self.en[m])) for m, mv in self.mv.items()])
        violation = z3.Or(z3.And(self.dis, _z(disabled)),
                          z3.And(z3.Not(self.dis), z3.Or(self.out_T, lvl_T >= lvl_S)))
        s.add(z3.Implies(self.main, z3.And(self.safe_S, z3.Not(self.goal_S), violation)))
        dead_terms = [z3.And(_z(robot_eq(T, p)), z3.Not(self.goal_T)) for p in self.dead]
        # A part's removed states are defined on the successor copy once the part is settled
        # (`finalize`); successors always belong to settled parts.
        self.rem_T = {p: z3.Bool(f"rem.t.{i}") for i, p in enumerate(self.cases)}
        rem_terms = [z3.And(_z(robot_eq(T, p)), lit) for p, lit in self.rem_T.items()]
        s.add(z3.Implies(self.out_T, z3.Or([z3.Not(self.safe_T)] + dead_terms + rem_terms)))
        self.case_lit = {p: self._define_lit(f"case.{i}", robot_eq(S, p)) for i, p in enumerate(self.cases)}

    def _define_lit(self, name: str, formula: object) -> z3.BoolRef:
        lit = z3.Bool(name)
        self.solver.add(lit == _z(formula))
        return lit

    def cube_formula(self, sv: StateVars, cube: Cube) -> object:
        terms: list[object] = [self.robot_eq(sv, cube.part)]
        for k, arr in enumerate(cube.sets):
            if arr is not None:
                terms.append(self.enc.member_set(sv, k, arr))
        return And(terms)

    def add_removal(self, cube: Cube) -> None:
        self.removed.setdefault(cube.part, []).append(cube)
        self.solver.add(z3.Implies(self.main, _z(Not(self.cube_formula(self.S, cube)))))

    def finalize(self, part: Part) -> None:
        """The part's inv is final: define its removed states on the successor copy."""
        cubes = [_z(self.cube_formula(self.T, c)) for c in self.removed.get(part, [])]
        self.solver.add(z3.Implies(self.rem_T[part], z3.Or(cubes) if cubes else z3.BoolVal(False)))

    def check(self, assumptions: list[object]) -> z3.ModelRef | None:
        self._check_time()
        t = time.perf_counter()
        self.z3_checks += 1
        res = self.solver.check(*[_z(a) for a in assumptions])
        self.times["verify"] += time.perf_counter() - t
        if res == z3.sat:
            return self.solver.model()
        if res == z3.unknown:
            if self.logic:
                raise _Recheck(f"the {self.logic} solver answered unknown")
            raise _GiveUp(f"Z3 answered unknown ({self.solver.reason_unknown()})")
        return None

    # -- policy trees in Z3

    def tree_formula(self, tree: tuple, tests: list[tuple[int, np.ndarray]]) -> object:
        if tree[0] == "leaf":
            return self.mv[tree[1]]
        _, j, yes, no = tree
        member, arr = tests[j]
        cond = self.enc.member_set(self.S, member, arr)
        a, b = self.tree_formula(yes, tests), self.tree_formula(no, tests)
        if isinstance(cond, bool):
            return a if cond else b
        return z3.If(cond, _z(a), _z(b))

    # -- the loop

    def run(self) -> CegisResult:
        self.setup()
        self.removed: dict[Part, list[Cube]] = {}
        self.wrong: dict[Part, list[tuple[Cube, int]]] = {}
        self.trees: dict[Part, tuple] = {}
        self.tests: dict[Part, list[tuple[int, np.ndarray]]] = {}
        self.pol_lit: dict[Part, z3.BoolRef] = {}
        self.case_state: dict[Part, tuple[list[State], dict[State, set[int]], dict[State, bool]]] = {}
        case_set = set(self.cases)
        settled: set[Part] = set()
        pending = list(self.cases)
        while pending:
            self._check_time()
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

    def use(self, part: Part) -> None:
        """Switch the per-case counterexample bookkeeping to `part`."""
        self.points, self.wrong_at, self.is_removed = self.case_state[part]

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
                    self.case_lit[part], _z(self.tree_formula(tree, self.tests[part])))))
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
            assert self._eval_tree(self.trees[part], part, s) == move, "policy encoding disagrees with the tree"
            if s in self.wrong_at:
                raise AssertionError("the verifier returned a known counterexample again")
            self.points.append(s)
            self.wrong_at[s] = self.wrong_moves(part, s)
            self.is_removed[s] = any(self.in_cube(c, s) for c in self.removed.get(part, []))
            self.learn(part, s, move, m)
            self.times["generalize"] += time.perf_counter() - t
            need = [part]

    def generate_consistent(self, part: Part, options: list[int]) -> tuple:
        """Enumerate a candidate on the counterexample states; while it picks a move on a
        known wrong set (outside the removed states), add such a state and enumerate again.
        After a few rounds, induce a tree from the generalized sets themselves."""
        for _ in range(CONSISTENCY_ROUNDS):
            self._check_time()
            active = [p for p in self.points if not self.is_removed[p]]
            tree = self.generate(part, active, self.wrong_at, options)
            if not self.generalize:
                return tree
            v = self.find_violation(tree, part)
            if v is None:
                return tree
            assert v not in self.wrong_at
            self.inner += 1
            self.points.append(v)
            self.wrong_at[v] = self.wrong_moves(part, v)
            self.is_removed[v] = False
            self.remove_if_losing(part, v)
        induced = self.induce(part, options)
        if induced is not None:
            self.induced_cases += 1
            return induced
        return tree

    def induce(self, part: Part, options: list[int]) -> tuple | None:
        """A tree that avoids every known wrong set: split the agents' space on the member
        sets of the wrong sets until one move is known right on each piece."""
        safe = self.safe_product(part)
        if safe is None:
            return None
        n = len(self.members)
        removed = [list(c.sets) for c in self.removed.get(part, [])]
        pieces = {o: [list(c.sets) for c, m in self.wrong[part] if m == o] for o in options}

        def test_index(k: int, arr: np.ndarray) -> int:
            j = self.add_test(part, k, arr)
            assert j is not None
            return j

        def build(region: list[np.ndarray | None], opts: list[int], depth: int) -> tuple:
            if depth > 200 or any(_subset(region, r) for r in removed) or not opts:
                return ("leaf", (opts or options)[0])
            best = None
            for o in opts:
                over = [p for p in pieces[o] if _intersect(region, p) is not None]
                if not over:
                    return ("leaf", o)
                if best is None or len(over) < len(best[1]):
                    best = (o, over)
            assert best is not None
            o, over = best
            for piece in over:
                if _subset(region, piece):
                    return build(region, [x for x in opts if x != o], depth + 1)
            piece = over[0]
            for k in range(n):
                pk = piece[k]
                if pk is None:
                    continue
                rk = region[k] if region[k] is not None else np.ones(pk.shape, dtype=bool)
                if (rk & ~pk).any():
                    yes = list(region)
                    no = list(region)
                    yes[k], no[k] = rk & pk, rk & ~pk
                    j = test_index(k, pk)
                    return ("br", j, build(yes, opts, depth + 1), build(no, opts, depth + 1))
            raise AssertionError("a region not inside a piece it overlaps")

        return build(list(safe), list(options), 0)

    def _eval_tree(self, tree: tuple, part: Part, s: State) -> int:
        tests = self.tests[part]
        while tree[0] != "leaf":
            member, arr = tests[tree[1]]
            tree = tree[2] if arr[self.local(s, member)] else tree[3]
        return tree[1]

    # -- counterexamples and generalization

    def wrong_moves(self, part: Part, s: State) -> set[int]:
        out = set()
        for cube, m in self.wrong[part]:
            if m not in out and self.in_cube(cube, s):
                out.add(m)
        return out

    def learn(self, part: Part, s: State, move: int, m: z3.ModelRef) -> None:
        """Record that `move` is wrong at s (from the verifier's model), find out which other
        candidate moves are wrong there too, and shrink inv if all are."""
        known = self.wrong_at[s]
        if self.generalize and self.factored:
            for o in self.options[part]:
                self.complete_wrong(part, o)
            if move not in known:
                self.missed += 1
        if move not in known:
            self.add_wrong(part, s, move, m)
        for other in self.options[part]:
            if other not in known and not self.complete.get((part, other), False):
                self.add_wrong(part, s, other, None)
        self.remove_if_losing(part, s)

    def remove_if_losing(self, part: Part, s: State) -> None:
        if all(o in self.wrong_at[s] for o in self.options[part]):
            for cube in self.losing_pieces(part, s):
                self.add_removal(cube)
                for p in self.points:
                    if not self.is_removed[p] and self.in_cube(cube, p):
                        self.is_removed[p] = True

    # -- exact generalization (agents moving independently)

    def safe_product(self, part: Part) -> list[np.ndarray] | None:
        """The safe states of `part` as a product of member sets, or None when a
        requirement conjunct reads several members."""
        hit = self._safe_cache.get(part)
        if hit is not None or part in self._safe_cache:
            return hit
        base = self.part_state(part)
        sets = [np.ones(self.member_shape(k), dtype=bool) for k in range(len(self.members))]
        out: list[np.ndarray] | None = sets
        for c in _conjuncts(self.game.safety):
            inv = self.members_of(c)
            if not inv:
                if not sem.holds(self.game, c, base):
                    sets = [np.zeros(self.member_shape(k), dtype=bool) for k in range(len(self.members))]
                    out = sets
                    break
            elif len(inv) == 1:
                sets[inv[0]] &= self.tab(c, base, self.mcomps[inv[0]])
            else:
                out = None
                break
        self._safe_cache[part] = out
        return out

    def bad_pieces(self, tpart: Part) -> list[list[np.ndarray | None]] | None:
        """¬inv at robot part tpart as a union of products of member sets (None if it is not
        one)."""
        base = self.part_state(tpart)
        pieces: list[list[np.ndarray | None]] = []
        conj = _conjuncts(self.game.safety)
        if tpart in self.dead:
            conj = conj + _conjuncts(self.game.goal)
        for c in conj:
            inv = self.members_of(c)
            if not inv:
                if not sem.holds(self.game, c, base):
                    return [[None] * len(self.members)]
            elif len(inv) == 1:
                arr = ~self.tab(c, base, self.mcomps[inv[0]])
                if arr.any():
                    sets: list[np.ndarray | None] = [None] * len(self.members)
                    sets[inv[0]] = arr
                    pieces.append(sets)
            else:
                return None
        pieces += [list(c.sets) for c in self.removed.get(tpart, [])]
        return pieces

    def complete_wrong(self, part: Part, move: int) -> None:
        """Every state of `part` where `move` is wrong, as a union of products: the
        one-round preimage of ¬inv at the move's successor part, plus where it is disabled."""
        key = (part, move)
        if key in self.complete:
            return
        t = time.perf_counter()
        exact = True
        tpart = self.successor[key]
        pieces = self.bad_pieces(tpart)
        cubes: list[Cube] = []
        if pieces is None:
            exact = False
        else:
            tbase = self.part_state(tpart)
            base = self.part_state(part)
            valid = [self.valid_set(k, tbase) for k in range(len(self.members))]
            for piece in pieces:
                sets: list[np.ndarray | None] = []
                for k in range(len(self.members)):
                    tk, vk = piece[k], valid[k]
                    if tk is None and vk is None:
                        sets.append(None)
                        continue
                    goal = np.ones(self.member_shape(k), dtype=bool) if tk is None else tk.copy()
                    if vk is not None:
                        goal &= vk
                    pre = self.preimage(k, goal, base)
                    sets.append(None if pre.all() else pre)
                if all(x is None or x.any() for x in sets):
                    cubes.append(Cube(part, tuple(sets)))
        base = self.part_state(part)
        for c in _conjuncts(self.game.robot_moves[move].guard):
            inv = self.members_of(c)
            if len(inv) == 1:
                arr = ~self.tab(c, base, self.mcomps[inv[0]])
                if arr.any():
                    sets = [None] * len(self.members)
                    sets[inv[0]] = arr
                    cubes.append(Cube(part, tuple(sets)))
            elif len(inv) > 1:
                exact = False
        for sets in _compact([list(c.sets) for c in cubes]):
            self.add_piece(part, Cube(part, tuple(sets)), move)
        self.complete[key] = exact
        self.times["generalize"] += 0.0 * (time.perf_counter() - t)

    @staticmethod
    def _key(sets: tuple[np.ndarray | None, ...] | list[np.ndarray | None]) -> tuple[object, ...]:
        return tuple(None if a is None else a.tobytes() for a in sets)

    def add_piece(self, part: Part, cube: Cube, move: int) -> None:
        self.wrong[part].append((cube, move))
        for p in self.points:
            if move not in self.wrong_at[p] and self.in_cube(cube, p):
                self.wrong_at[p].add(move)
        for k, arr in enumerate(cube.sets):
            self.add_test(part, k, arr)

    def losing_pieces(self, part: Part, s: State) -> list[Cube]:
        """States of `part` (as products) where every candidate move is wrong: all of them
        when every move's wrong set is complete, else one product around s."""
        options = self.options[part]
        if not self.generalize or not all(self.complete.get((part, o), False) for o in options):
            return [self.removal_cube(part, s)]
        n = len(self.members)
        safe = self.safe_product(part)
        acc: list[list[np.ndarray | None]] = [list(safe) if safe is not None else [None] * n]
        for o in options:
            pieces = [c.sets for c, m in self.wrong[part] if m == o]
            new: list[list[np.ndarray | None]] = []
            seen: set[tuple[object, ...]] = set()
            for a in acc:
                for b in pieces:
                    c = _intersect(a, b)
                    if c is None:
                        continue
                    key = self._key(c)
                    if key not in seen:
                        seen.add(key)
                        new.append(c)
            new = _compact(new)
            if len(new) > LOSING_CAP:
                return [self.removal_cube(part, s)]
            acc = new
        cubes = [Cube(part, tuple(c)) for c in acc]
        assert any(self.in_cube(c, s) for c in cubes), "the losing state is in no losing product"
        return cubes

    def find_violation(self, tree: tuple, part: Part) -> State | None:
        """A state of inv where the tree picks a move known to be wrong there (no solver
        needed: the wrong sets are products, the tree's tests are member sets)."""
        safe = self.safe_product(part)
        if safe is None:
            return None
        tests = self.tests[part]
        removed = self.removed.get(part, [])
        n = len(self.members)
        for cube, move in self.wrong[part]:
            start = _intersect(list(safe), list(cube.sets))
            if start is None:
                continue
            stack = [(tree, start)]
            while stack:
                node, sets = stack.pop()
                if node[0] == "leaf":
                    if node[1] != move:
                        continue
                    full = [np.ones(self.member_shape(k), dtype=bool) if sets[k] is None else sets[k]
                            for k in range(n)]
                    hit = self.sample(part, full, removed)  # type: ignore[arg-type]
                    if hit is not None:
                        return hit
                    continue
                k, arr = tests[node[1]]
                cur = np.ones(self.member_shape(k), dtype=bool) if sets[k] is None else sets[k]
                yes, no = cur & arr, cur & ~arr
                if yes.any():
                    stack.append((node[2], sets[:k] + [yes] + sets[k + 1:]))
                if no.any():
                    stack.append((node[3], sets[:k] + [no] + sets[k + 1:]))
        return None

    def sample(self, part: Part, sets: list[np.ndarray], cubes: list[Cube]) -> State | None:
        """A state of the product `sets` (robot part `part`) in none of `cubes`."""
        n = len(self.members)

        def rec(k: int, alive: tuple[int, ...], chosen: list[int]) -> list[int] | None:
            if k == n:
                return chosen if not alive else None
            allowed = sets[k].reshape(-1)
            idx = np.flatnonzero(allowed)
            if idx.size == 0:
                return None
            if not alive:
                return rec(k + 1, (), chosen + [int(idx[0])])
            rows = []
            for ci in alive:
                arr = cubes[ci].sets[k]
                rows.append(np.ones(idx.size, dtype=bool) if arr is None else arr.reshape(-1)[idx])
            mat = np.array(rows)
            keys, first = np.unique(mat, axis=1, return_index=True)
            order = np.argsort(keys.sum(axis=0), kind="stable")
            for col in order:
                still = tuple(ci for ci, b in zip(alive, keys[:, col]) if b)
                got = rec(k + 1, still, chosen + [int(idx[first[col]])])
                if got is not None:
                    return got
            return None

        got = rec(0, tuple(range(len(cubes))), [])
        if got is None:
            return None
        state = list(self.part_state(part))
        for k, flat in enumerate(got):
            local = np.unravel_index(flat, self.member_shape(k))
            for c, v in zip(self.mcomps[k], local):
                state[c] = int(v)
        return tuple(state)

    def add_wrong(self, part: Part, s: State, move: int, m: z3.ModelRef | None) -> None:
        """Add a wrong-set for `move` containing s if move is wrong at s (checking with Z3 when
        no model is given)."""
        if sem.robot_step(self.game, s, move) is None:
            cube = self.disabled_cube(part, s, move)
        else:
            if m is None:
                m = self.check([self.main, self.mv[move]]
                               + self.S.equals(s, range(len(s))))
                if m is None:
                    return
            t_state = self.T.decode(m)
            cube = self.witness_cube(part, s, move, t_state)
        assert self.in_cube(cube, s)
        self.wrong[part].append((cube, move))
        for p in self.points:
            if move not in self.wrong_at[p] and self.in_cube(cube, p):
                self.wrong_at[p].add(move)
        for k, arr in enumerate(cube.sets):
            self.add_test(part, k, arr)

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

    def point_cube(self, part: Part, s: State) -> Cube:
        return Cube(part, tuple(self.point_set(s, k) for k in range(len(self.members))), s)

    def _reason_sets(self, e: model.Expr, state: State) -> list[np.ndarray | None] | None:
        """Member sets, each containing state's member, on which the false formula e stays
        false with the robot part of `state` (None for members it does not read)."""
        sets: list[np.ndarray | None] = [None] * len(self.members)
        involved = self.members_of(e)
        if len(involved) == 1:
            k = involved[0]
            sets[k] = ~self.tab(e, state, self.mcomps[k])
        else:
            for k in involved:
                sets[k] = self.point_set(state, k)
        return sets

    def disabled_cube(self, part: Part, s: State, move: int) -> Cube:
        if not self.generalize:
            return self.point_cube(part, s)
        sets = self._reason_sets(self.game.robot_moves[move].guard, s)
        assert sets is not None
        return Cube(part, tuple(sets))

    def witness_cube(self, part: Part, s: State, move: int, t: State) -> Cube:
        """The states of `part` from which the environment can again make `move` fail."""
        if not self.generalize or not self.factored:
            return self.point_cube(part, s)
        g = self.game
        tpart = self.rank.part(t)
        if self.rank.level(tpart) >= self.rank.level(part):
            return Cube(part, tuple(None for _ in self.members))
        target: list[np.ndarray | None] | None = None
        if not sem.is_safe(g, t):
            for c in _conjuncts(g.safety):
                if not sem.holds(g, c, t):
                    target = self._reason_sets(c, t)
                    break
        elif tpart in self.dead and not sem.is_goal(g, t):
            target = self._reason_sets(g.goal, t)
        else:
            for cube in self.removed.get(tpart, []):
                if self.in_cube(cube, t):
                    target = list(cube.sets)
                    break
        if target is None:
            raise AssertionError(f"the verifier's successor {t} is inside inv")
        sets: list[np.ndarray | None] = []
        for k in range(len(self.members)):
            valid = self.valid_set(k, t)
            tk = target[k]
            if tk is None and valid is None:
                sets.append(None)
                continue
            goal = np.ones(self.member_shape(k), dtype=bool) if tk is None else tk.copy()
            if valid is not None:
                goal &= valid
            pre = self.preimage(k, goal, s)
            sets.append(None if pre.all() else pre)
        return Cube(part, tuple(sets))

    def valid_set(self, k: int, t: State) -> np.ndarray | None:
        """Member k's local states allowed by the `assume always` conjuncts it reads."""
        out = None
        for c in _conjuncts(self.game.env_invariant):
            if self.members_of(c) == [k]:
                arr = self.tab(c, t, self.mcomps[k])
                out = arr if out is None else out & arr
        return out

    def preimage(self, k: int, goal: np.ndarray, s: State) -> np.ndarray:
        """Member k's local states from which one of its moves lands in `goal` (the robot
        part as in s; member k moves independently)."""
        mem = self.members[k]
        comps = self.mcomps[k]
        nv = len(mem.vars)
        cell_axes = (nv, nv + 1) if mem.col is not None else ()
        dil = _dilate(goal, mem.step, cell_axes) if cell_axes else goal
        if not mem.actions:
            return dil
        shape = self.member_shape(k)
        grids = list(np.indices(shape))
        vals: list[object] = list(s)
        for c, gr in zip(comps, grids):
            vals[c] = gr
        out = np.zeros(shape, dtype=bool)
        none_ok = np.ones(shape, dtype=bool)
        for action in mem.actions:
            en = np.broadcast_to(np.asarray(self.ev.eval(action.guard, vals), dtype=bool), shape).copy()
            new = [gr for gr in grids]
            for comp, value in action.effects:
                idx, ok = self.ev.value_index(comp, self.ev.eval(value, vals))
                en &= np.broadcast_to(ok, shape)
                new[comps.index(comp)] = np.broadcast_to(idx, shape)
            none_ok &= ~en
            out |= en & dil[tuple(new)]
        out |= none_ok & dil
        return out

    def removal_cube(self, part: Part, s: State) -> Cube:
        """A set of states around s from which every candidate move is wrong."""
        if not self.generalize:
            return self.point_cube(part, s)
        sets: list[np.ndarray | None] = [None] * len(self.members)
        for o in self.options[part]:
            cube = next(c for c, m in self.wrong[part] if m == o and self.in_cube(c, s))
            for k, arr in enumerate(cube.sets):
                if arr is not None:
                    sets[k] = arr.copy() if sets[k] is None else sets[k] & arr  # type: ignore[operator]
        cube = Cube(part, tuple(sets))
        assert self.in_cube(cube, s)
        return cube

    # -- candidate generation

    def generate(self, part: Part, points: list[State], wrong_at: dict[State, set[int]],
                 options: list[int]) -> tuple:
        """The smallest tree (by bottom-up enumeration with observational equivalence)
        that avoids the known-wrong moves at every counterexample of this case."""
        if not points:
            return ("leaf", options[0])
        tests = self.tests[part]
        n = len(points)
        allowed = [[o not in wrong_at[p] for o in options] for p in points]
        assert all(any(row) for row in allowed), "a counterexample with no move left is still in inv"
        tv = [np.array([bool(arr[self.local(p, k)]) for p in points]) for k, arr in tests]
        opt_index = {o: i for i, o in enumerate(options)}
        ok_matrix = np.array(allowed, dtype=bool)  # points x options

        def consistent(sig: tuple[int, ...]) -> bool:
            return all(ok_matrix[i, opt_index[o]] for i, o in enumerate(sig))

        seen: dict[tuple[int, ...], tuple] = {}
        by_size: dict[int, list[tuple[tuple[int, ...], tuple]]] = {1: []}
        for o in options:
            sig = (o,) * n
            if sig in seen:
                continue
            seen[sig] = ("leaf", o)
            by_size[1].append((sig, ("leaf", o)))
            if consistent(sig):
                return ("leaf", o)
        built = 0
        size = 1
        if n > ENUM_MAX_POINTS or len(tests) > ENUM_MAX_TESTS:
            built = ENUM_BUDGET  # too many counterexamples to enumerate: induce the tree
        while size + 2 <= ENUM_MAX_SIZE and built < ENUM_BUDGET:
            size += 2
            layer: list[tuple[tuple[int, ...], tuple]] = []
            for j in range(len(tests)):
                mask = tv[j]
                for a in range(1, size - 1, 2):
                    b = size - 1 - a
                    for sa, ta in by_size.get(a, []):
                        for sb, tb in by_size.get(b, []):
                            built += 1
                            sig = tuple(x if mk else y for x, y, mk in zip(sa, sb, mask))
                            if sig in seen:
                                continue
                            tree = ("br", j, ta, tb)
                            seen[sig] = tree
                            layer.append((sig, tree))
                            if consistent(sig):
                                return tree
                    if built >= ENUM_BUDGET:
                        break
                if built >= ENUM_BUDGET:
                    break
            by_size[size] = layer
        self.greedy_cases += 1
        return self.greedy(part, list(range(n)), points, ok_matrix, options)

    def greedy(self, part: Part, idx: list[int], points: list[State], ok: np.ndarray,
               options: list[int]) -> tuple:
        common = np.logical_and.reduce(ok[idx], axis=0)
        if common.any():
            return ("leaf", options[int(np.flatnonzero(common)[0])])
        tests = self.tests[part]
        best = None
        for j, (k, arr) in enumerate(tests):
            side = np.array([bool(arr[self.local(points[i], k)]) for i in idx])
            if side.all() or not side.any():
                continue
            yes = [i for i, sd in zip(idx, side) if sd]
            no = [i for i, sd in zip(idx, side) if not sd]
            score = int(ok[yes].sum(axis=0).max()) + int(ok[no].sum(axis=0).max())
            if best is None or score > best[0]:
                best = (score, j, yes, no)
        if best is None:
            # No test separates these points: add one on the first member where two points
            # with nothing in common differ.
            a = points[idx[0]]
            other = next(i for i in idx[1:] if not (ok[idx[0]] & ok[i]).any())
            b = points[other]
            k = next(k for k in range(len(self.members)) if self.local(a, k) != self.local(b, k))
            self.add_test(part, k, self.point_set(a, k))
            return self.greedy(part, idx, points, ok, options)
        _, j, yes, no = best
        return ("br", j, self.greedy(part, yes, points, ok, options),
                self.greedy(part, no, points, ok, options))

    # -- the final check

    def final_check(self) -> None:
        g = self.game
        lits = [self.pol_lit[p] for p in self.cases]
        in_cases = Or(list(self.case_lit.values()))
        if self.cases:
            m = self.check([self.main, in_cases] + lits)
            if m is not None:
                raise AssertionError(f"final check failed at {self.S.decode(m)}")
        # Every initial state in inv.
        init: list[object] = []
        fixed = dict(g.init_robot)
        for c in self.rank.comps:
            init.append(self.S.lit(c, fixed.get(c, 0)))
        for comp, allowed in g.init_members:
            init.append(self.S.in_values(comp, allowed))
        q = self.start[0]
        init.append(self.enc.bool_expr(g.initially, self.S, q, self.places))
        init.append(self.enc.bool_expr(g.env_invariant, self.S, q, self.places))
        outside: list[object] = [z3.Not(self.safe_S)]
        if self.start in self.dead:
            outside.append(z3.Not(self.goal_S))
        outside += [self.cube_formula(self.S, c) for c in self.removed.get(self.start, [])]
        probe = z3.Bool("init.probe")
        self.solver.add(z3.Implies(probe, _z(And(init + [Or(outside)]))))
        m = self.check([probe])
        if m is not None:
            state = self.S.decode(m)
            raise _GiveUp(f"no winning policy relative to the ranking: the initial state "
                          f"{g.state_mapping(state)} is not in inv")

    # -- the Policy

    def set_branch(self, k: int, arr: np.ndarray, yes: pol.Tree, no: pol.Tree) -> pol.Tree:
        """if member k's local state is in arr then yes else no."""
        if arr.all():
            return yes
        if not arr.any():
            return no
        mem = self.members[k]
        nv = len(mem.vars)

        def cells(sub: np.ndarray, y: pol.Tree, n: pol.Tree) -> pol.Tree:
            if sub.all():
                return y
            if not sub.any():
                return n
            assert mem.col is not None and mem.row is not None
            flip = sub.sum() * 2 > sub.size
            target = ~sub if flip else sub
            rows, cols = np.nonzero(target)
            test = pol.InCells(mem.col, mem.row, frozenset(zip(cols.tolist(), rows.tolist())))
            return pol.Branch(test, n, y) if flip else pol.Branch(test, y, n)

        if nv == 0:
            return cells(arr, yes, no)
        cases = []
        for key in np.ndindex(*arr.shape[:nv]):
            sub = arr[key]
            if mem.col is None:
                t = yes if bool(sub) else no
            else:
                t = cells(sub, yes, no)
            cases.append((tuple(int(x) for x in key), t))
        return pol.Switch(tuple(mem.vars), tuple(cases), no)

    def expr_tree(self, e: model.Expr, part_state: State, yes: pol.Tree, no: pol.Tree) -> pol.Tree:
        """if e then yes else no, at the robot part of `part_state`, over tests on agents."""
        out = yes
        for c in reversed(_conjuncts(e)):
            involved = self.members_of(c)
            if not involved:
                if not sem.holds(self.game, c, part_state):
                    return no
                continue
            if len(involved) == 1:
                k = involved[0]
                out = self.set_branch(k, self.tab(c, part_state, self.mcomps[k]), out, no)
                continue
            # Several members: switch on all but the last one's local state.
            first, last = involved[:-1], involved[-1]
            comps = [c2 for k in first for c2 in self.mcomps[k]]
            shapes = [self.game.components[c2].size for c2 in comps]
            cases = []
            for key in np.ndindex(*shapes):
                st = list(part_state)
                for c2, v in zip(comps, key):
                    st[c2] = v
                arr = self.tab(c, st, self.mcomps[last])
                cases.append((tuple(int(x) for x in key), self.set_branch(last, arr, out, no)))
            out = pol.Switch(tuple(comps), tuple(cases), no)
        return out

    def to_policy_tree(self, tree: tuple, part: Part) -> pol.Tree:
        if tree[0] == "leaf":
            return pol.Leaf(tree[1])
        member, arr = self.tests[part][tree[1]]
        return self.set_branch(member, arr, self.to_policy_tree(tree[2], part),
                               self.to_policy_tree(tree[3], part))

    def part_state(self, part: Part) -> State:
        st = [0] * len(self.game.components)
        for c, v in zip(self.rank.comps, part):
            st[c] = v
        return tuple(st)

    def region_tree(self, part: Part) -> pol.Tree:
        base = self.part_state(part)
        inside: pol.Tree = pol.Leaf(1)
        for cube in reversed(self.removed.get(part, [])):
            hit: pol.Tree = pol.Leaf(0)
            for k in reversed(range(len(self.members))):
                arr = cube.sets[k]
                if arr is not None:
                    hit = self.set_branch(k, arr, hit, inside)
            inside = hit
        if part in self.dead:
            inside = self.expr_tree(self.game.goal, base, inside, pol.Leaf(0))
        return self.expr_tree(self.game.safety, base, inside, pol.Leaf(0))

    def build_policy(self) -> pol.Policy:
        comps = self.rank.comps
        decide_cases = tuple(sorted((p, self.to_policy_tree(self.trees[p], p)) for p in self.cases))
        default_move = self.moves[0] if self.moves else 0
        decide = pol.Switch(comps, decide_cases, pol.Leaf(default_move))
        region_cases = tuple(sorted((p, self.region_tree(p)) for p in self.parts))
        region = pol.Switch(comps, region_cases, pol.Leaf(0))
        size = sum(self.count_region(p) for p in self.parts)
        return pol.Policy(decide, region, "cegis", size, stats=self.stats())

    def count_region(self, part: Part) -> int:
        """Number of states of inv with this robot part (exact, by grouping member states
        by the removed sets that contain them)."""
        base = self.part_state(part)
        shapes = [self.member_shape(k) for k in range(len(self.members))]
        conj = _conjuncts(self.game.safety)
        if part in self.dead:
            conj = conj + _conjuncts(self.game.goal)
        single: list[np.ndarray] = [np.ones(sh, dtype=bool) for sh in shapes]
        joint: list[model.Expr] = []
        for c in conj:
            inv = self.members_of(c)
            if not inv:
                if not sem.holds(self.game, c, base):
                    return 0
            elif len(inv) == 1:
                single[inv[0]] &= self.tab(c, base, self.mcomps[inv[0]])
            else:
                joint.append(c)
        cubes = self.removed.get(part, [])
        if joint:
            comps = [c for k in range(len(self.members)) for c in self.mcomps[k]]
            arr = np.ones(tuple(self.game.components[c].size for c in comps), dtype=bool)
            for c in joint:
                arr &= tabulate(self.ev, c, base, comps)
            offset = 0
            for k, sh in enumerate(shapes):
                view = [1] * arr.ndim
                view[offset:offset + len(sh)] = sh
                arr &= single[k].reshape(view)
                offset += len(sh)
            for cube in cubes:
                hit = np.ones(arr.shape, dtype=bool)
                offset = 0
                for k, sh in enumerate(shapes):
                    if cube.sets[k] is not None:
                        view = [1] * arr.ndim
                        view[offset:offset + len(sh)] = sh
                        hit &= cube.sets[k].reshape(view)  # type: ignore[union-attr]
                    offset += len(sh)
                arr &= ~hit
            return int(arr.sum())

        def count(k: int, alive: tuple[int, ...]) -> int:
            if k == len(self.members):
                return 0 if alive else 1
            allowed = single[k].reshape(-1)
            if not alive:
                return int(allowed.sum()) * count(k + 1, ())
            rows = []
            for ci in alive:
                arr = cubes[ci].sets[k]
                rows.append(np.ones(allowed.shape, dtype=bool) if arr is None else arr.reshape(-1))
            mat = np.array(rows)[:, allowed]
            if mat.shape[1] == 0:
                return 0
            keys, counts = np.unique(mat, axis=1, return_counts=True)
            total = 0
            for col, cnt in zip(keys.T, counts):
                total += int(cnt) * count(k + 1, tuple(ci for ci, b in zip(alive, col) if b))
            return total

        return count(0, tuple(range(len(cubes))))


def _z(x: object) -> z3.BoolRef:
    if isinstance(x, (bool, np.bool_)):
        return z3.BoolVal(bool(x))
    return x  # type: ignore[return-value]


def synthesize(game: Game, *, generalize: bool = True, deadline: float | None = None,
               progress: Callable[[dict[str, object]], None] | None = None) -> CegisResult:
    """CEGIS for a liveness game. `deadline` is a `time.monotonic()` instant."""
    engine = _Cegis(game, generalize, deadline, progress)
    start = time.perf_counter()
    try:
        try:
            result = engine.run()
        except _Recheck as e:
            engine = _Cegis(game, generalize, deadline, progress)
            engine.logic = ""
            result = engine.run()
            result.stats["rechecked"] = str(e)
    except _GiveUp as e:
        result = CegisResult("gave_up", str(e), None, engine.iterations, engine.candidates,
                             engine.counterexamples, engine.stats())
    except Unsupported as e:
        result = CegisResult("gave_up", f"unsupported by the symbolic encoding: {e}", None,
                             engine.iterations, engine.candidates, engine.counterexamples,
                             engine.stats())
    result.stats["total"] = time.perf_counter() - start
    return result


__all__ = ["CegisResult", "Cube", "synthesize"]
