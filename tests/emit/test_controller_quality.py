"""Generated controllers pass `ruff check`, `ruff format --check` and `mypy --strict` as
written, for readable and table-encoded policies, hand-built trees of every node kind,
outlines, agents with variables, GR(1) policies with memory, and a real spec compiled end
to end."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.controllers import corridor, explicit_policy
from tests.support.controllers import hand_tree as _hand_tree
from tests.support.random_games import random_spec
from tmpdsl import emit
from tmpdsl.game import semantics
from tmpdsl.game.lower import lower
from tmpdsl.synth import policy as P

ROOT = Path(__file__).resolve().parents[2]



@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    out = tmp_path_factory.mktemp("controllers")
    files = []

    def write(name: str, text: str) -> None:
        path = out / f"{name}.py"
        path.write_text(text)
        files.append(path)

    game, graph, spec = corridor(energy=6)
    decide, region = _hand_tree(game)
    for size in (0, 10_000):
        write(f"hand_{size}", emit.emit(game, P.Policy(decide, region, "cegis", 7), graph, spec,  # type: ignore[arg-type]
                                        readable_size=size))
        write(f"table_{size}", emit.emit(game, explicit_policy(game), graph, spec,  # type: ignore[arg-type]
                                         readable_size=size))
    kinds = set()
    for seed in range(30):
        rspec, rgraph = random_spec(seed, max_states=400)
        rgame = lower(rspec, rgraph)
        policy = explicit_policy(rgame)
        if not any(policy.in_region(s) for s in semantics.initial_states(rgame)):
            continue
        kinds.add((rgame.outline is not None, any(mb.vars for mb in rgame.members)))
        write(f"random_{seed}", emit.emit(rgame, policy, rgraph, rspec,
                                          readable_size=0 if seed % 2 else 10_000))
    assert (True, False) in kinds or (True, True) in kinds  # outlines covered
    from tmpdsl.synth import exact  # trees with every test kind, as an engine learns them

    for seed in range(40, 100):
        rspec, rgraph = random_spec(seed)
        rgame = lower(rspec, rgraph)
        result = exact.solve(rgame)
        if result.policy is not None:
            write(f"exact_{seed}", emit.emit(rgame, result.policy, rgraph, rspec,
                                             readable_size=0 if seed % 3 == 0 else 10_000))
    from tmpdsl.synth.symbolic.gr1 import solve_gr1
    from tmpdsl.synth.symbolic.gr1_trees import extract_memory_policy

    gr1 = 0
    for seed in range(40):  # GR(1): controllers with memory (readable and encoded trees)
        rspec, rgraph = random_spec(seed, max_states=400, gr1=True)
        rgame = lower(rspec, rgraph)
        solved = solve_gr1(rgame)
        if rgame.is_gr1 and solved.realizable:
            memory_policy = extract_memory_policy(rgame, solved)
            write(f"gr1_{seed}", emit.emit(rgame, memory_policy, rgraph, rspec,
                                           readable_size=0 if seed % 2 else 10_000))
            gr1 += 1
    assert gr1 >= 4
    out_door = out / "door.py"
    done = subprocess.run([sys.executable, "-m", "tmpdsl", str(ROOT / "specs" / "door.tmp"), "-o",
                           str(out_door), "--quiet"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    files.append(out_door)
    return files


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """`ruff ...` / `mypy ...` as modules of this interpreter (test dependencies: no skip)."""
    return subprocess.run([sys.executable, "-m", *cmd], capture_output=True, text=True,
                          check=False, cwd=cwd)


def test_ruff_check(corpus: list[Path]) -> None:
    done = _run(["ruff", "check", "--isolated", *map(str, corpus)], corpus[0].parent)
    assert done.returncode == 0, done.stdout[-4000:]


def test_ruff_format_check(corpus: list[Path]) -> None:
    done = _run(["ruff", "format", "--isolated", "--check", "--diff", *map(str, corpus)],
                corpus[0].parent)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-4000:]


def test_mypy_strict(corpus: list[Path]) -> None:
    done = _run(["mypy", "--strict", "--no-incremental", "--python-version", "3.10",
                 *map(str, corpus)], corpus[0].parent)
    assert done.returncode == 0, done.stdout[-4000:]


def test_standard_library_only(corpus: list[Path]) -> None:
    allowed = set(sys.stdlib_module_names) | {"__future__"}
    for path in corpus:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in allowed for a in node.names), path
            elif isinstance(node, ast.ImportFrom):
                assert node.module is not None and node.module.split(".")[0] in allowed, path


def test_typed_and_documented(corpus: list[Path]) -> None:
    for path in corpus:
        tree = ast.parse(path.read_text())
        assert ast.get_docstring(tree)
        classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
        for name in ("Controller", "Action", "OutsideWinningRegion", "InvalidState"):
            assert ast.get_docstring(classes[name]), (path, name)
        for fn in ast.walk(classes["Controller"]):
            if isinstance(fn, ast.FunctionDef) and not fn.name.startswith("_"):
                assert ast.get_docstring(fn), (path, fn.name)
