"""The GR(1) kitchens of specs/ (patrol, kitchen_fair, kitchen_unfair, patrol_energy):
decided by the symbolic GR(1) solve from the parsed spec (the checker's restriction pass
left out), at N = 10.

- patrol.tmp: two recurrence goals (fetch at the sink, deliver at the dock): realizable;
- kitchen_fair.tmp: chefs free in FoodPrep, `assume breaks: always eventually chef in
  corner`: realizable;
- kitchen_unfair.tmp: the same without the assumption: unrealizable (a plain reach spec,
  and the reach engine agrees);
- patrol_energy.tmp: a reach goal, two recurrence goals and energy with a charger:
  realizable, and unrealizable without its `recharge` action (the battery runs down).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tmpdsl.check import PASSES, build_model, run_passes
from tmpdsl.check.restrictions import check_restrictions
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source
from tmpdsl.syntax.parse import parse
from tmpdsl.synth.symbolic import solve as solve_reach
from tmpdsl.synth.symbolic.gr1 import solve_gr1

SPECS = Path(__file__).resolve().parents[2] / "specs"


def _game(name: str, edit: tuple[str, str] = ("", "")) -> Game:
    source = Source.from_file(SPECS / name)
    if edit[0]:
        assert edit[0] in source.text
        source = Source(source.text.replace(edit[0], edit[1]), source.path)
    tree, diags = parse(source)
    assert tree is not None, diags
    state = run_passes(tree, source, [], tuple(p for p in PASSES if p is not check_restrictions))
    assert not state.diags.has_errors, [d.message for d in state.diags.sorted()]
    spec = build_model(state)
    return lower(spec, build_placement_graph(spec))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "realizable"), [
    ("patrol.tmp", True), ("kitchen_fair.tmp", True), ("kitchen_unfair.tmp", False),
    ("patrol_energy.tmp", True)])
def test_gr1_kitchens(name: str, realizable: bool) -> None:
    game = _game(name)
    assert solve_gr1(game).realizable == realizable
    if not game.is_gr1:
        assert solve_reach(game).realizable == realizable


@pytest.mark.slow
def test_patrol_energy_needs_its_charger() -> None:
    game = _game("patrol_energy.tmp", ("  action recharge { pre at == dock; eff energy := E }\n", ""))
    objective = game.objective()
    assert len(objective.reach) == 1 and len(objective.recurrence) == 2
    assert not solve_gr1(game).realizable
