"""The package type-checks under `mypy --strict` (pyproject's [tool.mypy] sets strict = true;
the flag is repeated so the test means the same even if that setting is lost)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support import ROOT

pytest.importorskip("mypy")


def test_mypy_strict_is_clean() -> None:
    # In the default run on purpose (issue #10), with the repository's .mypy_cache: a warm
    # run takes seconds, a cold one about half a minute.
    done = subprocess.run([sys.executable, "-m", "mypy", "--strict", "tmpdsl"], cwd=ROOT, check=False,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"mypy --strict tmpdsl failed:\n{done.stdout}{done.stderr}"
