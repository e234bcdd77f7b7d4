"""Cooperative deadline checks (tmpdsl.limits.checkpoint) inside the stages that can run long
on hostile input: the PRM's growth, the lowering (groundings, the outline's automaton, the
agents' body tables) and the ranked engine. Past the command's deadline each stops itself
with LimitExceeded naming the stage (exit 4 with that message), before the watchdog has to
interrupt it (issue #12)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.support import SPECS
from tmpdsl import limits
from tmpdsl.cli import main
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.game.bodies import add_agent_bodies
from tmpdsl.game.lower import lower
from tmpdsl.game.outline import compile_outline
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source
from tmpdsl.synth import ranked

EXPIRED = limits.Budget.start(0.0, None)  # every checkpoint past it: the first one stops


def _kitchen(until: str = "lower"):
    result = compile_spec(Source.from_file(SPECS / "kitchen.tmp"),
                          CompileOptions(until=until, use_cache=False))
    assert result.model is not None, result.diagnostics
    return result


def test_the_prm_growth_stops_at_the_deadline() -> None:
    spec = _kitchen("check").model
    with limits.active(EXPIRED), pytest.raises(limits.LimitExceeded) as info:
        build_placement_graph(spec, use_cache=False)
    assert info.value.kind == "time"
    assert "while growing the probabilistic roadmap (PRM)" in str(info.value)


def test_the_lowering_stops_at_the_deadline() -> None:
    result = _kitchen("graph")
    with limits.active(EXPIRED), pytest.raises(limits.LimitExceeded,
                                               match="while lowering the spec to a game"):
        lower(result.model, result.graph)


def test_the_outline_and_the_body_tables_stop_at_the_deadline() -> None:
    outlined = compile_spec(Source.from_file(SPECS / "warehouse.tmp"),
                            CompileOptions(until="lower", use_cache=False))
    assert outlined.game is not None, outlined.diagnostics
    with limits.active(EXPIRED), pytest.raises(limits.LimitExceeded,
                                               match="while lowering the outline"):
        compile_outline(outlined.model.outlines[0], outlined.game.robot_moves)
    kitchen = _kitchen()
    with limits.active(EXPIRED), pytest.raises(limits.LimitExceeded,
                                               match="while lowering the agents' bodies"):
        add_agent_bodies(kitchen.game, kitchen.model, kitchen.graph)


def test_the_ranked_engine_stops_at_the_deadline() -> None:
    game = _kitchen().game
    assert ranked.synthesize(game).status == "realizable"  # it decides kitchen in time
    with limits.active(EXPIRED), pytest.raises(limits.LimitExceeded,
                                               match="while synthesizing with the ranked engine"):
        ranked.synthesize(game)


def test_a_compile_past_its_deadline_names_the_stage(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    status = main([str(SPECS / "kitchen.tmp"), "--no-cache", "--timeout", "0",
                   "-o", str(tmp_path / "k.py")])
    err = capsys.readouterr().err
    assert status == 4
    # the watchdog (the check outlasts 0 s + 0.05 s) or a checkpoint: either names its stage
    assert re.fullmatch(r"tmpc: error: time limit of 0 s reached while (checking the spec|"
                        r"growing the probabilistic roadmap \(PRM\)): the --timeout deadline "
                        r"passed\n", err), err
    assert not (tmp_path / "k.py").exists()
