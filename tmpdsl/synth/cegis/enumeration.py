"""Candidate policy trees for one case (CEGIS's candidate generation).

Bottom-up enumeration by size with pruning by observational equivalence on the case's
counterexample states (Udupa et al. 2013), a tree being consistent when at every
counterexample it picks a move not known to be wrong there. Tests are the agent sets the
counterexamples produced (`InCells` on a member's cells, `Eq` on its variables). A
consistent candidate is also checked, without the solver, against the generalized sets; a
few such rounds, then (or past an enumeration budget) a tree is induced from the sets
(consistent, not necessarily smallest).
"""

from __future__ import annotations

import numpy as np

from tmpdsl.game.game import State
from tmpdsl.synth.cegis.base import Tree
from tmpdsl.synth.cegis.generalization import Generalization
from tmpdsl.synth.cegis.rank import Part
from tmpdsl.synth.cegis.sets import Cube, intersect, subset

ENUM_BUDGET = 3_000  # trees built per enumeration before the greedy induction takes over
ENUM_MAX_SIZE = 15
ENUM_MAX_POINTS = 12  # beyond these, the greedy induction builds the tree directly
ENUM_MAX_TESTS = 32
CONSISTENCY_ROUNDS = 3  # solver-free counterexample rounds before inducing from the sets


class Enumeration(Generalization):
    def generate_consistent(self, part: Part, options: list[int]) -> Tree:
        """Enumerate a candidate on the counterexample states; while it picks a move on a
        known wrong set (outside the removed states), add such a state and enumerate again.
        After a few rounds, induce a tree from the generalized sets themselves."""
        for _ in range(CONSISTENCY_ROUNDS):
            self.check_time()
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

    def induce(self, part: Part, options: list[int]) -> Tree | None:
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

        def build(region: list[np.ndarray | None], opts: list[int], depth: int) -> Tree:
            if depth > 200 or any(subset(region, r) for r in removed) or not opts:
                return ("leaf", (opts or options)[0])
            best = None
            for o in opts:
                over = [p for p in pieces[o] if intersect(region, p) is not None]
                if not over:
                    return ("leaf", o)
                if best is None or len(over) < len(best[1]):
                    best = (o, over)
            assert best is not None
            o, over = best
            for piece in over:
                if subset(region, piece):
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

    def find_violation(self, tree: Tree, part: Part) -> State | None:
        """A state of inv where the tree picks a move known to be wrong there (no solver
        needed: the wrong sets are products, the tree's tests are member sets)."""
        safe = self.safe_product(part)
        if safe is None:
            return None
        tests = self.tests[part]
        removed = self.removed.get(part, [])
        n = len(self.members)
        for cube, move in self.wrong[part]:
            start = intersect(list(safe), list(cube.sets))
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

    def generate(self, part: Part, points: list[State], wrong_at: dict[State, set[int]],
                 options: list[int]) -> Tree:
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

        seen: dict[tuple[int, ...], Tree] = {}
        by_size: dict[int, list[tuple[tuple[int, ...], Tree]]] = {1: []}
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
            layer: list[tuple[tuple[int, ...], Tree]] = []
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
               options: list[int]) -> Tree:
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


__all__ = ["CONSISTENCY_ROUNDS", "ENUM_BUDGET", "ENUM_MAX_POINTS", "ENUM_MAX_SIZE", "ENUM_MAX_TESTS",
           "Enumeration"]
