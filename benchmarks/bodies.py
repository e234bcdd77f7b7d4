"""The agents' body tables (issue #11): how much of the lowering they take, disc and PR2.

    python benchmarks/bodies.py                       # kitchen, disc and PR2, N = 10 20 40
    python benchmarks/bodies.py --n 40 --runs 5 --robots pr2
    python benchmarks/bodies.py --baseline c8c3304^   # also time bodies.py as of a revision

The disc robot is specs/kitchen.tmp as it is; the PR2 is the same kitchen with the body
`robots/pr2_right_arm.urdf` (and the sink 0.6 m further from the washer, where the PR2
fits), two chefs with `body disc 0.3` (it needs the `pr2` extra for the meshes). Each run is
a fresh process (the placement graph comes from the cache, warmed first) that reports CPU
seconds (`time.process_time`) of three parts of the lowering:

- rest: the lowering without the bodies (`tmpdsl.game.lower.lower` with the pass skipped),
- robot: loading the URDF robot model (its first load in the process, imports included;
  zero for the disc),
- tables: `add_agent_bodies` (the place and sweep tables, the moves' guards).

The issue's target: tables (with the robot) < 0.5 s for the disc and < 5 s for the PR2 at
N = 40 (on the quiet machine of earlier sessions). `--baseline REV` times the bodies module
of REV (`git show REV:tmpdsl/game/bodies.py`) in the same run, runs interleaved, for
before/after ratios. Prints medians; `--json FILE` keeps every run. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KITCHEN = ROOT / "specs" / "kitchen.tmp"


def kitchen_text(robot: str) -> str:
    text = KITCHEN.read_text()
    if robot == "disc":
        return text
    for old, new in (('body disc 0.35', 'body urdf "robots/pr2_right_arm.urdf"'),
                     ('place sink = (9.2, 3)', 'place sink = (8.6, 3)')):
        if old not in text:
            raise SystemExit(f"{KITCHEN}: no {old!r} to make the PR2 kitchen from")
        text = text.replace(old, new)
    return text


def child(robot: str, n: int, bodies_file: str) -> dict[str, float]:
    """One measurement, in this (fresh) process."""
    import importlib.util
    import time

    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.game import lower as lowering
    from tmpdsl.source import Source

    source = Source(kitchen_text(robot), str(KITCHEN.with_name(f"kitchen_{robot}.tmp")))
    result = compile_spec(source, CompileOptions(until="graph", overrides=(("N", str(n)),)))
    if result.graph is None or result.model is None:
        raise SystemExit(f"{robot} N={n}: {result.diagnostics}")
    bodies: object
    if bodies_file:
        spec = importlib.util.spec_from_file_location("tmpdsl.game.bodies_baseline", bodies_file)
        assert spec is not None and spec.loader is not None
        bodies = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = bodies  # type: ignore[assignment]
        spec.loader.exec_module(bodies)  # type: ignore[arg-type]
    else:
        from tmpdsl.game import bodies
    add_agent_bodies = bodies.add_agent_bodies  # type: ignore[attr-defined]
    lowering.add_agent_bodies = lambda game, spec, graph: game  # type: ignore[assignment]
    t0 = time.process_time()
    game = lowering.lower(result.model, result.graph)
    t1 = time.process_time()
    if robot != "disc":
        from tmpdsl.motion.urdf import load_robot

        load_robot(str(Path(source.directory) / result.model.robot.body.path))  # type: ignore[union-attr]
    t2 = time.process_time()
    with_bodies = add_agent_bodies(game, result.model, result.graph)
    t3 = time.process_time()
    tables = sum(t.size for t in (v.dense() if hasattr(v, "dense") else v
                                  for v in with_bodies.geometry.cell_tables.values()))
    return {"rest": t1 - t0, "robot": t2 - t1, "tables": t3 - t2, "cells": tables}


def measure(robot: str, n: int, bodies_file: str) -> dict[str, float]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT)
    env.setdefault("PYTHONPYCACHEPREFIX", str(Path(tempfile.gettempdir()) / "tmpc-bench-pycache"))
    out = subprocess.run([sys.executable, __file__, "--child", robot, str(n), bodies_file],
                         cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{robot} N={n}: exit {out.returncode}\n{out.stderr[-2000:]}")
    result: dict[str, float] = json.loads(out.stdout.splitlines()[-1])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 20, 40])
    ap.add_argument("--robots", nargs="+", default=["disc", "pr2"], choices=["disc", "pr2"])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--baseline", metavar="REV", help="also time tmpdsl/game/bodies.py of REV")
    ap.add_argument("--json", type=Path, help="write every run here")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        robot, n, bodies_file = args.child
        print(json.dumps(child(robot, int(n), bodies_file)))
        return
    versions = {"current": ""}
    if args.baseline:
        text = subprocess.run(["git", "show", f"{args.baseline}:tmpdsl/game/bodies.py"], cwd=ROOT,
                              capture_output=True, text=True, check=True).stdout
        baseline = Path(tempfile.mkdtemp()) / "bodies_baseline.py"
        baseline.write_text(text)
        versions = {args.baseline: str(baseline), "current": ""}
    runs: list[dict[str, object]] = []
    print(f"{'robot':5} {'N':>3} {'version':>12} {'rest':>7} {'robot':>7} {'tables':>7}   CPU s, "
          f"median of {args.runs}")
    for robot in args.robots:
        for n in args.n:
            measure(robot, n, "")  # warms the graph cache and the bytecode
            got: dict[str, list[dict[str, float]]] = {v: [] for v in versions}
            for _ in range(args.runs):
                for version, file in versions.items():  # interleaved: same load for both
                    got[version].append(measure(robot, n, file))
            for version, rows in got.items():
                med = {k: statistics.median(r[k] for r in rows) for k in ("rest", "robot", "tables")}
                print(f"{robot:5} {n:3} {version:>12} {med['rest']:7.2f} {med['robot']:7.2f} "
                      f"{med['tables']:7.2f}")
                runs += [{"robot": robot, "n": n, "version": version, **r} for r in rows]
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1) + "\n")


if __name__ == "__main__":
    main()
