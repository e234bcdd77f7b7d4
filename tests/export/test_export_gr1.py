"""`tmpc export` of GR(1) games (several goals, recurrence, fairness; reach goals as `fl_*`
memory flags) means the reference objective `semantics.solve_gr1`, on random GR(1) games
mixing reach goals, recurrence, fairness, energy, doors and outlines, realizable and not:

- omega on the exported module (`export_omega`, loaded and solved in process): its winning
  set equals the reference's on every state and flag valuation, its verdict the
  reference's, and the symbolic engine (`synth/symbolic/gr1.py`) agrees on every initial
  state;
- the structured-slugs text (`export_slugs`) solved with omega under slugs' own Mealy
  semantics (`tests/export/test_export.py`'s reader), and slugs itself where a binary is
  found (`$TMPC_SLUGS`, `slugs` on the PATH, or a checkout at /work/slugs; skipped
  otherwise): the reference's verdict.

The default run takes a small sample; the rest is `slow`."""

from __future__ import annotations

import contextlib
import io
import itertools
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from tests.support.random_games import random_game
from tmpdsl.export import export_omega, export_slugs, to_gr1_mealy, to_gr1_moore
from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game

pytest.importorskip("omega")
pytest.importorskip("dd.cudd")

from tests.export.test_export import _load, _to_omega, parse_slugs, tulip_realizable
from tests.game.test_gr1_semantics import PATROL

MAX_STATES = 150
DEFAULT_SEEDS = range(10)  # the default run (a few seconds)
SLOW_SEEDS = range(10, 90)  # with the default ones: 90 random GR(1) games through omega
EXTRAS_SEEDS = range(25)  # robot writes to agent variables, guards reading the robot
SLUGS_DEFAULT_SEEDS = range(4)
SLUGS_SLOW_SEEDS = range(4, 64)


def _game(seed: int, extras: bool = False) -> Game:
    return random_game(seed, max_states=MAX_STATES, gr1=True, extras=extras)


def _reference(game: Game) -> tuple[sem.Gr1Solution, list[sem.State]]:
    return sem.solve_gr1(game), sem.initial_states(game)


def _realizable(game: Game) -> bool:
    sol, init = _reference(game)
    return all(sol.wins(game, s) for s in init)


# ---------------------------------------------------------------- omega (Moore)


def _omega_winning_states(game: Game) -> tuple[Any, Any]:
    ns = _load(export_omega(game))
    with contextlib.redirect_stdout(io.StringIO()):
        aut, z = ns["winning_set"]()
    return aut, z


def _check_omega(game: Game) -> bool:
    """omega's winning set against the reference on every state and flag valuation (a
    state with flags `fl` is the reference's product state with the flags `fl` plus the
    goals holding in it); the symbolic engine on every initial state; returns the verdict."""
    from tmpdsl.synth.symbolic.gr1 import solve_gr1 as symbolic_gr1

    sol, init = _reference(game)
    aut, z = _omega_winning_states(game)
    g = to_gr1_moore(game)
    names = [v.name for v in g.vars]
    order = [i for i, c in enumerate(game.components) if c.owner == "agent"] + \
            [i for i, c in enumerate(game.components) if c.owner != "agent"]
    flag_names = [n for n in names if n.startswith("fl_")]
    fixed = {v.name: v.size - 1 for v in g.vars if v.name.startswith("sh_")}  # no write
    if "won" in names:
        fixed["won"] = 0
    for s in sem.all_states(game):
        values = {names[k]: s[c] for k, c in enumerate(order)} | fixed
        own = sem.reach_flags(game, s)
        for bits in itertools.product((0, 1), repeat=len(flag_names)):
            values.update(zip(flag_names, bits))
            flags = own | sum(b << i for i, b in enumerate(bits))
            if not flag_names:  # one reach goal, finite plays: the `won` latch is its memory
                flags = own
            got = aut.let(values, z) == aut.true
            assert got == ((s, flags) in sol.winning), (game.state_mapping(s), bits)
    symbolic = symbolic_gr1(game)
    for s in init:
        assert symbolic.wins(s) == sol.wins(game, s), game.state_mapping(s)
    verdict = all(sol.wins(game, s) for s in init)
    from omega.games import gr1  # the module's own solve() is run by the CLI test below

    with contextlib.redirect_stdout(io.StringIO()):
        ok = bool(gr1.is_realizable(z, aut))
    assert ok == verdict == symbolic.realizable
    return verdict


def _assert_mixed(games: list[Game], verdicts: list[bool],
                  kinds: tuple[str, ...] = ("recurrence", "fairness", "reach")) -> None:
    """The sample exercises what it claims: both verdicts and every one of `kinds`."""
    assert any(verdicts) and not all(verdicts)
    seen: Counter[str] = Counter()
    for game in games:
        o = game.objective()
        seen.update({"recurrence": bool(o.recurrence), "fairness": bool(o.fairness),
                     "reach": bool(o.reach), "several reach": len(o.reach) > 1,
                     "finite": not o.infinite,
                     "energy": any(c.name == "energy" for c in game.components),
                     "outline": game.outline is not None})
    missing = [k for k in kinds if not seen[k]]
    assert not missing, (missing, seen)


def test_default_sample_omega_winning_sets_equal_the_reference() -> None:
    games = [_game(seed) for seed in DEFAULT_SEEDS]
    _assert_mixed(games, [_check_omega(g) for g in games])


@pytest.mark.slow
def test_omega_winning_sets_equal_the_reference() -> None:
    games = [_game(seed) for seed in SLOW_SEEDS]
    _assert_mixed(games, [_check_omega(g) for g in games],
                  ("recurrence", "fairness", "reach", "several reach", "finite", "energy",
                   "outline"))


@pytest.mark.slow
def test_omega_winning_sets_equal_the_reference_with_extras() -> None:
    games = [_game(seed, extras=True) for seed in EXTRAS_SEEDS]
    _assert_mixed(games, [_check_omega(g) for g in games])


# ---------------------------------------------------------------- the files' shape


def test_sections_follow_the_objective() -> None:
    for seed in DEFAULT_SEEDS:
        game = _game(seed)
        o = game.objective()
        moore, mealy, text = to_gr1_moore(game), to_gr1_mealy(game), export_slugs(game)
        parsed = parse_slugs(text)
        want_flags = [] if len(o.reach) == 1 and not o.infinite else \
            [f"fl_{i}" for i in range(len(o.reach))]
        for g in (moore, mealy):
            assert [v.name for v in g.vars if v.name.startswith("fl_")] == want_flags
            assert ("won" in [v.name for v in g.vars]) == (not o.infinite)
            if o.infinite:
                assert len(g.sys_liveness) == len(o.recurrence) + bool(o.reach)
                assert len(g.env_liveness) == len(o.fairness)
            else:
                assert len(g.sys_liveness) == 1 and g.env_liveness == ()
        assert len(parsed["SYS_LIVENESS"]) == len(mealy.sys_liveness)
        assert len(parsed.get("ENV_LIVENESS", [])) == len(o.fairness)
        omega_text = export_omega(game)
        assert ("SYS_LIVENESS = " in omega_text) == (not moore.is_reach)


def test_one_reach_goal_has_no_flags_and_the_reach_header() -> None:
    """A memoryless spec's export is the reach game as before GR(1): no flag, one goal."""
    game = random_game(0, max_states=MAX_STATES)
    assert not game.objective().is_gr1
    for g in (to_gr1_moore(game), to_gr1_mealy(game)):
        assert g.is_reach and not any(v.name.startswith("fl_") for v in g.vars)
    text = export_omega(game)
    assert "ENV_INIT, SYS_INIT, ENV_ACTION, SYS_ACTION, GOAL = " in text
    assert "one system goal\n`[]<> GOAL`, no environment liveness" in text
    assert "[ENV_LIVENESS]" not in export_slugs(game)


# ---------------------------------------------------------------- `tmpc export`

# tests/game/test_gr1_semantics.py's patrol across the only crossing, which the chef (a
# point on a 1 x 3 grid) can block: unrealizable, and realizable once the chef goes to the
# far end again and again.
LEAVES = "assume leaves: always eventually chef.row == 2\n"


@pytest.mark.parametrize(("fairness", "want"), [("", False), (LEAVES, True)])
def test_cli_exports_a_gr1_spec(tmp_path: Path, fairness: str, want: bool) -> None:
    from tmpdsl.cli import main
    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.export.slugs_tool import solve_file
    from tmpdsl.source import Source

    spec = tmp_path / "patrol.tmp"
    spec.write_text(PATROL + fairness)
    cache = ["--cache-dir", str(tmp_path / "cache")]
    game = compile_spec(Source.from_file(str(spec)), CompileOptions(
        until="lower", cache_dir=str(tmp_path / "cache"))).game
    assert game is not None and _realizable(game) == want
    out = tmp_path / "patrol_omega.py"
    assert main(["export", str(spec), "--to", "omega", "-o", str(out), *cache]) == 0
    r = subprocess.run([sys.executable, str(out)], capture_output=True, check=False, text=True,
                       timeout=300)
    assert r.returncode == (0 if want else 3), r.stderr
    assert r.stdout.split()[0] == ("realizable" if want else "unrealizable")
    structured = tmp_path / "patrol.slugs"
    assert main(["export", str(spec), "--to", "slugs", "-o", str(structured), *cache]) == 0
    parsed = parse_slugs(structured.read_text())
    assert parsed["SYS_LIVENESS"] == ["at = 0", "at = 1"]
    assert parsed.get("ENV_LIVENESS", []) == (["chef_row = 2"] if fairness else [])
    assert _slugs_text_realizable(game) == want
    found = slugs_binary()
    if found is not None:
        assert solve_file(structured, *found, timeout=120).realizable == want


# ---------------------------------------------------------------- slugs (Mealy)


def _slugs_text_realizable(game: Game) -> bool:
    """The structured-slugs text solved with omega under slugs' semantics (Mealy, the
    environment first, `\\A \\E`), each liveness line one GR(1) condition."""
    from omega.games import gr1
    from omega.symbolic import temporal as trl

    parsed = parse_slugs(export_slugs(game))
    aut = trl.Automaton()
    aut.declare_variables(**{k: (lo, hi) for k, (_, lo, hi) in parsed["decls"].items()})
    aut.varlist.update(env=[k for k, v in parsed["decls"].items() if v[0] == "INPUT"],
                       sys=[k for k, v in parsed["decls"].items() if v[0] == "OUTPUT"])

    def conj(kind: str) -> Any:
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


def test_default_sample_slugs_text_agrees_with_the_reference() -> None:
    verdicts = []
    for seed in range(6):
        game = _game(seed)
        verdicts.append(_realizable(game))
        assert _slugs_text_realizable(game) == verdicts[-1], seed
    assert any(verdicts) and not all(verdicts)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6, 66))
def test_slugs_text_agrees_with_the_reference(seed: int) -> None:
    game = _game(seed)
    assert _slugs_text_realizable(game) == _realizable(game)


def slugs_binary() -> tuple[str, str] | None:
    """(slugs, compiler.py): `$TMPC_SLUGS`, else `slugs` on the PATH, else the checkout this
    project's machines build at /work/slugs; None when there is none."""
    from tmpdsl.export.slugs_tool import find_compiler, find_slugs

    binary = find_slugs()
    if binary is None and Path("/work/slugs/src/slugs").is_file():
        binary = find_slugs("/work/slugs/src/slugs")
    compiler = find_compiler(binary) if binary is not None else None
    return (binary, compiler) if binary is not None and compiler is not None else None


@pytest.fixture(scope="module")
def slugs() -> tuple[str, str]:
    found = slugs_binary()
    if found is None:
        pytest.skip("no slugs binary ($TMPC_SLUGS, slugs on the PATH, /work/slugs/src/slugs) "
                    "or its compiler.py")
    return found


def _slugs_verdicts(seeds: range, slugs: tuple[str, str], tmp_path: Path) -> list[bool]:
    from tmpdsl.export.slugs_tool import solve_file

    binary, compiler = slugs
    verdicts = []
    for seed in seeds:
        game = _game(seed)
        path = tmp_path / f"g{seed}.slugs"
        path.write_text(export_slugs(game, path.name))
        got = solve_file(path, binary, compiler, timeout=120).realizable
        assert got == _realizable(game), f"seed {seed}: slugs says {got}"
        verdicts.append(got)
    return verdicts


def test_default_sample_slugs_binary_agrees(slugs: tuple[str, str], tmp_path: Path) -> None:
    _slugs_verdicts(SLUGS_DEFAULT_SEEDS, slugs, tmp_path)


@pytest.mark.slow
def test_slugs_binary_agrees_with_the_reference(slugs: tuple[str, str],
                                                 tmp_path: Path) -> None:
    verdicts = _slugs_verdicts(SLUGS_SLOW_SEEDS, slugs, tmp_path)
    assert any(verdicts) and not all(verdicts)


@pytest.mark.slow
def test_tulip_verdicts_equal_the_reference(tmp_path: Path) -> None:
    """tulip (in its own environment, docs/benchmark.md) on the benchmark's GRSpec of the
    exported game (`env_prog`, `sys_prog` one per liveness condition); skipped when it is
    not installed."""
    verdicts, fair = [], 0
    for seed in range(8):
        game = _game(seed)
        fair += bool(game.objective().fairness)
        got = tulip_realizable(game, tmp_path / f"g{seed}.json")
        assert got == _realizable(game), seed
        verdicts.append(got)
    assert any(verdicts) and not all(verdicts) and fair
