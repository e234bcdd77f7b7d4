"""The documentation: the code table equals the registry, the docs build with mkdocs --strict
(no dead link, every page in the navigation), the README stays short and its commands work.

`UPDATE_DOCS=1 python -m pytest tests/test_docs.py` rewrites the generated code table in
docs/diagnostics.md from `tmpdsl/errors.py`.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import TmpcRunner
from tests.support import ROOT
from tmpdsl import errors

DOCS = ROOT / "docs"
START, END = "<!-- codes:start -->", "<!-- codes:end -->"


def test_diagnostics_page_lists_exactly_the_registry() -> None:
    page = DOCS / "diagnostics.md"
    text = page.read_text(encoding="utf-8")
    head, _, rest = text.partition(START)
    table, _, tail = rest.partition(END)
    assert rest and tail is not None, f"{page.name} lost its {START} ... {END} markers"
    wanted = "\n" + errors.codes_markdown()
    if os.environ.get("UPDATE_DOCS") and table != wanted:
        page.write_text(head + START + wanted + END + tail, encoding="utf-8")
        table = wanted
    assert table == wanted, "docs/diagnostics.md is stale: UPDATE_DOCS=1 pytest tests/test_docs.py"
    listed = re.findall(r"^\| `([EW]\d{4})` \|", table, flags=re.MULTILINE)
    assert listed == sorted(errors.REGISTRY, key=lambda c: (c[1:3], c[0], c))
    assert set(listed) == set(errors.REGISTRY)


def test_every_constant_is_a_registered_code() -> None:
    constants = {k: v for k, v in vars(errors).items() if k.isupper() and isinstance(v, str)}
    assert set(constants.values()) == set(errors.REGISTRY)
    for name, entry in constants.items():
        assert isinstance(entry, errors.ErrorCode) and entry.name == name
        assert entry.description and "\n" not in entry.description
    assert errors.UNSUPPORTED == "E0503" and errors.SYNTAX == "E0101"  # values never change


def test_explain_code(tmpc: TmpcRunner) -> None:
    shown = tmpc("explain-code", "E0503")
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.startswith("E0503 (UNSUPPORTED, error): ")
    assert errors.UNSUPPORTED.description in shown.stdout
    by_name = tmpc("explain-code", "unsupported")
    assert by_name.returncode == 0 and by_name.stdout == shown.stdout
    unknown = tmpc("explain-code", "E0530")
    assert unknown.returncode == 2 and unknown.stdout == ""
    assert "did you mean E0503?" in unknown.stderr
    assert "explain-code" in tmpc("--help").stdout


def _nav_pages(config: str) -> list[str]:
    return re.findall(r"^\s*- (?:[^:\n]+: )?([\w./-]+\.md)\s*$", config, flags=re.MULTILINE)


def test_every_page_is_in_the_navigation() -> None:
    nav = _nav_pages((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    pages = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.glob("**/*.md"))
    assert sorted(nav) == pages


def test_mkdocs_build_strict(tmp_path: Path) -> None:
    """A dead link, a missing anchor or a page outside the navigation fails the build."""
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                          "-f", str(ROOT / "mkdocs.yml"), "-d", str(tmp_path / "site")],
                         capture_output=True, text=True, cwd=ROOT, timeout=300, check=False,
                         env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "site" / "language" / "index.html").is_file()


# ---------------------------------------------------------------- the README


README = ROOT / "README.md"
PATH_IN_TEXT = re.compile(r"`((?:tmpdsl|tests|specs|examples|benchmarks|codegen|grammar|editors)"
                          r"/[\w./-]*\w)`")


def _blocks(text: str) -> list[str]:
    return re.findall(r"^```[a-z]*\n(.*?)^```$", text, flags=re.MULTILINE | re.DOTALL)


def test_readme_fits_a_screenful_or_so() -> None:
    assert len(README.read_bytes()) <= 12_500


def test_readme_quick_start_is_what_ci_runs() -> None:
    """The quick start's two commands: one compiles the kitchen, one runs the tests exactly as
    .ci/run does (the same install target and pytest command)."""
    text = README.read_text(encoding="utf-8")
    start = text.index("## Quick start")
    compile_cmd, test_cmd = _blocks(text[start:])[:2]
    assert "python3 -m venv" in compile_cmd and "tmpc specs/kitchen.tmp -o controller.py" in compile_cmd
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    install = re.search(r"pip install (?:--quiet )?('\.\[test\]')", ci)
    pytest_line = re.search(r"^(python -m pytest[^\n]*)$", ci, flags=re.MULTILINE)
    assert install and pytest_line
    assert test_cmd.strip().endswith(f"pip install {install.group(1)} && {pytest_line.group(1)}")


def test_readme_kitchen_is_the_kitchen_spec() -> None:
    """'A spec at a glance' is specs/kitchen.tmp without its comments and blank lines."""
    text = README.read_text(encoding="utf-8")
    shown = _blocks(text[text.index("## A spec at a glance"):])[0]
    spec = (ROOT / "specs" / "kitchen.tmp").read_text(encoding="utf-8")
    without_comments = [re.sub(r"\s+#.*$", "", line) for line in spec.splitlines()
                        if not line.lstrip().startswith("#")]
    assert [line for line in shown.splitlines() if line.strip()] == [
        line for line in without_comments if line.strip()], "copy specs/kitchen.tmp into the README"


def test_readme_links_exist() -> None:
    text = README.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target


@pytest.mark.parametrize("page", [README, *sorted(DOCS.glob("*.md"))], ids=lambda p: p.name)
def test_paths_named_in_the_docs_exist(page: Path) -> None:
    """Every repository path a page names in backquotes exists (modules move; docs follow)."""
    text = page.read_text(encoding="utf-8")
    # benchmarks/results/ holds what a benchmark run writes: a page may name a file the next
    # run makes.
    missing = [p for p in PATH_IN_TEXT.findall(text)
               if not (ROOT / p).exists() and not p.startswith("benchmarks/results/")]
    assert not missing, f"{page.name} names paths that do not exist: {missing}"
    assert "LANGUAGE.md" not in text  # the reference is docs/language.md


def test_no_readme_paragraph_is_repeated_in_the_docs() -> None:
    paragraphs = [p.strip() for p in README.read_text(encoding="utf-8").split("\n\n")]
    long_ones = [" ".join(p.split()) for p in paragraphs if len(p) > 200 and not p.startswith("```")]
    for page in sorted(DOCS.glob("*.md")):
        flat = " ".join(page.read_text(encoding="utf-8").split())
        repeated = [p[:60] for p in long_ones if p in flat]
        assert not repeated, f"{page.name} repeats README paragraphs: {repeated}"


DOTTED_IN_TEXT = re.compile(r"`(tmpdsl(?:\.\w+)+)")


def _resolves(dotted: str) -> bool:
    """`tmpdsl.synth.exact.solve`: the longest importable module prefix, then attributes."""
    import importlib

    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value: object = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            if not hasattr(value, attr):
                return False
            value = getattr(value, attr)
        return True
    return False


@pytest.mark.parametrize("page", [README, *sorted(DOCS.glob("*.md"))], ids=lambda p: p.name)
def test_python_names_in_the_docs_resolve(page: Path) -> None:
    """Every `tmpdsl.module.name` a page names can be imported (the API the docs promise)."""
    names = sorted(set(DOTTED_IN_TEXT.findall(page.read_text(encoding="utf-8"))))
    missing = [n for n in names if not _resolves(n)]
    assert not missing, f"{page.name} names Python objects that do not exist: {missing}"


LIST_ITEM = re.compile(r"^(?:[-*]|\d+\.) ")


@pytest.mark.parametrize("page", sorted(DOCS.glob("*.md")), ids=lambda p: p.name)
def test_lists_start_after_a_blank_line(page: Path) -> None:
    """Python-Markdown (mkdocs) reads a list glued to the paragraph above it as more of that
    paragraph, where GitHub shows a list: keep a blank line before every list."""
    glued, fenced, previous = [], False, ""
    for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and LIST_ITEM.match(line) and previous.strip() and not (
                LIST_ITEM.match(previous) or previous[:1].isspace() or previous.startswith("#")):
            glued.append(number)
        previous = "" if fenced else line
    assert not glued, f"{page.name}: a list right after a paragraph at lines {glued}"


def test_readme_controller_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The README's Python lines run as written against the kitchen's controller: its
    observation keeps the spec's assumptions (no AssumptionViolated) and the robot moves."""
    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.source import Source

    result = compile_spec(Source.from_file(ROOT / "specs" / "kitchen.tmp"),
                          CompileOptions(cache_dir=str(tmp_path / "cache")))
    assert result.status == "realizable" and result.controller is not None
    (tmp_path / "controller.py").write_text(result.controller, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    # Another test may have imported a module named `controller` from its own folder.
    monkeypatch.delitem(sys.modules, "controller", raising=False)
    text = README.read_text(encoding="utf-8")
    example = re.search(r"^```python\n(.*?)^```$", text, flags=re.MULTILINE | re.DOTALL)
    assert example is not None
    scope: dict[str, object] = {}
    exec(compile(example.group(1), "README.md", "exec"), scope)  # noqa: S102 - our own README
    act = scope["act"]
    assert act is not None and act.name == "move"  # type: ignore[attr-defined]
    sys.modules.pop("controller", None)
