"""The exact engine: a complete, vectorized solver of the game (`--engine exact`).

`solve(game)` computes the robot's attractor to safe goal states over the whole state space
with numpy boolean arrays, exploiting the game's structure. The package reads as the engine:

- `layout`: the (rows, cells) layout of the state space, the transition `Structure`, the
  window filter for the agents' cell moves, results and limits;
- `fixpoint`: the attractor and `solve` (ranks of the winning region);
- `extract`: a compact verified policy from the ranks;
- `explanation`: why a spec is unrealizable, in the spec's names;
- `check`: `check_policy`, any engine's policy verified exhaustively.

Callers use the package: `from tmpdsl.synth import exact; exact.solve(game)`.
"""

from tmpdsl.game.grid import window_filter
from tmpdsl.synth.exact import extract
from tmpdsl.synth.exact.check import PolicyCheck, check_policy
from tmpdsl.synth.exact.explanation import explain
from tmpdsl.synth.exact.fixpoint import solve
from tmpdsl.synth.exact.layout import (
    INF,
    ExactResult,
    Layout,
    LimitExceeded,
    Structure,
    available_memory,
    estimate_bytes,
)

__all__ = [
    "INF",
    "ExactResult",
    "Layout",
    "LimitExceeded",
    "PolicyCheck",
    "Structure",
    "available_memory",
    "check_policy",
    "estimate_bytes",
    "explain",
    "extract",
    "solve",
    "window_filter",
]
