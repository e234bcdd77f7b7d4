"""Fixtures shared by every test folder: running the `tmpc` command in a child process."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.support import ROOT

TmpcRunner = Callable[..., "subprocess.CompletedProcess[str]"]


def run_tmpc(*args: str | Path, cwd: Path = ROOT, timeout: float = 300,
             input: str | None = None) -> subprocess.CompletedProcess[str]:
    """`python -m tmpdsl ARGS` with this interpreter (so an unactivated venv works too)."""
    return subprocess.run([sys.executable, "-m", "tmpdsl", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout, input=input, check=False)


@pytest.fixture
def tmpc() -> TmpcRunner:
    return run_tmpc
