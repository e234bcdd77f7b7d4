"""Finding and running the slugs GR(1) synthesizer on an exported structured-slugs file.

slugs (github.com/VerifiableRobotics/slugs) is not packaged: it is built from its checkout
(`make` in `src/`). Its binary is found through `$TMPC_SLUGS` or `slugs` on the PATH; its
structured-slugs compiler (`tools/StructuredSlugsParser/compiler.py`, Python 3) through
`$TMPC_SLUGS_COMPILER` or next to the binary in the checkout. slugs runs with its default
semantics (no option): realizable iff every input valuation satisfying ENV_INIT has an
output valuation satisfying SYS_INIT from which the system wins, which is the semantics
`export_slugs` writes for (`--sysInitRoboticsSemantics` would be a different game).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

COMPILER_IN_CHECKOUT = Path("tools") / "StructuredSlugsParser" / "compiler.py"
REALIZABLE = "RESULT: Specification is realizable."
UNREALIZABLE = "RESULT: Specification is unrealizable."


def find_slugs(explicit: str | None = None) -> str | None:
    """The slugs binary: `explicit`, else `$TMPC_SLUGS`, else `slugs` on the PATH."""
    for candidate in (explicit, os.environ.get("TMPC_SLUGS")):
        if candidate:
            return candidate if Path(candidate).is_file() and os.access(candidate, os.X_OK) \
                else None
    return shutil.which("slugs")


def find_compiler(slugs: str, explicit: str | None = None) -> str | None:
    """compiler.py: `explicit`, else `$TMPC_SLUGS_COMPILER`, else in the checkout the binary
    was built in (`<checkout>/src/slugs` -> `<checkout>/tools/StructuredSlugsParser/`)."""
    for candidate in (explicit, os.environ.get("TMPC_SLUGS_COMPILER")):
        if candidate:
            return candidate if Path(candidate).is_file() else None
    binary = Path(slugs).resolve()
    for root in (binary.parent.parent, binary.parent):
        if (root / COMPILER_IN_CHECKOUT).is_file():
            return str(root / COMPILER_IN_CHECKOUT)
    return None


def compile_command(compiler: str, structured: str | Path) -> list[str]:
    """structured slugs -> slugsin on stdout (compiler.py is Python 3 and imports its
    sibling Parser.py, so it runs as a script, from any directory)."""
    return [sys.executable, compiler, str(structured)]


def solve_command(slugs: str, slugsin: str | Path) -> list[str]:
    return [slugs, str(slugsin)]


def verdict(output: str) -> bool | None:
    """slugs' printed verdict: True (realizable), False (unrealizable), None (neither)."""
    if REALIZABLE in output:
        return True
    if UNREALIZABLE in output:
        return False
    return None


@dataclass(frozen=True)
class SlugsRun:
    realizable: bool
    output: str


class SlugsError(Exception):
    """compiler.py or slugs failed, or printed no verdict."""


def solve_file(structured: str | Path, slugs: str, compiler: str,
               timeout: float = 600.0) -> SlugsRun:
    """Compile a structured-slugs file and solve it with slugs' default semantics."""
    slugsin = Path(str(structured) + "in")
    with slugsin.open("w") as out:
        c = subprocess.run(compile_command(compiler, structured), stdout=out,
                           stderr=subprocess.PIPE, text=True, timeout=timeout, check=False)
    if c.returncode != 0:
        raise SlugsError(f"compiler.py failed: {c.stderr.strip()[-500:]}")
    r = subprocess.run(solve_command(slugs, slugsin), capture_output=True, text=True,
                       timeout=timeout, check=False)
    answer = verdict(r.stdout + r.stderr)
    if r.returncode != 0 or answer is None:
        raise SlugsError(f"slugs exit {r.returncode}: {(r.stdout + r.stderr).strip()[-500:]}")
    return SlugsRun(answer, r.stdout + r.stderr)


__all__ = ["SlugsError", "SlugsRun", "compile_command", "find_compiler", "find_slugs",
           "solve_command", "solve_file", "verdict"]
