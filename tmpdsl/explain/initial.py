"""The initial states in an unrealizable spec (Game, a solved game -> Initial): how many the
robot loses from, and whether restricting the `initially` assumptions can help.

What relaxing `initially` means here: leaving an `assume initially` out enlarges the initial
states, which only helps the environment, so a minimal core never needs one (the core is
found with them kept, and stays unrealizable with them all left out). The direction that
matters is the other one: restricting the initial states repairs the spec exactly when some
initial state is won. So:

- every initial state lost: no restriction of `initially` helps (the core's statements must
  change);
- some won, some lost: the `assume initially` statements are named as the place to restrict
  (notes at their lines), with the count and one losing initial state in the spec's names,
  and their numbers become repair knobs (bisected, each value re-decided by the engine).

Initial states are enumerated (`semantics.initial_states`) up to `MAX_INITIAL` candidates;
beyond that only the engine's one losing initial state is known.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from tmpdsl.game import semantics as sem
from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.source import Span
from tmpdsl.syntax import ast

MAX_INITIAL = 50_000  # candidate initial states (before the assumptions) enumerated


@dataclass(frozen=True)
class Initial:
    total: int | None  # initial states (None: too many to enumerate)
    losing: int | None
    example: str  # one losing initial state, in the spec's names
    assumptions: tuple[tuple[str, Span, int], ...]  # `assume initially`: (name, span, decl index)

    @property
    def restrictable(self) -> bool:
        """Some initial state is won: restricting the initial states can repair the spec."""
        return self.total is not None and self.losing is not None and 0 < self.losing < self.total

    @property
    def text(self) -> str:
        if self.total is None or self.losing is None:
            return f"the robot loses from {self.example} (too many initial states to count)"
        if not self.restrictable:
            return (f"the robot loses from every initial state ({self.total:,}, e.g. {self.example}): "
                    "no restriction of `initially` helps")
        where = (", ".join(f"`{n}` (line {s.line})" for n, s, _ in self.assumptions)
                 if self.assumptions else "a new `assume NAME: initially E`")
        return (f"the robot loses from {self.losing:,} of {self.total:,} initial states "
                f"(e.g. {self.example}) and wins from the others: restrict them with {where}")


def initially_assumptions(tree: ast.Spec) -> tuple[tuple[str, Span, int], ...]:
    return tuple((d.name.ident, d.span, i) for i, d in enumerate(tree.decls)
                 if isinstance(d, ast.AssumeDecl) and d.kind == "initially")


def initial_analysis(game: Game, tree: ast.Spec, losing_initial: State,
                     wins: Callable[[State], bool]) -> Initial:
    example = describe_state(game, losing_initial, "inline")
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    candidates = math.prod(len(allowed[c]) if c in allowed else 1
                           for c in range(len(game.components)) if c not in fixed)
    assumptions = initially_assumptions(tree)
    if candidates > MAX_INITIAL:
        return Initial(None, None, example, assumptions)
    states = sem.initial_states(game)
    losing = sum(1 for s in states if not wins(s))
    return Initial(len(states), losing, example, assumptions)
