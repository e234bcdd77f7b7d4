"""A winning Policy from the attractor's layers (SymbolicResult -> Policy), checked on the sets.

The attractor strategy: in a state of layer k (won within k rounds, not k-1) a move is good
when it is enabled and every answer lands in layer k-1, i.e. the state lies in
pre_m(Φ_{k-1}) with Φ_{k-1} the successor predicate kept by `fixpoint.attractor`. Per move,
good_m = en_m ∧ ∨_k (L_k ∧ pre_m Φ_{k-1}). The decide tree plays, in each robot part, the
first good move of a per-part order (the move good in most of the part's states first), as
a decision list whose sets are simplified with CUDD's `restrict` against what is still to be
decided; `trees.TreeBuilder` turns it into a Switch over robot parts with InCells chains over
the agents' cells. The region tree is the winning region itself.

Before returning, the policy is checked symbolically: the trees are read back into sets, every
state of the region outside the goal plays a good move, and the region is exactly W.
"""

from __future__ import annotations

import time

import numpy as np
from dd import cudd

from tmpdsl.synth import policy as P
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Encoding, Function
from tmpdsl.synth.symbolic.solve import SymbolicResult
from tmpdsl.synth.symbolic.trees import TreeBuilder


class PolicyCheckError(AssertionError):
    """The extracted policy failed its check (a bug: never returned silently)."""


def good_moves(result: SymbolicResult) -> dict[int, Function]:
    """Per robot move index: the region states (outside the goal) where it is rank-decreasing."""
    g = result.game
    layers = result.attractor.layers
    answers = result.attractor.answers
    out: dict[int, Function] = {}
    for mv in g.moves:
        good = g.enc.bdd.false
        for k in range(1, len(layers)):
            fresh = layers[k] & ~layers[k - 1] & mv.enabled
            if fresh == g.enc.bdd.false:
                continue
            good |= fresh & fixpoint.move_pre(g, mv.relation, answers[k - 1])
        if good != g.enc.bdd.false:
            out[mv.index] = good
    return out


def _decision_list(enc: Encoding, good: dict[int, Function], care: Function) -> tuple[list[int], list[Function]]:
    """Moves and sets for one scope: the first set that holds names the move to play."""
    order = sorted(good, key=lambda m: (-enc.count(good[m] & care), m))
    labels: list[int] = []
    sets: list[Function] = []
    remaining = care
    for m in order:
        chosen = good[m] & remaining
        if chosen == enc.bdd.false:
            continue
        labels.append(m)
        sets.append(cudd.restrict(chosen, remaining))
        remaining &= ~chosen
        if remaining == enc.bdd.false:
            break
    return labels, sets


def tree_sets(enc: Encoding, tree: P.Tree, labels: list[int]) -> dict[int, Function]:
    """Read a tree back: for every leaf value, the set of states reaching it."""
    out: dict[int, Function] = {}
    cache: dict[P.Test, Function] = {}

    def test_set(t: P.Test) -> Function:
        got = cache.get(t)
        if got is None:
            got = cache[t] = _test_set(t)
        return got

    def _test_set(t: P.Test) -> Function:
        match t:
            case P.Eq(component=c, value=v):
                return enc.value_cube(c, v)
            case P.InCells(col=c, row=r, cells=cells):
                grid = np.zeros((enc.game.components[c].size, enc.game.components[r].size), dtype=bool)
                if cells:
                    grid[tuple(np.array(sorted(cells)).T)] = True
                return enc.table_bdd(grid, [(c, False), (r, False)])
            case _:
                raise TypeError(t)

    def walk(t: P.Tree, where: Function) -> None:
        if where == enc.bdd.false:
            return
        match t:
            case P.Leaf(value=v):
                out[v] = out.get(v, enc.bdd.false) | where
            case P.Branch(test=test, yes=y, no=n):
                s = test_set(test)
                walk(y, where & s)
                walk(n, where & ~s)
            case P.Switch(components=comps, cases=cases, default=d):
                for key, sub in cases:
                    cube = enc.bdd.true
                    for c, v in zip(comps, key):
                        cube &= enc.value_cube(c, v)
                    walk(sub, where & cube)
                keyed = np.zeros([enc.game.components[c].size for c in comps], dtype=bool)
                if cases:
                    keyed[tuple(np.array([key for key, _ in cases]).T)] = True
                walk(d, where & ~enc.table_bdd(keyed, [(c, False) for c in comps]))
            case _:
                raise TypeError(t)

    walk(tree, enc.domain(range(len(enc.game.components))))
    return out


def extract_policy(result: SymbolicResult, *, check: bool = True) -> P.Policy:
    """The attractor strategy as a Policy (decide and region trees)."""
    t0 = time.monotonic()
    g = result.game
    enc = g.enc
    region = result.region
    todo = region & ~result.attractor.layers[0]
    good = good_moves(result)
    t_good = time.monotonic() - t0
    moves = sorted(good)
    first_move = moves[0] if moves else 0

    def part_decision(reached: list[Function]) -> tuple[list[int], list[Function]]:
        # reached = [what is to decide at this part, then each move's good set there]
        return _decision_list(enc, dict(zip(moves, reached[1:])), reached[0])

    decide = TreeBuilder(enc, moves).build_per_part([todo] + [good[m] for m in moves], part_decision)
    labels = moves
    if decide is None:
        decide = P.Leaf(first_move)
    region_tree = TreeBuilder(enc, [1, 0]).build([region, g.domain & ~region]) or P.Leaf(0)
    stats: dict[str, object] = {"good_s": t_good, "moves_used": len(labels)}
    if check:
        _check(result, decide, region_tree, good, todo)
    stats["extract_s"] = time.monotonic() - t0
    return P.Policy(decide, region_tree, "symbolic", result.winning_count, stats)


def _check(result: SymbolicResult, decide: P.Tree, region_tree: P.Tree,
           good: dict[int, Function], todo: Function) -> None:
    enc = result.enc
    regions = tree_sets(enc, region_tree, [0, 1])
    if regions.get(1, enc.bdd.false) != result.region:
        raise PolicyCheckError("the region tree differs from the winning region")
    plays = tree_sets(enc, decide, sorted(good))
    uncovered = todo
    for m, where in plays.items():
        bad = where & todo & ~good.get(m, enc.bdd.false)
        if bad != enc.bdd.false:
            raise PolicyCheckError(f"the policy plays move {m} where it does not make progress: "
                                   f"{enc.pick_state(bad)}")
        uncovered &= ~where
    if uncovered != enc.bdd.false:
        raise PolicyCheckError(f"the policy decides nothing in {enc.pick_state(uncovered)}")
