"""The arguments of `tmpc sweep` (kept apart so that building tmpc's parsers stays cheap:
this module imports nothing but argparse)."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def _limit(kind: type) -> Callable[[str], float | int]:
    """argparse type of --timeout (float) and --memory (int): `tmpdsl.limits`' parsers, as
    for `tmpc SPEC`, imported only when a sweep's arguments are parsed."""

    def parse(text: str) -> float | int:
        from tmpdsl import limits

        try:
            return limits.parse_timeout(text) if kind is float else limits.parse_memory(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", metavar="SPEC", help="a .tmp specification")
    p.add_argument("-D", dest="define", action="append", default=[], metavar="NAME=VALUES",
                   help="a param's values: a list 10,20,40 and/or ranges start:stop:step (stop "
                   "included when reached, decimal arithmetic); repeatable, one per param")
    p.add_argument("--engine", choices=("auto", "ranked", "cegis", "exact", "symbolic"),
                   default="auto",
                   help="synthesis engine for every point (default: auto)")
    p.add_argument("--no-generalize", action="store_true",
                   help="CEGIS: do not generalize counterexamples by relative pose")
    p.add_argument("--timeout", type=_limit(float), metavar="S",
                   help="each point's compile, every stage, gives up after S seconds "
                   "(verdict 'limit')")
    p.add_argument("--memory", type=_limit(int), metavar="SIZE",
                   help="each point's memory budget, e.g. 2G (verdict 'limit' past it)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask scheduler (tcp://host:8786)")
    where.add_argument("--workers", type=int, metavar="K",
                       help="start a local cluster of K worker processes (default: one per core)")
    p.add_argument("--memory-limit", metavar="SIZE",
                   help="local workers: restart a worker past SIZE (e.g. 2GiB); its point is "
                   "retried, then reported")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="results: .jsonl, .json, .csv or .parquet (default: JSON lines on stdout)")
    p.add_argument("--resume", action="store_true",
                   help="keep the points already in -o FILE and compile only the others")
    p.add_argument("--plot", metavar="MAP",
                   help="draw the realizability map (.png or .svg): a grid for two swept "
                   "params, a line for one")
    p.add_argument("--refine", type=int, default=0, metavar="K",
                   help="bisect K times between neighbouring points of opposite verdicts")
    p.add_argument("--emit", metavar="DIR", help="write each realizable point's controller "
                   "to DIR/<point>.py")
    p.add_argument("--cache-dir", metavar="DIR", help="placement-graph cache directory")
    p.add_argument("--no-cache", action="store_true",
                   help="every point builds its own placement graph")
    p.add_argument("--quiet", action="store_true", help="no progress display or summary")
