"""Closed-loop simulation: a controller module + a Game + an environment -> a Trace.

The controller is driven the way embedding software drives it: one `Controller()` from the
start state, and each round `step(observation)` with the agents' part of the state. The
environment answers by the reference semantics, either at random (seeded) or as the most
hostile opponent: it picks the agents' start and every answer to maximize the exact
engine's rank (the number of rounds the best robot needs from there; a state outside the
winning region ranks highest), so a controller that can be beaten is beaten.
"""

from __future__ import annotations

import random
import types
from collections.abc import Callable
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


def simulate(game: Game, module: types.ModuleType, *, env: Environment = "random", steps: int = 50,
             seed: int = 0, rank: Callable[[State], float] | None = None) -> Trace:
    """Play `module.Controller` against the environment for at most `steps` rounds."""
    rng = random.Random(seed)
    if env == "adversarial" and rank is None:
        rank = hostile_ranks(game)

    def pick(options: list[State]) -> State:
        if env == "random" or rank is None:
            return rng.choice(options)
        worst = max(rank(s) for s in options)
        return rng.choice([s for s in options if rank(s) == worst])

    moves = {(m.action, tuple(sorted(m.args))): i for i, m in enumerate(game.robot_moves)}
    robot_names = {c.name for c in game.components if c.owner in ("robot", "outline")}
    outside = getattr(module, "OutsideWinningRegion", None)
    initial = semantics.initial_states(game)
    if not initial:
        return Trace(env, seed, (), "no_env_move", "the spec has no initial state")
    state = pick(initial)
    ctl = module.Controller()
    rounds: list[Round] = []

    def end(outcome: Outcome, message: str = "", move: int | None = None) -> Trace:
        rounds.append(Round(state, move))
        return Trace(env, seed, tuple(rounds), outcome, message)

    for _ in range(steps):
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


__all__ = ["Round", "Trace", "describe_trace", "hostile_ranks", "simulate"]
