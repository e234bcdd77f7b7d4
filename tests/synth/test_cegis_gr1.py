"""CEGIS on GR(1) games: a clean refusal (status "limit", exit 4 in the CLI) naming the
first construct it does not take and its place in the spec, never an answer to another
objective (docs/cegis.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.support.random_games import random_game
from tmpdsl.synth import synthesize
from tmpdsl.synth.cegis import gr1

SPECS = Path(__file__).resolve().parents[2] / "specs"


def test_refuses_every_kind_of_gr1_game() -> None:
    kinds = set()
    for seed in range(40):
        game = random_game(seed, max_states=150, gr1=True)
        if not game.is_gr1:
            continue
        outcome = synthesize(game, engine="cegis")
        assert outcome.status == "limit" and outcome.policy is None and outcome.decided_by is None
        assert outcome.message == gr1.refusal(game)
        assert "does not support GR(1)" in outcome.message and "line " in outcome.message
        objective = game.objective()
        kinds.add("recurrence" if objective.recurrence else "fairness" if objective.fairness
                  else "reach")
        named = (objective.recurrence or objective.fairness or objective.reach[1:])[0]
        assert f"`{named.name}` (line {named.span.line}, column {named.span.col})" in outcome.message
    assert kinds == {"recurrence", "fairness", "reach"}, kinds


def test_cli_exit_4_names_the_goal(tmpc: Any, tmp_path: Path) -> None:
    done = tmpc(str(SPECS / "patrol.tmp"), "-D", "N=6", "--engine", "cegis", "-o", str(tmp_path / "c.py"))
    assert done.returncode == 4, done.stderr
    assert "goal `fetch` (line" in done.stderr and "--engine exact, ranked or symbolic" in done.stderr
    assert not (tmp_path / "c.py").exists()
