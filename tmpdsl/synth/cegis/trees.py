"""The found policy as `tmpdsl.synth.policy` trees (CEGIS's case trees -> Policy).

The decide tree switches on the robot part; each case's enumerated tree becomes tests on
member sets; the region tree is inv: the safe states of each case minus its removed sets.
"""

from __future__ import annotations

import numpy as np

from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import State
from tmpdsl.synth import policy as pol
from tmpdsl.synth.cegis.base import CegisBase, Tree
from tmpdsl.synth.cegis.rank import Part
from tmpdsl.synth.cegis.sets import conjuncts


class PolicyTrees(CegisBase):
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
        for c in reversed(conjuncts(e)):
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

    def to_policy_tree(self, tree: Tree, part: Part) -> pol.Tree:
        if tree[0] == "leaf":
            return pol.Leaf(tree[1])
        member, arr = self.tests[part][tree[1]]
        return self.set_branch(member, arr, self.to_policy_tree(tree[2], part),
                               self.to_policy_tree(tree[3], part))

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
        conj = conjuncts(self.game.safety)
        if part in self.dead:
            conj = conj + conjuncts(self.game.goal)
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
                arr &= self.vz.tabulate(c, base, comps)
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


__all__ = ["PolicyTrees"]
