"""The symbolic GR(1) strategy as a `MemoryPolicy` (Gr1Result -> one tree pair per memory mode).

`gr1.Gr1Strategy` answers one state at a time; the controller needs the whole function. For
each memory mode (flags F, recurrence goal pursued) this module builds, per robot move m, the
set G_m of states where m is a move the strategy may play, exactly as `Gr1Strategy.allowed`
defines them: a state s of rank k (its first μY iterate) plays into T = escape ∪ Y_{k-1}
when some move is answered inside T, and otherwise into escape ∪ X_{k,j} for the least
fairness assumption j whose νX holds s. Every such move wins (it lowers the rank, or keeps
the play in the νX of an assumption the environment then misses), so the tree may pick any
of them: per robot part it plays the move allowed in most of the part's states first, as a
decision list whose sets are simplified with CUDD's `restrict` against what is still to be
decided (`_part_decision`; the memoryless strategy's trees are built the same way). That
freedom is what keeps the trees small: patrol at N = 40, 3 k decide nodes per mode instead
of 20 k with the game's fixed move order. tests/synth/test_gr1_trees.py checks state by
state that the tree's move is one `Gr1Strategy.allowed` gives and the memory is its memory.
A mode's region tree is exact only where the mode is consulted (the state's own reach goals
within its flags).

Modes: below the full flag set, (F, 0) for every level F the solve won somewhere, with the
level W[F] as region and no advance; at the full flag set on infinite plays, (full, i) for
each recurrence goal i (one mode when there are none: safety, or "every flag", alone), with
Z as region and the pursued goal advancing when goal i holds (the state then plays into Z).
Finite plays have no mode at the full flag set: the play is over there.

The νX sets of the waiting ranks below the full flag set are the solve's own
(`Gr1Result.level_waits`); the others are computed here as `Gr1Strategy` computes them (the
same formula, so the same sets). Decisions equal in two modes or two parts are built once
and shared (`TreeBuilder`'s memo, one leaf object per move: `shared_leaves`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping

from dd import cudd

from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game
from tmpdsl.synth import policy as P
from tmpdsl.synth.symbolic import fixpoint
from tmpdsl.synth.symbolic.encoding import Encoding, Function
from tmpdsl.synth.symbolic.gr1 import Gr1Result
from tmpdsl.synth.symbolic.transitions import SymbolicGame
from tmpdsl.synth.symbolic.trees import StateCounter, TreeBuilder


class _Moves:
    """Per robot move, the states of a set from which it is answered inside a target, and
    where it is enabled.

    The choices of a mode are gathered per move without its guard (`into`), and the guard
    en_m is put on once per move at the end (`enabled`): the sets `into` returns are small
    (a rank's states), en_m is not, and en_m ∧ (A ∨ B) = (en_m ∧ A) ∨ (en_m ∧ B), so one
    AND per move and mode instead of one per move and rank (patrol at N = 40: that AND
    was half the cost of the choice sets). A move is enabled in a few robot parts only
    (P_m, en_m's projection on the robot's variables; the moves leaving one part share
    it): a rank's states are cut down to P_m once per distinct P_m, and a rank with no
    state in P_m is skipped before any product (patrol: 60 % of the (move, rank) pairs)."""

    def __init__(self, g: SymbolicGame):
        self.g = g
        self._answers: dict[Function, Function] = {}
        self._relations = g.move_relations
        robot = {"s" + v[1:] for v in g.robot_vars}  # the robot's own (non-cell) variables
        self._others = [v for v in g.enc.current_vars if v not in robot]
        # The moves by the robot values they are enabled in (P_m), in move order.
        self._by_parts: dict[Function, list[int]] = {}
        for m, mv in enumerate(g.moves):
            self._by_parts.setdefault(self._parts(mv.enabled), []).append(m)

    def _parts(self, u: Function) -> Function:
        """∃ (every variable but the robot's). u: the robot values u meets."""
        return self.g.enc.bdd.exist(self._others, u) if self._others else u

    def into(self, target: Function, states: Function) -> list[Function]:
        """[states ∧ pre_m(target) for m in g.moves] (the game's move order): the states
        from which move m, where enabled, is answered inside `target` (pre_m ⊆ en_m ⊆ P_m,
        so states ∧ pre_m = (states ∧ P_m) ∧ pre_m)."""
        g = self.g
        false = g.enc.bdd.false
        phi = self._answers.get(target)
        if phi is None:  # the solve's own Φ where its cpre met this target (its ranks)
            phi = self._answers[target] = fixpoint.answer(g, target)
        out = [false] * len(g.moves)
        parts = self._parts(states)
        for enabled_parts, moves in self._by_parts.items():
            if (enabled_parts & parts) == false:
                continue
            here = states & enabled_parts
            for m in moves:
                out[m] = here & fixpoint.move_pre(g, self._relations[m], phi)
        return out

    def enabled(self, chosen: list[Function]) -> list[Function]:
        """Each move's set within its guard."""
        return [mv.enabled & u for mv, u in zip(self.g.moves, chosen)]


def _unfair(g: SymbolicGame, reach: Function, within: Function, escape: Function,
            assumption: Function, start: Function) -> Function:
    """νX. within ∧ (reach ∨ (¬A ∧ cpre(escape ∨ X))), the set `Gr1Strategy` computes,
    iterated down from `start`: `within`, or the same set for a larger `reach` (it holds
    this one's, and the map sends it inside itself, so the iterates fall to the same
    greatest fixpoint in fewer rounds)."""
    x = start
    while True:
        x_next = within & (reach | (~assumption & fixpoint.cpre(g, escape | x)))
        if x_next == x:
            return x
        x = x_next


def _ranked_choices(moves: _Moves, region: Function, iterates: list[Function], escape: Function,
                    reach_of: Callable[[int], Function], within: Function,
                    fairness: list[Function], solved: Mapping[tuple[int, int], Function],
                    good: list[Function]) -> None:
    """Add to `good` (per move, without its guard: `_Moves.enabled` puts it on) the
    strategy's moves in the states of `region` ranked by `iterates`: down a rank (into
    escape ∪ Y_{k-1}), else into the νX of the least fairness assumption j holding the
    state (into escape ∪ X_{k,j}). `solved` holds the X_{k,j} the solve already knows;
    the others are computed, and `reach_of(k)` only then."""
    g = moves.g
    false = g.enc.bdd.false
    # Ranks from the top: reach_of grows with k, so X_{k,j} ⊆ X_{k+1,j} and each X starts
    # from the last one computed for its j.
    upper: dict[int, Function] = {}
    for k in range(len(iterates) - 1, 0, -1):
        fresh = region & iterates[k] & ~iterates[k - 1]
        if fresh == false:
            continue
        some = false
        for m, (chosen, mv) in enumerate(zip(moves.into(escape | iterates[k - 1], fresh),
                                             g.moves)):
            if chosen != false:
                good[m] |= chosen
                if fairness:  # only the waiting states need what no move takes
                    some |= chosen & mv.enabled
        if not fairness:
            continue
        waiting = fresh & ~some
        for j, a in enumerate(fairness):
            if waiting == false:
                break
            x = solved.get((k, j))
            if x is None:
                x = _unfair(g, reach_of(k), within, escape, a, upper.get(j, within))
            upper[j] = x
            here = waiting & x
            if here == false:
                continue
            for m, chosen in enumerate(moves.into(escape | x, here)):
                if chosen != false:
                    good[m] |= chosen
            waiting &= ~x


def _mode_sets(game: Game, result: Gr1Result) -> Iterator[tuple[P.Memory, Function, list[Function], bool]]:
    """(memory, region, per-move choice sets, advance) of each memory mode, sorted."""
    g = result.game
    false = g.enc.bdd.false
    moves = _Moves(g)
    full = (1 << len(result.reach_sets)) - 1
    for flags in sorted(result.levels):
        if flags == full:
            continue
        region = result.levels[flags]
        if region == false:
            continue
        level, escape = result.level_sets[flags], result.escapes[flags]
        iterates = result.level_ranks[flags]

        def level_reach(k: int, level: Function = level, escape: Function = escape,
                        iterates: list[Function] = iterates) -> Function:
            return level & fixpoint.cpre(g, escape | iterates[k - 1])

        # The waiting ranks' νX are the solve's (`Gr1Result.level_waits`); at the other
        # ranks every state moves down, so no X is needed there.
        solved = {(k, j): x for (f, k, j), x in result.level_waits.items() if f == flags}
        good = [false] * len(g.moves)
        _ranked_choices(moves, region, iterates, escape, level_reach, level, result.fairness,
                        solved, good)
        yield (flags, 0), region, moves.enabled(good), False
    if not result.infinite or result.full_level is None:
        return
    z = result.full_level.region
    if z == false:
        return
    goals = result.recurrence or [g.domain]
    for i, goal in enumerate(goals):
        iterates = result.full_level.ranks[i]
        at_goal = z & goal  # plays into Z (and the next goal is pursued)
        to_goal: list[Function] = []  # computed once, when a waiting state needs an X

        def goal_reach(k: int, goal: Function = goal, iterates: list[Function] = iterates,
                       to_goal: list[Function] = to_goal) -> Function:
            if not to_goal:
                to_goal.append(goal & g.safe & fixpoint.cpre(g, z))
            return to_goal[0] | (g.safe & fixpoint.cpre(g, iterates[k - 1]))

        good = moves.into(z, at_goal)
        _ranked_choices(moves, z & ~goal, iterates, false, goal_reach, z, result.fairness, {},
                        good)
        yield (full, i), z, moves.enabled(good), True


def _part_decision(enc: Encoding, labels: list[int], reached: list[Function],
                   counter: StateCounter) -> tuple[list[int], list[Function]]:
    """One robot part's decision list: `reached` is (the mode's region, then each move's
    G_m, inside the region as `_mode_sets` gives them) at that part. The move allowed in
    most of the part's region states comes first (ties: the game's move order), each set
    restricted (CUDD's `restrict`) to the states no earlier move takes, the rest being
    don't-care: on the region the first set that holds is an allowed move; outside it the
    decide tree may answer anything (the region tree says no). The counts are `counter`'s
    (parts and modes share most nodes); a lone candidate needs none."""
    region = remaining = reached[0]
    false = enc.bdd.false
    # Most moves are not allowed at a given part: drop them before any BDD operation.
    allowed = [(m, u) for m, u in zip(labels, reached[1:]) if u != false]
    for m, u in allowed:
        # A move allowed in every state of the part has the largest count, and any other
        # with that count is allowed everywhere too: the first such move (the tie's order)
        # decides the whole part, with no count (half of patrol's parts).
        if u == region:
            return [m], [enc.bdd.true]
    ranked = allowed if len(allowed) < 2 else sorted(
        allowed, key=lambda mu: (-counter.count(mu[1]), mu[0]))
    out_labels: list[int] = []
    sets: list[Function] = []
    for m, chosen_here in ranked:
        chosen = chosen_here if remaining is region else chosen_here & remaining
        if chosen == false:
            continue
        out_labels.append(m)
        sets.append(cudd.restrict(chosen, remaining))
        remaining = remaining & ~chosen
        if remaining == false:
            break
    return out_labels, sets


def extract_memory_policy(game: Game, result: Gr1Result) -> P.MemoryPolicy:
    """The strategy of a realizable `Gr1Result` as a MemoryPolicy (decide and region trees
    per memory mode)."""
    t0 = time.monotonic()
    g = result.game
    enc = g.enc
    labels = [mv.index for mv in g.moves]
    # One leaf object per move: decisions met in two modes or parts ending in the same
    # move are one subtree.
    decide_builder = TreeBuilder(enc, labels, shared_leaves=True)
    region_builder = TreeBuilder(enc, [1, 0], shared_leaves=True)
    counter = StateCounter(enc)
    modes = []
    for memory, region, good, advance in _mode_sets(game, result):
        decide = decide_builder.build_per_part(
            [region, *good], lambda reached: _part_decision(enc, labels, reached, counter)
        ) or P.Leaf(labels[0] if labels else 0)
        # A mode (F, p) is consulted only in states whose own reach goals are within F.
        care = g.domain
        for i, r in enumerate(result.reach_sets):
            if not memory[0] >> i & 1:
                care &= ~r
        # Where only the domain is cared for, the tree of [R, ¬R] is that of [R, care ∧ ¬R]
        # (a tree reads valid patterns only) and ¬R's exits are R's, complemented.
        region_tree = region_builder.build(
            [region, ~region if care == g.domain else care & ~region]) or P.Leaf(0)
        modes.append(P.MemoryMode(memory, decide, region_tree, advance))
    objective = game.objective()
    stats: dict[str, object] = {"extract_s": time.monotonic() - t0, "modes": len(modes)}
    return P.MemoryPolicy(tuple(modes), "symbolic", tuple(goal.name for goal in objective.reach),
                          tuple(goal.name for goal in objective.recurrence), objective.infinite,
                          enc.count(result.region), stats)


def explain_gr1(game: Game, result: Gr1Result) -> list[str]:
    """Why a GR(1) spec is unrealizable, in the spec's names: a losing initial state and what
    the environment keeps from the robot there (the fuller explanation is `tmpc explain`)."""
    objective = game.objective()
    lines = []
    state = result.losing_initial
    if state is not None:
        shown = describe_state(game, state, "inline")
        lines.append(f"the environment wins from the initial state {shown}")
    safe = state is not None and result.enc.contains(result.game.safe, state)
    if state is not None and not safe:
        lines.append("a requirement is already broken there")
    else:
        wanted = [f"`{goal.name}` once" for goal in objective.reach]
        wanted += [f"`{goal.name}` again and again" for goal in objective.recurrence]
        fair = " and ".join(f"`{a.name}`" for a in objective.fairness)
        what = ", ".join(wanted) if wanted else "the goals"
        lines.append(
            "whatever the robot does, the environment can keep it from meeting " + what
            + " or make it break a requirement"
            + (f", while meeting {fair} again and again" if fair else ""))
    return lines
