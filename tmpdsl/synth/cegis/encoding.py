"""Formula 1 of the paper, negated, in one persistent Z3 solver (the CEGIS verifier).

Is there a state s in inv, not a goal, and an environment move such that p(s) is not
enabled, or δ(s, ae, p(s)) leaves inv, or the level does not drop? Two copies of the state
(`S` now, `T` after the round), the robot's moves split by place, the agents' moves and
actions, the levels of the robot parts, and literals (`main`, `dis`, `out.t`, `rem.t.*`,
`case.*`) that the loop switches on with `check(assumptions)` only. The assertions are made
in a fixed order (Z3's answers depend on it), step by step below.
"""

from __future__ import annotations

import time

import numpy as np
import z3

from tmpdsl.game.game import State
from tmpdsl.synth.cegis.base import CegisBase, GiveUp, Recheck, Tree
from tmpdsl.synth.cegis.rank import Part
from tmpdsl.synth.cegis.sets import Cube
from tmpdsl.synth.cegis.terms import And, Encoder, Not, Or, StateVars, as_bool

# A robot write to an agent's variable: (the move is taken here, the value written).
RobotWrites = dict[int, list[tuple[z3.BoolRef, z3.ExprRef]]]


class Encoding(CegisBase):
    def encode(self) -> None:
        """Build the solver: state copies, predicates, robot moves, environment, levels,
        and Formula 1 under its literals."""
        self._encode_states()
        envinv_T = self._encode_predicates()
        trans, robot_writes = self._encode_robot_moves()
        env = self._encode_environment(robot_writes)
        env.append(envinv_T)
        lvl_S, lvl_T = self._encode_levels()
        self._encode_formula1(trans, env, lvl_S, lvl_T)

    def robot_eq(self, sv: StateVars, part: Part) -> object:
        """The robot part of `sv` is `part` (place and the other robot components)."""
        robot_rest = self.rank.comps[1:]
        return And([sv.at[part[0]]] + [sv.lit(c, v) for c, v in zip(robot_rest, part[1:])])

    def _encode_states(self) -> None:
        """The solver (seeded), the encoder, two state copies with their domains, and one
        literal per candidate move (exactly one is taken)."""
        g = self.game
        z3.set_param("smt.random_seed", 0)
        z3.set_param("sat.random_seed", 0)
        s = self.solver = z3.SolverFor(self.logic) if self.logic else z3.Solver()
        self.enc = Encoder(g, s)
        S = self.S = StateVars(g, "s")
        T = self.T = StateVars(g, "t")
        for c in S.domain() + T.domain():
            s.add(c)
        self.places = sorted({p[0] for p in self.parts})
        self.moves = sorted({m for ms in self.options.values() for m in ms})
        self.mv = {m: z3.Bool(f"mv.{m}") for m in self.moves}
        if self.moves:
            s.add(z3.PbEq([(v, 1) for v in self.mv.values()], 1))

    def _encode_predicates(self) -> object:
        """Safety and goal on both copies (defined literals); the environment's invariant
        on the successor copy (returned: it joins the environment's constraints)."""
        g, enc, places = self.game, self.enc, self.places
        self.safe_S = self.define_lit("safe.s", enc.bool_expr(g.safety, self.S, None, places))
        self.goal_S = self.define_lit("goal.s", enc.bool_expr(g.goal, self.S, None, places))
        self.safe_T = self.define_lit("safe.t", enc.bool_expr(g.safety, self.T, None, places))
        self.goal_T = self.define_lit("goal.t", enc.bool_expr(g.goal, self.T, None, places))
        return enc.bool_expr(g.env_invariant, self.T, None, places)

    def _encode_robot_moves(self) -> tuple[list[object], RobotWrites]:
        """Enabledness and effects of the candidate moves, split by place: `en.m` literals,
        the transition constraints, and the robot's writes to agents' variables."""
        g, S, T = self.game, self.S, self.T
        en_terms: dict[int, list[object]] = {m: [] for m in self.moves}
        trans: list[object] = []
        pairs = sorted({(p[0], m) for p in self.cases for m in self.options[p]})
        robot_writes: RobotWrites = {}
        outline = g.outline
        robot_rest = self.rank.comps[1:]
        for q, m in pairs:
            mv = g.robot_moves[m]
            conds: list[object] = []
            post: list[object] = []
            if outline is not None:
                ol = outline.component
                allowed = [(oq, q2) for (oq, om), q2 in sorted(outline.delta.items()) if om == m]
                conds.append(S.in_values(ol, [oq for oq, _ in allowed]))
                post.append(And([z3.Implies(S.lit(ol, oq), T.lit(ol, q2)) for oq, q2 in allowed]))
            conds.append(self.enc.bool_expr(mv.guard, S, q, self.places))
            target = q if mv.target_place is None else mv.target_place
            written = {g.at}
            for comp, value in mv.effects:
                if comp == g.at:
                    continue
                written.add(comp)
                self._encode_robot_effect(q, m, comp, value, conds, post, robot_writes)
            if outline is not None:
                written.add(outline.component)
            for comp in robot_rest:
                if comp not in written:
                    post.append(T.var[comp] == S.var[comp])
            post.append(T.at[target])
            en = And(conds)
            en_terms[m].append(And([S.at[q], en]))
            trans.append(z3.Implies(z3.And(S.at[q], self.mv[m]), as_bool(And(post))))
        self.en = {m: self.define_lit(f"en.{m}", Or(en_terms[m])) for m in self.moves}
        return trans, robot_writes

    def _encode_robot_effect(self, q: int, m: int, comp: int, value: object, conds: list[object],
                             post: list[object], robot_writes: RobotWrites) -> None:
        """One effect `comp := value` of move m at place q: a condition that the value is in
        range (added to `conds`) and the successor's value (to `post`, or to `robot_writes`
        when the robot writes an agent's variable)."""
        g, S, T, enc = self.game, self.S, self.T, self.enc
        v = enc.num_expr(value, S, q, self.places)  # type: ignore[arg-type]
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
                return
            zv = enc.to_z3(v)
            if kind != "bool":
                lo, hi = T.value_bounds(comp)
                conds.append(z3.And(zv >= lo, zv <= hi))
            robot_writes.setdefault(comp, []).append((z3.And(S.at[q], self.mv[m]), zv))
            return
        if kind == "bool":
            if isinstance(v, bool):
                post.append(T.lit(comp, 1 if v else 0))
            else:
                post.append(T.var[comp] == v)
            return
        if isinstance(v, str):
            labels = g.components[comp].labels
            if v not in labels:
                conds.append(False)
                return
            v = labels.index(v)
        if isinstance(v, float):
            if not v.is_integer():
                conds.append(False)
                return
            v = int(v)
        zv = enc.to_z3(v)
        lo, hi = T.value_bounds(comp)
        conds.append(z3.And(zv >= lo, zv <= hi))
        post.append(T.var[comp] == zv)

    def _encode_environment(self, robot_writes: RobotWrites) -> list[object]:
        """The agents' round: cell moves within their step, one enabled action (or none when
        none is enabled) per member, and each agent variable's successor value."""
        g, S, T, enc, s = self.game, self.S, self.T, self.enc, self.solver
        env: list[object] = []
        writers: dict[int, list[tuple[z3.BoolRef, object]]] = {}
        for k, mem in enumerate(self.members):
            if mem.col is not None and mem.row is not None:
                for c in (mem.col, mem.row):
                    size = g.components[c].size
                    for cell in range(size):
                        near = range(max(0, cell - mem.step), min(size - 1, cell + mem.step) + 1)
                        env.append(z3.Implies(S.lit(c, cell), as_bool(T.in_values(c, near))))
            if mem.actions:
                act = z3.Int(f"act.{mem.name}")
                s.add(act >= -1)
                s.add(act <= len(mem.actions) - 1)
                valids = []
                for a, action in enumerate(mem.actions):
                    ok: list[object] = [enc.bool_expr(action.guard, S, None, self.places)]
                    chosen = act == a
                    for comp, value in action.effects:
                        v = enc.num_expr(value, S, None, self.places, default=S.var[comp])
                        if S.kind[comp] == "bool":
                            val = as_bool(v) if not isinstance(v, bool) else z3.BoolVal(v)
                        else:
                            if isinstance(v, str):
                                labels = g.components[comp].labels
                                v = labels.index(v) if v in labels else -10**9
                            val = enc.to_z3(v)
                            lo, hi = S.value_bounds(comp)
                            ok.append(z3.And(val >= lo, val <= hi))
                        writers.setdefault(comp, []).append((chosen, val))
                    valid = self.define_lit(f"valid.{mem.name}.{a}", And(ok))
                    valids.append(valid)
                    env.append(z3.Implies(chosen, valid))
                env.append(z3.Implies(act == -1, z3.And([z3.Not(v) for v in valids])))
        for k, mem in enumerate(self.members):
            for comp in mem.vars:
                if not writers.get(comp) and not robot_writes.get(comp):
                    env.append(T.same(S, comp))
                    continue
                nxt_val: z3.ExprRef = S.var[comp]
                for chosen, wv in robot_writes.get(comp, []):
                    nxt_val = z3.If(chosen, wv, nxt_val)
                for chosen, written in writers.get(comp, []):
                    nxt_val = z3.If(chosen, written, nxt_val)
                env.append(T.var[comp] == nxt_val)
        return env

    def _encode_levels(self) -> tuple[z3.ArithRef, z3.ArithRef]:
        """The level (DistanceToGoal) of the robot part of each copy, as bounded Ints."""
        top = self.rank.top
        robot_rest = self.rank.comps[1:]
        by_place: dict[int, list[Part]] = {}
        for p in self.parts:
            by_place.setdefault(p[0], []).append(p)

        def level_term(sv: StateVars) -> z3.ArithRef:
            out: z3.ArithRef = z3.IntVal(top)
            for q in reversed(self.places):
                inner: z3.ArithRef = z3.IntVal(top)
                for p in by_place[q]:
                    cond = And([sv.lit(c, v) for c, v in zip(robot_rest, p[1:])])
                    lv = z3.IntVal(self.rank.level(p))
                    inner = lv if cond is True else z3.If(as_bool(cond), lv, inner)
                out = z3.If(sv.at[q], inner, out)
            return out

        s = self.solver
        lvl_S, lvl_T = z3.Int("lvl.s"), z3.Int("lvl.t")
        s.add(lvl_S == level_term(self.S), lvl_T == level_term(self.T))
        for lv in (lvl_S, lvl_T):
            s.add(lv >= 0, lv <= top)
        return lvl_S, lvl_T

    def _encode_formula1(self, trans: list[object], env: list[object], lvl_S: z3.ArithRef,
                         lvl_T: z3.ArithRef) -> None:
        """Formula 1, negated, under the literal `main`; `dis` asks for a disabled move,
        `out.t` for a successor outside inv (unsafe, a dead part, or a removed state)."""
        s, T = self.solver, self.T
        self.main = z3.Bool("main")
        self.dis = z3.Bool("dis")
        self.out_T = z3.Bool("out.t")
        stepped = [z3.Implies(mv, self.en[m]) for m, mv in self.mv.items()] + [as_bool(x) for x in trans + env]
        s.add(z3.Implies(z3.Not(self.dis), z3.And(stepped) if stepped else z3.BoolVal(True)))
        disabled = Or([z3.And(mv, z3.Not(self.en[m])) for m, mv in self.mv.items()])
        violation = z3.Or(z3.And(self.dis, as_bool(disabled)),
                          z3.And(z3.Not(self.dis), z3.Or(self.out_T, lvl_T >= lvl_S)))
        s.add(z3.Implies(self.main, z3.And(self.safe_S, z3.Not(self.goal_S), violation)))
        dead_terms = [z3.And(as_bool(self.robot_eq(T, p)), z3.Not(self.goal_T)) for p in self.dead]
        # A part's removed states are defined on the successor copy once the part is settled
        # (`finalize`); successors always belong to settled parts.
        # A goal mode's goal parts may have removed states too (`ModeScope.goal_removed`).
        preset = [p for p, _ in self.preset_removals() if p not in self.cases]
        self.rem_T = {p: z3.Bool(f"rem.t.{i}") for i, p in enumerate(self.cases + preset)}
        rem_terms = [z3.And(as_bool(self.robot_eq(T, p)), lit) for p, lit in self.rem_T.items()]
        s.add(z3.Implies(self.out_T, z3.Or([z3.Not(self.safe_T)] + dead_terms + rem_terms)))
        self.case_lit = {p: self.define_lit(f"case.{i}", self.robot_eq(self.S, p))
                         for i, p in enumerate(self.cases)}

    def define_lit(self, name: str, formula: object) -> z3.BoolRef:
        lit = z3.Bool(name)
        self.solver.add(lit == as_bool(formula))
        return lit

    def cube_formula(self, sv: StateVars, cube: Cube) -> object:
        terms: list[object] = [self.robot_eq(sv, cube.part)]
        for k, arr in enumerate(cube.sets):
            if arr is not None:
                terms.append(self.enc.member_set(sv, k, arr))
        return And(terms)

    def add_removal(self, cube: Cube) -> None:
        self.removed.setdefault(cube.part, []).append(cube)
        self.solver.add(z3.Implies(self.main, as_bool(Not(self.cube_formula(self.S, cube)))))

    def finalize(self, part: Part) -> None:
        """The part's inv is final: define its removed states on the successor copy."""
        cubes = [as_bool(self.cube_formula(self.T, c)) for c in self.removed.get(part, [])]
        self.solver.add(z3.Implies(self.rem_T[part], z3.Or(cubes) if cubes else z3.BoolVal(False)))

    def check(self, assumptions: list[object]) -> z3.ModelRef | None:
        self.check_time()
        t = time.perf_counter()
        self.z3_checks += 1
        res = self.solver.check(*[as_bool(a) for a in assumptions])
        self.times["verify"] += time.perf_counter() - t
        if res == z3.sat:
            return self.solver.model()
        if res == z3.unknown:
            if self.logic:
                raise Recheck(f"the {self.logic} solver answered unknown")
            raise GiveUp(f"Z3 answered unknown ({self.solver.reason_unknown()})")
        return None

    def tree_formula(self, tree: Tree, tests: list[tuple[int, np.ndarray]]) -> object:
        if tree[0] == "leaf":
            return self.mv[tree[1]]
        _, j, yes, no = tree
        member, arr = tests[j]
        cond = self.enc.member_set(self.S, member, arr)
        a, b = self.tree_formula(yes, tests), self.tree_formula(no, tests)
        if isinstance(cond, bool):
            return a if cond else b
        return z3.If(cond, as_bool(a), as_bool(b))

    def final_check(self) -> None:
        g = self.game
        lits = [self.pol_lit[p] for p in self.cases]
        in_cases = Or(list(self.case_lit.values()))
        if self.cases:
            m = self.check([self.main, in_cases] + lits)
            if m is not None:
                raise AssertionError(f"final check failed at {self.S.decode(m)}")
        if self.scope is None:
            state = self.initial_outside()
            if state is not None:
                raise GiveUp(f"no winning policy relative to the ranking: the initial state "
                             f"{g.state_mapping(state)} is not in inv")
        elif self.scope.owns_start:
            self.outside_start = self.initial_outside()

    def initial_outside(self) -> State | None:
        """An initial state outside inv, or None when inv holds them all."""
        g = self.game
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
        self.solver.add(z3.Implies(probe, as_bool(And(init + [Or(outside)]))))
        m = self.check([probe])
        return None if m is None else self.S.decode(m)


__all__ = ["Encoding"]
