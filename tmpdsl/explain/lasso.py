"""The trap of an unrealizable GR(1) game (Game, Gr1Result -> Lasso -> Trap): one play of the
environment's winning strategy (`tmpdsl.synth.symbolic.gr1_counter`) against the robot's best
effort, told in the spec's names, and replayed on the game's own rules before it is told.

The robot's best effort, in each state: of its enabled moves, one the environment's strategy
does not answer by breaking a requirement, then one after which it can stay safe forever
whatever the environment does, then one whose answer meets the goal the
environment is keeping from holding, then the one whose place is fewest graph edges from a
place of that goal. The environment answers with its strategy (an answer it has already
played first, then one where the agents stay), so the play soon repeats a state of both
players' memories: a lasso, whose cycle misses the goal and meets every fairness assumption.
It may instead end at a broken requirement, or with the robot out of moves.

`check_lasso` replays a lasso on `tmpdsl.game.semantics` (the reference rules), independent
of the strategy that made it: an initial state, every move enabled, every answer a successor,
every state safe (the last one too, unless the play ends at a broken requirement), and for a
lasso a cycle back to its start that misses the goal and meets every fairness assumption.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from tmpdsl import model
from tmpdsl.explain.causes import goal_places_anywhere
from tmpdsl.explain.trap import (
    Holding,
    Round,
    Trap,
    broken,
    broken_text,
    hops_to,
    moves_text,
    nearest_member,
)
from tmpdsl.game import semantics as sem
from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.synth.symbolic.gr1_counter import CounterMemory, Gr1Counter

MAX_ROUNDS = 60


@dataclass(frozen=True)
class Lasso:
    """A play: states[k] --moves[k]--> states[k + 1]. A lasso ends where its cycle starts
    again (states[-1] == states[cycle_from])."""

    states: tuple[State, ...]
    moves: tuple[int, ...]
    ending: str  # "lasso" | "requirement" | "stuck" | "long"
    cycle_from: int | None
    missed: tuple[str, ...]  # the goal(s) the play keeps from holding
    # per round: (robot place blocked, robot place, answer) for moves toward the goal that
    # the environment answers by breaking a requirement
    blocked: tuple[tuple[int, int, State], ...] = ()


def _missed(game: Game, counter: Gr1Counter, flags: int, memory: CounterMemory) -> tuple[model.Goal, ...]:
    objective = game.objective()
    kind, which = counter.missed_goal(flags, memory)
    if kind == "reach":
        return tuple(g for i, g in enumerate(objective.reach) if not which >> i & 1)
    return (objective.recurrence[which],) if objective.recurrence else ()


def counter_lasso(game: Game, counter: Gr1Counter, start: State, max_rounds: int = MAX_ROUNDS,
                  choose: Callable[[State, list[int]], int] | None = None) -> Lasso:
    """The play of the environment's strategy against the robot's best effort from `start`
    (a losing initial state), see the module docstring. `choose(state, moves)`, when given,
    picks the robot's move instead (a memoryless policy: tests play many against it)."""
    places: dict[str, dict[int, int]] = {}

    def hops(goal: model.Goal | None) -> dict[int, int]:
        key = goal.name if goal is not None else ""
        if key not in places:
            goal_places = goal_places_anywhere(game, goal.body) if goal is not None else set()
            places[key] = hops_to(game, goal_places) if goal_places else {}
        return places[key]

    far = len(game.geometry.place_names) + 1
    states: list[State] = [start]
    moves: list[int] = []
    blocked: list[tuple[int, int, State]] = []
    flags = counter.flags_of(start)
    memory: CounterMemory = (0, 0)
    seen: dict[tuple[State, int, CounterMemory], int] = {}
    state = start
    missed = _missed(game, counter, flags, memory)
    for _ in range(max_rounds):
        if not sem.is_safe(game, state):
            return Lasso(tuple(states), tuple(moves), "requirement", None, tuple(g.name for g in missed),
                         tuple(blocked))
        key = (state, flags, memory)
        if key in seen:
            return Lasso(tuple(states), tuple(moves), "lasso", seen[key], tuple(g.name for g in missed),
                         tuple(blocked))
        seen[key] = len(states) - 1
        missed = _missed(game, counter, flags, memory)
        pursued = missed[0] if missed else None
        distance = hops(pursued)
        here = state[game.at]
        options = []
        played = frozenset(states)
        keeps_safe = counter.safe_moves(state)
        for mi in sem.enabled_moves(game, state):
            answer = counter.answer(state, flags, memory, mi, prefer=played)
            if answer is None:
                continue  # a correct strategy always answers an enabled move from its region
            target = game.robot_moves[mi].target_place
            place = here if target is None else target
            meets = pursued is not None and sem.holds(game, pursued.body, answer.state)
            options.append((answer.target == "unsafe", mi not in keeps_safe, not meets,
                            distance.get(place, far), mi, answer))
            if answer.target == "unsafe" and place != here and distance.get(place, far) < distance.get(here, far):
                blocked.append((place, here, answer.state))
        if not options:
            return Lasso(tuple(states), tuple(moves), "stuck", None, tuple(g.name for g in missed),
                         tuple(blocked))
        options.sort(key=lambda o: o[:5])
        mi, answer = options[0][4], options[0][5]
        if choose is not None:
            mi = choose(state, sorted(o[4] for o in options))
            answer = next(o[5] for o in options if o[4] == mi)
        moves.append(mi)
        state = answer.state
        states.append(state)
        new_flags = flags | counter.flags_of(state)
        # a new reach goal changes the level: the environment's memory starts again
        memory = answer.memory if new_flags == flags else (0, 0)
        flags = new_flags
    return Lasso(tuple(states), tuple(moves), "long", None, tuple(g.name for g in missed), tuple(blocked))


def _is_initial(game: Game, state: State) -> bool:
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    for comp, value in enumerate(state):
        if comp in fixed and value != fixed[comp]:
            return False
        if comp in allowed and value not in allowed[comp]:
            return False
        if comp not in fixed and comp not in allowed and value != 0:
            return False
    return sem.holds(game, game.initially, state) and sem.holds(game, game.env_invariant, state)


def check_lasso(game: Game, lasso: Lasso) -> list[str]:
    """What is wrong with the play on the reference rules (empty: it is a play of the game,
    and a lasso is fair for the environment and misses `lasso.missed`)."""
    problems = []
    states, moves = lasso.states, lasso.moves
    if not states or len(moves) != len(states) - 1:
        return ["the play's states and moves do not match"]
    if not _is_initial(game, states[0]):
        problems.append("the play does not start in an initial state")
    for k, (s, m) in enumerate(zip(states, moves)):
        if not sem.is_safe(game, s):
            problems.append(f"state {k} breaks a requirement before the end")
        if m not in sem.enabled_moves(game, s):
            problems.append(f"move {k} is not enabled")
        elif states[k + 1] not in sem.successors(game, s, m):
            problems.append(f"state {k + 1} is no answer to move {k}")
    last = states[-1]
    if lasso.ending == "requirement" and sem.is_safe(game, last):
        problems.append("the play ends at a broken requirement, but its last state is safe")
    if lasso.ending == "stuck" and (not sem.is_safe(game, last) or sem.enabled_moves(game, last)):
        problems.append("the robot is said to be stuck, but it has a move")
    if lasso.ending != "lasso":
        return problems
    c = lasso.cycle_from
    if c is None or states[c] != last or c == len(states) - 1:
        return problems + ["the lasso does not return to its cycle's start"]
    cycle = states[c:-1]
    objective = game.objective()
    flags = [0]
    for s in states:
        flags.append(flags[-1] | sem.reach_flags(game, s))
    if len(set(flags[c + 1:])) != 1:
        problems.append("a reach goal is met on the cycle")
    goals = {g.name: g for g in (*objective.reach, *objective.recurrence)}
    for name in lasso.missed:
        goal = goals.get(name)
        if goal is None:
            problems.append(f"no goal `{name}`")
        elif any(sem.holds(game, goal.body, s) for s in (states if goal.kind == "eventually" else cycle)):
            problems.append(f"goal `{name}` holds on the play")
    if not lasso.missed and objective.infinite:
        problems.append("the lasso names no goal it misses")
    for a in objective.fairness:
        if not any(sem.holds(game, a.body, s) for s in cycle):
            problems.append(f"fairness assumption `{a.name}` never holds on the cycle")
    return problems


def lasso_trap(game: Game, lasso: Lasso, agents: set[str] | None = None, checked: bool = False) -> Trap:
    """The lasso as the trap's numbered story, and what each agent (of `agents`, all when
    None) keeps to and blocks."""
    names = game.geometry.place_names
    rounds: list[Round] = []
    missed = " and ".join(f"`{n}`" for n in lasso.missed) or "the goal"
    fair = tuple(a.name for a in game.objective().fairness)
    n_moves = len(lasso.moves)
    for k, s in enumerate(lasso.states):
        number = k + 1
        if k < n_moves:
            mi = lasso.moves[k]
            label = game.robot_moves[mi].label
            nxt = lasso.states[k + 1]
            mark = " (the cycle starts here)" if lasso.cycle_from == k else ""
            text = f"at `{names[s[game.at]]}` the robot does {label}; {moves_text(game, s, nxt)}{mark}"
            if lasso.ending == "requirement" and k == n_moves - 1:
                text = (f"at `{names[s[game.at]]}` every move loses; the robot does {label}, "
                        f"{moves_text(game, s, nxt)}: " + broken_text(broken(game, nxt)))
                rounds.append(Round(number, s, label, nxt, text))
                break
            rounds.append(Round(number, s, label, nxt, text))
            continue
        if lasso.ending == "lasso":
            assert lasso.cycle_from is not None
            also = (f"; every fairness assumption ({', '.join(f'`{a}`' for a in fair)}) holds on it"
                    if fair else "")
            rounds.append(Round(number, s, None, None,
                                f"the state of round {lasso.cycle_from + 1} again: the environment "
                                f"repeats this cycle forever and {missed} never "
                                f"{'holds' if len(lasso.missed) < 2 else 'hold'}{also}"))
        elif lasso.ending == "stuck":
            rounds.append(Round(number, s, None, None,
                                f"at `{names[s[game.at]]}` the robot has no move and {missed} does not hold"))
        elif lasso.ending == "requirement":
            rounds.append(Round(number, s, None, None,
                                f"{describe_state(game, s, 'inline')}: " + broken_text(broken(game, s))))
    cells: dict[int, list[tuple[int, int]]] = {k: [] for k in range(len(game.members))}
    shown = lasso.states if lasso.cycle_from is None else lasso.states[lasso.cycle_from:]
    for s in shown:
        for k, m in enumerate(game.members):
            if m.col is not None and m.row is not None and (s[m.col], s[m.row]) not in cells[k]:
                cells[k].append((s[m.col], s[m.row]))
    blocks: dict[int, dict[str, set[str]]] = {k: {} for k in range(len(game.members))}
    for place, here, answer in lasso.blocked:
        who = nearest_member(game, answer, place)
        if who is not None:
            blocks[who].setdefault(names[place], set()).add(names[here])
    holdings = tuple(
        Holding(m.name, m.region, tuple(cells[k]),
                tuple((p, tuple(sorted(fs))) for p, fs in sorted(blocks[k].items())))
        for k, m in enumerate(game.members) if agents is None or m.agent in agents)
    return Trap(describe_state(game, lasso.states[0], "inline"), tuple(rounds), lasso.ending, holdings,
                lasso.cycle_from + 1 if lasso.cycle_from is not None else None,
                ", ".join(lasso.missed) or None, fair if lasso.ending == "lasso" else (), checked)


def with_agents(trap: Trap, game: Game, agents: set[str]) -> Trap:
    """The trap's holdings of the members of `agents` only."""
    keep = tuple(h for h, m in zip(trap.holdings, game.members) if m.agent in agents)
    return dataclasses.replace(trap, holdings=keep)
