"""The symbolic engine (`--engine symbolic`): a complete solver whose cost follows the game's
structure, not its state count (Game -> SymbolicResult -> Policy or explanation).

Layers, bottom up:
- `encoding`: the state's bits as BDD variables (dd.cudd), tables and expressions as BDDs;
- `transitions`: the game's rules as BDDs (robot relation, per-member steps);
- `fixpoint`: `cpre`, `attractor` (layers and successor predicates kept), `greatest`;
- `solve`: the reach objective, with an early exit once every initial state is won;
- `strategy`: a winning `Policy` from the layers (a separate call), checked on the sets;
- `explain`: why a spec is unrealizable, the exact engine's explanation read off our sets.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

from tmpdsl.game.game import Game, State
from tmpdsl.synth.symbolic.solve import LimitExceeded, SymbolicResult, solve
from tmpdsl.synth.symbolic.strategy import PolicyCheckError, extract_policy

if TYPE_CHECKING:
    from tmpdsl.synth.exact import ExactResult


class _Membership:
    """What `exact.explain` reads of a result: the losing initial state and whether a state
    is won (one walk down the region's BDD; the rank itself is not needed there)."""

    def __init__(self, result: SymbolicResult):
        self.losing_initial = result.losing_initial
        self._result = result

    def rank(self, state: State) -> int | None:
        return 0 if self._result.enc.contains(self._result.region, state) else None


def explain(game: Game, result: SymbolicResult) -> list[str]:
    """Why the spec is unrealizable, in the spec's names ([] if realizable): from the least
    safe losing initial state, the environment's answers that keep the robot outside W."""
    from tmpdsl.synth import exact

    if result.realizable:
        return []
    return exact.explain(game, cast("ExactResult", _Membership(result)))


__all__ = ["LimitExceeded", "PolicyCheckError", "SymbolicResult", "explain", "extract_policy", "solve"]
