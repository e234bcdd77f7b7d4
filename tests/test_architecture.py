"""The package's shape: every module imports, the import graph has no cycle, and no module
uses another module's private names.

The graph is read statically from each file's `ast`: every `import` and `from ... import`
anywhere in the file (top level, inside functions, under `if TYPE_CHECKING:`), so a cycle
hidden in a function-level import counts too. An edge goes to the module named, or to the
submodule when `from package import name` names one. A private name is one with a single
leading underscore, imported from or read as an attribute of another tmpdsl module.
"""

from __future__ import annotations

import ast
import importlib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tmpdsl"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


@dataclass(frozen=True)
class Use:
    module: str  # the importing module
    target: str  # the tmpdsl module it imports
    name: str | None  # the name taken from it (None: the module itself)
    line: int


def _resolve(module: str, level: int, name: str | None) -> str:
    """The absolute module of a (possibly relative) `from` import in `module`."""
    if level == 0:
        return name or ""
    base = module.split(".")
    if MODULES[module].name != "__init__.py":
        base = base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _uses(module: str, text: str | None = None) -> list[Use]:
    """Every use of another tmpdsl module in `module` (or in `text` read as that module):
    imports, and attributes read from a name bound to a tmpdsl module (`exact._x`)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8") if text is None else text)
    out: list[Use] = []
    aliases: dict[str, str] = {}  # local name -> tmpdsl module
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in MODULES:
                    out.append(Use(module, a.name, None, node.lineno))
                    if a.asname:
                        aliases[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            source = _resolve(module, node.level, node.module)
            if source not in MODULES:
                continue
            for a in node.names:
                sub = f"{source}.{a.name}"
                if sub in MODULES:  # `from package import submodule`
                    out.append(Use(module, sub, None, node.lineno))
                    aliases[a.asname or a.name] = sub
                else:
                    out.append(Use(module, source, a.name, node.lineno))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and _is_private(node.attr)):
            out.append(Use(module, aliases[node.value.id], node.attr, node.lineno))
    return [u for u in out if u.target != module]


USES = {m: _uses(m) for m in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_package_has_the_stage_packages() -> None:
    # The file list reads as the pipeline (docs/architecture.md); a guard against a module
    # silently reappearing at the top level.
    for package in ("syntax", "check", "motion", "game", "synth", "synth.exact", "synth.cegis",
                    "emit", "export", "verify", "play", "lsp"):
        assert f"tmpdsl.{package}" in MODULES, package
    assert len(MODULES) > 60


@pytest.mark.parametrize("module", sorted(set(MODULES) - {"tmpdsl.__main__"}))  # that one runs the CLI
def test_every_module_imports(module: str) -> None:
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as e:  # an optional extra that is not installed here
        if e.name is None or e.name.split(".")[0] == "tmpdsl":
            raise
        pytest.skip(f"{module} needs {e.name}")


def test_the_import_graph_has_no_cycle() -> None:
    graph = {m: {u.target for u in USES[m]} for m in MODULES}
    cycles = _cycles(graph)
    described = []
    for comp in cycles:
        inside = set(comp)
        edges = sorted(f"{u.module} -> {u.target} (line {u.line})"
                       for m in comp for u in USES[m] if u.target in inside)
        described.append("\n  ".join(edges))
    assert not cycles, "import cycles:\n  " + "\n\n  ".join(described)


def test_no_module_uses_another_modules_private_names() -> None:
    bad = sorted(f"{u.module}:{u.line} uses {u.target}.{u.name}"
                 for uses in USES.values() for u in uses
                 if u.name is not None and _is_private(u.name))
    assert not bad, "private names used across modules:\n" + "\n".join(bad)


def test_the_analysis_finds_what_it_looks_for() -> None:
    # The analysis itself: a cycle through a function-level import and a private import
    # are both found (so the two tests above cannot pass by seeing nothing).
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    uses = USES["tmpdsl.synth.exact.fixpoint"]
    assert any(u.target == "tmpdsl.synth.exact.layout" and u.name == "LimitExceeded" for u in uses)
    assert any(u.target == "tmpdsl.synth.policy" for u in USES["tmpdsl.synth.exact.extract"]), \
        "`from tmpdsl.synth import policy as P` is an edge to the submodule"
    lazy = [u for u in USES["tmpdsl.verify.states"] if u.target == "tmpdsl.verify.sets"]
    assert lazy, "the function-level import of verify.sets in verify.states is seen"
    probe = _uses("tmpdsl.synth.exact.check", (
        "from .layout import _hidden\n"
        "def f():\n"
        "    from tmpdsl.synth import exact\n"
        "    return exact._private_attr\n"))
    assert {(u.target, u.name) for u in probe} == {
        ("tmpdsl.synth.exact.layout", "_hidden"), ("tmpdsl.synth.exact", None),
        ("tmpdsl.synth.exact", "_private_attr")}
