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
"""

from __future__ import annotations

import itertools
import math
import random
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

from tmpdsl.game import semantics
from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State

Environment = Literal["random", "adversarial"]
Outcome = Literal["goal", "unsafe", "outside", "error", "disabled", "tracking", "steps",
                  "no_env_move"]


@dataclass(frozen=True)
class Round:
    state: State
    move: int | None  # the robot's move this round (None when the play ended here)
    path: tuple[tuple[float, ...], ...] = ()  # the motion the controller returned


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


def greedy_hostility(game: Game, module: types.ModuleType) -> Callable[[State], tuple[float, ...]]:
    """State -> how bad it is for the robot, from what one state shows (higher is worse):
    a broken requirement, then a state `module.Controller.decide` refuses as outside its
    winning region, then the agents' nearness to the robot (minus the smallest distance)."""
    outside = getattr(module, "OutsideWinningRegion", None)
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
            return (2.0, 0.0)
        if semantics.is_goal(game, state):
            return (-1.0, 0.0)
        refused = 0.0
        if outside is not None:
            try:
                module.Controller.decide(game.state_mapping(state))
            except outside:
                refused = 1.0
            except Exception:  # noqa: BLE001, S110 - a controller that raises is judged when it plays
                pass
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
             progress: Callable[[int], None] | None = None) -> Trace:
    """Play `module.Controller` against the environment for at most `steps` rounds;
    `progress(k)` is called as round k starts."""
    rng = random.Random(seed)
    score: Callable[[State], object] | None = None
    if env == "adversarial":
        score = rank if rank is not None else greedy_hostility(game, module)

    def pick(options: Sequence[State]) -> State:
        if score is None:
            return rng.choice(options)
        scores = [score(s) for s in options]
        worst = max(scores)  # type: ignore[type-var]
        return rng.choice([s for s, v in zip(options, scores) if v == worst])

    moves = {(m.action, tuple(sorted(m.args))): i for i, m in enumerate(game.robot_moves)}
    robot_names = {c.name for c in game.components if c.owner in ("robot", "outline")}
    outside = getattr(module, "OutsideWinningRegion", None)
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
        mapping = game.state_mapping(state)
        tracked = dict(ctl.state)
        if any(tracked.get(k) != mapping[k] for k in robot_names if k in mapping):
            return end("tracking", f"the controller tracks {tracked!r}")
        observation = {k: v for k, v in mapping.items() if k not in robot_names}
        try:
            action = ctl.step(observation)
        except Exception as e:  # noqa: BLE001 - a controller's fault is an outcome
            if outside is not None and isinstance(e, outside):
                return end("outside", "the controller says the state is outside its winning region")
            return end("error", f"step raised {type(e).__name__}: {e}")
        if action is None:
            return end("error", "the controller stopped, but the goal does not hold")
        key = (getattr(action, "name", None), tuple(sorted(dict(getattr(action, "args", {})).items())))
        move = moves.get(key)  # type: ignore[arg-type]
        if move is None or semantics.robot_step(game, state, move) is None:
            return end("disabled", f"the controller plays {action!r}, which is not enabled here")
        succ = semantics.successors(game, state, move)
        path = tuple(tuple(c) for c in getattr(action, "path", ()) or ())
        rounds.append(Round(state, move, path))
        if not succ:
            return Trace(env, seed, tuple(rounds), "no_env_move",
                         "the environment has no move that keeps its assumptions")
        state = pick(succ)
    if semantics.is_goal(game, state) and semantics.is_safe(game, state):
        return end("goal", "the goal holds")
    return end("steps", f"no goal within {steps} rounds")


def describe_trace(game: Game, trace: Trace) -> list[str]:
    """The play in the spec's names, one line per round, and how it ended."""
    lines = []
    for k, r in enumerate(trace.rounds):
        text = f"{k:>3}: {describe_state(game, r.state)}"
        if r.move is not None:
            text += f"  -> {game.robot_moves[r.move].label}"
        lines.append(text)
    lines.append(f"{trace.outcome}: {trace.message}")
    return lines


__all__ = ["Round", "Trace", "describe_trace", "greedy_hostility", "hostile_ranks",
           "sample_initial_states", "simulate"]
