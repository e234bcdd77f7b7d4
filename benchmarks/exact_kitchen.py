"""Benchmark of the exact engine on the kitchen family: `python benchmarks/exact_kitchen.py`.

For each FoodPrep size N (default 10 16 20 30 40) it checks `specs/kitchen.tmp -D N=...`,
builds the placement graph (timed separately, not cached), lowers the game and runs
`tmpdsl.synth.exact.solve` (attractor + policy extraction + exhaustive policy check) in a
fresh subprocess per run, so that each run's peak memory (ru_maxrss) is its own. It prints a
table of medians over `--runs` runs and, with `--json PATH`, writes every measurement.
Sizes whose estimated memory exceeds `--memory-gib` (default: 80% of the available memory)
or whose previous size already took longer than `--max-seconds` are skipped and reported as
skipped, with the reason.

    python benchmarks/exact_kitchen.py --sizes 10 16 20 --runs 3
    python benchmarks/exact_kitchen.py --spec specs/kitchen_energy.tmp --sizes 10
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _game(spec_path: str, n: int):
    from tmpdsl.driver import check_source
    from tmpdsl.game.lower import lower
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import Source

    checked = check_source(Source.from_file(spec_path), [("N", str(n))])
    if checked.model is None:
        raise SystemExit("\n".join(str(d) for d in checked.diagnostics))
    t0 = time.perf_counter()
    graph = build_placement_graph(checked.model, use_cache=False)
    t_graph = time.perf_counter() - t0
    t0 = time.perf_counter()
    game = lower(checked.model, graph)
    t_lower = time.perf_counter() - t0
    return game, graph, t_graph, t_lower


def one_run(spec_path: str, n: int) -> dict[str, object]:
    from tmpdsl.synth import exact
    from tmpdsl.synth.policy import tree_size

    game, graph, t_graph, t_lower = _game(spec_path, n)
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = exact.solve(game)
    total = time.perf_counter() - t0
    cpu = time.process_time() - c0
    out: dict[str, object] = {
        "N": n, "states": game.state_count, "places": len(graph.nodes), "edges": len(graph.edges),
        "graph_s": t_graph, "lower_s": t_lower, "total_s": total, "cpu_s": cpu,
        "setup_s": res.stats.get("setup_s"), "solve_s": res.stats.get("solve_s"),
        "extract_s": res.stats.get("extract_s"), "iterations": res.iterations,
        "realizable": res.realizable, "winning": res.winning_count,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if res.policy is not None:
        out["decide_size"] = tree_size(res.policy.decide)
        out["region_size"] = tree_size(res.policy.region)
        out["learn_s"] = res.policy.stats.get("learn_s")
        out["check_s"] = res.policy.stats.get("check_s")
    return out


def _available_gib() -> float:
    from tmpdsl.synth.exact import available_memory

    return available_memory() / 2**30


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "kitchen.tmp"))
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 16, 20, 30, 40])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--memory-gib", type=float, default=None)
    ap.add_argument("--max-seconds", type=float, default=600.0,
                    help="skip larger sizes once one size's median exceeds this")
    ap.add_argument("--json", default=None)
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one is not None:
        print(json.dumps(one_run(args.spec, args.one)))
        return 0

    from tmpdsl.synth import exact

    budget = args.memory_gib if args.memory_gib is not None else 0.8 * _available_gib()
    rows: list[dict[str, object]] = []
    slow = False
    for n in args.sizes:
        game, _, _, _ = _game(args.spec, n)
        need = exact.estimate_bytes(game) / 2**30
        if need > budget:
            rows.append({"N": n, "states": game.state_count,
                         "skipped": f"needs about {need:.1f} GiB > budget {budget:.1f} GiB"})
            print(f"N={n}: skipped ({rows[-1]['skipped']})", flush=True)
            continue
        if slow:
            rows.append({"N": n, "states": game.state_count,
                         "skipped": f"a smaller size took over {args.max_seconds:.0f} s"})
            print(f"N={n}: skipped ({rows[-1]['skipped']})", flush=True)
            continue
        runs = []
        for _ in range(args.runs):
            env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
            proc = subprocess.run([sys.executable, __file__, "--spec", args.spec, "--one", str(n)],
                                  check=False, capture_output=True, text=True, env=env)
            if proc.returncode != 0:
                raise SystemExit(f"N={n} failed:\n{proc.stderr}")
            runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        med = {k: statistics.median([r[k] for r in runs]) for k in
               ("graph_s", "total_s", "cpu_s", "solve_s", "extract_s", "peak_rss_mib")
               if all(isinstance(r.get(k), (int, float)) for r in runs)}
        row = dict(runs[0])
        row.update({f"median_{k}": v for k, v in med.items()})
        row["runs"] = runs
        rows.append(row)
        print(f"N={n}: {row['states']:,} states, median total {med.get('total_s', 0):.2f} s "
              f"(solve {med.get('solve_s', 0):.2f} s, extract {med.get('extract_s', 0) or 0:.2f} s), "
              f"peak {med.get('peak_rss_mib', 0):.0f} MiB, realizable={row['realizable']}", flush=True)
        if med.get("total_s", 0) > args.max_seconds:
            slow = True

    print()
    print("| N | states | rounds | realizable | graph s | solve s | extract+check s | total s | cpu s | peak MiB | decide/region nodes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "skipped" in r:
            print(f"| {r['N']} | {r['states']:,} | skipped: {r['skipped']} ||||||||")
            continue
        ex = r.get("median_extract_s")
        print(f"| {r['N']} | {r['states']:,} | {r['iterations']} | {r['realizable']} | "
              f"{r['median_graph_s']:.2f} | {r['median_solve_s']:.2f} | "
              f"{ex if ex is None else format(ex, '.2f')} | {r['median_total_s']:.2f} | "
              f"{r['median_cpu_s']:.2f} | "
              f"{r['median_peak_rss_mib']:.0f} | {r.get('decide_size', '-')}/{r.get('region_size', '-')} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
