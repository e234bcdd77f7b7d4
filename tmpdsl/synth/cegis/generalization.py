"""From one counterexample to a set of states (CEGIS's generalization).

A counterexample (s, ae) for move m: the successor leaves inv because some agents stand in
a failing relation to the robot's next pose (a requirement conjunct or an already removed
set, read per member). Every state with the same robot part from which those agents can put
themselves in the same relation in one round (the exact one-step preimage of that member
set under the member's moves), whatever the other agents do, has m wrong as well. On a
case's first counterexample this is done for every failure of every candidate move, and a
state with no move left removes the case's whole losing set (a canonical union of
products). It needs the agents to move independently (`factored`), else it falls back to
the single state.
"""

from __future__ import annotations

import time

import numpy as np
import z3

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import State
from tmpdsl.synth.cegis.encoding import Encoding
from tmpdsl.synth.cegis.rank import Part
from tmpdsl.synth.cegis.sets import Cube, compact, conjuncts, dilate, intersect, sets_key

LOSING_CAP = 4_000  # products in an exact losing set before falling back to one per state


class Generalization(Encoding):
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

    def safe_product(self, part: Part) -> list[np.ndarray] | None:
        """The safe states of `part` as a product of member sets, or None when a
        requirement conjunct reads several members."""
        hit = self._safe_cache.get(part)
        if hit is not None or part in self._safe_cache:
            return hit
        base = self.part_state(part)
        sets = [np.ones(self.member_shape(k), dtype=bool) for k in range(len(self.members))]
        out: list[np.ndarray] | None = sets
        for c in conjuncts(self.game.safety):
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
        conj = conjuncts(self.game.safety)
        if tpart in self.dead:
            conj = conj + conjuncts(self.game.goal)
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
        for c in conjuncts(self.game.robot_moves[move].guard):
            inv = self.members_of(c)
            if len(inv) == 1:
                arr = ~self.tab(c, base, self.mcomps[inv[0]])
                if arr.any():
                    sets = [None] * len(self.members)
                    sets[inv[0]] = arr
                    cubes.append(Cube(part, tuple(sets)))
            elif len(inv) > 1:
                exact = False
        for sets in compact([list(c.sets) for c in cubes]):
            self.add_piece(part, Cube(part, tuple(sets)), move)
        self.complete[key] = exact
        self.times["generalize"] += 0.0 * (time.perf_counter() - t)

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
                    c = intersect(a, b)
                    if c is None:
                        continue
                    key = sets_key(c)
                    if key not in seen:
                        seen.add(key)
                        new.append(c)
            new = compact(new)
            if len(new) > LOSING_CAP:
                return [self.removal_cube(part, s)]
            acc = new
        cubes = [Cube(part, tuple(c)) for c in acc]
        assert any(self.in_cube(c, s) for c in cubes), "the losing state is in no losing product"
        return cubes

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
            for c in conjuncts(g.safety):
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
        for c in conjuncts(self.game.env_invariant):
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
        dil = dilate(goal, mem.step, cell_axes) if cell_axes else goal
        if not mem.actions:
            return dil
        shape = self.member_shape(k)
        grids = list(np.indices(shape))
        vals: list[int | np.ndarray] = list(s)
        for c, gr in zip(comps, grids):
            vals[c] = gr
        out = np.zeros(shape, dtype=bool)
        none_ok = np.ones(shape, dtype=bool)
        for action in mem.actions:
            en = np.broadcast_to(self.vz.boolean_at(action.guard, vals), shape).copy()
            new = [gr for gr in grids]
            for comp, value in action.effects:
                idx, ok = self.vz.effect_at(comp, value, vals)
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
                    sets[k] = arr.copy() if sets[k] is None else sets[k] & arr
        cube = Cube(part, tuple(sets))
        assert self.in_cube(cube, s)
        return cube


__all__ = ["LOSING_CAP", "Generalization"]
