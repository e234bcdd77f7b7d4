"""A real assigned to an integer variable is rounded down (LANGUAGE.md, *Expressions*): a cost
is never free. Every consumer of effects agrees: the reference semantics, the numpy
evaluators, the Z3 encoding and the emitted controller."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.controllers import stepped_values
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game import semantics as sem
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.source import Source

# Seven places 0.6 m apart in a line: 6 moves, 3.6 m. With rounding up (the old rule) every
# move was free and a battery of 3 sufficed; rounded down each move costs one unit.
CHAIN = """
workspace { bounds (0, 0) .. (6, 2) }
robot r {
  body disc 0.1
  roadmap none
  place p0 = (0.5, 1)
  place p1 = (1.1, 1)
  place p2 = (1.7, 1)
  place p3 = (2.3, 1)
  place p4 = (2.9, 1)
  place p5 = (3.5, 1)
  place p6 = (4.1, 1)
  link p0 -- p1
  link p1 -- p2
  link p2 -- p3
  link p3 -- p4
  link p4 -- p5
  link p5 -- p6
  start p0
  var battery: 0..BATTERY = BATTERY
  action move(to: place) { pre adjacent(to); eff at := to; battery -= length(to) }
}
goal there: eventually at == p6
require power: always battery > 0
"""


def _compile(battery: int, until: str = "emit", engine: str = "exact"):
    text = CHAIN.replace("BATTERY", str(battery))
    return compile_spec(Source(text, "chain.tmp"), CompileOptions(until=until, engine=engine,
                                                                    use_cache=False))


def _game():
    result = _compile(7, until="lower")
    assert result.game is not None, result.diagnostics
    return result.game


def _move_to(game, place: str) -> int:
    return next(i for i, m in enumerate(game.robot_moves) if m.args == (("to", place),))


def test_semantics_rounds_a_short_move_down():
    game = _game()
    start = sem.initial_states(game)[0]
    half = sem.robot_step(game, start, _move_to(game, "p1"))
    assert half is not None
    battery = game.component_index["battery"]
    assert game.components[battery].labels[half[battery]] == 6  # 7 - 0.6 = 6.4 -> 6


def test_numpy_evaluators_round_down():
    game = _game()
    move = game.robot_moves[_move_to(game, "p1")]
    battery = game.component_index["battery"]
    (value,) = [e for c, e in move.effects if c == battery]
    index, valid = Vectorizer(game).effect(battery, value)
    # at p0 (index 0) with a full battery (index 7): 7 - 0.6 = 6.4 rounds to 6
    state = [0] * len(game.components)
    state[battery] = 7
    at_start = tuple(0 if n == 1 else s for n, s in zip(index.shape, state))
    assert bool(valid[at_start]) and game.components[battery].labels[int(index[at_start])] == 6
    assert Vectorizer(game).python_value_at(value, state) == 6


@pytest.mark.parametrize("engine", ["exact", "cegis"])
def test_six_short_moves_need_six_units(engine):
    assert _compile(7, engine=engine).status == "realizable"
    # The exact engine proves 6 units too few; CEGIS can only fail to find a policy.
    assert _compile(6, engine=engine).status == ("unrealizable" if engine == "exact" else "limit")


def test_emitted_controller_rounds_down(tmp_path):
    result = _compile(7)
    assert result.status == "realizable" and result.controller is not None
    levels, ctl = stepped_values(tmp_path, result.controller, "chain_controller", "battery", 6)
    assert levels == [6, 5, 4, 3, 2, 1]
    assert ctl.state["at"] == "p6"
