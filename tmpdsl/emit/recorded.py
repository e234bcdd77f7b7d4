"""An emitted controller module -> what it records of its compilation (`SPEC_PARAMS`), and
the `-D` overrides that rebuild the game it was compiled for.

`tmpc verify` and `tmpc simulate` take a controller's parameters from the controller, so a
controller compiled with `-D N=40` is checked against the N = 40 game without repeating the
`-D`; a `-D` that contradicts the recorded value is an error naming both values.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping, Sequence

from tmpdsl.tree import Record, record

Number = int | float


def recorded_params(controller_text: str) -> dict[str, Number] | None:
    """The module's `SPEC_PARAMS`, read from its text without running it (a controller
    file is not trusted: `verify` runs it in a child process only), or None when the
    module does not record them (an older tmpc) or is not valid Python."""
    try:
        tree = ast.parse(controller_text)
    except (SyntaxError, ValueError):
        return None
    for node in tree.body:
        target: ast.expr | None = node.target if isinstance(node, ast.AnnAssign) else None
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
        if isinstance(target, ast.Name) and target.id == "SPEC_PARAMS":
            assert isinstance(node, (ast.Assign, ast.AnnAssign))
            try:
                params = ast.literal_eval(node.value) if node.value is not None else None
            except ValueError:
                return None
            if not isinstance(params, dict):
                return None
            return {
                str(name): value
                for name, value in params.items()
                if isinstance(value, (int, float)) and not isinstance(value, bool)
            }
    return None


def override_text(value: Number) -> str:
    """A parameter value as `-D` text that reads back to the same number."""
    return str(value) if isinstance(value, int) else repr(float(value))


@record
class Reconciled(Record):
    overrides: tuple[tuple[str, str], ...]  # the recorded values the user did not give
    conflicts: tuple[str, ...]  # one message per -D that contradicts the controller


def reconcile(recorded: Mapping[str, Number], folded: Mapping[str, Number],
              given: Sequence[str]) -> Reconciled:
    """`folded`: the spec's parameters with the user's `-D` (names `given`) applied.
    Parameters the spec no longer declares are left out (the source differs anyway, and
    `SPEC_SHA256` says so)."""
    conflicts = tuple(
        f"-D {name}={override_text(folded[name])} contradicts the controller, compiled with "
        f"{name} = {override_text(value)}"
        for name, value in recorded.items()
        if name in given and name in folded and folded[name] != value
    )
    overrides = tuple(
        (name, override_text(value))
        for name, value in recorded.items()
        if name in folded and name not in given
    )
    return Reconciled(overrides, conflicts)
