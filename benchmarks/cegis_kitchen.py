"""Benchmark of the CEGIS engine on the kitchen family: `python benchmarks/cegis_kitchen.py`.

For each FoodPrep size N (default 10 16 20 30 40) it checks `specs/kitchen.tmp -D N=...`,
builds the placement graph once (timed separately: graph time is not synthesis time),
lowers the game and runs `tmpdsl.synth.cegis.synthesize` `--runs` times in three settings:
with generalization, without it (`--no-generalize` in the CLI) and with the energy
requirement (`specs/kitchen_energy.tmp`, with generalization). Each run gets `--cap` seconds;
a run that hits it is reported as "timeout", and a setting that timed out at one N is not
run at larger N (reported "skipped"). It prints medians (synthesis time, iterations,
counterexamples) and, with `--json PATH`, writes every measurement. Wall time and CPU time
(`time.process_time`, Z3 included: it runs in-process) are both reported, with the load
average, because the machines are shared.

    python benchmarks/cegis_kitchen.py --sizes 10 16 --runs 3 --cap 120
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tmpdsl.driver import check_source
from tmpdsl.game.lower import lower
from tmpdsl.motion.roadmap import build_graph_uncached
from tmpdsl.source import Source
from tmpdsl.synth.cegis import synthesize

SETTINGS = (
    ("generalize", "specs/kitchen.tmp", True),
    ("no-generalize", "specs/kitchen.tmp", False),
    ("energy", "specs/kitchen_energy.tmp", True),
)


def build_game(spec: str, n: int):
    checked = check_source(Source.from_file(ROOT / spec), [("N", str(n))])
    if checked.model is None:
        raise SystemExit("\n".join(str(d) for d in checked.diagnostics))
    t = time.perf_counter()
    graph = build_graph_uncached(checked.model)
    graph_time = time.perf_counter() - t
    return lower(checked.model, graph), graph_time


def run(game, generalize: bool, cap: float) -> dict[str, object]:
    cpu = time.process_time()
    res = synthesize(game, generalize=generalize, deadline=time.monotonic() + cap)
    cpu = time.process_time() - cpu
    timeout = res.status == "gave_up" and "time limit" in res.reason
    return {
        "status": "timeout" if timeout else res.status,
        "reason": res.reason,
        "seconds": float(res.stats["total"]),  # type: ignore[arg-type]
        "cpu_seconds": cpu,
        "iterations": res.iterations,
        "counterexamples": res.counterexamples,
        "stats": {k: v for k, v in res.stats.items() if k != "time"},
        "time": res.stats.get("time"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 16, 20, 30, 40])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cap", type=float, default=120.0, help="seconds per run")
    ap.add_argument("--only", nargs="+", choices=[s[0] for s in SETTINGS])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    settings = [s for s in SETTINGS if not args.only or s[0] in args.only]
    stopped: set[str] = set()
    rows = []
    for n in args.sizes:
        games = {}
        for name, spec, generalize in settings:
            if name in stopped:
                rows.append({"N": n, "setting": name, "status": "skipped"})
                print(f"N={n:3d} {name:14s} skipped (timed out at a smaller N)", flush=True)
                continue
            if spec not in games:
                games[spec] = build_game(spec, n)
            game, graph_time = games[spec]
            runs = [run(game, generalize, args.cap) for _ in range(args.runs)]
            statuses = sorted({r["status"] for r in runs})
            med = statistics.median(float(r["seconds"]) for r in runs)  # type: ignore[arg-type]
            cpu = statistics.median(float(r["cpu_seconds"]) for r in runs)  # type: ignore[arg-type]
            iters = statistics.median(int(r["iterations"]) for r in runs)  # type: ignore[arg-type]
            cex = statistics.median(int(r["counterexamples"]) for r in runs)  # type: ignore[arg-type]
            status = "/".join(statuses)
            if "timeout" in statuses:
                stopped.add(name)
            row = {"N": n, "setting": name, "status": status, "median_seconds": med,
                   "median_cpu_seconds": cpu, "load_average": os.getloadavg()[0],
                   "graph_seconds": graph_time, "states": game.state_count,
                   "iterations": iters, "counterexamples": cex, "runs": runs}
            rows.append(row)
            shown = "timeout" if status == "timeout" else f"{med:6.2f} s (cpu {cpu:5.2f} s)"
            print(f"N={n:3d} {name:14s} {status:10s} {shown:>10s}  iterations {iters:6.0f}  "
                  f"cex {cex:6.0f}  states {game.state_count:.2e}  graph {graph_time:.2f} s  "
                  f"load {os.getloadavg()[0]:.1f}",
                  flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=str) + "\n")


if __name__ == "__main__":
    main()
