"""What CEGIS answers for a GR(1) game (several goals, recurrence, fairness): a refusal.

Formula 1 proves one reach goal: a policy whose every move lowers a well-founded `round`
inside an invariant. Recurrence needs a policy per goal mode over a shared invariant and
fairness a waiting rule; CEGIS does neither yet (docs/cegis.md), so `--engine cegis` on a
GR(1) spec is a limit (exit 4) whose message names the first construct it does not take,
with its place in the spec, and the engines that do take it. It never answers for a
different objective (such as the reach goals' conjunction).
"""

from __future__ import annotations

from tmpdsl.game.game import Game
from tmpdsl.source import Span


def _at(span: Span) -> str:
    return f"line {span.line}, column {span.col}"


def refusal(game: Game) -> str:
    """The limit message for `--engine cegis` on a GR(1) game."""
    objective = game.objective()
    if objective.recurrence:
        goal = objective.recurrence[0]
        what = f"goal `{goal.name}` ({_at(goal.span)}) is `always eventually`"
    elif objective.fairness:
        assumption = objective.fairness[0]
        what = (f"assumption `{assumption.name}` ({_at(assumption.span)}) is "
                "`always eventually`")
    else:
        second = objective.reach[1]
        what = f"goal `{second.name}` ({_at(second.span)}) is a second goal"
    return (f"the CEGIS engine does not support GR(1) specs (several goals, `always eventually` "
            f"goals or assumptions) yet: {what}; use --engine exact, ranked or symbolic (or auto)")


__all__ = ["refusal"]
