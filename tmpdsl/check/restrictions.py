"""Pass: what the language allows but the compiler does not take yet (E0503 and kin).

These restrictions belong to the checker, not to the game lowering, so that `tmpc check`, the
language server and the compile always agree on which specs are refused, with the same span.
`game/lower.py` only asserts them.

Each restriction is one rule in `RULES`: a function from the checked state to the problems it
finds. Lifting a restriction (when an engine learns the construct) is deleting its rule here
and the matching assert in `game/lower.py`; nothing else refers to a rule.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from tmpdsl import errors
from tmpdsl.check.state import CheckState
from tmpdsl.source import Span
from tmpdsl.syntax import ast


@dataclass(frozen=True, slots=True)
class Refusal:
    """One construct the compiler refuses, where it is written."""

    code: str
    message: str
    span: Span


Rule = Callable[[CheckState], Iterator[Refusal]]


def one_goal(state: CheckState) -> Iterator[Refusal]:
    """The game has one reach objective: a second goal is refused (lifted by GR(1) goals)."""
    goals = [d for d in state.tree.decls if isinstance(d, ast.GoalDecl)]
    if len(goals) > 1:
        yield Refusal(errors.UNSUPPORTED,
                      "several goals are not supported yet: conjoin them, or order them with "
                      "robot variables", goals[1].span)


def no_recurrence(state: CheckState) -> Iterator[Refusal]:
    """`goal NAME: always eventually E` needs a GR(1) engine (lifted by recurrence goals)."""
    for decl in state.tree.decls:
        if isinstance(decl, ast.GoalDecl) and decl.kind != "eventually":
            yield Refusal(errors.UNSUPPORTED,
                          "`always eventually` (recurrence) goals are not supported yet",
                          decl.span)


def no_fairness(state: CheckState) -> Iterator[Refusal]:
    """`assume NAME: always eventually E` is parsed, checked and lowered (Game.fairness, and
    the reference `semantics.solve_gr1`), but the compile pipeline does not take it yet."""
    for decl in state.tree.decls:
        if isinstance(decl, ast.AssumeDecl) and decl.kind == "always eventually":
            yield Refusal(errors.UNSUPPORTED,
                          "`always eventually` (fairness) assumptions are not supported yet",
                          decl.span)


def one_outline(state: CheckState) -> Iterator[Refusal]:
    """The game tracks one outline automaton; several would need their product."""
    outlines = [d for d in state.tree.decls if isinstance(d, ast.OutlineDecl)]
    if len(outlines) > 1:
        yield Refusal(errors.OUTLINE_ERROR,
                      "only one outline per spec is supported; combine them into one",
                      outlines[1].span)


RULES: tuple[Rule, ...] = (
    one_goal,
    no_recurrence,
    no_fairness,
    one_outline,
)


def check_restrictions(state: CheckState, rules: tuple[Rule, ...] = RULES) -> None:
    for rule in rules:
        for refusal in rule(state):
            state.diags.error(refusal.code, refusal.message, refusal.span)
