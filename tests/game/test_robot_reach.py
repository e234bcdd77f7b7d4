"""The vacuity check's reach of the robot's parts (`vacuity._robot_reach`, issue #13: one
numpy step per move instead of a Python step per part and move) reaches the same parts and
sees the same moves as the breadth-first loop it replaced, kept here as the reference, on
the fixture specs and random games with and without outlines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.support.random_games import random_games
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game import vacuity
from tmpdsl.source import Source

ROOT = Path(__file__).resolve().parents[2]


def _reference_reach(shape, start, enabled, targets, robot, outline):
    """The breadth-first loop over robot parts that `_robot_reach` replaced."""
    seen = np.zeros(shape, dtype=bool)
    seen[start] = True
    frontier = [start]
    move_seen = [False] * len(enabled)
    guard_seen = [False] * len(enabled)
    while frontier:
        nxt = []
        for part in frontier:
            for k in range(len(enabled)):
                if not enabled[k][part]:
                    continue
                guard_seen[k] = True
                new = list(part)
                if outline is not None:
                    q = part[robot.index(outline.component)]
                    if (q, k) not in outline.delta:
                        continue
                    new[robot.index(outline.component)] = outline.delta[(q, k)]
                move_seen[k] = True
                for pos, idx, _ in targets[k]:
                    new[pos] = int(idx[part])
                t = tuple(new)
                if not seen[t]:
                    seen[t] = True
                    nxt.append(t)
        frontier = nxt
    return seen, guard_seen, move_seen


@pytest.fixture
def compared(monkeypatch):
    """Every `_robot_reach` call checked against the reference; the calls counted."""
    calls = []
    fast = vacuity._robot_reach

    def both(shape, start, enabled, targets, robot, outline):
        got = fast(shape, start, enabled, targets, robot, outline)
        want = _reference_reach(shape, start, enabled, targets, robot, outline)
        assert got is not None
        assert np.array_equal(got[0], want[0])
        assert got[1] == want[1] and got[2] == want[2]
        calls.append((int(want[0].sum()), sum(want[2]), outline is not None))
        return got

    monkeypatch.setattr(vacuity, "_robot_reach", both)
    return calls


@pytest.mark.parametrize("spec, overrides", [
    ("specs/room.tmp", (("chefs", "1"), ("N", "8"))),
    ("specs/kitchen.tmp", (("N", "10"),)),
    ("specs/kitchen_energy.tmp", (("N", "10"),)),
    ("specs/warehouse.tmp", ()),
    ("examples/yard.tmp", ()),
])
def test_fixture_specs_reach_the_same_parts(compared, spec, overrides):
    result = compile_spec(Source.from_file(ROOT / spec),
                          CompileOptions(overrides=overrides, until="lower", use_cache=False))
    assert result.game is not None
    vacuity.check_vacuity(result.game)
    assert len(compared) == 1 and compared[0][0] > 1 and compared[0][1] > 0


def test_random_games_reach_the_same_parts(compared):
    for _, game in random_games(60, seed=500, extras=True):
        vacuity.check_vacuity(game)
    assert len(compared) >= 30, len(compared)
    assert any(outlined for _, _, outlined in compared)  # some with an outline
    assert any(parts > 1 for parts, _, _ in compared)
