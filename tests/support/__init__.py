"""Helpers shared by the test folders: paths of the checkout, fixtures' games, random games."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository's top level
SPECS = ROOT / "specs"
SEMANTIC_ERRORS = ROOT / "tests" / "check" / "semantic_errors"
SYNTAX_ERRORS = ROOT / "tests" / "syntax" / "syntax_errors"
