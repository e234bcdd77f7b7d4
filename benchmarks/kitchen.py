"""The kitchen benchmark (BENCHMARK.md): tmpc against GR(1) synthesizers, side by side.

    python benchmarks/kitchen.py                    # N = 10, 16, 20, 30, 40 (+ larger while < 1 min)
    python benchmarks/kitchen.py --sizes 10,16 --runs 2 --timeout 120

For every N, `specs/kitchen.tmp -D N=…` (and `kitchen_energy.tmp`) is checked, its placement
graph built (timed on its own, uncached) and lowered; then each system solves the same game,
each run in a fresh child process with a time cap, its peak memory read from the child's
`ru_maxrss`:

- `tmpc` (the default `--engine auto`: the ranked engine first), `tmpc-cegis` (the paper's
  CEGIS with generalization), `tmpc-nogen` (CEGIS without), `tmpc-energy` and
  `tmpc-cegis-energy` (the same two on the energy variant), `tmpc-exact` (the exact engine):
  the time of `tmpdsl.synth.synthesize`;
- `omega` (omega 0.4 + dd.cudd) and `omega-energy`: the module written by `tmpc export --to
  omega`, timed over its `solve()` (building the BDDs from the exported formulas, then the
  GR(1) fixpoint); `tulip` (tulip 1.4, whose GR(1) back end is omega 0.3): the same game as a
  `GRSpec`, timed over `tulip.synth.is_realizable`. A peer that is not installed is reported
  as skipped. tulip cannot share an environment with omega 0.4 (it pins omega<0.4); it is
  looked for in `$TMPC_TULIP_PYTHON` or `~/.cache/tmpc/tulip-venv/bin/python` (see the
  README's benchmark section for the install).

Writes `benchmarks/results/results.json` (one row per system and N), `results.md` (medians,
peak memory, verdicts, and each peer's time divided by tmpc's) and semi-log plots
`fig5_kitchen.png` and `fig6_energy.png`. Medians are over `--runs` runs (fewer when one
run already uses most of `--budget`; the row says how many).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPECS = {"kitchen": ROOT / "specs" / "kitchen.tmp", "energy": ROOT / "specs" / "kitchen_energy.tmp"}
RESULTS = ROOT / "benchmarks" / "results"
TMPC_SYSTEMS = {
    # system: (spec, engine, generalize)
    "tmpc": ("kitchen", "auto", True),
    "tmpc-cegis": ("kitchen", "cegis", True),
    "tmpc-nogen": ("kitchen", "cegis", False),
    "tmpc-energy": ("energy", "auto", True),
    "tmpc-cegis-energy": ("energy", "cegis", True),
    "tmpc-exact": ("kitchen", "exact", True),
}
PEERS = {"omega": "kitchen", "tulip": "kitchen", "omega-energy": "energy"}
ORDER = ["tmpc", "tmpc-cegis", "tmpc-nogen", "tmpc-energy", "tmpc-cegis-energy", "tmpc-exact",
         "omega", "tulip", "omega-energy"]
# The energy counterpart of each tmpc system a ratio table is based on.
ENERGY_BASE = {"tmpc": "tmpc-energy", "tmpc-cegis": "tmpc-cegis-energy"}
DEFAULT_SIZES = [10, 16, 20, 30, 40]
# The paper's reported times at N = 40 (8-core 3.4 GHz, Z3): Figs. 5 and 6, read off the plots.
PAPER_N40 = {"fig5_kitchen.png": (5.0, "paper, with generalization (reported, ~5 s)"),
             "fig6_energy.png": (10.0, "paper, with energy (reported, ~10 s)")}
TULIP_DEFAULT = Path.home() / ".cache" / "tmpc" / "tulip-venv" / "bin" / "python"


# ---------------------------------------------------------------- children (one run each)


def _load_game(spec_key: str, n: int, cache_dir: str):
    from tmpdsl.driver import check_source
    from tmpdsl.game.lower import lower
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import Source

    checked = check_source(Source.from_file(str(SPECS[spec_key])), [("N", str(n))])
    if checked.model is None:
        raise SystemExit("spec errors: " + "; ".join(d.message for d in checked.diagnostics))
    graph = build_placement_graph(checked.model, cache_dir=Path(cache_dir), use_cache=True)
    max_edge = os.environ.get("TMPC_BENCH_MAX_EDGE")
    if max_edge:  # emulate a `range R` roadmap: no move longer than R metres
        graph = dataclasses.replace(graph, edges=tuple(
            e for e in graph.edges if e.length <= float(max_edge) + 1e-9))
    return checked.model, graph, lower(checked.model, graph)


def child_tmpc(system: str, n: int, cache_dir: str, timeout: float) -> dict:
    from tmpdsl.synth import synthesize

    spec_key, engine, generalize = TMPC_SYSTEMS[system]
    _, _, game = _load_game(spec_key, n, cache_dir)
    # The engines' modules are imported before the clock starts, as the peers' are: the
    # time is the solver call alone for every system.
    t0 = time.perf_counter()
    outcome = synthesize(game, engine=engine, generalize=generalize, timeout=timeout)  # type: ignore[arg-type]
    seconds = time.perf_counter() - t0
    return {"seconds": seconds, "verdict": outcome.status, "states": game.state_count,
            "decided_by": outcome.decided_by, "message": outcome.message}


def child_graph(n: int, cache_dir: str) -> dict:
    from tmpdsl.driver import check_source
    from tmpdsl.motion.roadmap import build_graph_uncached, build_placement_graph
    from tmpdsl.source import Source

    spec = check_source(Source.from_file(str(SPECS["kitchen"])), [("N", str(n))]).model
    assert spec is not None
    t0 = time.perf_counter()
    graph = build_graph_uncached(spec)
    seconds = time.perf_counter() - t0
    for path in SPECS.values():  # warm the cache the timed runs read
        s = check_source(Source.from_file(str(path)), [("N", str(n))]).model
        assert s is not None
        build_placement_graph(s, cache_dir=Path(cache_dir), use_cache=True)
    return {"seconds": seconds, "nodes": len(graph.nodes), "edges": len(graph.edges)}


def child_omega(path: str) -> dict:
    import importlib.util

    spec = importlib.util.spec_from_file_location("exported_game", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    t0 = time.perf_counter()
    ok, t_build, t_solve = module.solve()
    return {"seconds": time.perf_counter() - t0, "verdict": "realizable" if ok else "unrealizable",
            "build_s": t_build, "solve_s": t_solve}


def child_tulip(path: str) -> dict:
    """Runs under tulip's own interpreter: only the standard library and tulip."""
    from tulip import spec as tspec
    from tulip import synth

    data = json.loads(Path(path).read_text())
    t0 = time.perf_counter()
    s = tspec.GRSpec(env_vars={k: tuple(v) for k, v in data["env_vars"].items()},
                     sys_vars={k: tuple(v) for k, v in data["sys_vars"].items()},
                     env_init=data["env_init"], sys_init=data["sys_init"],
                     env_safety=data["env_safety"], sys_safety=data["sys_safety"],
                     env_prog=[], sys_prog=data["sys_prog"])
    s.moore = True
    s.plus_one = True
    s.qinit = r"\A \E"
    ok = synth.is_realizable(s, solver="omega")
    return {"seconds": time.perf_counter() - t0, "verdict": "realizable" if ok else "unrealizable"}


def tulip_spec(game) -> dict:
    """The exported Moore game as the pieces of a tulip `GRSpec` (its syntax is slugs-like)."""
    from tmpdsl.export import And, _slugs, to_gr1_moore

    g = to_gr1_moore(game)
    memo: dict = {}

    def conjuncts(f) -> list[str]:
        return [_slugs(i, memo) for i in (f.items if isinstance(f, And) else (f,))]

    return {
        "env_vars": {v.name: (0, max(1, v.size - 1)) for v in g.vars if v.owner == "env"},
        "sys_vars": {v.name: (0, max(1, v.size - 1)) for v in g.vars if v.owner == "sys"},
        "env_init": conjuncts(g.env_init), "sys_init": conjuncts(g.sys_init),
        "env_safety": conjuncts(g.env_trans), "sys_safety": conjuncts(g.sys_trans),
        "sys_prog": conjuncts(g.goal),
    }


# ---------------------------------------------------------------- the parent


def run_child(argv: list[str], timeout: float) -> dict:
    """Run one child; its JSON answer plus `peak_mib`, or {"status": "timeout"/"error"}."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + timeout
    rusage = None
    while True:
        pid, status, rusage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            proc.kill()
            os.wait4(proc.pid, 0)
            return {"status": "timeout"}
        time.sleep(0.02)
    out = proc.stdout.read() if proc.stdout else ""
    err = proc.stderr.read() if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    peak = rusage.ru_maxrss / 1024.0  # KiB on Linux
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if code != 0 or not lines:
        return {"status": "error", "message": (err.strip().splitlines() or [f"exit {code}"])[-1],
                "peak_mib": peak}
    answer = json.loads(lines[-1])
    answer.update(status="ok", peak_mib=peak)
    return answer


def measure(argv: list[str], runs: int, timeout: float, budget: float) -> dict:
    """Up to `runs` runs (stopping early when the next would overrun `budget` seconds)."""
    results = []
    spent = 0.0
    for _ in range(runs):
        r = run_child(argv, timeout)
        results.append(r)
        if r["status"] != "ok":
            break
        spent += r["seconds"]
        if spent + r["seconds"] > budget:
            break
    ok = [r for r in results if r["status"] == "ok"]
    if not ok or len(ok) < len(results):
        bad = results[-1]
        return {"status": bad["status"], "median_s": None,
                "peak_mib": bad.get("peak_mib"), "message": bad.get("message", ""),
                "runs": len(results)}
    verdicts = sorted({r.get("verdict") for r in ok})
    row = {"status": "ok", "median_s": statistics.median(r["seconds"] for r in ok),
           "peak_mib": max(r["peak_mib"] for r in ok), "runs": len(ok),
           "times_s": [round(r["seconds"], 4) for r in ok], "verdict": "/".join(map(str, verdicts))}
    for key in ("states", "decided_by", "build_s", "solve_s"):
        if key in ok[0]:
            row[key] = ok[0][key] if key in ("states", "decided_by") else \
                statistics.median(r[key] for r in ok)
    if ok[0].get("verdict") == "limit":
        row["status"] = "timeout"
        row["median_s"] = None
        row["message"] = ok[0].get("message", "")
    return row


def tulip_python() -> str | None:
    env = os.environ.get("TMPC_TULIP_PYTHON")
    candidates = [Path(env)] if env else []
    candidates.append(TULIP_DEFAULT)
    for c in candidates:
        if c.exists():
            r = subprocess.run([str(c), "-c", "import tulip, omega, dd.cudd"], capture_output=True, check=False)
            if r.returncode == 0:
                return str(c)
    try:
        import tulip  # noqa: F401
        return sys.executable
    except ImportError:
        return None


def peer_available(name: str) -> tuple[bool, str]:
    if name in ("omega", "omega-energy"):
        try:
            import dd.cudd  # noqa: F401
            import omega  # noqa: F401
        except ImportError as e:
            return False, f"not installed ({e.name}); pip install '.[bench]'"
        return True, ""
    if tulip_python() is None:
        return False, "tulip is not installed (see the README's benchmark section)"
    return True, ""


def versions() -> dict:
    out = {"python": platform.python_version()}
    for mod in ("omega", "dd", "z3"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", None) or (m.get_version_string() if mod == "z3" else "?")
        except ImportError:
            pass
    tp = tulip_python()
    if tp:
        r = subprocess.run([tp, "-c", "import tulip, omega; print(tulip.__version__, omega.__version__)"],
                           capture_output=True, check=False, text=True)
        if r.returncode == 0:
            t, o = r.stdout.split()
            out["tulip"] = f"{t} (omega {o})"
    return out


def machine() -> dict:
    info = {"nproc": os.cpu_count(), "platform": platform.platform(),
            "loadavg": " ".join(f"{x:.1f}" for x in os.getloadavg())}
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, check=False, text=True).stdout
        for line in lscpu.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("Model name", "CPU max MHz", "CPU MHz", "Thread(s) per core"):
                info[key.strip()] = value.strip()
    except OSError:
        pass
    try:
        mem = Path("/proc/meminfo").read_text().splitlines()[0].split()[1]
        info["memory_gib"] = round(int(mem) / 2**20, 1)
    except OSError:
        pass
    return info


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", help="comma-separated N (default 10,16,20,30,40, then larger "
                                   "while every system stays under a minute)")
    p.add_argument("--runs", type=int, default=3, help="runs per system and N (median)")
    p.add_argument("--timeout", type=float, default=300.0, help="cap per run, seconds")
    p.add_argument("--budget", type=float, default=150.0,
                   help="stop repeating a system at one N after this many seconds")
    p.add_argument("--systems", help=f"comma-separated subset of {','.join(ORDER)}")
    p.add_argument("--out", default=str(RESULTS), help="results directory")
    p.add_argument("--max-edge", type=float, metavar="R",
                   help="drop roadmap edges longer than R metres before lowering, for every "
                        "system alike (emulates a `range R` roadmap when the spec lacks it)")
    p.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.max_edge:
        os.environ["TMPC_BENCH_MAX_EDGE"] = str(args.max_edge)

    if args.child:
        kind, *rest = args.child
        if kind == "tmpc":
            answer = child_tmpc(rest[0], int(rest[1]), rest[2], float(rest[3]))
        elif kind == "graph":
            answer = child_graph(int(rest[0]), rest[1])
        elif kind == "omega":
            answer = child_omega(rest[0])
        else:
            answer = child_tulip(rest[0])
        print(json.dumps(answer))
        return 0

    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="tmpc-bench-"))
    cache_dir = str(work / "graph-cache")
    systems = args.systems.split(",") if args.systems else ORDER
    explicit = [int(s) for s in args.sizes.split(",")] if args.sizes else None
    sizes = explicit or list(DEFAULT_SIZES)
    me = [sys.executable, str(Path(__file__).resolve())]
    rows: list[dict] = []
    given_up: dict[str, int] = {}  # system -> N at which it timed out
    available = {s: peer_available(s) for s in systems if s in PEERS}
    tp = tulip_python()

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    k = 0
    while k < len(sizes):
        n = sizes[k]
        k += 1
        g = run_child(me + ["--child", "graph", str(n), cache_dir], args.timeout)
        graph_s = g.get("seconds")
        log(f"N={n}: placement graph {graph_s if graph_s is None else round(graph_s, 2)} s "
            f"({g.get('nodes')} nodes, {g.get('edges')} edges)")
        games = {}
        export_s = {}
        for system in systems:
            row = {"system": system, "N": n, "median_s": None, "peak_mib": None}
            if system in given_up:
                row.update(status="skipped", message=f"timed out at N={given_up[system]}")
            elif system in TMPC_SYSTEMS:
                row.update(measure(me + ["--child", "tmpc", system, str(n), cache_dir,
                                         str(args.timeout)], args.runs, args.timeout, args.budget))
            else:
                ok, why = available[system]
                if not ok:
                    row.update(status="skipped", message=why)
                else:
                    spec_key = PEERS[system]
                    if spec_key not in games:
                        t0 = time.perf_counter()
                        games[spec_key] = _load_game(spec_key, n, cache_dir)[2]
                        export_s[spec_key] = time.perf_counter() - t0
                    game = games[spec_key]
                    t0 = time.perf_counter()
                    if system == "tulip":
                        path = work / f"{spec_key}_{n}_tulip.json"
                        path.write_text(json.dumps(tulip_spec(game)))
                        argv_ = [tp, str(Path(__file__).resolve()), "--child", "tulip", str(path)]
                    else:
                        from tmpdsl.export import export_omega

                        path = work / f"{spec_key}_{n}_omega.py"
                        path.write_text(export_omega(game, path.name))
                        argv_ = me + ["--child", "omega", str(path)]
                    row["export_s"] = round(time.perf_counter() - t0, 3)
                    row.update(measure(argv_, args.runs, args.timeout, args.budget))
            if row["status"] == "timeout":
                given_up[system] = n
            row["graph_s"] = graph_s
            rows.append(row)
            med, peak = row["median_s"], row.get("peak_mib")
            log(f"  {system:13s} {row['status']:8s} "
                + ("-" if med is None else f"{med:.3f} s") + " "
                + ("" if peak is None else f"{peak:.0f} MiB") + " "
                + f"{row.get('verdict', '')} {row.get('message', '')}")
        if explicit is None and k == len(sizes):
            at_n = [r for r in rows if r["N"] == n and r["status"] == "ok"]
            measured = [r for r in rows if r["N"] == n and r["status"] in ("ok", "timeout")]
            if measured and len(at_n) == len(measured) and all(r["median_s"] < 60 for r in at_n):
                sizes.append(n + 10)
        write_results(rows, out_dir)
    write_results(rows, out_dir, final=True)
    return 0


# ---------------------------------------------------------------- reports


def write_results(rows: list[dict], out_dir: Path, final: bool = False) -> None:
    keep = []
    for r in rows:
        row = {"system": r["system"], "N": r["N"], "median_s": r["median_s"],
               "peak_mib": None if r.get("peak_mib") is None else round(r["peak_mib"], 1),
               "status": r["status"]}
        for key in ("runs", "times_s", "verdict", "states", "decided_by", "graph_s", "export_s",
                    "build_s", "solve_s", "message"):
            if r.get(key) not in (None, ""):
                row[key] = r[key]
        if row["median_s"] is not None:
            row["median_s"] = round(row["median_s"], 4)
        keep.append(row)
    doc = keep
    (out_dir / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out_dir / "results.md").write_text(markdown(keep))
    if final:
        plot(keep, out_dir)


def markdown(rows: list[dict]) -> str:
    ns = sorted({r["N"] for r in rows})
    systems = [s for s in ORDER if any(r["system"] == s for r in rows)]
    cell = {(r["system"], r["N"]): r for r in rows}

    def show(r: dict | None) -> str:
        if r is None:
            return ""
        if r["status"] != "ok":
            return r["status"]
        return f"{r['median_s']:.2f} s / {r['peak_mib']:.0f} MiB"

    m = machine()
    v = versions()
    lines = ["# Kitchen benchmark (`python benchmarks/kitchen.py`)", "",
             f"Machine: {m.get('Model name', '?')}, {m.get('nproc')} CPUs, "
             f"{m.get('memory_gib', '?')} GiB; {m.get('platform')}; load average at the end "
             f"{m.get('loadavg')} (other work shares the machine); "
             + ", ".join(f"{k} {val}" for k, val in v.items()) + ".", "",
             (f"Roadmap edges longer than {os.environ['TMPC_BENCH_MAX_EDGE']} m dropped "
                "(`--max-edge`) for every system. " if os.environ.get("TMPC_BENCH_MAX_EDGE") else "")
             + "Median synthesis time over the runs / peak memory of the run's process "
             "(placement graph excluded; it is the `graph` column).", ""]
    lines.append("| N | states | graph | " + " | ".join(systems) + " |")
    lines.append("|---" * (len(systems) + 3) + "|")
    for n in ns:
        states = next((r.get("states") for r in rows if r["N"] == n and r.get("states")), None)
        graph = next((r.get("graph_s") for r in rows if r["N"] == n and r.get("graph_s")), None)
        lines.append(f"| {n} | {'' if states is None else f'{states:.2e}'} | "
                     f"{'' if graph is None else f'{graph:.2f} s'} | "
                     + " | ".join(show(cell.get((s, n))) for s in systems) + " |")
    for base in ("tmpc", "tmpc-cegis", "tmpc-exact"):
        if not any(cell.get((base, n), {}).get("status") == "ok" for n in ns):
            continue
        peers = [s for s in systems if s not in TMPC_SYSTEMS
                 and (base in ENERGY_BASE or not s.endswith("-energy"))]
        lines += ["", (f"Each peer's median time divided by `{base}`'s at the same N "
                       "(same run; > 1 means tmpc is faster):"), ""]
        lines.append("| N | " + " | ".join(f"{p} / {base}" for p in peers) + " |")
        lines.append("|---" * (len(peers) + 1) + "|")
        for n in ns:
            parts = []
            for p in peers:
                base_row = cell.get((ENERGY_BASE[base] if p.endswith("-energy") and base in ENERGY_BASE
                                     else base, n))
                r = cell.get((p, n))
                if (r and base_row and r["status"] == "ok" and base_row["status"] == "ok"
                        and base_row["median_s"]):
                    parts.append(f"{r['median_s'] / base_row['median_s']:.2g}×")
                elif r and r["status"] == "timeout" and base_row and base_row["status"] == "ok":
                    parts.append("timeout")
                else:
                    parts.append("–" if r is None else r["status"])
            lines.append(f"| {n} | " + " | ".join(parts) + " |")
        if base in ENERGY_BASE:
            lines.append("")
            lines.append(f"(`omega-energy` is divided by `{ENERGY_BASE[base]}`.)")
    verdicts = sorted({(r["system"], r["N"], r["verdict"]) for r in rows if r.get("verdict")})
    by_n: dict[int, set[str]] = {}
    for _, n, verdict in verdicts:
        by_n.setdefault(n, set()).add(verdict)
    lines += ["", "Verdicts: " + "; ".join(
        f"N={n}: " + ", ".join(f"{s} {vd}" for s, nn, vd in verdicts if nn == n) for n in sorted(by_n))]
    notes = [f"- {r['system']} at N={r['N']}: {r['status']} ({r['message']})"
             for r in rows if r["status"] != "ok" and r.get("message")]
    if notes:
        lines += ["", "Not measured:"] + notes
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"tmpc": ("o-", "tmpc (default engine)"),
             "tmpc-cegis": ("P-", "tmpc CEGIS, generalization"),
             "tmpc-cegis-energy": ("P--", "tmpc CEGIS with energy"),
             "tmpc-nogen": ("s--", "tmpc, no generalization"),
             "tmpc-exact": ("^-", "tmpc exact engine"),
             "tmpc-energy": ("o-", "tmpc with energy"),
             "omega": ("D-", "omega 0.4 + dd.cudd (GR(1))"),
             "tulip": ("v-", "tulip 1.4 (GR(1), omega 0.3)"),
             "omega-energy": ("D--", "omega with energy (GR(1))")}
    figures = [("fig5_kitchen.png", ["tmpc", "tmpc-cegis", "tmpc-nogen", "tmpc-exact", "omega",
                                     "tulip"],
                "Kitchen: synthesis time vs FoodPrep size (cf. Fig. 5)"),
               ("fig6_energy.png", ["tmpc", "tmpc-energy", "tmpc-cegis", "tmpc-cegis-energy",
                                    "omega", "omega-energy"],
                "Kitchen with the energy requirement (cf. Fig. 6)")]
    for name, systems, title in figures:
        fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
        drawn = False
        for s in systems:
            pts = sorted((r["N"], r["median_s"]) for r in rows
                         if r["system"] == s and r["status"] == "ok" and r["median_s"])
            if not pts:
                continue
            fmt, label = style[s]
            ax.semilogy([p[0] for p in pts], [p[1] for p in pts], fmt, label=label)
            drawn = True
            timeouts = [r["N"] for r in rows if r["system"] == s and r["status"] == "timeout"]
            for n in timeouts:
                ax.annotate("timeout", (n, pts[-1][1]), fontsize=7, ha="center")
        notes = []
        for s in systems:
            if not any(r["system"] == s and r["status"] == "ok" for r in rows):
                first = min((r["N"] for r in rows if r["system"] == s
                             and r["status"] in ("timeout", "error")), default=None)
                if first is not None:
                    status = next(r["status"] for r in rows if r["system"] == s and r["N"] == first)
                    notes.append(f"{style[s][1]}: {status} at N = {first}")
        if notes:
            ax.text(0.02, 0.02, "\n".join(notes), transform=ax.transAxes, fontsize=7,
                    va="bottom")
        paper = PAPER_N40.get(name)
        if paper is not None:
            ax.semilogy([40], [paper[0]], "k*", markersize=10, label=paper[1])
            drawn = True
        ax.set_xlabel("FoodPrep region size N (N × N cells)")
        ax.set_ylabel("synthesis time (s, log scale)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        if drawn:
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out_dir / name)
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
