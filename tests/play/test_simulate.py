"""`tmpc simulate`: closed-loop plays against random and hostile environments, traces in the
spec's names, PNG and GIF rendering."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import run_tmpc
from tests.support.controllers import corridor, explicit_policy
from tmpdsl import emit
from tmpdsl.game import semantics
from tmpdsl.play.render import render_gif, render_png
from tmpdsl.play.simulate import describe_trace, hostile_ranks, simulate
from tmpdsl.synth import policy as P
from tmpdsl.verify.states import load_controller

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def setup(tmp_path: Path):  # type: ignore[no-untyped-def]
    game, graph, spec = corridor(energy=6)
    path = tmp_path / "ctl.py"
    path.write_text(emit.emit(game, explicit_policy(game), graph, spec))  # type: ignore[arg-type]
    return game, graph, spec, load_controller(path)


def test_random_plays_reach_the_goal_and_follow_the_rules(setup) -> None:  # type: ignore[no-untyped-def]
    game, _, _, module = setup
    for seed in range(20):
        trace = simulate(game, module, env="random", steps=30, seed=seed)
        assert trace.won, (seed, trace.message)
        assert trace.rounds[0].state in semantics.initial_states(game)
        for a, b in zip(trace.rounds, trace.rounds[1:]):
            assert a.move is not None
            assert b.state in semantics.successors(game, a.state, a.move)
        assert semantics.is_goal(game, trace.rounds[-1].state)


def test_plays_are_deterministic_in_the_seed(setup) -> None:  # type: ignore[no-untyped-def]
    game, _, _, module = setup
    first = [simulate(game, module, seed=s).rounds for s in range(6)]
    again = [simulate(game, module, seed=s).rounds for s in range(6)]
    assert first == again
    assert len({r for r in first}) > 1  # the seed matters


def test_the_hostile_environment_maximizes_the_rank(setup) -> None:  # type: ignore[no-untyped-def]
    game, _, _, module = setup
    rank = hostile_ranks(game)
    trace = simulate(game, module, env="adversarial", steps=30, seed=0, rank=rank)
    assert trace.won
    start = trace.rounds[0].state
    assert rank(start) == max(rank(s) for s in semantics.initial_states(game))
    for a, b in zip(trace.rounds, trace.rounds[1:]):
        assert a.move is not None
        assert rank(b.state) == max(rank(t) for t in semantics.successors(game, a.state, a.move))
    random_lengths = [len(simulate(game, module, seed=s).rounds) for s in range(10)]
    assert len(trace.rounds) >= max(random_lengths)


def test_the_hostile_environment_beats_a_careless_controller(tmp_path: Path) -> None:
    game, graph, spec = corridor(clearance=1.2)
    at = game.component_index["at"]
    label = {m.label: i for i, m in enumerate(game.robot_moves)}
    decide = P.Switch((at,), (((0,), P.Leaf(label["move(mid)"])), ((1,), P.Leaf(label["move(sink)"]))),
                      P.Leaf(label["pick"]))
    path = tmp_path / "careless.py"
    path.write_text(emit.emit(game, P.Policy(decide, P.Leaf(1), "cegis", 1), graph, spec))  # type: ignore[arg-type]
    trace = simulate(game, load_controller(path), env="adversarial", steps=10, seed=0)
    assert trace.outcome == "unsafe"
    lines = describe_trace(game, trace)
    assert lines[-1].startswith("unsafe:")
    assert "at = mid" in lines[-2]


def test_running_out_of_steps(setup) -> None:  # type: ignore[no-untyped-def]
    game, _, _, module = setup
    trace = simulate(game, module, steps=1, seed=0)
    assert trace.outcome == "steps" and len(trace.rounds) == 2


def test_render_png_and_gif(setup) -> None:  # type: ignore[no-untyped-def]
    game, graph, spec, module = setup
    trace = simulate(game, module, seed=3)
    png = render_png(spec, graph, game, trace)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000
    assert render_png(spec, graph, game, trace) == png  # no timestamps
    gif = render_gif(spec, graph, game, trace)
    assert gif.startswith(b"GIF8")
    import io

    from PIL import Image

    with Image.open(io.BytesIO(gif)) as im:
        assert im.n_frames == len(trace.rounds)


def test_cli_simulate(tmp_path: Path) -> None:
    door = str(ROOT / "specs" / "door.tmp")
    out = tmp_path / "door_controller.py"
    assert run_tmpc(door, "-o", str(out), "--quiet", cwd=tmp_path).returncode == 0
    done = run_tmpc("simulate", door, str(out), "--env", "adversarial", "--steps", "40",
                 "--render", str(tmp_path / "play.gif"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0].startswith("  0: at = home, door.open = false")
    assert done.stdout.splitlines()[-1].startswith("goal:")
    assert (tmp_path / "play.gif").read_bytes().startswith(b"GIF8")
    again = run_tmpc("simulate", door, str(out), "--seed", "5", "--render", str(tmp_path / "p.png"),
                  cwd=tmp_path)
    assert again.returncode == 0 and (tmp_path / "p.png").read_bytes().startswith(b"\x89PNG")
    bad = run_tmpc("simulate", door, str(out), "--render", str(tmp_path / "p.svg"), cwd=tmp_path)
    assert bad.returncode == 2 and ".png or .gif" in bad.stderr


class _Waiter:
    """A controller that always waits (the play's length is all these tests need)."""

    def __init__(self) -> None:
        self.state = {"at": "dock", "holding": False}

    def step(self, observation: dict[str, object]) -> object:
        import types

        return types.SimpleNamespace(name="wait", args={}, path=())


@pytest.mark.parametrize("env", ["random", "adversarial"])
def test_simulate_starts_at_once_on_a_large_game(env: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Kitchen N = 40 (5.1 M agent starts): the start is sampled, not enumerated, and the
    adversary ranks the answers it has instead of solving the whole game first."""
    import time
    import types

    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.play import simulate as sim
    from tmpdsl.source import Source

    source = Source.from_file(ROOT / "specs" / "kitchen.tmp")
    result = compile_spec(source, CompileOptions(overrides=(("N", "40"),), until="lower"))
    assert result.game is not None
    game = result.game

    def refuse(*_: object, **__: object) -> None:
        raise AssertionError("enumerated every initial state / solved the whole game")

    monkeypatch.setattr(sim.semantics, "initial_states", refuse)
    monkeypatch.setattr(sim, "hostile_ranks", refuse)
    started = time.process_time()  # CPU time: the same on a loaded machine
    trace = sim.simulate(game, types.SimpleNamespace(Controller=_Waiter), env=env, steps=1,  # type: ignore[arg-type]
                         seed=3)
    assert time.process_time() - started < 30  # 0.3 s on a quiet machine
    first = trace.rounds[0].state
    assert semantics.holds(game, game.initially, first)
    assert semantics.holds(game, game.env_invariant, first)
    assert len(trace.rounds) == 2 and trace.rounds[0].move is not None


def test_sampled_starts_are_initial_states_and_follow_the_seed() -> None:
    import random

    from tmpdsl.play.simulate import sample_initial_states

    game, _, _ = corridor(energy=6)
    assert sample_initial_states(game, random.Random(0), 5) == semantics.initial_states(game)


def test_workspace_labels_fit_their_shapes_and_the_picture() -> None:
    """Obstacle labels stay inside their obstacle, region labels inside the workspace, and
    the saved picture holds every label (issue #11: labels were clipped)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from tmpdsl.driver import check_source
    from tmpdsl.motion.plot import draw_workspace
    from tmpdsl.source import Source

    spec = check_source(Source.from_file(ROOT / "specs" / "kitchen.tmp")).model
    assert spec is not None
    ws = spec.workspace
    fig = Figure(figsize=(9.0, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal")
    ax.set_xlim(ws.bounds.x0 - 0.3, ws.bounds.x1 + 0.3)
    ax.set_ylim(ws.bounds.y0 - 0.3, ws.bounds.y1 + 0.3)
    draw_workspace(ax, ws)
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    texts = {t.get_text(): t.get_window_extent(renderer) for t in ax.texts}

    def box(x0: float, y0: float, x1: float, y1: float):  # type: ignore[no-untyped-def]
        (a, b), (c, d) = ax.transData.transform([(x0, y0), (x1, y1)])
        return a, b, c, d

    for ob in ws.obstacles:
        r = ob.rect
        extent = next(e for text, e in texts.items() if text.startswith(ob.name))
        a, b, c, d = box(r.x0, r.y0, r.x1, r.y1)
        assert a - 1 <= extent.x0 and extent.x1 <= c + 1, ob.name
        assert b - 1 <= extent.y0 and extent.y1 <= d + 1, ob.name
    a, b, c, d = box(ws.bounds.x0, ws.bounds.y0, ws.bounds.x1, ws.bounds.y1)
    for region in ws.regions:
        extent = texts[region.name]
        assert a - 1 <= extent.x0 and extent.x1 <= c + 1, region.name
