"""`tmpc check` refuses a spec exactly when the compile refuses it with a spec error (exit 1).

The corpus is every spec the repository has: `specs/`, `examples/`, the golden error files of
the checker and the parser, and the spec texts the tests keep as module-level strings. The
compile runs to the end of the lowering, where every restriction of the compiler used to live:
a restriction found only by the lowering (as "several goals" once was) makes this fail.

Beyond it, the vacuity checks (`game/vacuity.py`, E0504-E0508) read the lowered game and its
placement graph, which `tmpc check` does not build; they are about what a well-formed spec
means, and are tested in tests/game/test_vacuity.py.
"""

from __future__ import annotations

import ast
import json
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import run_tmpc
from tests.support import ROOT, SEMANTIC_ERRORS, SPECS, SYNTAX_ERRORS
from tmpdsl import errors
from tmpdsl.driver import CompileOptions, check_source, compile_spec
from tmpdsl.source import Source


@dataclass(frozen=True)
class Case:
    name: str
    source: Source


def _files() -> list[Case]:
    paths = [*sorted(SPECS.glob("*.tmp")), *sorted((ROOT / "examples").glob("**/*.tmp")),
             *sorted(SEMANTIC_ERRORS.glob("*.tmp")), *sorted(SYNTAX_ERRORS.glob("*.tmp"))]
    return [Case(str(p.relative_to(ROOT)), Source.from_file(p)) for p in paths]


def _fixture_texts() -> list[Case]:
    """Module-level string constants of the test files that look like specs (a workspace and
    a robot), read with Python's parser (no test module is imported). Templates and fragments
    are included too: they must be refused by both or by neither."""
    cases = []
    for test_file in sorted((ROOT / "tests").glob("**/test_*.py")):
        tree = ast.parse(test_file.read_text(encoding="utf-8"))
        for node in tree.body:
            if not (isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
                    and isinstance(node.value.value, str)):
                continue
            text = node.value.value
            if "workspace" not in text or "robot" not in text:
                continue
            for target in node.targets:
                if isinstance(target, ast.Name):
                    where = test_file.parent / f"{target.id.lower()}.tmp"
                    cases.append(Case(f"{test_file.relative_to(ROOT)}:{target.id}",
                                      Source(text, str(where))))
    return cases


CASES = _files() + _fixture_texts()


def _needs_missing_meshes(source: Source) -> bool:
    """The PR2's meshes ship in the optional `pr2` extra: without it the graph stage reports
    URDF_ERROR for the installation, not for the spec, and `tmpc check` does not load meshes."""
    from importlib.util import find_spec

    return "example-robot-data" in source.text or (
        "pr2_right_arm.urdf" in source.text and find_spec("example_robot_data") is None)


def test_corpus_is_large() -> None:
    assert len([c for c in CASES if c.name.startswith("specs/")]) >= 8
    assert len([c for c in CASES if ":" in c.name]) >= 10
    assert any(c.name.endswith("unsupported.tmp") for c in CASES)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("graphs")


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_check_fails_exactly_when_compile_fails(case: Case, cache_dir: Path) -> None:
    checked = check_source(case.source)
    compiled = compile_spec(case.source, CompileOptions(until="lower", cache_dir=str(cache_dir)))
    check_fails = checked.model is None
    compile_fails = compiled.status == "spec_error"
    if compile_fails and not check_fails and _needs_missing_meshes(case.source):
        pytest.skip("the PR2's meshes are not installed (pip install 'tmpc[pr2]')")
    only_compile = [f"{d.code} {d.message}" for d in compiled.diagnostics
                    if d.severity == "error" and d not in checked.diagnostics]
    assert check_fails == compile_fails, (
        f"check {'fails' if check_fails else 'passes'}, compile "
        f"{'fails' if compile_fails else 'passes'}; errors only the compile reports: "
        f"{only_compile}")
    if check_fails:  # the compile stopped at the checker: the same diagnostics
        assert compiled.diagnostics == checked.diagnostics


def test_restrictions_are_checker_errors_on_the_command_line(tmp_path: Path) -> None:
    spec = str(SEMANTIC_ERRORS / "unsupported.tmp")
    check = run_tmpc("check", spec, "--format", "json")
    assert check.returncode == 1
    records = [json.loads(line) for line in check.stdout.splitlines()]
    assert records and all(r["code"] in (errors.UNSUPPORTED, errors.OUTLINE_ERROR)
                           for r in records)
    compile_ = run_tmpc(spec, "-o", str(tmp_path / "c.py"), "--quiet")
    assert compile_.returncode == 1
    for r in records:  # the compile reports the same refusals, at the same places
        assert f"unsupported.tmp:{r['line']}:{r['col']}: error" in compile_.stderr
        assert r["message"] in compile_.stderr
    assert not (tmp_path / "c.py").exists()


def test_lifting_a_restriction_is_deleting_its_rule() -> None:
    """The rules are independent: leaving one out removes exactly its own refusals (so a
    restriction is lifted by deleting its rule), and every rule refuses something in the
    golden `unsupported.tmp` (a rule without a case there is a rule without a test)."""
    from tmpdsl.check import restrictions
    from tmpdsl.check.state import CheckState
    from tmpdsl.syntax.parse import parse

    source = Source.from_file(SEMANTIC_ERRORS / "unsupported.tmp")
    tree, _ = parse(source)
    assert tree is not None

    def refusals(rules: tuple[restrictions.Rule, ...]) -> list[tuple[str, str]]:
        state = CheckState(tree, source, [])
        restrictions.check_restrictions(state, rules)
        return [(d.code, d.message) for d in state.diags.items]

    everything = refusals(restrictions.RULES)
    for rule in restrictions.RULES:
        own = [(r.code, r.message) for r in rule(CheckState(tree, source, []))]
        assert own, f"{rule.__name__} refuses nothing in unsupported.tmp"
        others = tuple(r for r in restrictions.RULES if r is not rule)
        assert refusals(others) == [d for d in everything if d not in own]
