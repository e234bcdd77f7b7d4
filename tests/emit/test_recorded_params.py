"""Controllers know what they were compiled from (issue #11): `SPEC_PARAMS` records the
folded parameters with the `-D` overrides, and `tmpc verify` / `tmpc simulate` take them
from the controller; a contradicting `-D` is a usage error saying what differs."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import run_tmpc
from tests.support.controllers import load_module
from tmpdsl.emit.recorded import reconcile, recorded_params

# A hall the robot crosses in 5 moves with `fuel0` moves of fuel; the cat stays on a strip
# beside it. W sets the cat's grid and the fuel, so W = 3 and W = 4 are different games.
HALL = """\
param W = 4
param fuel0 = W + 2

workspace {
  bounds (0, 0) .. (6, 2)
  region floor = rect (0, 1.2) .. (6, 2) cells W x 1
}

robot bot {
  body disc 0.2
  roadmap grid 1 connect 4
  place home = (0.5, 0.5)
  place goal_spot = (5.5, 0.5)
  start home
  var fuel: 0 .. 20 = fuel0
  action move(to: place) { pre adjacent(to) and fuel >= 1; eff at := to; eff fuel := fuel - 1 }
  action wait { }
}

agent cat {
  body disc 0.1
  moves in floor step 1
  start in floor
}

goal there: eventually at == goal_spot
require clear: always distance(bot, cat) >= 0.3
"""


def _compiled(tmp_path: Path) -> tuple[Path, Path]:
    spec = tmp_path / "hall.tmp"
    spec.write_text(HALL)
    out = tmp_path / "hall3.py"
    done = run_tmpc(spec, "-D", "W=3", "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    return spec, out


def test_the_module_records_the_folded_parameters(tmp_path: Path) -> None:
    _, out = _compiled(tmp_path)
    module = load_module(out)
    assert module.SPEC_PARAMS == {"W": 3, "fuel0": 5}  # the derived one folded too
    assert recorded_params(out.read_text()) == {"W": 3, "fuel0": 5}


def test_verify_and_simulate_take_the_parameters_from_the_controller(tmp_path: Path) -> None:
    spec, out = _compiled(tmp_path)
    done = run_tmpc("verify", spec, out)  # no -D: the controller's W = 3 applies
    assert done.returncode == 0, done.stdout + done.stderr
    assert "verified" in done.stdout
    done = run_tmpc("verify", spec, out, "-D", "W=3")  # an agreeing -D is fine
    assert done.returncode == 0, done.stdout + done.stderr
    done = run_tmpc("simulate", spec, out, "--steps", "10")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "goal: the goal holds" in done.stdout


def test_a_contradicting_define_is_an_error_naming_both_values(tmp_path: Path) -> None:
    spec, out = _compiled(tmp_path)
    for command in ("verify", "simulate"):
        done = run_tmpc(command, spec, out, "-D", "W=4")
        assert done.returncode == 2, done.stdout + done.stderr
        assert "-D W=4 contradicts the controller, compiled with W = 3" in done.stderr
        assert "Traceback" not in done.stderr


def test_reconcile() -> None:
    plan = reconcile({"N": 40, "step": 4, "gone": 1}, {"N": 40, "step": 2}, given=["N"])
    assert plan.conflicts == ()
    assert plan.overrides == (("step", "4"),)  # the recorded value; `gone` left out
    plan = reconcile({"N": 40, "r": 0.1}, {"N": 20, "r": 0.1}, given=["N", "r"])
    assert plan.conflicts == ("-D N=20 contradicts the controller, compiled with N = 40",)
    assert recorded_params("SPEC_PARAMS = {'r': 0.1, 'b': True}\n") == {"r": 0.1}
    assert recorded_params("x = (\n") is None
    assert recorded_params("SPEC_NAME = 'old'\n") is None  # an older tmpc's controller
