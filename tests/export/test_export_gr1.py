"""GR(1) objectives written for omega (tmpdsl/export/liveness.py: flags, system and
environment liveness) decide the same realizability as the reference
(`semantics.solve_gr1`) on random GR(1) games mixing reach goals, recurrence, fairness,
energy, doors and outlines."""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game

pytest.importorskip("omega")

from tmpdsl.export.liveness import (
    export_slugs_gr1,
    omega_realizable,
    to_gr1_objective,
)


def _reference(game: Game) -> bool:
    sol = sem.solve_gr1(game)
    return all(sol.wins(game, s) for s in sem.initial_states(game))


def test_default_sample_agrees_with_both_verdicts() -> None:
    verdicts = []
    for seed in range(12):
        game = random_game(seed, max_states=150, gr1=True)
        verdict = _reference(game)
        assert omega_realizable(game) == verdict, seed
        verdicts.append(verdict)
    assert any(verdicts) and not all(verdicts)


def test_liveness_sections_follow_the_objective() -> None:
    for seed in range(12):
        game = random_game(seed, max_states=150, gr1=True)
        objective = game.objective()
        g = to_gr1_objective(game)
        assert [v.name for v in g.base.vars if v.name.startswith("fl_")] == [
            f"fl_{i}" for i in range(len(objective.reach))]
        if objective.infinite:
            assert len(g.sys_liveness) == len(objective.recurrence) + bool(objective.reach)
            assert len(g.env_liveness) == len(objective.fairness)
        else:
            assert len(g.sys_liveness) == 1 and g.env_liveness == ()


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12, 92))
def test_omega_agrees_with_the_reference(seed: int) -> None:
    game = random_game(seed, max_states=150, gr1=True)
    assert omega_realizable(game) == _reference(game)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20))
def test_omega_agrees_with_the_reference_with_extras(seed: int) -> None:
    game = random_game(seed, max_states=150, gr1=True, extras=True)
    assert omega_realizable(game) == _reference(game)


# ---------------------------------------------------------------- the slugs rendering


def _slugs_text_realizable(game: Game) -> bool:
    """The structured-slugs text solved with omega under slugs' semantics (Mealy, the
    environment first, `\\A \\E`), each liveness line one GR(1) condition."""
    import contextlib
    import io

    from omega.games import gr1
    from omega.symbolic import temporal as trl

    from tests.export.test_export import _to_omega, parse_slugs

    parsed = parse_slugs(export_slugs_gr1(game))
    aut = trl.Automaton()
    aut.declare_variables(**{k: (lo, hi) for k, (_, lo, hi) in parsed["decls"].items()})
    aut.varlist.update(env=[k for k, v in parsed["decls"].items() if v[0] == "INPUT"],
                       sys=[k for k, v in parsed["decls"].items() if v[0] == "OUTPUT"])

    def conj(kind: str):  # type: ignore[no-untyped-def]
        u = aut.true
        for line in parsed.get(kind, []):
            u &= aut.add_expr(_to_omega(line))
        return u

    aut.init["env"], aut.init["sys"] = conj("ENV_INIT"), conj("SYS_INIT")
    aut.action["env"], aut.action["sys"] = conj("ENV_TRANS"), conj("SYS_TRANS")
    aut.win["[]<>"] = [aut.add_expr(_to_omega(line)) for line in parsed["SYS_LIVENESS"]]
    aut.win["<>[]"] = [~aut.add_expr(_to_omega(line))
                       for line in parsed.get("ENV_LIVENESS", [])] or [aut.false]
    aut.moore, aut.plus_one, aut.qinit = False, False, r"\A \E"
    z, _, _ = gr1.solve_streett_game(aut)
    with contextlib.redirect_stdout(io.StringIO()):
        return bool(gr1.is_realizable(z, aut))


def test_slugs_text_default_sample() -> None:
    for seed in range(8):
        game = random_game(seed, max_states=150, gr1=True)
        text = export_slugs_gr1(game)
        objective = game.objective()
        assert ("[ENV_LIVENESS]" in text) == bool(objective.fairness)
        assert _slugs_text_realizable(game) == _reference(game), seed


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(8, 68))
def test_slugs_text_agrees_with_the_reference(seed: int) -> None:
    game = random_game(seed, max_states=150, gr1=True)
    assert _slugs_text_realizable(game) == _reference(game)


@pytest.mark.slow
def test_slugs_binary_agrees_with_the_reference(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tmpdsl.export.slugs_tool import find_compiler, find_slugs, solve_file

    binary = find_slugs()
    compiler = find_compiler(binary) if binary is not None else None
    if binary is None or compiler is None:
        pytest.skip("no slugs binary ($TMPC_SLUGS or slugs on the PATH) or its compiler.py")
    verdicts = set()
    for seed in range(24):
        game = random_game(seed, max_states=150, gr1=True)
        path = tmp_path / f"g{seed}.slugs"
        path.write_text(export_slugs_gr1(game))
        got = solve_file(path, binary, compiler, timeout=120).realizable
        assert got == _reference(game), f"seed {seed}: slugs says {got}"
        verdicts.add(got)
    assert verdicts == {True, False}
