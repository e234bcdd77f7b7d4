"""States and values in the spec's names (Game, State -> text), for every message that shows one.

Two styles, one formatter of values: a *trace* lists every component spaced out, one state
per line (`verify` and `simulate` traces: `at = dock, holding = false, chef = (1, 0)`); an
*inline* state sits inside a sentence of an explanation, compact and without the outline's
internal state (`at=dock, holding=false, chef[0]=(3, 4)`).
"""

from __future__ import annotations

from typing import Literal

from tmpdsl.game.game import Game, State

StateStyle = Literal["trace", "inline"]


def format_value(value: object) -> str:
    """A component's value as the spec writes it: `true`/`false`, `(col, row)`, a name, a number."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "(" + ", ".join(str(v) for v in value) + ")"
    return str(value)


def describe_state(game: Game, state: State, style: StateStyle = "trace") -> str:
    """`state` in the spec's names (`game.state_mapping`), in the given style."""
    mapping = game.state_mapping(state)
    if style == "inline":
        return ", ".join(f"{k}={format_value(v)}" for k, v in mapping.items() if k != "outline")
    return ", ".join(f"{k} = {format_value(v)}" for k, v in mapping.items())


__all__ = ["StateStyle", "describe_state", "format_value"]
