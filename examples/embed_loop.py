"""Embed a tmpc controller in a plain Python control loop.

    tmpc examples/yard.tmp -o controller.py
    python examples/embed_loop.py controller.py --rounds 60 --seed 1

The loop is what a robot's software does every round: sense the agents, ask the
controller for an action, execute it. Here the "sensors" are a toy world in which every
agent wanders at most one cell per round and agent variables keep their values, and the
"actuators" just print the motion. Only the standard library and the generated module
are used: tmpc itself need not be installed where this runs.

The controller raises one of two exceptions instead of guessing: `AssumptionViolated` when
an observation breaks the spec's assumptions (an agent moved further than its step, left
its region, or broke an `assume`: the environment, not the proof, is at fault), and
`OutsideWinningRegion` when the state is one the proof does not cover although no
assumption is seen broken (a perception error, or a robot that did not do what it was
told). What to do then is the application's call; this loop does what a real robot should
at least do in both cases: stop moving, report what was observed, and hand over (to an
operator, a re-plan, a safe fallback).
"""

from __future__ import annotations

import argparse
import importlib.util
import random
import sys
import types
from pathlib import Path
from typing import Any


def load_controller(path: str) -> types.ModuleType:
    """Import a generated controller module from a file."""
    spec = importlib.util.spec_from_file_location("controller", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"{path}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules["controller"] = module
    spec.loader.exec_module(module)
    return module


class ToyWorld:
    """Stands in for perception: agents wander by at most one cell per round."""

    def __init__(self, controller: types.ModuleType, rng: random.Random) -> None:
        self.grids: dict[str, tuple[int, int]] = dict(controller.AGENT_GRIDS)
        self.variables: dict[str, tuple[Any, ...]] = dict(controller.AGENT_VARIABLES)
        self.rng = rng
        self.observation: dict[str, Any] = {}

    def first_observation(self, controller: types.ModuleType) -> dict[str, Any]:
        """Agents start anywhere the spec allows: draw until the controller accepts."""
        start = controller.Controller().state
        for _ in range(10_000):
            obs: dict[str, Any] = {
                name: (self.rng.randrange(cols), self.rng.randrange(rows))
                for name, (cols, rows) in self.grids.items()
            }
            obs.update({name: domain[0] for name, domain in self.variables.items()})
            try:
                controller.Controller.decide({**start, **obs})
            except controller.OutsideWinningRegion:
                continue
            self.observation = obs
            return dict(obs)
        raise SystemExit("no start for the agents that the controller accepts")

    def sense(self) -> dict[str, Any]:
        for name, (cols, rows) in self.grids.items():
            col, row = self.observation[name]
            col = min(cols - 1, max(0, col + self.rng.choice((-1, 0, 1))))
            row = min(rows - 1, max(0, row + self.rng.choice((-1, 0, 1))))
            self.observation[name] = (col, row)
        return dict(self.observation)


def execute(action: Any) -> None:
    """Stands in for the robot's motion and manipulation stack."""
    where = f" along {len(action.path)} waypoints" if action.path else ""
    args = ", ".join(f"{k}={v}" for k, v in action.args.items())
    print(f"  execute {action.name}({args}){where}")


def run(controller: types.ModuleType, rounds: int, seed: int) -> str:
    """The control loop; returns "goal", "assumption" (an assumption broken), "outside" (the
    winning region left) or "rounds"."""
    rng = random.Random(seed)
    world = ToyWorld(controller, rng)
    ctl = controller.Controller()
    observation = world.first_observation(controller)
    for k in range(rounds):
        print(f"round {k}: robot {ctl.state}, observed {observation}")
        try:
            action = ctl.step(observation)
        except controller.AssumptionViolated as e:
            print(f"  stop: the world broke {e.assumption!r} ({e}); handing over")
            return "assumption"
        except controller.OutsideWinningRegion as e:
            print(f"  stop: outside the winning region at {e.state}; handing over")
            return "outside"
        if action is None:
            print("  goal reached")
            return "goal"
        execute(action)
        observation = world.sense()
    print(f"  no goal within {rounds} rounds")
    return "rounds"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("controller", help="a module written by `tmpc SPEC -o controller.py`")
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if not Path(args.controller).is_file():
        parser.error(f"{args.controller}: no such file")
    module = load_controller(args.controller)
    print(f"controller for {module.SPEC_NAME!r} ({module.GENERATOR})")
    outcome = run(module, args.rounds, args.seed)
    return 0 if outcome == "goal" else 1


if __name__ == "__main__":
    sys.exit(main())
