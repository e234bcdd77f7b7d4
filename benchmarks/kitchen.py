"""The benchmark (BENCHMARK.md): tmpc against slugs, omega and tulip, family by family.

    python benchmarks/kitchen.py --slugs ~/slugs/src/slugs          # every family, N up to 100
    python benchmarks/kitchen.py --families kitchen,room1 --sizes 10,16 --reps 1 --cap 120
    python benchmarks/kitchen.py --engine symbolic                  # tmpc's engine, passed on

Every number is a **whole process**, started fresh, on the same machine and in the same run:

- `tmpc`: `python -m tmpdsl SPEC -D N=… -o controller.py` (the full compile a user runs:
  check, placement graph from a warm cache, lowering, synthesis, emitted controller), with
  `--engine` passed through when given (`tmpc`'s own default otherwise). Exit 0 is
  realizable, 3 unrealizable, 4 a limit; `--tmpc-variants cegis,exact,nogen` adds rows for
  other engines.
- `slugs`: the structured-slugs file from `tmpc export --to slugs` (its export time is the
  `export` column, not charged to slugs), turned into slugsin by slugs' own `compiler.py`
  (its time is reported apart, `compile_s`, also not charged), then the `slugs` binary with
  its default semantics (as the exported header says). `--slugs PATH` is the binary;
  `compiler.py` is taken from the same checkout (or `--slugs-compiler PATH`).
- `omega`: `python game_omega.py`, the module written by `tmpc export --to omega` (omega 0.4 +
  dd.cudd: it builds the BDDs from the exported formulas and runs omega's GR(1) fixpoint).
- `tulip`: tulip 1.4 (GR(1) back end omega 0.3) on the same Moore game as a `GRSpec`, in its
  own interpreter (`$TMPC_TULIP_PYTHON` or `~/.cache/tmpc/tulip-venv/bin/python`, see
  docs/benchmark.md); the process imports tulip, builds the spec and calls `is_realizable`.

A peer that is not installed is reported as skipped, never faked. Each cell is the median
of `--reps` runs (fewer when one run already used most of `--budget`; the row says how
many), with the run's peak memory (`ru_maxrss` of the process and its children). A run over
`--cap` seconds is killed (`timeout`) and that system is not run at larger N of the family.
Each family knows its expected verdict; a system that answers otherwise is flagged.

Families (`--families`, default all): kitchen, kitchen_blocked, kitchen_energy,
kitchen_energy_unreal (emin = 4), room1 / room2 (an open 8 m room, one / two chefs),
kitchen_three (three chefs; skipped while specs/kitchen_three.tmp does not exist), small
(pursuit.tmp, a grid of about 40 places and one hunter: start-up time), and the GR(1)
families patrol (specs/patrol.tmp: two recurrence goals) and kitchen_fair
(specs/kitchen_fair.tmp: a reach goal under a fairness assumption on the chefs), exported
with their liveness sections (slugs' ENV_LIVENESS/SYS_LIVENESS, omega's `[]<>`, tulip's
env_prog/sys_prog). `--stop-above 60` runs larger N of a family for a system only while
its median stays under 60 s.

Writes `benchmarks/results/families.json` (one row per family, system and N),
`families.md` (per family: times, memory, verdicts, and each peer's time divided by
tmpc's at the same N) and semi-log plots `family_<name>.png`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
GR1_FIXTURES = ROOT / "tests" / "synth" / "gr1_specs"  # where the GR(1) specs were before specs/
RESULTS = ROOT / "benchmarks" / "results"
TULIP_DEFAULT = Path.home() / ".cache" / "tmpc" / "tulip-venv" / "bin" / "python"
KITCHEN_SIZES = (10, 16, 20, 30, 40, 50, 60, 80, 100)
ROOM_SIZES = (8, 16, 24, 32, 48, 64, 80, 100)
GR1_SIZES = (10, 20, 30, 40, 50, 60, 80, 100)


@dataclass(frozen=True)
class Family:
    name: str
    spec: str  # file name under specs/
    param: str  # the size parameter
    defines: tuple[tuple[str, str], ...]
    sizes: tuple[int, ...]
    expected: str  # "realizable" | "unrealizable"
    title: str


FAMILIES = {f.name: f for f in (
    Family("kitchen", "kitchen.tmp", "N", (), KITCHEN_SIZES, "realizable",
           "kitchen(N): two chefs at the passes (cf. Fig. 5)"),
    Family("kitchen_blocked", "kitchen_blocked.tmp", "N", (), KITCHEN_SIZES, "unrealizable",
           "kitchen_blocked(N): the chefs roam the counter line"),
    # E = 28: since a real assigned to an integer is rounded down (a move costs ceil(2 x
    # length) units), the spec's own E = 18 no longer reaches the sink at all; with 28 the
    # budget again suffices for a route through any pass but only a nearly shortest one, and
    # emin = 4 (one unit less) is unrealizable while the sink stays in reach (N = 10, 16).
    Family("kitchen_energy", "kitchen_energy.tmp", "N", (("E", "28"),), KITCHEN_SIZES,
           "realizable", "kitchen_energy(N), E = 28: battery above emin = 3 (cf. Fig. 6)"),
    Family("kitchen_energy_unreal", "kitchen_energy.tmp", "N", (("E", "28"), ("emin", "4")),
           KITCHEN_SIZES, "unrealizable", "kitchen_energy(N), E = 28, emin = 4: one unit short"),
    Family("room1", "room.tmp", "N", (("chefs", "1"),), ROOM_SIZES, "realizable",
           "open 8 m room, N x N chef grid, one chef"),
    Family("room2", "room.tmp", "N", (("chefs", "2"),), ROOM_SIZES, "unrealizable",
           "open 8 m room, N x N chef grid, two chefs"),
    Family("kitchen_three", "kitchen_three.tmp", "N", (), KITCHEN_SIZES, "unrealizable",
           "kitchen with three chefs"),
    Family("small", "pursuit.tmp", "size", (), (6, 7, 8), "unrealizable",
           "small grid games (pursuit.tmp, size x size places, one hunter): start-up"),
    # GR(1) (issue #14): recurrence goals, and a fairness assumption on the chefs.
    Family("patrol", "patrol.tmp", "N", (), GR1_SIZES, "realizable",
           "patrol(N): fetch at the sink, deliver at the dock, forever (two recurrence goals)"),
    Family("kitchen_fair", "kitchen_fair.tmp", "N", (), GR1_SIZES, "realizable",
           "kitchen_fair(N): chefs anywhere in FoodPrep, fair (always eventually in the corner)"),
)}
PEERS = ("slugs", "omega", "tulip")


# ---------------------------------------------------------------- child modes


def _load_game(spec: str, defines: list[tuple[str, str]], cache_dir: str):
    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.source import Source

    result = compile_spec(Source.from_file(spec), CompileOptions(
        overrides=tuple(defines), until="lower", cache_dir=cache_dir))
    if result.game is None:
        raise SystemExit("spec errors: " + "; ".join(d.message for d in result.diagnostics))
    return result.game


def tulip_spec(game) -> dict:
    """The exported Moore game as the pieces of a tulip `GRSpec` (its syntax is slugs-like)."""
    from tmpdsl.export import And, slugs_formula, to_gr1_moore

    g = to_gr1_moore(game)
    memo: dict = {}

    def conjuncts(f) -> list[str]:
        return [slugs_formula(i, memo) for i in (f.items if isinstance(f, And) else (f,))]

    return {
        "env_vars": {v.name: (0, max(1, v.size - 1)) for v in g.vars if v.owner == "env"},
        "sys_vars": {v.name: (0, max(1, v.size - 1)) for v in g.vars if v.owner == "sys"},
        "env_init": conjuncts(g.env_init), "sys_init": conjuncts(g.sys_init),
        "env_safety": conjuncts(g.env_trans), "sys_safety": conjuncts(g.sys_trans),
        # One progress formula per GR(1) liveness condition, never split at a conjunction.
        "sys_prog": [slugs_formula(f, memo) for f in g.sys_liveness],
        "env_prog": [slugs_formula(f, memo) for f in g.env_liveness],
    }


def child_tulip(path: str) -> dict:
    """Runs under tulip's own interpreter: only the standard library and tulip. tulip's
    parser recurses once per operand of a long disjunction (the tabulated atoms), so it
    runs with a deep recursion limit on a thread with a large stack (as slugs' compiler.py
    raises its own limits)."""
    import threading

    answer: dict = {}

    def run() -> None:
        answer.update(_tulip_solve(path))

    sys.setrecursionlimit(1_000_000)
    threading.stack_size(1 << 29)
    worker = threading.Thread(target=run)
    worker.start()
    worker.join()
    if not answer:
        raise SystemExit("tulip failed (see above)")
    return answer


def _tulip_solve(path: str) -> dict:
    from tulip import spec as tspec
    from tulip import synth

    data = json.loads(Path(path).read_text())
    s = tspec.GRSpec(env_vars={k: tuple(v) for k, v in data["env_vars"].items()},
                     sys_vars={k: tuple(v) for k, v in data["sys_vars"].items()},
                     env_init=data["env_init"], sys_init=data["sys_init"],
                     env_safety=data["env_safety"], sys_safety=data["sys_safety"],
                     env_prog=data["env_prog"], sys_prog=data["sys_prog"])
    s.moore = True
    s.plus_one = True
    s.qinit = r"\A \E"
    ok = synth.is_realizable(s, solver="omega")
    return {"verdict": "realizable" if ok else "unrealizable"}


# ---------------------------------------------------------------- running one process


# GNU time reports the peak memory of exactly the process it starts (and its children):
# `ru_maxrss` read by this script would also count this script's own memory, which a child
# inherits until it executes its program.
GNU_TIME = "/usr/bin/time"


def child_environment() -> dict[str, str]:
    """The runs' environment: this checkout first on the path, and Python's bytecode cached
    (in a directory of the run, not the source tree), as in an installed tmpc: without it
    (PYTHONDONTWRITEBYTECODE) every tmpc process would recompile its modules from source."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT)
    env.setdefault("PYTHONPYCACHEPREFIX", str(Path(tempfile.gettempdir()) / "tmpc-bench-pycache"))
    return env


def run_process(argv: list[str], cap: float, stdout_path: Path | None = None) -> dict:
    """One whole process: wall seconds, peak MiB (its own and its children's), exit code and
    output; {"status": "timeout"} past the cap."""
    out_file = stdout_path.open("w") if stdout_path else subprocess.PIPE
    rss_file = None
    if Path(GNU_TIME).exists():
        fd, rss_file = tempfile.mkstemp(prefix="tmpc-bench-rss-")
        os.close(fd)
        argv = [GNU_TIME, "-q", "-f", "%M", "-o", rss_file, *argv]
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=out_file, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=child_environment(), start_new_session=True)
    deadline = time.monotonic() + cap
    while True:
        pid, status, rusage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)  # the run's own process group, children too
            os.wait4(proc.pid, 0)
            if rss_file is not None:
                os.unlink(rss_file)
            if stdout_path:
                out_file.close()  # type: ignore[union-attr]
            return {"status": "timeout", "seconds": None}
        time.sleep(0.005)
    seconds = time.perf_counter() - t0
    out = "" if stdout_path else (proc.stdout.read() if proc.stdout else "")
    if stdout_path:
        out_file.close()  # type: ignore[union-attr]
    err = proc.stderr.read() if proc.stderr else ""
    peak_kib = rusage.ru_maxrss
    if rss_file is not None:
        text = Path(rss_file).read_text().split()
        os.unlink(rss_file)
        if text and text[-1].isdigit():
            peak_kib = int(text[-1])
    return {"status": "done", "seconds": seconds, "peak_mib": peak_kib / 1024.0,
            "code": os.waitstatus_to_exitcode(status), "out": out, "err": err}


def tmpc_verdict(r: dict) -> tuple[str, str]:
    """(status, verdict) of a tmpc compile: exit 0 realizable, 3 unrealizable, 4 limit."""
    code = r["code"]
    if code == 0:
        return "ok", "realizable"
    if code == 3:
        return "ok", "unrealizable"
    if code == 4:
        return "limit", ""
    return "error", ""


def omega_verdict(r: dict) -> tuple[str, str]:
    words = r["out"].split()
    if r["code"] in (0, 3) and words and words[0] in ("realizable", "unrealizable"):
        return "ok", words[0]
    return "error", ""


def slugs_verdict(r: dict) -> tuple[str, str]:
    from tmpdsl.export.slugs_tool import verdict

    v = verdict(r["out"] + r["err"])
    if r["code"] != 0 or v is None:
        return "error", ""
    return "ok", "realizable" if v else "unrealizable"


def json_verdict(r: dict) -> tuple[str, str]:
    lines = [ln for ln in r["out"].splitlines() if ln.startswith("{")]
    if r["code"] != 0 or not lines:
        return "error", ""
    return "ok", json.loads(lines[-1])["verdict"]


def measure(argv: list[str], judge, reps: int, cap: float, budget: float) -> dict:
    """Up to `reps` whole-process runs (fewer once `budget` seconds would be exceeded)."""
    times, peaks, verdicts = [], [], set()
    spent = 0.0
    for _ in range(reps):
        r = run_process(argv, cap)
        if r["status"] == "timeout":
            return {"status": "timeout", "median_s": None, "runs": len(times) + 1,
                    "message": f"over the {cap:.0f} s cap"}
        status, verdict = judge(r)
        if status != "ok":
            lines = (r["err"].strip() or r["out"].strip()).splitlines()
            return {"status": status, "median_s": None, "peak_mib": r["peak_mib"],
                    "runs": len(times) + 1, "seconds": round(r["seconds"], 3),
                    "message": lines[-1][:300] if lines else f"exit {r['code']}"}
        times.append(r["seconds"])
        peaks.append(r["peak_mib"])
        verdicts.add(verdict)
        spent += r["seconds"]
        if spent + r["seconds"] > budget:
            break
    return {"status": "ok", "median_s": statistics.median(times), "peak_mib": max(peaks),
            "runs": len(times), "times_s": [round(t, 4) for t in times],
            "verdict": "/".join(sorted(verdicts))}


# ---------------------------------------------------------------- peers


def tulip_python() -> str | None:
    env = os.environ.get("TMPC_TULIP_PYTHON")
    candidates = [Path(env)] if env else []
    candidates.append(TULIP_DEFAULT)
    for c in candidates:
        if c.exists():
            r = subprocess.run([str(c), "-c", "import tulip, omega, dd.cudd"], capture_output=True,
                               check=False)
            if r.returncode == 0:
                return str(c)
    try:
        import tulip  # noqa: F401
        return sys.executable
    except ImportError:
        return None


def omega_available() -> tuple[bool, str]:
    try:
        import dd.cudd  # noqa: F401
        import omega  # noqa: F401
    except ImportError as e:
        return False, f"not installed ({e.name}); pip install '.[bench]'"
    return True, ""


def versions(slugs: str | None) -> dict:
    out = {"python": platform.python_version()}
    for mod in ("omega", "dd"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", "?")
        except ImportError:
            pass
    tp = tulip_python()
    if tp:
        r = subprocess.run([tp, "-c", "import tulip, omega; print(tulip.__version__, omega.__version__)"],
                           capture_output=True, check=False, text=True)
        if r.returncode == 0:
            t, o = r.stdout.split()
            out["tulip"] = f"{t} (omega {o})"
    if slugs:
        git = Path(slugs).resolve().parent.parent
        r = subprocess.run(["git", "-C", str(git), "log", "-1", "--format=%h %cs"],
                           capture_output=True, check=False, text=True)
        out["slugs"] = r.stdout.strip() or "(built from source)"
    return out


def machine() -> dict:
    info = {"nproc": os.cpu_count(), "platform": platform.platform(),
            "loadavg": " ".join(f"{x:.1f}" for x in os.getloadavg())}
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, check=False, text=True).stdout
        for line in lscpu.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("Model name", "Thread(s) per core"):
                info[key.strip()] = value.strip()
    except OSError:
        pass
    try:
        mem = Path("/proc/meminfo").read_text().splitlines()[0].split()[1]
        info["memory_gib"] = round(int(mem) / 2**20, 1)
    except OSError:
        pass
    return info


# ---------------------------------------------------------------- the parent


def spec_path(fam: Family) -> Path:
    """specs/<spec>, or the GR(1) test fixture of that name while it is not in specs/."""
    spec = SPECS / fam.spec
    if not spec.exists() and (GR1_FIXTURES / fam.spec).exists():
        return GR1_FIXTURES / fam.spec
    return spec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", help=f"comma-separated subset of {','.join(FAMILIES)}")
    p.add_argument("--sizes", help="comma-separated N for every family chosen (default: each "
                                   "family's own list, up to 100)")
    p.add_argument("--max-n", type=int, default=None, help="drop default sizes above this")
    p.add_argument("--reps", type=int, default=3, help="runs per system and N (median)")
    p.add_argument("--cap", type=float, default=600.0, help="per-run cap, seconds")
    p.add_argument("--stop-above", type=float, default=None, metavar="S",
                   help="do not run a system at larger N of a family once its median is over "
                        "S seconds (default: only a timeout stops it)")
    p.add_argument("--budget", type=float, default=900.0,
                   help="stop repeating a system at one N after this many seconds")
    p.add_argument("--systems", help="comma-separated subset of tmpc,slugs,omega,tulip "
                                     "(plus tmpc-<engine> variants)")
    p.add_argument("--engine", help="tmpc's --engine for the `tmpc` rows (default: tmpc's own)")
    p.add_argument("--tmpc-variants", default="",
                   help="extra tmpc rows, comma-separated engines (e.g. cegis,exact; nogen = "
                        "cegis --no-generalize)")
    p.add_argument("--slugs", help="the slugs binary (else $TMPC_SLUGS or slugs on the PATH)")
    p.add_argument("--slugs-compiler", help="slugs' tools/StructuredSlugsParser/compiler.py "
                                            "(default: in the binary's checkout)")
    p.add_argument("--out", default=str(RESULTS), help="results directory")
    p.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = p.parse_args(argv)

    if args.child:
        kind, *rest = args.child
        if kind == "tulip":
            print(json.dumps(child_tulip(rest[0])))
        elif kind == "tulip-export":  # SPEC CACHE OUT NAME=VALUE...
            defines = [tuple(d.split("=", 1)) for d in rest[3:]]
            game = _load_game(rest[0], defines, rest[1])  # type: ignore[arg-type]
            Path(rest[2]).write_text(json.dumps(tulip_spec(game)))
        else:
            raise SystemExit(f"unknown child {kind}")
        return 0

    from tmpdsl.export.slugs_tool import compile_command, find_compiler, find_slugs, solve_command

    families = [FAMILIES[f] for f in args.families.split(",")] if args.families \
        else list(FAMILIES.values())
    variants = [v for v in args.tmpc_variants.split(",") if v]
    systems = args.systems.split(",") if args.systems else \
        ["tmpc"] + [f"tmpc-{v}" for v in variants] + list(PEERS)
    slugs = find_slugs(args.slugs)
    compiler = find_compiler(slugs, args.slugs_compiler) if slugs else None
    if args.slugs and slugs is None:
        raise SystemExit(f"--slugs {args.slugs}: not an executable file")
    tp = tulip_python()
    available = {"omega": omega_available(),
                 "slugs": (True, "") if slugs and compiler else
                 (False, "no slugs binary (--slugs PATH or $TMPC_SLUGS)" if not slugs
                  else "slugs' compiler.py not found (--slugs-compiler PATH)"),
                 "tulip": (True, "") if tp else
                 (False, "tulip is not installed (see docs/benchmark.md)")}
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="tmpc-bench-"))
    cache = str(work / "graph-cache")
    py = sys.executable
    me = str(Path(__file__).resolve())
    rows: list[dict] = []
    meta = {"machine": machine(), "versions": versions(slugs if available["slugs"][0] else None),
            "argv": sys.argv[1:], "engine": args.engine or "(tmpc's default)",
            "started_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    for fam in families:
        spec = spec_path(fam)
        if not spec.exists():
            log(f"{fam.name}: {spec.relative_to(ROOT)} does not exist: skipped")
            rows.append({"family": fam.name, "system": "-", "N": None, "status": "skipped",
                         "message": f"{fam.spec} does not exist"})
            continue
        sizes = [int(s) for s in args.sizes.split(",")] if args.sizes else list(fam.sizes)
        if args.max_n:
            sizes = [n for n in sizes if n <= args.max_n]
        given_up: dict[str, int] = {}
        slow: dict[str, int] = {}  # over --stop-above at that N
        for n in sizes:
            defines = [*fam.defines, (fam.param, str(n))]
            dflags = [x for name, value in defines for x in ("-D", f"{name}={value}")]
            tag = f"{fam.name}_{n}"
            log(f"{fam.name} {fam.param}={n}:")
            exports: dict[str, dict] = {}

            def export(to: str, path: Path, spec: Path = spec, dflags: list[str] = dflags,
                       exports: dict[str, dict] = exports) -> dict:
                """`tmpc export` once per format (whole process; it also warms the cache)."""
                if to not in exports:
                    r = run_process([py, "-m", "tmpdsl", "export", str(spec), *dflags, "--to", to,
                                     "-o", str(path), "--cache-dir", cache], args.cap)
                    ok = r["status"] == "done" and r["code"] == 0
                    exports[to] = {"ok": ok, "seconds": r.get("seconds"),
                                   "message": "" if ok else (r.get("err", "").strip()
                                                             .splitlines() or ["timeout"])[-1]}
                return exports[to]

            # The placement graph alone, uncached (one whole `tmpc graph` process), then
            # the cache the compiles read is warmed by the slugs export (timed too).
            g = run_process([py, "-m", "tmpdsl", "graph", str(spec), *dflags, "--no-cache"],
                            args.cap)
            graph_s = round(g["seconds"], 3) if g["status"] == "done" and g["code"] == 0 else None
            slugs_file = work / f"{tag}.slugs"
            export("slugs", slugs_file)
            for system in systems:
                row: dict = {"family": fam.name, "system": system, "N": n, "median_s": None,
                             "graph_s": graph_s}
                if system in given_up:
                    row.update(status="skipped", message=f"timed out at N={given_up[system]}")
                elif system in slow:
                    row.update(status="skipped", message=f"over {args.stop_above:g} s at "
                                                         f"N={slow[system]}")
                elif system == "tmpc" or system.startswith("tmpc-"):
                    engine = args.engine if system == "tmpc" else system[5:]
                    flags = []
                    if engine == "nogen":
                        flags = ["--engine", "cegis", "--no-generalize"]
                    elif engine:
                        flags = ["--engine", engine]
                    argv_ = [py, "-m", "tmpdsl", str(spec), *dflags, "-o", str(work / "ctl.py"),
                             "--quiet", "--cache-dir", cache, *flags]
                    row.update(measure(argv_, tmpc_verdict, args.reps, args.cap, args.budget))
                elif not available[system][0]:
                    row.update(status="skipped", message=available[system][1])
                elif system == "slugs":
                    e = export("slugs", slugs_file)
                    row["export_s"] = e["seconds"]
                    if not e["ok"]:
                        row.update(status="export-error", message=e["message"])
                    else:
                        slugsin = work / f"{tag}.slugsin"
                        c = run_process(compile_command(compiler, slugs_file), args.cap,
                                        stdout_path=slugsin)
                        if c["status"] != "done" or c["code"] != 0:
                            row.update(status="error", message="compiler.py: " + (
                                c.get("err", "").strip().splitlines() or ["timeout"])[-1])
                        else:
                            row["compile_s"] = round(c["seconds"], 3)
                            row.update(measure(solve_command(slugs, slugsin), slugs_verdict,
                                               args.reps, args.cap, args.budget))
                elif system == "omega":
                    path = work / f"{tag}_omega.py"
                    e = export("omega", path)
                    row["export_s"] = e["seconds"]
                    if not e["ok"]:
                        row.update(status="export-error", message=e["message"])
                    else:
                        row.update(measure([py, str(path)], omega_verdict, args.reps, args.cap,
                                           args.budget))
                elif system == "tulip":
                    path = work / f"{tag}_tulip.json"
                    t0 = time.perf_counter()
                    r = run_process([py, me, "--child", "tulip-export", str(spec), cache,
                                     str(path), *[f"{a}={b}" for a, b in defines]], args.cap)
                    row["export_s"] = round(time.perf_counter() - t0, 3)
                    if r["status"] != "done" or r["code"] != 0:
                        row.update(status="export-error", message=(
                            r.get("err", "").strip().splitlines() or ["timeout"])[-1])
                    else:
                        row.update(measure([tp, me, "--child", "tulip", str(path)],
                                           json_verdict, args.reps, args.cap, args.budget))
                else:
                    raise SystemExit(f"unknown system {system}")
                if row["status"] == "timeout":
                    given_up[system] = n
                elif args.stop_above is not None and row["median_s"] is not None \
                        and row["median_s"] > args.stop_above:
                    slow[system] = n
                if row.get("verdict") and row["verdict"] != fam.expected:
                    row["wrong_verdict"] = True
                if row.get("export_s") is not None:
                    row["export_s"] = round(row["export_s"], 3)
                rows.append(row)
                med, peak = row["median_s"], row.get("peak_mib")
                log(f"  {system:12s} {row['status']:8s} "
                    + ("-" if med is None else f"{med:.3f} s") + " "
                    + ("" if peak is None else f"{peak:.0f} MiB ")
                    + f"{row.get('verdict', '')}{' (WRONG)' if row.get('wrong_verdict') else ''} "
                    + f"{row.get('message', '')}")
            write_results(rows, meta, out_dir)
    write_results(rows, meta, out_dir, final=True)
    return 0


# ---------------------------------------------------------------- reports


def write_results(rows: list[dict], meta: dict, out_dir: Path, final: bool = False) -> None:
    keep = []
    for r in rows:
        row = {k: v for k, v in r.items() if v not in (None, "") or k in ("median_s", "N")}
        for key in ("median_s", "peak_mib"):
            if isinstance(row.get(key), float):
                row[key] = round(row[key], 4 if key == "median_s" else 1)
        keep.append(row)
    meta = {**meta, "finished_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
            "loadavg_end": " ".join(f"{x:.1f}" for x in os.getloadavg())}
    (out_dir / "families.json").write_text(json.dumps({"meta": meta, "rows": keep}, indent=1)
                                           + "\n")
    (out_dir / "families.md").write_text(markdown(keep, meta))
    if final:
        plot(keep, out_dir)


def _systems(rows: list[dict]) -> list[str]:
    seen = [r["system"] for r in rows if r["system"] != "-"]
    tmpc = [s for s in dict.fromkeys(seen) if s.startswith("tmpc")]
    return tmpc + [s for s in PEERS if s in seen]


def markdown(rows: list[dict], meta: dict) -> str:
    m, v = meta["machine"], meta["versions"]
    lines = ["# Benchmark families (`python benchmarks/kitchen.py`)", "",
             f"Machine: {m.get('Model name', '?')}, {m.get('nproc')} CPUs, "
             f"{m.get('memory_gib', '?')} GiB; {m.get('platform')}; "
             + ", ".join(f"{k} {val}" for k, val in v.items())
             + f". tmpc engine: {meta['engine']}. Started {meta['started_utc']} UTC, load "
             f"average at the start {m.get('loadavg')}, at the end {meta.get('loadavg_end')}.",
             "", ("Each cell: median whole-process wall time over the runs / peak memory. "
             "slugs is its binary alone (the export and compiler.py are not charged to it; "
             "the `export` column is `tmpc export --to slugs`, whole process); `graph` is "
             "`tmpc graph --no-cache`, whole process (tmpc's compiles read the graph from a "
             "warm cache)."), ""]
    for fam in FAMILIES.values():
        frows = [r for r in rows if r["family"] == fam.name]
        if not frows:
            continue
        lines += [f"## {fam.name}: {fam.title}", "",
                  f"`specs/{fam.spec}`" + "".join(f" -D {a}={b}" for a, b in fam.defines)
                  + f" -D {fam.param}=…; expected: {fam.expected}.", ""]
        if all(r["status"] == "skipped" and r["system"] == "-" for r in frows):
            lines += [f"Skipped: {frows[0]['message']}.", ""]
            continue
        systems = _systems(frows)
        cell = {(r["system"], r["N"]): r for r in frows}
        ns = sorted({r["N"] for r in frows if r["N"] is not None})

        def show(r: dict | None) -> str:
            if r is None:
                return ""
            if r["status"] != "ok":
                return r["status"]
            flag = " **WRONG**" if r.get("wrong_verdict") else ""
            runs = "" if r.get("runs", 1) >= 3 else f" ({r['runs']} run{'s' if r['runs'] > 1 else ''})"
            return f"{r['median_s']:.2f} s / {r['peak_mib']:.0f} MiB{runs}{flag}"

        lines.append(f"| {fam.param} | graph | export | " + " | ".join(systems) + " |")
        lines.append("|---" * (len(systems) + 3) + "|")
        for n in ns:
            ex = next((r.get("export_s") for r in frows if r["N"] == n and r.get("export_s")), None)
            gr = next((r.get("graph_s") for r in frows if r["N"] == n and r.get("graph_s")), None)
            lines.append(f"| {n} | {'' if gr is None else f'{gr:.2f} s'} | "
                         f"{'' if ex is None else f'{ex:.2f} s'} | "
                         + " | ".join(show(cell.get((s, n))) for s in systems) + " |")
        peers = [s for s in systems if s in PEERS]
        if cell and peers and any(cell.get(("tmpc", n), {}).get("status") == "ok" for n in ns):
            lines += ["", "Peer time / tmpc time at the same N (same run; > 1: tmpc is faster):",
                      "", f"| {fam.param} | " + " | ".join(f"{p} / tmpc" for p in peers) + " |",
                      "|---" * (len(peers) + 1) + "|"]
            for n in ns:
                base = cell.get(("tmpc", n))
                parts = []
                for p in peers:
                    r = cell.get((p, n))
                    if r and base and r["status"] == "ok" and base["status"] == "ok":
                        parts.append(f"{r['median_s'] / base['median_s']:.2g}×")
                    elif r and base and base["status"] == "ok" and r["status"] == "timeout":
                        parts.append("peer timeout")
                    elif r and base and r["status"] == "ok" and base["status"] != "ok":
                        parts.append(f"tmpc {base['status']}")
                    else:
                        parts.append("–" if r is None else r["status"])
                lines.append(f"| {n} | " + " | ".join(parts) + " |")
        notes = [f"- {r['system']} at {fam.param}={r['N']}: {r['status']} ({r['message']})"
                 for r in frows if r["status"] not in ("ok", "skipped") and r.get("message")]
        skipped = sorted({f"{r['system']}: {r['message']}" for r in frows
                          if r["status"] == "skipped" and not r["message"].startswith(("timed out", "over "))})
        if notes:
            lines += ["", "Not measured:"] + notes
        if skipped:
            lines += ["", "Skipped: " + "; ".join(skipped) + "."]
        lines.append("")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    marks = {"slugs": "s-", "omega": "D-", "tulip": "v-"}
    for fam in FAMILIES.values():
        frows = [r for r in rows if r["family"] == fam.name and r["N"] is not None]
        if not frows:
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
        drawn = False
        notes = []
        for s in _systems(frows):
            pts = sorted((r["N"], r["median_s"]) for r in frows
                         if r["system"] == s and r["status"] == "ok" and r["median_s"])
            bad = sorted((r["N"], r["status"]) for r in frows
                         if r["system"] == s and r["status"] in ("timeout", "limit", "error"))
            if bad:
                notes.append(f"{s}: {bad[0][1]} at {fam.param} = {bad[0][0]}")
            if not pts:
                continue
            ax.semilogy([q[0] for q in pts], [q[1] for q in pts], marks.get(s, "o-"), label=s)
            drawn = True
        if notes:
            ax.text(0.02, 0.98, "\n".join(notes), transform=ax.transAxes, fontsize=7, va="top")
        ax.set_xlabel(f"{fam.param}")
        ax.set_ylabel("whole-process time (s, log scale)")
        ax.set_title(fam.title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        if drawn:
            ax.legend(fontsize=8, loc="lower right")
        fig.tight_layout()
        fig.savefig(out_dir / f"family_{fam.name}.png")
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
