"""Placement-graph timings: median wall time of `build_graph_uncached` over several runs.

    python benchmarks/graph.py [--runs 7] [--only kitchen,paper_arm]

Cases: the disc kitchen (specs/kitchen.tmp, prm 80, connect 8; and connect 5, about 400
edges), the 3-joint mobile arm, the paper-sized 10-DOF arm (specs/paper_arm.tmp) and, when
example-robot-data is installed, the real PR2 (specs/pr2_kitchen.tmp). Graph time is the
stage alone (body + collision world + roadmap), after parsing and checking, without the
cache; a cache hit is timed separately. `cpu s` is the median process CPU time, which
stays meaningful on a busy machine. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tmpdsl.driver import check_source
from tmpdsl.motion.roadmap import build_graph_uncached, build_placement_graph
from tmpdsl.source import Source

SPECS = ROOT / "specs"


def _has_pr2() -> bool:
    try:
        distribution("example-robot-data")
    except PackageNotFoundError:
        return False
    return True


def cases() -> list[tuple[str, Source]]:
    kitchen = Source.from_file(SPECS / "kitchen.tmp")
    connect5 = Source(kitchen.text.replace("roadmap prm 80 seed 1",
                                           "roadmap prm 80 seed 1 connect 5"), kitchen.path)
    found = [("kitchen (disc, prm 80)", kitchen), ("kitchen (disc, prm 80 connect 5)", connect5),
             ("mobile_arm (URDF, 6 DOF)", Source.from_file(SPECS / "mobile_arm.tmp")),
             ("paper_arm (URDF, 10 DOF)", Source.from_file(SPECS / "paper_arm.tmp"))]
    if _has_pr2():
        found.append(("pr2_kitchen (real PR2, 10 DOF)",
                      Source.from_file(SPECS / "pr2_kitchen.tmp")))
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--only", help="comma-separated case-name prefixes")
    args = parser.parse_args()
    wanted = args.only.split(",") if args.only else None
    print(f"{'case':36} {'nodes':>5} {'edges':>5} {'median s':>9} {'min s':>7} "
          f"{'cpu s':>7} {'cache hit s':>11}")
    for name, source in cases():
        if wanted and not any(name.startswith(w) for w in wanted):
            continue
        result = check_source(source)
        if result.model is None:
            print(f"{name}: spec errors: {[d.message for d in result.diagnostics]}")
            return 1
        spec = result.model
        graph = build_graph_uncached(spec)  # warm-up: imports, first-use costs
        times, cpu = [], []
        for _ in range(args.runs):
            start, start_cpu = time.perf_counter(), time.process_time()
            again = build_graph_uncached(spec)
            times.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
            assert again == graph, "the graph changed between runs"
        with tempfile.TemporaryDirectory() as cache_dir:
            build_placement_graph(spec, cache_dir=Path(cache_dir))
            hits = []
            for _ in range(args.runs):
                start = time.perf_counter()
                build_placement_graph(spec, cache_dir=Path(cache_dir))
                hits.append(time.perf_counter() - start)
        print(f"{name:36} {len(graph.nodes):5d} {len(graph.edges):5d} "
              f"{statistics.median(times):9.3f} {min(times):7.3f} "
              f"{statistics.median(cpu):7.3f} {statistics.median(hits):11.4f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
