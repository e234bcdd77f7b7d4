"""Pass: what the language allows but the compiler does not take yet (E0503 and kin; today one
outline per spec, E0308).

These restrictions belong to the checker, not to the game lowering, so that `tmpc check`, the
language server and the compile always agree on which specs are refused, with the same span.
`game/lower.py` only asserts them.

Each restriction is one rule in `RULES`: a function from the checked state to the problems it
finds. Lifting a restriction (when an engine learns the construct) is deleting its rule here
and the matching assert in `game/lower.py`; nothing else refers to a rule.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from tmpdsl import errors
from tmpdsl.check.state import CheckState
from tmpdsl.source import Span
from tmpdsl.syntax import ast
from tmpdsl.tree import Record, record


@record
class Refusal(Record):
    """One construct the compiler refuses, where it is written."""

    code: str
    message: str
    span: Span


Rule = Callable[[CheckState], Iterator[Refusal]]


def one_outline(state: CheckState) -> Iterator[Refusal]:
    """The game tracks one outline automaton; several would need their product."""
    outlines = [d for d in state.tree.decls if isinstance(d, ast.OutlineDecl)]
    if len(outlines) > 1:
        yield Refusal(errors.OUTLINE_ERROR,
                      "only one outline per spec is supported; combine them into one",
                      outlines[1].span)


# GR(1) (several goals, `always eventually` goals and assumptions) was refused here until the
# compile took it (issue 14): its rules are gone. Whether an engine asked for with --engine
# decides GR(1) is not a matter of the spec but of the engine: `tmpdsl.synth.synthesize`
# answers "limit" (exit 4) with the reason for an engine that does not.
RULES: tuple[Rule, ...] = (
    one_outline,
)


def check_restrictions(state: CheckState, rules: tuple[Rule, ...] = RULES) -> None:
    for rule in rules:
        for refusal in rule(state):
            state.diags.error(refusal.code, refusal.message, refusal.span)
