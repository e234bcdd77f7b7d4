"""The set-based closed-loop check (`tmpdsl.verify.sets`) agrees with the state-by-state one
(`method="states"`): same verdicts and state counts on correct controllers, same verdicts on
broken and randomly mutated ones, and every losing play it reports is a real play of the
closed loop (checked against the reference semantics) that shows the failure."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from tests.support.controllers import corridor, explicit_policy
from tests.support.random_games import random_spec
from tmpdsl import emit
from tmpdsl.game import semantics
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.verify.sets import applicable
from tmpdsl.verify.states import Verdict, _Checker, load_controller, verify_controller

ROOT = Path(__file__).resolve().parents[2]


def _load(tmp_path: Path, text: str, name: str) -> types.ModuleType:
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return load_controller(path)


def _both(game: Game, module: types.ModuleType) -> tuple[Verdict, Verdict]:
    sets = verify_controller(game, module, method="sets")
    states = verify_controller(game, module, method="states")
    assert sets.details["method"] == "set-based" and states.details["method"] == "states"
    return sets, states


def _assert_real_play(game: Game, module: types.ModuleType, verdict: Verdict) -> None:
    """The play starts in an initial state, follows the controller's moves through the
    game's successors, and ends in a state that shows the failure."""
    play = verdict.play
    assert play, verdict
    assert play[0].state in semantics.initial_states(game)
    checker = _Checker(game, module, check_step=False)
    for here, there in itertools.pairwise(play):
        move, failure, _ = checker.choose(here.state)
        assert failure is None and move == here.move
        assert semantics.is_safe(game, here.state) and not semantics.is_goal(game, here.state)
        assert there.state in semantics.successors(game, here.state, here.move)
    last = play[-1].state
    if verdict.failure == "unsafe":
        assert not semantics.is_safe(game, last)
    elif verdict.failure == "loop":
        assert last in [s.state for s in play[:-1]]
    elif verdict.failure != "tracking":
        assert checker.choose(last)[1] == verdict.failure


@pytest.fixture()
def corridor_text() -> tuple[Game, str]:
    game, graph, spec = corridor(energy=6)
    return game, emit.emit(game, explicit_policy(game), graph, spec, readable_size=0)  # type: ignore[arg-type]


def test_correct_controllers_agree(corridor_text: tuple[Game, str], tmp_path: Path) -> None:
    game, text = corridor_text
    assert applicable(game)
    sets, states = _both(game, _load(tmp_path, text, "ok"))
    assert sets.ok and states.ok
    assert (sets.states, sets.initial) == (states.states, states.initial)


def test_random_games_agree(tmp_path: Path) -> None:
    compared = 0
    for seed in range(30):
        spec, graph = random_spec(seed, max_states=500)
        game = lower(spec, graph)
        if not applicable(game):
            continue
        policy = explicit_policy(game)
        if not all(policy.in_region(s) for s in semantics.initial_states(game)):
            continue
        module = _load(tmp_path, emit.emit(game, policy, graph, spec), f"r{seed}")
        sets, states = _both(game, module)
        assert sets.status == states.status == "verified", (seed, sets.message, states.message)
        assert sets.states == states.states, seed
        compared += 1
    assert compared >= 3


MUTATIONS = {
    "loop": lambda game, text: re.sub(
        r"(def _decide\(s: State\) -> int:\n    \"\"\".*?\"\"\"\n)",
        lambda mt: mt.group(1) + f"    return {_wait(game)}\n", text, count=1, flags=re.DOTALL),
    "unknown_action": lambda game, text: text.replace('("move", (("to", ', '("go", (("to", '),
    "outside": lambda game, text: text.replace(
        "def _in_region(s: State) -> bool:\n", "def _in_region(s: State) -> bool:\n    return s[I_AT] != 1\n", 1),
    "tracking": lambda game, text: re.sub(
        r"_range_index\(I_ENERGY, (.*)\)$", r"_range_index(I_ENERGY, \1 + 1)", text, flags=re.MULTILINE),
}


def _wait(game: Game) -> int:
    return next(i for i, m in enumerate(game.robot_moves) if m.action == "wait")


@pytest.mark.parametrize("failure", sorted(MUTATIONS))
def test_broken_controllers_agree(failure: str, corridor_text: tuple[Game, str], tmp_path: Path) -> None:
    game, text = corridor_text
    mutated = MUTATIONS[failure](game, text)
    assert mutated != text
    module = _load(tmp_path, mutated, failure)
    sets, states = _both(game, module)
    assert sets.status == states.status == "failed"
    assert sets.failure == states.failure == failure
    _assert_real_play(game, module, sets)


def test_randomly_mutated_controllers_agree(corridor_text: tuple[Game, str], tmp_path: Path) -> None:
    """A controller that plays move k in the states whose hash falls in one class: the two
    checks give the same verdict, and the set-based one's losing play is real."""
    game, text = corridor_text
    outcomes = set()
    for k in range(len(game.robot_moves)):
        for mod in (3, 5):
            mutated = re.sub(r"(def _decide\(s: State\) -> int:\n    \"\"\".*?\"\"\"\n)",
                             lambda mt, k=k, mod=mod: mt.group(1) + f"    if hash(s) % {mod} == 0:\n"
                             f"        return {k}\n", text, count=1, flags=re.DOTALL)
            assert mutated != text
            module = _load(tmp_path, mutated, f"m{k}_{mod}")
            sets, states = _both(game, module)
            assert sets.status == states.status, (k, mod, sets.message, states.message)
            if sets.status == "failed":
                _assert_real_play(game, module, sets)
                outcomes.add(sets.failure)
            else:
                assert sets.states == states.states
                outcomes.add("verified")
    assert len(outcomes) >= 2  # the mutants are not all alike


def test_an_explicit_budget_is_a_limit_for_both(corridor_text: tuple[Game, str], tmp_path: Path) -> None:
    game, text = corridor_text
    module = _load(tmp_path, text, "lim")
    for method in ("sets", "states"):
        assert verify_controller(game, module, method=method, max_states=5).status == "limit"  # type: ignore[arg-type]


def test_games_without_grid_agents_use_the_state_path(tmp_path: Path) -> None:
    door = ROOT / "specs" / "door.tmp"
    out = tmp_path / "door_controller.py"
    done = subprocess.run([sys.executable, "-m", "tmpdsl", str(door), "-o", str(out), "--quiet"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    ok = subprocess.run([sys.executable, "-m", "tmpdsl", "verify", str(door), str(out)],
                        capture_output=True, text=True, check=False)
    assert ok.returncode == 0 and "state by state, exhaustive" in ok.stdout, ok.stdout + ok.stderr
    sets = subprocess.run([sys.executable, "-m", "tmpdsl", "verify", str(door), str(out), "--method", "sets"],
                          capture_output=True, text=True, check=False)
    assert sets.returncode == 2 and "--method sets needs agents" in sets.stderr


@pytest.mark.slow  # a compile and a set-based verify at N = 40: about a minute, 6 GB
def test_kitchen_n40_verifies_set_based(tmp_path: Path) -> None:
    kitchen = str(ROOT / "specs" / "kitchen.tmp")
    out = tmp_path / "c40.py"
    done = subprocess.run([sys.executable, "-m", "tmpdsl", kitchen, "-D", "N=40", "-o", str(out), "--quiet"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    t0 = time.monotonic()
    ok = subprocess.run([sys.executable, "-m", "tmpdsl", "verify", kitchen, str(out), "-D", "N=40"],
                        capture_output=True, text=True, check=False)
    elapsed = time.monotonic() - t0
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "set-based, exhaustive" in ok.stdout
    assert "635,520 closed-loop states checked" in ok.stdout
    assert elapsed < 120


def test_step_tracking_per_part_still_catches_wrong_effects(corridor_text: tuple[Game, str], tmp_path: Path) -> None:
    game, text = corridor_text
    ok = _load(tmp_path, text, "pp_ok")
    good = verify_controller(game, ok, method="sets", step_every_state=False)
    assert good.ok and good.states == verify_controller(game, ok, method="sets").states
    mutated = MUTATIONS["tracking"](game, text)
    bad = verify_controller(game, _load(tmp_path, mutated, "pp_bad"), method="sets", step_every_state=False)
    assert bad.failure == "tracking" and "energy" in bad.message


def test_cli_prints_a_set_based_losing_play(tmp_path: Path) -> None:
    kitchen = str(ROOT / "specs" / "kitchen.tmp")
    out = tmp_path / "c10.py"
    done = subprocess.run([sys.executable, "-m", "tmpdsl", kitchen, "-o", str(out), "--quiet"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    text = out.read_text()
    broken = re.sub(r"(def _decide\(s: State\) -> int:\n    \"\"\".*?\"\"\"\n)",
                    lambda mt: mt.group(1) + "    return len(_MOVES) - 1\n", text, count=1, flags=re.DOTALL)
    assert broken != text
    bad = tmp_path / "broken.py"
    bad.write_text(broken)
    failed = subprocess.run([sys.executable, "-m", "tmpdsl", "verify", kitchen, str(bad)],
                            capture_output=True, text=True, check=False)
    assert failed.returncode == 3, failed.stdout + failed.stderr
    assert "FAILED" in failed.stdout and "first losing play" in failed.stdout
    assert "cycle" in failed.stdout and "  0: at = dock, holding = false" in failed.stdout
