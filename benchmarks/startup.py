"""Start-up of `tmpc` on a small spec: whole-process time and where the imports go.

    python benchmarks/startup.py                    # specs/door.tmp, 7 runs each
    python benchmarks/startup.py --spec specs/pursuit.tmp --runs 11

For `tmpc check SPEC` and `tmpc SPEC -o controller.py` (the compile): the median and the
minimum wall time and CPU time (user + system, children included) of fresh processes, the
share of Python's own start-up (`python -c pass`, and `python -S -c pass` without the site
packages' .pth files) in each, then one `python -X importtime` run of each, summed by
top-level package (tmpdsl's own modules by module), largest first. Bytecode is cached outside the source tree (as in an installed
tmpc) and one warm-up run precedes the timed ones, so the graph and grammar caches are warm.
The issue's target: under 0.25 s whole process. Not a test: numbers depend on the machine
(on a loaded one every figure is inflated; quote them from a quiet machine).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")


def environment() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT)
    env.setdefault("PYTHONPYCACHEPREFIX", str(Path(tempfile.gettempdir()) / "tmpc-bench-pycache"))
    return env


def timed(argv: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, env=environment(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) not in (0, 3):
        raise SystemExit(f"{' '.join(argv)}: exit {os.waitstatus_to_exitcode(status)}")
    return wall, usage.ru_utime + usage.ru_stime


def import_costs(argv: list[str]) -> list[tuple[str, float]]:
    """Self import time (ms) by top-level package; tmpdsl by module."""
    r = subprocess.run([argv[0], "-X", "importtime", *argv[1:]], cwd=ROOT, env=environment(),
                       capture_output=True, text=True, check=False)
    totals: dict[str, float] = {}
    for line in r.stderr.splitlines():
        m = LINE.match(line)
        if not m:
            continue
        name = m.group(4)
        key = name if name.startswith("tmpdsl") else name.split(".")[0]
        totals[key] = totals.get(key, 0.0) + int(m.group(1)) / 1000.0
    return sorted(totals.items(), key=lambda kv: -kv[1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", default="specs/door.tmp")
    p.add_argument("--runs", type=int, default=7)
    p.add_argument("--top", type=int, default=12, help="import costs shown per command")
    args = p.parse_args(argv)
    out = Path(tempfile.mkdtemp(prefix="tmpc-startup-")) / "controller.py"
    py = sys.executable
    commands = {"tmpc check": [py, "-m", "tmpdsl", "check", args.spec],
                "tmpc compile": [py, "-m", "tmpdsl", args.spec, "-o", str(out), "--quiet"],
                "python -c pass": [py, "-c", "pass"],
                "python -S -c pass": [py, "-S", "-c", "pass"]}
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}; {args.runs} runs each")
    cpu_medians: dict[str, float] = {}
    for name, cmd in commands.items():
        timed(cmd)  # warm-up: bytecode, grammar and graph caches
        runs = [timed(cmd) for _ in range(args.runs)]
        walls = [w for w, _ in runs]
        cpus = [c for _, c in runs]
        cpu_medians[name] = statistics.median(cpus)
        print(f"{name:17s} wall median {statistics.median(walls):.3f} s (min {min(walls):.3f}), "
              f"CPU median {statistics.median(cpus):.3f} s (min {min(cpus):.3f})")
    # Python's own start-up (with site-packages' .pth files, and bare) in each command's CPU.
    for name in ("tmpc check", "tmpc compile"):
        print(f"{name}: python's start-up is {cpu_medians['python -c pass'] / cpu_medians[name]:.0%}"
              f" of its CPU ({cpu_medians['python -S -c pass'] / cpu_medians[name]:.0%} without site)")
    for name in ("tmpc check", "tmpc compile"):
        costs = import_costs(commands[name])
        total = sum(ms for _, ms in costs)
        print(f"\n{name}: imports {total:.0f} ms in all (self times, -X importtime):")
        for key, ms in costs[:args.top]:
            print(f"  {ms:7.1f} ms  {key}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
