"""What `auto` shares between engines and what the engines load: one evaluator for the ranked
engine and the symbolic one after it changes no answer, the ranked region's size is its
exact state count, and the symbolic engine loads dd without networkx."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support.random_games import random_games
from tmpdsl.game import semantics as sem
from tmpdsl.game.vectorize import Vectorizer
from tmpdsl.synth import ranked, symbolic


@pytest.mark.slow  # ~10 s on a quiet machine
def test_a_shared_evaluator_changes_no_answer():
    decided = 0
    for seed, game in random_games(24):
        alone = ranked.synthesize(game)
        vec = Vectorizer(game)
        shared = ranked.synthesize(game, vectorizer=vec)
        assert (alone.status, alone.reason) == (shared.status, shared.reason), seed
        if alone.policy is not None:
            decided += 1
            assert alone.policy.decide == shared.policy.decide, seed
            assert alone.policy.region == shared.policy.region, seed
        # The symbolic engine after it, on the evaluator the ranked engine filled.
        mine = symbolic.solve(game, early_exit=False, vectorizer=vec)
        fresh = symbolic.solve(game, early_exit=False)
        assert mine.realizable == fresh.realizable, seed
        assert mine.winning_count == fresh.winning_count, seed
        assert mine.iterations == fresh.iterations, seed
    assert decided >= 3


def test_ranked_region_size_is_its_state_count():
    # The size is counted by grouping cells by the products holding them (int signatures).
    checked = 0
    for seed, game in random_games(48):
        result = ranked.synthesize(game)
        if result.policy is None:
            continue
        inside = sum(1 for s in sem.all_states(game) if result.policy.in_region(s))
        assert result.policy.region_size == inside, seed
        checked += 1
    assert checked >= 5


def test_symbolic_engine_loads_dd_without_networkx():
    code = (
        "import sys\n"
        "import tmpdsl.synth.symbolic\n"
        "assert 'dd.cudd' in sys.modules\n"
        "assert 'networkx' not in sys.modules, 'networkx loaded'\n"
        "import networkx\n"  # still importable by anyone who needs it
        "print('ok')\n")
    done = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
