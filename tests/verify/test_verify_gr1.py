"""`verify` on GR(1) objectives and controllers with memory (tmpdsl/verify/gr1.py): winning
controllers pass, and a controller that stops pursuing a goal, breaks a requirement,
relies on an unfairness the spec does not grant, or mis-tracks its memory fails with the
losing lasso (a stem from an initial state, then a cycle) in the spec's names; every
reported lasso is replayed against the reference semantics."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import pytest

from tests.game.test_gr1_semantics import PATROL, _model
from tests.support.memory_controllers import write_table_controller
from tests.support.random_games import random_game
from tmpdsl import model
from tmpdsl.game import semantics as sem
from tmpdsl.game.closed_loop import reference_strategy
from tmpdsl.game.game import Game
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_graph_uncached
from tmpdsl.synth.symbolic.gr1 import Gr1Strategy, solve_gr1
from tmpdsl.verify.common import Verdict
from tmpdsl.verify.isolated import verify_file
from tmpdsl.verify.report import failure_lines, verified_claim
from tmpdsl.verify.states import load_controller, verify_controller

LEAVES = "assume leaves: always eventually chef.row == 2\n"


def _game(text: str) -> Game:
    spec = _model(text)
    return lower(spec, build_graph_uncached(spec))


@pytest.fixture(scope="module")
def fair() -> Game:
    return _game(PATROL + LEAVES)


@pytest.fixture(params=["states", "sets"])
def method(request: pytest.FixtureRequest) -> str:
    """Both exhaustive checks: node by node (verify/gr1.py) and set-based (verify/gr1_sets.py)."""
    return str(request.param)


def _verify(game: Game, decide, memory, tmp_path: Path, name: str, **kw: object) -> Verdict:  # type: ignore[no-untyped-def]
    path = write_table_controller(tmp_path / f"{name}.py", game, decide, memory)
    return verify_controller(game, load_controller(path), **kw)  # type: ignore[arg-type]


def _replay(game: Game, verdict: Verdict) -> None:
    """The reported play is a play of the game under the controller's moves, from an
    initial state; a lasso's last move leads back to the start of its cycle."""
    play = verdict.play
    assert play[0].state in sem.initial_states(game)
    for a, b in itertools.pairwise(play):
        assert a.move is not None
        assert b.state in sem.successors(game, a.state, a.move)
    start = verdict.details.get("cycle_start")
    if isinstance(start, int):
        last = play[-1]
        assert last.move is not None
        assert play[start].state in sem.successors(game, last.state, last.move)


def _move(game: Game, label: str) -> int:
    return next(i for i, m in enumerate(game.robot_moves) if m.label == label)


def test_the_reference_strategy_with_memory_is_verified(fair: Game, tmp_path: Path, method: str) -> None:
    decide, memory = reference_strategy(fair)
    verdict = _verify(fair, decide, memory, tmp_path, "ok", method=method)
    assert verdict.ok, verdict.message
    assert verdict.initial == 3 and verdict.states >= 10
    assert verdict.details["memory"] is True and verdict.details["step_checked"] is True
    assert verdict.details["method"] == {"states": "states", "sets": "set-based"}[method]
    assert verified_claim(fair, verdict) == (
        "stays safe forever and meets a and b again and again whenever the environment is fair "
        "(leaves again and again)")


def test_the_symbolic_strategy_with_memory_is_verified(fair: Game, tmp_path: Path, method: str) -> None:
    strategy = Gr1Strategy(solve_gr1(fair))
    verdict = _verify(fair, strategy.decide, strategy.INITIAL_MEMORY, tmp_path, "sym", method=method)
    assert verdict.ok, verdict.message


def test_a_controller_that_stops_pursuing_a_goal_fails_naming_it(fair: Game, tmp_path: Path, method: str) -> None:
    only_a = dataclasses.replace(fair, goals=fair.goals[:1])  # it never goes for b
    decide, memory = reference_strategy(only_a)
    verdict = _verify(fair, decide, memory, tmp_path, "only_a", method=method)
    assert verdict.status == "failed" and verdict.failure == "loop"
    assert verdict.details["goal"] == "b"
    assert verdict.message == "a play fair for the environment misses goal b forever"
    _replay(fair, verdict)
    start = verdict.details["cycle_start"]
    assert isinstance(start, int)
    cycle = [s.state for s in verdict.play[start:]]
    assert not any(fair.state_mapping(s)["at"] == "table" for s in cycle)
    assert any(fair.state_mapping(s)["chef"][1] == 2 for s in cycle)  # type: ignore[index]
    lines = failure_lines(fair, verdict)
    assert lines[0].endswith("then a cycle it repeats forever without meeting b:")
    assert lines[1].startswith("  0: at = dock, chef = (0, ") and "[memory (0, 0): pursuing a]" in lines[1]
    assert f"  cycle, repeated forever from round {start}:" in lines
    assert lines[-1] == f"  ... and back to round {start}"


def test_a_controller_that_breaks_a_requirement_fails_naming_it(fair: Game, tmp_path: Path, method: str) -> None:
    decide, memory = reference_strategy(fair)
    to_mid = _move(fair, "move(mid)")

    def reckless(state, memory):  # type: ignore[no-untyped-def]
        choice = decide(state, memory)
        if fair.state_mapping(state)["at"] == "dock" and choice is not None:
            return to_mid, choice[1]  # whether or not the chef is at the crossing
        return choice

    verdict = _verify(fair, reckless, memory, tmp_path, "reckless", method=method)
    assert verdict.failure == "unsafe"
    assert verdict.message == "requirement clear is violated"
    _replay(fair, verdict)
    assert fair.state_mapping(verdict.play[-1].state)["at"] == "mid"
    assert "cycle_start" not in verdict.details


def test_a_controller_that_counts_on_an_unfair_environment_fails(fair: Game, tmp_path: Path, method: str) -> None:
    """Solved as if the chef were never fair, the robot only stays safe; under the spec's
    fairness that play misses the patrol on a fair cycle."""
    never = dataclasses.replace(fair, fairness=(
        model.Assume("never", "always eventually", model.Const(False, model.BOOL)),))
    lazy, memory = reference_strategy(never)
    verdict = _verify(fair, lazy, memory, tmp_path, "lazy", method=method)
    assert verdict.failure == "loop" and verdict.details["goal"] in ("a", "b")
    assert "fair for the environment" in verdict.message
    _replay(fair, verdict)


def test_fairness_is_what_makes_the_fair_controller_win(fair: Game, tmp_path: Path, method: str) -> None:
    """The controller that wins under `assume leaves` loses without it: the chef may sit
    on the crossing forever."""
    decide, memory = reference_strategy(fair)
    path = write_table_controller(tmp_path / "fair.py", fair, decide, memory)
    plain = _game(PATROL)
    verdict = verify_controller(plain, load_controller(path), method=method)
    assert verdict.failure == "loop"
    assert verdict.message.startswith("a play misses goal ")
    _replay(plain, verdict)


def test_a_controller_whose_step_forgets_its_memory_fails(fair: Game, tmp_path: Path, method: str) -> None:
    decide, memory = reference_strategy(fair)
    path = write_table_controller(tmp_path / "forget.py", fair, decide, memory)
    path.write_text(path.read_text().replace("self.memory = next_memory",
                                             "self.memory = INITIAL_MEMORY"))
    verdict = verify_controller(fair, load_controller(path), method=method)
    assert verdict.failure == "tracking"
    assert "memory" in verdict.message


def test_a_controller_that_answers_without_its_memory_fails(fair: Game, tmp_path: Path, method: str) -> None:
    decide, memory = reference_strategy(fair)
    path = write_table_controller(tmp_path / "bare.py", fair, decide, memory)
    path.write_text(path.read_text().replace("if INITIAL_MEMORY is None:", "if True:"))
    verdict = verify_controller(fair, load_controller(path), method=method)
    assert verdict.failure == "error"
    assert "not (action, next_memory)" in verdict.message


def test_a_memoryless_controller_of_a_gr1_game_is_checked_against_its_objective(tmp_path: Path, method: str) -> None:
    """One recurrence goal needs no memory: `INITIAL_MEMORY = None`, `decide(state)`."""
    game = _game(PATROL.replace("goal b: always eventually at == table\n", "") + LEAVES)
    decide, memory = reference_strategy(game)

    def memoryless(state, _):  # type: ignore[no-untyped-def]
        choice = decide(state, memory)  # one goal: the reference's memory never changes
        return None if choice is None else (choice[0], None)

    verdict = _verify(game, memoryless, None, tmp_path, "memoryless", method=method)
    assert verdict.ok, verdict.message
    assert verdict.details["memory"] is False
    assert all(s.memory is None for s in verdict.play)


def test_the_budget_is_a_limit_never_a_pass(fair: Game, tmp_path: Path, method: str) -> None:
    decide, memory = reference_strategy(fair)
    verdict = _verify(fair, decide, memory, tmp_path, "lim", max_states=3, method=method)
    assert verdict.status == "limit"
    assert "more than 3 states" in verdict.message


def test_the_isolated_child_reports_the_lasso_with_memory(fair: Game, tmp_path: Path) -> None:
    only_a = dataclasses.replace(fair, goals=fair.goals[:1])
    decide, memory = reference_strategy(only_a)
    path = write_table_controller(tmp_path / "child.py", fair, decide, memory)
    in_process = verify_controller(fair, load_controller(path))
    report = verify_file(fair, str(path))
    assert report.verdict is not None
    assert report.verdict.play == in_process.play
    assert report.verdict.details["cycle_start"] == in_process.details["cycle_start"]
    assert report.verdict.details["goal"] == "b"


def test_reference_controllers_verify_exactly_on_realizable_random_games(tmp_path: Path) -> None:
    outcomes = []
    for seed in range(3, 8):  # realizable and not
        game = random_game(seed, max_states=80, gr1=True)
        solution = sem.solve_gr1(game)
        realizable = all(solution.wins(game, s) for s in sem.initial_states(game))
        if not sem.initial_states(game):
            continue
        decide, memory = reference_strategy(game, solution)
        verdict = _verify(game, decide, memory, tmp_path, f"r{seed}", check_step=False)
        assert verdict.ok == realizable, (seed, verdict.message)
        if not verdict.ok:
            _replay(game, verdict)
        outcomes.append(realizable)
    assert any(outcomes) and not all(outcomes), outcomes


def _mutated(game: Game, decide, rate: float, seed: int):  # type: ignore[no-untyped-def]
    """`decide` with a seeded fraction of its answers replaced by another enabled move."""
    import random

    def wrong(state, memory):  # type: ignore[no-untyped-def]
        choice = decide(state, memory)
        rng = random.Random(hash((seed, state, memory)))
        if choice is None or rng.random() >= rate:
            return choice
        return rng.choice(sem.enabled_moves(game, state)), choice[1]

    return wrong


def _cross_check(seed: int, tmp_path: Path) -> tuple[bool, bool]:
    """Both methods and the reference closed loop agree on a (mutated) reference controller
    of a random GR(1) game whose agents move on grids; verified closed loops have the same
    size; every failure's play is a real play."""
    from tmpdsl.game.closed_loop import check_closed_loop
    from tmpdsl.verify.sets import applicable

    game = random_game(seed, max_states=80, gr1=True)
    if not applicable(game) or not sem.initial_states(game):
        return False, False
    decide, memory = reference_strategy(game)
    if seed % 2:
        decide = _mutated(game, decide, 0.2, seed)
    reference = check_closed_loop(game, decide, memory)
    path = write_table_controller(tmp_path / f"x{seed}.py", game, decide, memory)
    module = load_controller(path)
    by_states = verify_controller(game, module, method="states")
    by_sets = verify_controller(game, module, method="sets")
    assert by_states.ok == by_sets.ok, (seed, by_states.message, by_sets.message)
    if reference.wins or reference.failure in ("unsafe", "loop", "disabled"):
        assert by_states.ok == reference.wins, (seed, reference.reason, by_states.message)
    if by_states.ok:
        assert by_states.states == by_sets.states, seed
    else:
        _replay(game, by_states)
        _replay(game, by_sets)
    return True, by_states.ok


def test_both_methods_agree_with_the_reference_on_random_games(tmp_path: Path) -> None:
    results = [_cross_check(seed, tmp_path) for seed in range(13)]
    checked = [ok for applies, ok in results if applies]
    assert len(checked) >= 6 and any(checked) and not all(checked), results


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(13, 213))
def test_both_methods_agree_on_more_random_games(seed: int, tmp_path: Path) -> None:
    _cross_check(seed, tmp_path)


def test_running_out_of_memory_is_a_limit_not_a_verdict(fair: Game, tmp_path: Path) -> None:
    """A MemoryError in the check (here raised from inside `decide`, as an allocation past
    `--memory` would) ends the isolated check with "limit", never with a pass or a fail."""
    decide, memory = reference_strategy(fair)
    path = write_table_controller(tmp_path / "oom.py", fair, decide, memory)
    path.write_text(path.read_text().replace("        entry = TABLE.get((_key(state), memory))\n",
                                             "        raise MemoryError\n"))
    report = verify_file(fair, str(path))
    assert report.verdict is not None and report.verdict.status == "limit"
    assert "out of memory" in report.verdict.message


def _emitted_check(seed: int, tmp_path: Path) -> bool | None:
    """The controller tmpc emits for a random realizable GR(1) spec verifies by both
    methods, `step` and its memory tracking included; the same controller edited never to
    move on to the next goal gets the reference closed loop's verdict. None: not GR(1) or
    not realizable."""
    from tests.support.random_games import random_spec
    from tmpdsl import emit
    from tmpdsl.game.closed_loop import check_closed_loop
    from tmpdsl.synth.symbolic.gr1_trees import extract_memory_policy
    from tmpdsl.verify.sets import applicable

    spec, graph = random_spec(seed, max_states=150, gr1=True)
    game = lower(spec, graph)
    result = solve_gr1(game)
    if not game.is_gr1 or not result.realizable:
        return None
    text = emit.emit(game, extract_memory_policy(game, result), graph, spec)
    module = load_controller(_write_text(tmp_path / f"emitted{seed}.py", text))
    methods = ["states", "sets"] if applicable(game) else ["states"]
    for method in methods:
        verdict = verify_controller(game, module, method=method)  # type: ignore[arg-type]
        assert verdict.ok, (seed, method, verdict.message)
        assert verdict.details["step_checked"] is True and verdict.details["memory"] is True
    advance = "        pursued = (pursued + 1) % len(_RECURRENCE_GOALS)\n"
    if advance not in text:
        return True
    stuck = load_controller(_write_text(tmp_path / f"stuck{seed}.py",
                                        text.replace(advance, "        pursued = pursued\n")))
    outside = stuck.OutsideWinningRegion

    def decide(state, memory):  # type: ignore[no-untyped-def]
        try:
            answer = stuck.Controller.decide(game.state_mapping(state), memory)
        except outside:
            return None
        if answer is None:
            return None
        action, next_memory = answer
        move = next(i for i, m in enumerate(game.robot_moves)
                    if m.action == action.name and dict(m.args) == dict(action.args))
        return move, next_memory

    reference = check_closed_loop(game, decide, stuck.Controller.INITIAL_MEMORY)
    for method in methods:
        verdict = verify_controller(game, stuck, method=method)  # type: ignore[arg-type]
        assert verdict.ok == reference.wins, (seed, method, verdict.message, reference.reason)
        if not verdict.ok:
            _replay(game, verdict)
    return reference.wins


def _write_text(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_emitted_controllers_verify_and_edited_ones_get_the_reference_verdict(tmp_path: Path) -> None:
    # Seeds 25 and 55 have two recurrence goals: the edited controller loses there.
    outcomes = [_emitted_check(seed, tmp_path) for seed in (0, 3, 25, 55)]
    assert outcomes == [True, True, False, False], outcomes


@pytest.mark.slow
@pytest.mark.parametrize("seed", [s for s in range(1, 112) if s not in (3, 25, 55)])
def test_more_emitted_controllers(seed: int, tmp_path: Path) -> None:
    _emitted_check(seed, tmp_path)
