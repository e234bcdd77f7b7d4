"""What `tmpc verify` prints about a verdict, in the spec's names: what a verified
controller was shown to do, and the first losing play of a failed one (a lasso for a
cycle: the stem from an initial state, then the cycle the play repeats forever).

Reach games checked without memory keep the wording and layout they have always had.
"""

from __future__ import annotations

from tmpdsl.game.game import Game
from tmpdsl.verify.common import Verdict
from tmpdsl.verify.states import describe_play


def _names(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def verified_claim(game: Game, verdict: Verdict) -> str:
    """What every play was checked to do: "stays safe and reaches the goal" for a reach
    game; for a GR(1) objective its goals and the fairness it relies on."""
    objective = game.objective()
    if not objective.is_gr1:
        return "stays safe and reaches the goal"
    reach = [g.name for g in objective.reach]
    recurrence = [g.name for g in objective.recurrence]
    if not objective.infinite:
        return f"stays safe and meets {'goal' if len(reach) == 1 else 'goals'} {_names(reach)}"
    parts = []
    if recurrence:
        parts.append(f"meets {_names(recurrence)} again and again")
    if reach:
        parts.append(f"meets {_names(reach)} at least once")
    claim = "stays safe forever" + (" and " + " and ".join(parts) if parts else "")
    fairness = [a.name for a in objective.fairness]
    if fairness:
        claim += f" whenever the environment is fair ({_names(fairness)} again and again)"
    return claim


def checked_what(verdict: Verdict) -> str:
    """How the closed loop was explored, for the verdict line."""
    if verdict.details.get("method") == "set-based":
        how = "set-based, exhaustive"
    else:
        how = "state by state, exhaustive"
    if verdict.details.get("memory"):
        how += ", with the controller's memory"
    return how


def failure_lines(game: Game, verdict: Verdict) -> list[str]:
    """The losing play under its heading."""
    start = verdict.details.get("cycle_start")
    if isinstance(start, int):
        goal = verdict.details.get("goal")
        heading = ("losing play (state -> the controller's action): a stem from an initial "
                   "state, then a cycle it repeats forever"
                   + (f" without meeting {goal}" if isinstance(goal, str) else "") + ":")
        return [heading, *describe_play(game, verdict.play, start)]
    return ["first losing play (state -> the controller's action):",
            *describe_play(game, verdict.play)]


__all__ = ["checked_what", "failure_lines", "verified_claim"]
