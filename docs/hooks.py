"""mkdocs hook: the benchmark's figures live in benchmarks/results/ (where benchmarks/kitchen.py
writes them) and docs/benchmark.md links them as `../benchmarks/results/NAME.png`, which reads
right on a repository browser. For the site, each such image becomes a file of the docs and
the link is rewritten to it, so `mkdocs build --strict` still checks every other link."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]
PREFIX = "../benchmarks/results/"
SITE_DIR = "assets/benchmark"
LINK = re.compile(r"\]\(" + re.escape(PREFIX) + r"([\w.-]+\.(?:png|svg))\)")


def on_files(files: Files, config: Any) -> Files:
    results = ROOT / "benchmarks" / "results"
    for image in sorted([*results.glob("*.png"), *results.glob("*.svg")]):
        files.append(File.generated(config, f"{SITE_DIR}/{image.name}", abs_src_path=str(image)))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    return LINK.sub(lambda m: f"]({SITE_DIR}/{m.group(1)})", markdown)
