"""The symbolic engine (`--engine symbolic`): a complete solver whose cost follows the game's
structure, not its state count (Game -> SymbolicResult -> Policy or explanation).

Layers, bottom up:
- `encoding`: the state's bits as BDD variables (dd.cudd), tables and expressions as BDDs;
- `transitions`: the game's rules as BDDs (robot relation, per-member steps);
- `fixpoint`: `cpre` (incremental: `Predecessors` redoes only the robot parts where the
  target changed), `attractor` (layers and successor predicates kept), `greatest`, `gr1`;
- `solve`: the reach objective, with an early exit once every initial state is won;
- `strategy`: a winning `Policy` from the layers (a separate call), checked on the sets;
- `explain`: why a spec is unrealizable, the exact engine's explanation read off our sets.
"""

from __future__ import annotations

from tmpdsl.limits import LimitExceeded
from tmpdsl.synth.symbolic import dd_loader  # noqa: F401  (before any dd import: no networkx)
from tmpdsl.synth.symbolic.explain import explain
from tmpdsl.synth.symbolic.solve import SymbolicResult, solve
from tmpdsl.synth.symbolic.strategy import PolicyCheckError, extract_policy

__all__ = ["LimitExceeded", "PolicyCheckError", "SymbolicResult", "explain", "extract_policy", "solve"]
