"""Why a spec is unrealizable (Game, ExactResult -> lines of text in the spec's names).

From the least losing initial state, a few rounds of the environment's winning strategy:
whatever the robot does, an answer that keeps it outside the winning region or breaks a
requirement.
"""

from __future__ import annotations

from collections.abc import Callable

from tmpdsl.game import semantics as sem
from tmpdsl.game.describe import describe_state, format_value
from tmpdsl.game.game import Game, State
from tmpdsl.synth.exact.layout import ExactResult


def _inline(game: Game, state: State) -> str:
    return describe_state(game, state, "inline")


def _env_answer(game: Game, before: State, after: State) -> str:
    a, b = game.state_mapping(before), game.state_mapping(after)
    parts = []
    for mem in game.members:
        for key in [mem.name] + [game.components[c].name for c in mem.vars]:
            if key in b and a.get(key) != b[key]:
                parts.append(f"{key} -> {format_value(b[key])}")
            elif key == mem.name and key in b:
                parts.append(f"{key} stays at {format_value(b[key])}")
    return ", ".join(parts) if parts else "the environment does nothing"


def _broken(game: Game, state: State) -> list[str]:
    names = []
    for req in game.requires:
        try:
            if not sem.holds(game, req.body, state):
                names.append(req.name)
        except sem.EvalError:
            continue
    if not names and not sem.is_safe(game, state):
        names.append("a requirement")
    return names


# (state, robot move) -> (a losing answer, a losing answer that breaks a requirement, whether
# every answer loses): how an engine with its own sets answers without enumerating them.
Answers = Callable[[State, int], tuple[State | None, State | None, bool]]


def explain(game: Game, result: ExactResult, rounds: int = 4, max_moves: int = 6,
            scan_limit: int = 20000, answers_of: Answers | None = None) -> list[str]:
    """Why the spec is unrealizable: from `result.losing_initial`, a few rounds of the
    environment's winning strategy (whatever the robot does, an answer that keeps it outside
    the winning region or breaks a requirement), in the spec's names. [] if realizable.
    `answers_of` replaces the enumeration of the environment's answers (and `result.rank`)."""
    state = result.losing_initial
    if state is None:
        return []
    lines = [(f"from the initial state {_inline(game, state)} the environment can prevent "
             f"'{game.goal_name}' whatever the robot does:")]
    visited: set[State] = set()
    for rnd in range(1, rounds + 1):
        broken = _broken(game, state)
        if broken:
            lines.append(f"  round {rnd}: {_inline(game, state)} breaks "
                         + ", ".join(f"'{n}'" for n in broken))
            return lines
        moves = sem.enabled_moves(game, state)
        if not moves:
            lines.append(f"  round {rnd}: in {_inline(game, state)} no robot action is "
                         f"enabled and '{game.goal_name}' does not hold")
            return lines
        lines.append(f"  round {rnd}: in {_inline(game, state)}")
        answers: list[tuple[int, State, bool, bool]] = []
        for mi in moves:
            half = sem.robot_step(game, state, mi)
            if half is None:
                continue
            first_losing: State | None = None
            first_unsafe: State | None = None
            every = True  # every answer seen loses
            if answers_of is not None:
                first_losing, first_unsafe, every = answers_of(state, mi)
            for n_seen, t in enumerate(() if answers_of is not None else
                                       sem.env_successors(game, state, half)):
                if result.rank(t) is None:
                    if first_losing is None:
                        first_losing = t
                    if not sem.is_safe(game, t):
                        first_unsafe = t
                        break
                else:
                    every = False
                if n_seen >= scan_limit:  # huge answer sets: stop at a losing answer
                    every = False
                    if first_losing is not None:
                        break
            if first_losing is None:  # cannot happen outside W; kept as a guard for the reader
                continue
            pick = first_unsafe if first_unsafe is not None else first_losing
            answers.append((mi, pick, first_unsafe is not None, every and first_unsafe is None))
        for mi, t, is_unsafe, always in answers[:max_moves]:
            label = game.robot_moves[mi].label
            env = "whatever the environment does" if always and not is_unsafe else _env_answer(game, state, t)
            tail = (" and " + ", ".join(f"'{n}'" for n in _broken(game, t)) + " is broken"
                    if is_unsafe else f"; from {_inline(game, t)} the robot still cannot win")
            lines.append(f"    if the robot does {label}: {env}{tail}")
        if len(answers) > max_moves:
            lines.append(f"    (and likewise for the other {len(answers) - max_moves} robot actions)")
        survive = [(mi, t) for mi, t, lost_now, _ in answers if not lost_now]
        if not survive:
            lines.append("  every robot action is answered by a violation")
            return lines
        visited.add(state)
        fresh = [(mi, t) for mi, t in survive if t not in visited]
        if not fresh:
            lines.append("  the environment can repeat these answers forever")
            return lines
        mi, state = fresh[0]
        lines.append(f"  the play goes on after {game.robot_moves[mi].label}")
    lines.append(f"  ... and so on: the environment keeps the robot from '{game.goal_name}' forever")
    return lines


__all__ = ["explain"]
