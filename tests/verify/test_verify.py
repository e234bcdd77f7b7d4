"""`tmpc verify`: the closed-loop check accepts correct controllers and catches broken ones
(hand-mutated modules, wrong actions, wrong effects, loops, unsafe moves, a controller for
another spec), printing the first losing play in the spec's names."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import run_tmpc
from tests.support.controllers import corridor, explicit_policy
from tests.support.random_games import random_spec
from tmpdsl import emit
from tmpdsl.game import semantics
from tmpdsl.game.lower import lower
from tmpdsl.synth import policy as P
from tmpdsl.verify.states import (
    ControllerLoadError,
    describe_play,
    load_controller,
    verify_controller,
)

ROOT = Path(__file__).resolve().parents[2]


def _write(tmp_path: Path, text: str, name: str) -> Path:
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return path


@pytest.fixture()
def corridor_controller(tmp_path: Path) -> tuple[object, str]:
    game, graph, spec = corridor(energy=6)
    return game, emit.emit(game, explicit_policy(game), graph, spec, readable_size=0)  # type: ignore[arg-type]


def _verify(game: object, text: str, tmp_path: Path, name: str):  # type: ignore[no-untyped-def]
    return verify_controller(game, load_controller(_write(tmp_path, text, name)))  # type: ignore[arg-type]


def test_correct_controller_is_verified(corridor_controller: tuple[object, str], tmp_path: Path) -> None:
    game, text = corridor_controller
    verdict = _verify(game, text, tmp_path, "ok")
    assert verdict.ok, verdict.message
    assert verdict.initial == 3 and verdict.states > 10
    assert verdict.details["step_checked"] is True


def test_random_games_controllers_verify(tmp_path: Path) -> None:
    # Realizable random games are about a third of the seeds (3 of the first 10 now): draw
    # seeds until three are verified rather than at the edge of a fixed ten.
    verified = 0
    for seed in range(30):
        if verified >= 3:
            break
        spec, graph = random_spec(seed, max_states=500)
        game = lower(spec, graph)
        policy = explicit_policy(game)
        if not all(policy.in_region(s) for s in semantics.initial_states(game)):
            continue
        verdict = _verify(game, emit.emit(game, policy, graph, spec), tmp_path, f"r{seed}")
        assert verdict.ok, (seed, verdict.message)
        verified += 1
    assert verified >= 3


def test_wrong_effects_are_caught(corridor_controller: tuple[object, str], tmp_path: Path) -> None:
    game, text = corridor_controller
    mutated = re.sub(r"_range_index\(I_ENERGY, (.*)\)$", r"_range_index(I_ENERGY, \1 + 1)", text,
                     flags=re.MULTILINE)
    assert mutated != text
    verdict = _verify(game, mutated, tmp_path, "effects")
    assert verdict.failure == "tracking"
    assert "energy" in verdict.message


def test_a_decision_that_loops_is_caught(corridor_controller: tuple[object, str], tmp_path: Path) -> None:
    game, text = corridor_controller
    wait = next(i for i, m in enumerate(game.robot_moves) if m.action == "wait")  # type: ignore[attr-defined]
    mutated = re.sub(r"(def _decide\(s: State\) -> int:\n    \"\"\".*?\"\"\"\n)",
                     lambda mt: mt.group(1) + f"    return {wait}\n", text, count=1, flags=re.DOTALL)
    assert mutated != text
    verdict = _verify(game, mutated, tmp_path, "loop")
    assert verdict.failure == "loop"
    assert verdict.play[0].state in semantics.initial_states(game)  # type: ignore[arg-type]
    lines = describe_play(game, verdict.play)  # type: ignore[arg-type]
    assert lines[0].startswith("  0: at = dock, holding = false, energy = 6, chef = (")
    assert lines[0].endswith("-> wait")


def test_an_unknown_action_is_caught(corridor_controller: tuple[object, str], tmp_path: Path) -> None:
    game, text = corridor_controller
    mutated = text.replace('("move", (("to", ', '("go", (("to", ')
    verdict = _verify(game, mutated, tmp_path, "unknown")
    assert verdict.failure == "unknown_action"


def test_a_disabled_action_is_caught(tmp_path: Path) -> None:
    game, graph, spec = corridor(energy=6)
    pick = next(i for i, m in enumerate(game.robot_moves) if m.action == "pick")
    policy = P.Policy(P.Leaf(pick), P.Leaf(1), "cegis", 1)  # pick at the dock: not enabled
    verdict = _verify(game, emit.emit(game, policy, graph, spec), tmp_path, "disabled")  # type: ignore[arg-type]
    assert verdict.failure == "disabled"
    assert "pick" in verdict.message


def test_an_unsafe_controller_is_caught(tmp_path: Path) -> None:
    game, graph, spec = corridor(clearance=1.2)  # mid is within 1.2 m of chef cells 0 and 1
    at = game.component_index["at"]
    label = {m.label: i for i, m in enumerate(game.robot_moves)}
    decide = P.Switch((at,), (((0,), P.Leaf(label["move(mid)"])), ((1,), P.Leaf(label["move(sink)"]))),
                      P.Leaf(label["pick"]))
    verdict = _verify(game, emit.emit(game, P.Policy(decide, P.Leaf(1), "cegis", 1), graph, spec),  # type: ignore[arg-type]
                      tmp_path, "unsafe")
    assert verdict.failure == "unsafe"
    assert game.state_mapping(verdict.play[-1].state)["at"] == "mid"


def test_a_controller_that_gives_up_is_caught(corridor_controller: tuple[object, str], tmp_path: Path) -> None:
    game, text = corridor_controller
    mutated = text.replace("def _in_region(s: State) -> bool:\n",
                           "def _in_region(s: State) -> bool:\n    return s[I_AT] != 1\n", 1)
    verdict = _verify(game, mutated, tmp_path, "outside")
    assert verdict.failure == "outside"


def test_a_controller_for_another_spec_is_caught(tmp_path: Path) -> None:
    game, _, _ = corridor(energy=6)
    other_game, other_graph, other_spec = corridor()  # no energy variable
    text = emit.emit(other_game, explicit_policy(other_game), other_graph, other_spec)  # type: ignore[arg-type]
    verdict = _verify(game, text, tmp_path, "other")
    assert verdict.failure == "error"
    assert "energy" in verdict.message


def test_a_file_without_a_controller_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ControllerLoadError):
        load_controller(_write(tmp_path, "x = 1\n", "empty"))
    with pytest.raises(ControllerLoadError):
        load_controller(_write(tmp_path, "raise SystemError('boom')\n", "boom"))
    with pytest.raises(ControllerLoadError):
        load_controller(tmp_path / "missing.py")


def test_a_limit_is_a_limit(corridor_controller: tuple[object, str], tmp_path: Path) -> None:
    game, text = corridor_controller
    verdict = verify_controller(game, load_controller(_write(tmp_path, text, "lim")), max_states=5)  # type: ignore[arg-type]
    assert verdict.status == "limit"


def test_cli_verify_exit_statuses(tmp_path: Path) -> None:
    door = str(ROOT / "specs" / "door.tmp")
    out = tmp_path / "door_controller.py"
    done = run_tmpc(door, "-o", str(out), "--quiet", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    ok = run_tmpc("verify", door, str(out), cwd=tmp_path)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "verified" in ok.stdout
    text = out.read_text()
    broken = re.sub(r"(def _decide\(s: State\) -> int:\n    \"\"\".*?\"\"\"\n)",
                    lambda mt: mt.group(1) + "    return len(_MOVES) - 1\n", text, count=1, flags=re.DOTALL)
    bad = tmp_path / "broken.py"
    bad.write_text(broken)
    failed = run_tmpc("verify", door, str(bad), cwd=tmp_path)
    assert failed.returncode == 3, failed.stdout + failed.stderr
    assert "FAILED" in failed.stdout and "first losing play" in failed.stdout
    assert "  0: at = home, door.open = false" in failed.stdout
    missing = run_tmpc("verify", door, str(tmp_path / "nope.py"), cwd=tmp_path)
    assert missing.returncode == 1 and "no such file" in missing.stderr
    warehouse = run_tmpc("verify", str(ROOT / "specs" / "warehouse.tmp"), str(out), cwd=tmp_path)
    assert warehouse.returncode == 3
    assert "different source text" in warehouse.stderr


def test_cli_verify_warns_when_there_is_nothing_to_check(tmp_path: Path) -> None:
    door = ROOT / "specs" / "door.tmp"
    out = tmp_path / "door_controller.py"
    assert run_tmpc(str(door), "-o", str(out), "--quiet", cwd=tmp_path).returncode == 0
    empty = tmp_path / "door_never.tmp"
    empty.write_text(door.read_text() + "assume never: initially at != home\n")
    done = run_tmpc("verify", str(empty), str(out), cwd=tmp_path)
    assert done.returncode == 0
    assert "no initial state" in done.stderr
