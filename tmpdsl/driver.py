"""Compose the compiler's stages: source -> AST -> checked model -> graph -> game -> policy -> text.

Each stage is a pure function in its own module; this module only chains them and gathers
diagnostics. It never prints, reads files (other than through the stages' explicit inputs)
or exits: that is `tmpdsl.cli`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tmpdsl import model
from tmpdsl.source import Diagnostic, Source
from tmpdsl.syntax import ast


@dataclass(frozen=True)
class CheckResult:
    """The front end's answer: the AST (None on a syntax error), the checked model (None when
    there are errors) and every diagnostic found."""

    tree: ast.Spec | None
    model: model.Spec | None
    diagnostics: tuple[Diagnostic, ...] = field(default=())


def check_source(source: Source, overrides: list[tuple[str, str]] | None = None) -> CheckResult:
    """Parse and check a spec. `overrides` are `-D NAME=VALUE` pairs (text values)."""
    from tmpdsl.check import check
    from tmpdsl.syntax.parse import parse

    tree, syntax_diags = parse(source)
    if tree is None:
        return CheckResult(None, None, tuple(syntax_diags))
    checked, diags = check(tree, source, overrides or [])
    all_diags = tuple(syntax_diags) + tuple(diags)
    has_errors = any(d.severity == "error" for d in all_diags)
    return CheckResult(tree, None if has_errors else checked, all_diags)


def format_source(source: Source) -> tuple[str | None, tuple[Diagnostic, ...]]:
    """Canonical text of a spec, or None with the syntax errors that prevent it."""
    from tmpdsl.syntax.parse import parse
    from tmpdsl.syntax.printer import format_spec

    tree, diags = parse(source)
    if tree is None:
        return None, tuple(diags)
    return format_spec(tree), tuple(diags)
