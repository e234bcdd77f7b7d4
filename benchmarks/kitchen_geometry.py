"""Evidence for the kitchen's geometry: realizable / ranked / open-loop verdicts per N.

    python benchmarks/kitchen_geometry.py [--n 10 16 20] [--spec kitchen ...] [--range 1.5]
                                          [--workers K] [--scheduler ADDRESS]

For each kitchen spec and N it prints, from the exact engine (`tmpdsl.synth.exact`):
- full:     the game is realizable (the robot may wait, react, take any move);
- ranked:   realizable when the robot may only make moves that strictly decrease the
            shortest-path length (over the roadmap) from its place to the sink, and never
            wait: the only policies the paper's CEGIS synthesizer (DistanceToGoal ranking,
            `tmpdsl.synth.cegis`) can find;
- openloop: a fixed path exists that is safe against every chef behaviour: a path through
            places at least the clearance away from every cell a chef may stand on (the
            FoodPrep cells inside the regions named in `assume ... always` conditions, or
            all FoodPrep cells if there are none).
The specs' roadmaps carry `range 1.5`, limiting a move to 1.5 m (without it OMPL's PRM joins
places up to 7 m apart, and the robot jumps through a pass in one move). --range R further
drops the placement graph's edges longer than R, to probe other robot speeds (at the default
1.5 it changes nothing). --cegis S also runs the CEGIS synthesizer on each game.

The points (spec x N) run on `tmpc sweep`'s Python API (`tmpdsl.sweep.run.run_sweep`, with
this script's `geometry_point` as the task): one at a time by default, so that the seconds
shown do not share cores; --workers K or --scheduler ADDRESS spread them (verdicts only).

Expected: kitchen and kitchen_energy full and ranked realizable, openloop False, at every N;
kitchen_blocked unrealizable; kitchen_energy with a too-small budget (-D emin=...)
unrealizable (--energy-check).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import heapq
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tmpdsl import model as m
from tmpdsl.driver import check_source
from tmpdsl.game.lower import lower
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.motion.roadmap import build_placement_graph
from tmpdsl.source import Source
from tmpdsl.sweep.params import Axis
from tmpdsl.sweep.point import PointOptions, base_record
from tmpdsl.sweep.run import ClusterOptions, connect, run_sweep
from tmpdsl.sweep.store import MemoryStore
from tmpdsl.synth import exact

SPECS = ("kitchen", "kitchen_energy", "kitchen_blocked")


def load(name: str, defs: list[tuple[str, str]]):
    path = ROOT / "specs" / f"{name}.tmp"
    r = check_source(Source(path.read_text(), str(path)), defs)
    errs = [d for d in r.diagnostics if d.severity == "error"]
    if errs or r.model is None:
        raise SystemExit("\n".join(map(str, r.diagnostics)))
    return r.model


def limited(graph: PlacementGraph, R: float | None) -> PlacementGraph:
    if R is None:
        return graph
    return PlacementGraph(
        graph.nodes, tuple(e for e in graph.edges if e.length <= R), graph.joint_names
    )


def _regions_in(expr, out: set[str]) -> None:
    if isinstance(expr, m.InRegion):
        out.add(expr.region)
    if dataclasses.is_dataclass(expr):
        for f in dataclasses.fields(expr):
            v = getattr(expr, f.name)
            for x in v if isinstance(v, tuple) else (v,):
                if dataclasses.is_dataclass(x):
                    _regions_in(x, out)


def chef_cells(spec) -> list[tuple[float, float]]:
    fp = spec.workspace.region("foodprep")
    cells = [fp.cell_centre(c, r) for c in range(fp.cells[0]) for r in range(fp.cells[1])]
    names: set[str] = set()
    for a in spec.assumes:
        if a.kind == "always":
            _regions_in(a.body, names)
    names.discard("foodprep")
    if names:
        rects = [spec.workspace.region(n).rect for n in names]
        cells = [p for p in cells if any(r.contains(*p) for r in rects)]
    return cells


def clearance(spec) -> float:
    for req in spec.requires:
        body = req.body
        if isinstance(body, m.Compare) and isinstance(body.left, m.Distance):
            return float(body.right.value)
        if isinstance(body, m.BoolOp):  # an array expands to a conjunction of one bound
            while isinstance(body, m.BoolOp):
                body = body.left
            if isinstance(body, m.Compare) and isinstance(body.left, m.Distance):
                return float(body.right.value)
    raise SystemExit("no `require ...: always distance(robot, chef) >= C` found")


def sink_distance(graph: PlacementGraph, goal: int) -> list[float]:
    dist = [math.inf] * len(graph.nodes)
    dist[goal] = 0.0
    pq = [(0.0, goal)]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u]:
            continue
        for v in graph.neighbours[u]:
            nd = d + graph.edge(u, v).length
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(pq, (nd, v))
    return dist


def ranked_game(game, graph: PlacementGraph, dist: list[float]):
    """The same game, the robot restricted to strictly sink-closer moves and no waiting."""
    moves = []
    for mv in game.robot_moves:
        if mv.action == "move":
            here = m.Const(False, m.BOOL)
            for q, node in enumerate(graph.nodes):
                if dist[mv.target_place] < dist[q]:
                    here = m.BoolOp("or", here, m.Compare("==", m.At(), m.PlaceLit(node.name)))
            moves.append(dataclasses.replace(mv, guard=m.BoolOp("and", mv.guard, here)))
        elif mv.action == "wait":
            moves.append(dataclasses.replace(mv, guard=m.Const(False, m.BOOL)))
        else:
            moves.append(mv)
    return dataclasses.replace(game, robot_moves=tuple(moves))


def open_loop(spec, graph: PlacementGraph) -> bool:
    cells, c = chef_cells(spec), clearance(spec)
    safe = [min(math.dist(n.pose[:2], p) for p in cells) >= c for n in graph.nodes]
    start, goal = graph.index[spec.robot.start], graph.index["sink"]
    seen, todo = {start}, [start]
    while todo:
        u = todo.pop()
        for v in graph.neighbours[u]:
            if safe[v] and v not in seen:
                seen.add(v)
                todo.append(v)
    return goal in seen


def solve(game) -> str:
    try:
        return str(exact.solve(game).realizable)
    except exact.LimitExceeded:  # the exact engine's memory budget
        return "limit"


def verdicts(spec, graph: PlacementGraph, ranked: bool = True, cegis_s: float = 0) -> dict:
    game = lower(spec, graph)
    t = time.perf_counter()
    out = {"full": solve(game)}
    out["t_full"] = round(time.perf_counter() - t, 1)
    if ranked:
        dist = sink_distance(graph, graph.index["sink"])
        t = time.perf_counter()
        out["ranked"] = solve(ranked_game(game, graph, dist))
        out["t_ranked"] = round(time.perf_counter() - t, 1)
    out["openloop"] = open_loop(spec, graph)
    out["places"], out["edges"] = len(graph.nodes), len(graph.edges)
    if cegis_s:
        from tmpdsl.synth import cegis

        t = time.perf_counter()
        r = cegis.synthesize(game, deadline=time.monotonic() + cegis_s)
        out["cegis"] = f"{r.status} ({time.perf_counter() - t:.1f} s)"
    return out


def geometry_point(source_text, source_path, point_id, params, origin, options, shared, *,
                   max_edge: float | None = None, ranked: bool = True, cegis_s: float = 0):
    """The sweep task: one (spec, N, ...) point's verdicts as a sweep record. The placement
    graph is the sweep's shared build for this geometry (it does not depend on N)."""
    record = base_record(point_id, params, origin, source_text, options)
    checked = check_source(Source(source_text, source_path), list(params.items()))
    if checked.model is None:
        record.update(status="spec_error", message="; ".join(map(str, checked.diagnostics)))
        return record
    spec = checked.model
    graph = shared[1] if shared is not None and shared[1] is not None else \
        build_placement_graph(spec, cache_dir=None, use_cache=False)
    out = verdicts(spec, limited(graph, max_edge), ranked, cegis_s)
    record.update(out, status={"True": "realizable", "False": "unrealizable"}.get(out["full"],
                                                                                  "limit"),
                  decided_by="exact", graph_build_s=shared[2] if shared else None)
    return record


def sweep_points(name: str, axes, client, **task_options) -> list[dict]:
    path = ROOT / "specs" / f"{name}.tmp"
    result = run_sweep(Source(path.read_text(), str(path)), axes, PointOptions(engine="exact"),
                       store=MemoryStore(), client=client,
                       task=functools.partial(geometry_point, **task_options))
    if result.interrupted:
        raise KeyboardInterrupt
    return result.records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 16, 20])
    ap.add_argument("--spec", nargs="+", default=list(SPECS), choices=SPECS)
    ap.add_argument(
        "--range",
        type=float,
        default=1.5,
        help="emulated `range R` (metres); 0 keeps every PRM edge",
    )
    ap.add_argument(
        "--energy-check",
        action="store_true",
        help="also show that kitchen_energy with a budget one unit smaller "
        "(emin + 1) is unrealizable at the first N",
    )
    ap.add_argument(
        "--cegis",
        type=float,
        default=0,
        metavar="S",
        help="also run the CEGIS synthesizer (at most S seconds) on each game",
    )
    ap.add_argument("--workers", type=int, default=1, metavar="K",
                    help="points at a time on a local Dask cluster (default 1: timings do not "
                    "share cores)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask scheduler")
    args = ap.parse_args()
    R = args.range or None
    print(f"range {R} m; exact engine; N in {args.n}", flush=True)
    print(
        f"{'spec':16} {'N':>3} {'full':>6} {'ranked':>7} {'openloop':>9}  "
        "(seconds: full, ranked; places, edges)",
        flush=True,
    )
    n_axis = Axis("N", tuple(str(n) for n in args.n))
    with connect(ClusterOptions(scheduler=args.scheduler, workers=args.workers)) as client:
        for name in args.spec:
            for o in sweep_points(name, (n_axis,), client, max_edge=R, cegis_s=args.cegis):
                if o["status"] == "spec_error":
                    raise SystemExit(o["message"])
                print(
                    f"{name:16} {o['params']['N']:>3} {o['full']:>6} {o['ranked']:>7} "
                    f"{o['openloop']!s:>9}  ({o['t_full']}, {o['t_ranked']}; {o['places']}, "
                    f"{o['edges']})" + (f"  cegis: {o['cegis']}" if "cegis" in o else ""),
                    flush=True,
                )
        if args.energy_check:
            spec = load("kitchen_energy", [("N", str(args.n[0]))])
            emin = dict(spec.params)["emin"]
            axes = (Axis("N", (str(args.n[0]),)), Axis("emin", (str(int(emin) + 1),)))
            (o,) = sweep_points("kitchen_energy", axes, client, max_edge=R, ranked=False)
            print(
                f"kitchen_energy -D emin={int(emin) + 1} N={args.n[0]}: full {o['full']} "
                f"({o['t_full']} s)",
                flush=True,
            )

if __name__ == "__main__":
    main()
