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
  and their numbers become repair knobs (bisected, each value decided as below).

Initial states are evaluated on the grid of candidates (the robot's start, each agent
member's allowed starts) at once with the vectorized evaluator, up to `MAX_INITIAL`
candidates; beyond that only the engine's one losing initial state is known. The same grid
decides a restriction of `initially` without another solve (`InitialGrid.verdict`): the
assumptions shape the initial states only, never the game's moves, so a restricted spec is
realizable exactly when every initial state it keeps is won in the spec's own game.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tmpdsl.game.describe import describe_state
from tmpdsl.game.game import Game, State
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.source import Span
from tmpdsl.syntax import ast

MAX_INITIAL = 50_000  # candidate initial states (before the assumptions) evaluated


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


def candidate_choices(game: Game) -> tuple[tuple[int, ...], ...]:
    """Per component, the indices an initial state may have before the assumptions."""
    fixed = dict(game.init_robot)
    allowed = dict(game.init_members)
    return tuple((fixed[c],) if c in fixed else tuple(allowed[c]) if c in allowed else (0,)
                 for c in range(len(game.components)))


class InitialGrid:
    """The candidate initial states of a solved game as a grid (one axis per component),
    which of them are lost, and the initial states of games that differ from it only there."""

    def __init__(self, game: Game, wins: Callable[[State], bool], ranks: np.ndarray | None):
        """`ranks`: the exact engine's ranks in game order (65535 outside the winning
        region), read at once; else `wins` is asked state by state, as needed."""
        self.game = game
        self.choices = candidate_choices(game)
        self.count = math.prod(len(c) for c in self.choices)
        self._wins = wins
        self._index = np.ix_(*[np.asarray(c, dtype=np.intp) for c in self.choices])
        self._lost = None if ranks is None else np.asarray(ranks[self._index] == np.iinfo(np.uint16).max)

    def initial(self, game: Game) -> np.ndarray:
        """Which candidates are initial states of `game` (a bool array over the grid)."""
        vec = Vectorizer(game)
        shape = tuple(len(c) for c in self.choices)
        mask = vec.boolean_at(game.initially, self._index) & vec.boolean_at(game.env_invariant, self._index)
        return np.broadcast_to(mask, shape)

    def lost(self, mask: np.ndarray) -> np.ndarray:
        """The candidates of `mask` the robot loses from (a bool array over the grid)."""
        if self._lost is not None:
            lost: np.ndarray = mask & self._lost
            return lost
        out = np.zeros(mask.shape, dtype=bool)
        for where in np.argwhere(mask):
            state = tuple(self.choices[c][int(i)] for c, i in enumerate(where))
            out[tuple(where)] = not self._wins(state)
        return out

    def verdict(self, game: Game) -> str | None:
        """The verdict on `game`, the spec with other `initially` numbers (None: not the
        same game apart from its initial states; let the engine decide)."""
        if (game.components != self.game.components or candidate_choices(game) != self.choices
                or game.env_invariant != self.game.env_invariant):
            return None
        mask = self.initial(game)
        if not mask.any():
            return "spec_error"  # no initial state left: not a spec
        return "unrealizable" if self.lost(mask).any() else "realizable"


def initial_analysis(game: Game, tree: ast.Spec, losing_initial: State,
                     grid: InitialGrid | None) -> Initial:
    """`grid`: the game's initial grid (None: too many candidates to evaluate)."""
    example = describe_state(game, losing_initial, "inline")
    assumptions = initially_assumptions(tree)
    if grid is None:
        return Initial(None, None, example, assumptions)
    mask = grid.initial(game)
    return Initial(int(np.count_nonzero(mask)), int(np.count_nonzero(grid.lost(mask))), example, assumptions)


def initial_grid(game: Game, wins: Callable[[State], bool], ranks: np.ndarray | None) -> InitialGrid | None:
    """The game's initial grid, or None beyond `MAX_INITIAL` candidates."""
    if math.prod(len(c) for c in candidate_choices(game)) > MAX_INITIAL:
        return None
    return InitialGrid(game, wins, ranks)
