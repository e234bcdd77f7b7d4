"""slugs itself on `export_slugs` files: its verdict (default semantics) equals tmpc's.

Runs only where a slugs binary is available (`$TMPC_SLUGS` or `slugs` on the PATH, with
its `compiler.py` found next to it in the checkout or through `$TMPC_SLUGS_COMPILER`);
skipped otherwise. docs/benchmark.md says how to build slugs.
"""

from __future__ import annotations

import pytest

from tests.support.random_games import random_game
from tmpdsl.export import export_slugs
from tmpdsl.export.slugs_tool import find_compiler, find_slugs, solve_file
from tmpdsl.game import semantics as sem

SEEDS = range(24)


@pytest.fixture(scope="module")
def slugs() -> tuple[str, str]:
    binary = find_slugs()
    if binary is None:
        pytest.skip("no slugs binary ($TMPC_SLUGS or slugs on the PATH)")
    compiler = find_compiler(binary)
    if compiler is None:
        pytest.skip("slugs' compiler.py not found ($TMPC_SLUGS_COMPILER)")
    return binary, compiler


def _realizable(game) -> bool:
    rank = sem.solve_explicit(game)
    return all(s in rank for s in sem.initial_states(game))


@pytest.mark.slow
def test_slugs_verdicts_equal_the_reference_on_random_games(slugs, tmp_path):
    binary, compiler = slugs
    verdicts = set()
    for seed in SEEDS:
        game = random_game(seed, max_states=600)
        path = tmp_path / f"g{seed}.slugs"
        path.write_text(export_slugs(game, path.name))
        got = solve_file(path, binary, compiler, timeout=120).realizable
        assert got == _realizable(game), f"seed {seed}: slugs says {got}"
        verdicts.add(got)
    assert verdicts == {True, False}  # both answers occur, so the check can fail
