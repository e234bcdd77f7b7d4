"""Closed-loop simulation: a controller module + a Game + an environment -> a Trace.

The controller is driven the way embedding software drives it: one `Controller()` from the
start state, and each round `step(observation)` with the agents' part of the state. The
environment answers by the reference semantics, either at random (seeded) or as a hostile
opponent. Given `rank` (`hostile_ranks`: the exact engine's rank, the number of rounds the
best robot needs from there, a state outside the winning region ranking highest) it picks
the agents' start and every answer to maximize it, so a controller that can be beaten is
beaten; ranking every state costs a full solve, so without `rank` the opponent is greedy
and ranks only the answers it has (`greedy_hostility`): a requirement broken first, then a
state the controller says it cannot win from, then agents as close to the robot as they
can get.

A game's initial states are a product of every agent's start cells: for a large product
the start is drawn by rejection sampling (uniform over the initial states), so a play
starts at once instead of after enumerating millions of states.

GR(1) objectives (several goals, recurrence, fairness) and controllers with memory: the
controller's `memory` is carried from step to step as `step` updates it (and recorded in
each round), the reach goals met so far are tracked, and a play with recurrence goals or
fairness never ends on a goal: it runs its `steps` and reports how often each goal held.
The `fair` environment is the random one made fair: an `always eventually` assumption that
has not held in the last `fair_within` states (K) is forced on the next answer whenever
some answer satisfies it (the most overdue assumption first; among the answers left, a
uniform choice). The adversary applies the same rule, so its plays are fair too and a
patrol that stalls is the controller's fault. An assumption no answer can satisfy stays
overdue until one can.
"""

from __future__ import annotations

import itertools
import math
import random
import types
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Literal

from tmpdsl import model
from tmpdsl.game import semantics
from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.verify.common import describe_memory

Environment = Literal["random", "adversarial", "fair"]
FAIR_WITHIN = 10  # K: an assumption not held in the last K states is forced when it can be
Outcome = Literal["goal", "unsafe", "outside", "error", "disabled", "tracking", "steps",
                  "no_env_move"]


@dataclass(frozen=True)
class Round:
    state: State
    move: int | None  # the robot's move this round (None when the play ended here)
    path: tuple[tuple[float, ...], ...] = ()  # the motion the controller returned
    memory: Hashable = None  # the controller's memory as the round starts (with memory only)
    # The fairness rule's work on the answer to this round: the names of the assumptions
    # it forced, "toward NAME" where no answer met an overdue NAME and it headed for it.
    forced: tuple[str, ...] = ()


@dataclass(frozen=True)
class Trace:
    env: Environment
    seed: int
    rounds: tuple[Round, ...]
    outcome: Outcome
    message: str = ""

    @property
    def won(self) -> bool:
        return self.outcome == "goal"


def hostile_ranks(game: Game) -> Callable[[State], float]:
    """State -> the exact engine's rank (inf outside the winning region)."""
    from tmpdsl.synth import exact

    result = exact.solve(game, extract=False)

    def rank(state: State) -> float:
        r = result.rank(state)
        return float("inf") if r is None else float(r)

    return rank


ENUMERATE_STARTS = 20_000  # start products up to this size are enumerated exactly
START_SAMPLES = 64  # initial states the greedy opponent draws to pick its start from
SAMPLE_TRIES = 200_000  # rejection-sampling draws before falling back to enumeration


def greedy_hostility(game: Game, module: types.ModuleType,
                     memory: Callable[[], Hashable] | None = None
                     ) -> Callable[[State], tuple[float, ...]]:
    """State -> how bad it is for the robot, from what one state shows (higher is worse):
    a broken requirement, then a state `module.Controller.decide` refuses as outside its
    winning region (asked with `memory()`, the controller's memory now, when it has
    memory), then, for a GR(1) objective, the fewer goals holding the better, then the
    agents' nearness to the robot (minus the smallest distance)."""
    outside = getattr(module, "OutsideWinningRegion", None)
    gr1 = game.is_gr1
    goals = [g.body for g in game.objective().recurrence + game.objective().reach]
    members = [m for m in game.members if m.col is not None and m.row is not None]

    def nearness(state: State) -> float:
        x, y = game.geometry.place_xy[state[game.at]]
        best = math.inf
        for m in members:
            assert m.col is not None and m.row is not None and m.region is not None
            col = game.components[m.col].labels[state[m.col]]
            row = game.components[m.row].labels[state[m.row]]
            assert isinstance(col, int) and isinstance(row, int)
            cx, cy = game.geometry.cell_xy(m.region, col, row)
            best = min(best, math.hypot(cx - x, cy - y))
        return -best if members else 0.0

    def hostility(state: State) -> tuple[float, ...]:
        if not semantics.is_safe(game, state):
            return (2.0, 0.0) if not gr1 else (2.0, 0.0, 0.0)
        if not gr1 and semantics.is_goal(game, state):
            return (-1.0, 0.0)
        refused = 0.0
        if outside is not None:
            try:
                if memory is not None and memory() is not None:
                    module.Controller.decide(game.state_mapping(state), memory())
                else:
                    module.Controller.decide(game.state_mapping(state))
            except outside:
                refused = 1.0
            except Exception:  # noqa: BLE001, S110 - a controller that raises is judged when it plays
                pass
        if gr1:
            held = sum(semantics.holds(game, g, state) for g in goals)
            return (refused, -float(held), nearness(state))
        return (refused, nearness(state))

    return hostility


def _start_choices(game: Game) -> list[tuple[int, ...]]:
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    return [(fixed[i],) if i in fixed else allowed.get(i, (0,)) for i in range(len(game.components))]


def _is_initial(game: Game, state: State) -> bool:
    return semantics.holds(game, game.initially, state) and \
        semantics.holds(game, game.env_invariant, state)


def sample_initial_states(game: Game, rng: random.Random, count: int) -> list[State]:
    """`count` initial states drawn uniformly (with replacement), or every one of them when
    the product of the start choices is small; [] if the spec has no initial state."""
    choices = _start_choices(game)
    if math.prod(len(c) for c in choices) <= ENUMERATE_STARTS:
        return semantics.initial_states(game)
    found: list[State] = []
    for _ in range(SAMPLE_TRIES):
        state = tuple(rng.choice(c) for c in choices)
        if _is_initial(game, state):
            found.append(state)
            if len(found) == count:
                return found
    if found:
        return found
    # The assumptions exclude almost every start: enumerate (slow, but exact).
    return [s for s in itertools.product(*choices) if _is_initial(game, s)]


def simulate(game: Game, module: types.ModuleType, *, env: Environment = "random", steps: int = 50,
             seed: int = 0, rank: Callable[[State], float] | None = None,
             progress: Callable[[int], None] | None = None,
             fair_within: int = FAIR_WITHIN) -> Trace:
    """Play `module.Controller` against the environment for at most `steps` rounds;
    `progress(k)` is called as round k starts. `fair_within` is the `fair` (and
    adversarial) environment's K (see the module doc)."""
    if not game.is_gr1 and getattr(getattr(module, "Controller", None), "INITIAL_MEMORY",
                                   None) is None:
        return _simulate_reach(game, module, env=env, steps=steps, seed=seed, rank=rank,
                               progress=progress)
    return _simulate_gr1(game, module, env=env, steps=steps, seed=seed, rank=rank,
                         progress=progress, fair_within=fair_within)


def _choose(rng: random.Random, score: Callable[[State], object] | None,
            options: Sequence[State]) -> State:
    """A uniform choice among the options, or among those scoring highest."""
    if score is None:
        return rng.choice(options)
    scores = [score(s) for s in options]
    worst = max(scores)  # type: ignore[type-var]
    return rng.choice([s for s, v in zip(options, scores) if v == worst])


def _controller_round(game: Game, ctl: object, state: State, module: types.ModuleType,
                      stopped: str) -> tuple[int, tuple[tuple[float, ...], ...], Outcome | None, str]:
    """One round of the controller as embedding software drives it: its tracked robot state
    must be the state's, `step(observation)` gives the action. The move and the motion it
    returned, or (-1, (), the outcome that ends the play, why; `stopped` for a `None`)."""
    mapping = game.state_mapping(state)
    robot_names = {c.name for c in game.components if c.owner in ("robot", "outline")}
    tracked = dict(ctl.state)  # type: ignore[attr-defined]
    if any(tracked.get(k) != mapping[k] for k in robot_names if k in mapping):
        return -1, (), "tracking", f"the controller tracks {tracked!r}"
    observation = {k: v for k, v in mapping.items() if k not in robot_names}
    outside = getattr(module, "OutsideWinningRegion", None)
    try:
        action = ctl.step(observation)  # type: ignore[attr-defined]
    except MemoryError:
        raise  # the memory budget (exit 4), not the controller's fault
    except Exception as e:  # noqa: BLE001 - a controller's fault is an outcome
        if outside is not None and isinstance(e, outside):
            return -1, (), "outside", "the controller says the state is outside its winning region"
        return -1, (), "error", f"step raised {type(e).__name__}: {e}"
    if action is None:
        return -1, (), "error", stopped
    moves = {(m.action, tuple(sorted(m.args))): i for i, m in enumerate(game.robot_moves)}
    key = (getattr(action, "name", None), tuple(sorted(dict(getattr(action, "args", {})).items())))
    move = moves.get(key)  # type: ignore[arg-type]
    if move is None or semantics.robot_step(game, state, move) is None:
        return -1, (), "disabled", f"the controller plays {action!r}, which is not enabled here"
    return move, tuple(tuple(c) for c in getattr(action, "path", ()) or ()), None, ""


def _simulate_reach(game: Game, module: types.ModuleType, *, env: Environment, steps: int,
                    seed: int, rank: Callable[[State], float] | None,
                    progress: Callable[[int], None] | None) -> Trace:
    """A reach game and a memoryless controller: the play ends at the goal."""
    rng = random.Random(seed)
    score: Callable[[State], object] | None = None
    if env == "adversarial":
        score = rank if rank is not None else greedy_hostility(game, module)

    def pick(options: Sequence[State]) -> State:
        return _choose(rng, score, options)

    initial = sample_initial_states(game, rng, 1 if score is None else START_SAMPLES)
    if not initial:
        return Trace(env, seed, (), "no_env_move", "the spec has no initial state")
    state = pick(initial)
    ctl = module.Controller()
    rounds: list[Round] = []

    def end(outcome: Outcome, message: str = "", move: int | None = None) -> Trace:
        rounds.append(Round(state, move))
        return Trace(env, seed, tuple(rounds), outcome, message)

    for k in range(steps):
        if progress is not None:
            progress(k)
        if not semantics.is_safe(game, state):
            return end("unsafe", "a requirement is violated")
        if semantics.is_goal(game, state):
            return end("goal", "the goal holds")
        played = _controller_round(game, ctl, state, module,
                                   "the controller stopped, but the goal does not hold")
        move, path, outcome, message = played
        if outcome is not None:
            return end(outcome, message)
        succ = semantics.successors(game, state, move)
        rounds.append(Round(state, move, path))
        if not succ:
            return Trace(env, seed, tuple(rounds), "no_env_move",
                         "the environment has no move that keeps its assumptions")
        state = pick(succ)
    if semantics.is_goal(game, state) and semantics.is_safe(game, state):
        return end("goal", "the goal holds")
    return end("steps", f"no goal within {steps} rounds")


def _simulate_gr1(game: Game, module: types.ModuleType, *, env: Environment, steps: int,
                  seed: int, rank: Callable[[State], float] | None,
                  progress: Callable[[int], None] | None, fair_within: int) -> Trace:
    """A GR(1) objective or a controller with memory (see the module doc)."""
    rng = random.Random(seed)
    objective = game.objective()
    full = (1 << objective.flag_count) - 1
    fairness = objective.fairness
    ctl: object = None

    def current_memory() -> Hashable:
        return getattr(ctl, "memory", None)

    score: Callable[[State], object] | None = None
    if env == "adversarial":
        score = rank if rank is not None else greedy_hostility(game, module, current_memory)
    # Rounds since each fairness assumption last held (the state of this round included).
    waiting = [0] * len(fairness)
    forced: tuple[str, ...] = ()

    def pick(options: Sequence[State]) -> State:
        nonlocal forced
        forced = ()
        if env != "random":
            overdue = sorted((j for j in range(len(fairness)) if waiting[j] >= fair_within),
                             key=lambda j: (-waiting[j], j))
            for j in overdue:
                meeting = [s for s in options if semantics.holds(game, fairness[j].body, s)]
                if meeting:
                    options = meeting
                    forced += (fairness[j].name,)
                    continue
                # No answer meets it now: head for it (the answers nearest to a state
                # meeting it), and never score the answers while it is overdue.
                options = _nearest(game, options, fairness[j].body)
                forced += (f"toward {fairness[j].name}",)
                return rng.choice(options)
        return _choose(rng, score, options)

    initial = sample_initial_states(game, rng, 1 if score is None else START_SAMPLES)
    if not initial:
        return Trace(env, seed, (), "no_env_move", "the spec has no initial state")
    ctl = module.Controller()
    state = pick(initial)
    forced = ()
    rounds: list[Round] = []
    flags = 0

    def end(outcome: Outcome, message: str = "", move: int | None = None) -> Trace:
        rounds.append(Round(state, move, memory=current_memory()))
        return Trace(env, seed, tuple(rounds), outcome, message)

    for k in range(steps):
        if progress is not None:
            progress(k)
        if not semantics.is_safe(game, state):
            return end("unsafe", "a requirement is violated")
        flags |= semantics.reach_flags(game, state)
        if not objective.infinite and flags == full:
            return end("goal", "every goal has held")
        for j, a in enumerate(fairness):
            waiting[j] = 0 if semantics.holds(game, a.body, state) else waiting[j] + 1
        memory = current_memory()
        played = _controller_round(game, ctl, state, module,
                                   "the controller stopped, but the play goes on")
        move, path, outcome, message = played
        if outcome is not None:
            return end(outcome, message)
        succ = semantics.successors(game, state, move)
        if not succ:
            rounds.append(Round(state, move, path, memory))
            return Trace(env, seed, tuple(rounds), "no_env_move",
                         "the environment has no move that keeps its assumptions")
        nxt = pick(succ)
        rounds.append(Round(state, move, path, memory, forced))
        state = nxt
    if not semantics.is_safe(game, state):
        return end("unsafe", "a requirement is violated")
    flags |= semantics.reach_flags(game, state)
    if not objective.infinite and flags == full:
        return end("goal", "every goal has held")
    trace = end("steps", "")
    return Trace(env, seed, trace.rounds, "steps", _tally(game, trace.rounds, steps, flags))


STEER_BUDGET = 2_000  # states a fair environment explores to head for an overdue assumption


def _nearest(game: Game, options: Sequence[State], target: model.Expr) -> list[State]:
    """The options from which the agents alone (the robot staying as it is there) reach a
    state meeting `target` in the fewest rounds: a breadth-first search from every option at
    once, at most `STEER_BUDGET` states; every option when none is found within it."""
    origin: dict[State, int] = {s: i for i, s in reversed(list(enumerate(options)))}
    frontier = list(dict.fromkeys(options))
    while frontier and len(origin) < STEER_BUDGET:
        found = sorted({origin[s] for s in frontier if semantics.holds(game, target, s)})
        if found:
            return [options[i] for i in found]
        nxt = []
        for s in frontier:
            for t in semantics.env_successors(game, s, list(s)):
                if t not in origin:
                    origin[t] = origin[s]
                    nxt.append(t)
                    if len(origin) >= STEER_BUDGET:
                        break
            if len(origin) >= STEER_BUDGET:
                break
        frontier = nxt
    return list(options)


def _tally(game: Game, rounds: Sequence[Round], steps: int, flags: int) -> str:
    """How a play that ran its steps went: how often each goal held (the states where it
    holds), the reach goals not met, how often each fairness assumption held."""
    objective = game.objective()
    parts = []
    for g in objective.recurrence:
        n = sum(semantics.holds(game, g.body, r.state) for r in rounds)
        parts.append(f"{g.name} held {n} {'time' if n == 1 else 'times'}")
    missing = [g.name for i, g in enumerate(objective.reach) if not flags >> i & 1]
    met = [g.name for i, g in enumerate(objective.reach) if flags >> i & 1]
    if met:
        parts.append(f"{', '.join(met)} met")
    if missing:
        parts.append(f"{', '.join(missing)} not met yet")
    text = f"{steps} rounds played" + (": " + ", ".join(parts) if parts else "")
    fair = []
    for a in objective.fairness:
        n = sum(semantics.holds(game, a.body, r.state) for r in rounds)
        fair.append(f"{a.name} {n} {'time' if n == 1 else 'times'}")
    if fair:
        text += f"; the environment's assumptions held: {', '.join(fair)}"
    return text


def goals_holding(game: Game, state: State) -> list[str]:
    """The names of the GR(1) objective's goals (recurrence, then reach) holding in a state."""
    objective = game.objective()
    return [g.name for g in objective.recurrence + objective.reach
            if semantics.holds(game, g.body, state)]


def describe_trace(game: Game, trace: Trace) -> list[str]:
    """The play in the spec's names, one line per round, and how it ended."""
    lines = []
    gr1 = game.is_gr1
    for k, r in enumerate(trace.rounds):
        text = f"{k:>3}: {describe_state(game, r.state)}"
        if gr1 and (held := goals_holding(game, r.state)):
            text += f"  goals: {', '.join(held)}"
        if r.memory is not None:
            text += f"  [memory {describe_memory(game, r.memory)}]"
        if r.move is not None:
            text += f"  -> {game.robot_moves[r.move].label}"
        if r.forced:
            text += "  (fair: " + ", ".join(
                f"heading for {f.removeprefix('toward ')}" if f.startswith("toward ")
                else f"{f} forced" for f in r.forced) + ")"
        lines.append(text)
    lines.append(f"{trace.outcome}: {trace.message}")
    return lines


__all__ = ["FAIR_WITHIN", "Round", "Trace", "describe_trace", "goals_holding",
           "greedy_hostility", "hostile_ranks", "sample_initial_states", "simulate"]
