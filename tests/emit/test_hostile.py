"""Hostile specs cannot inject code into a controller.

Names, values, paths and comments from a spec reach the module only as string literals,
comments or mangled identifiers. The strongest check here: a controller emitted for a game
whose every name is hostile has exactly the same code (AST with string constants and
mangled identifiers blanked out) as the controller for the same game with tame names.
"""

from __future__ import annotations

import ast
import io
import math
import re
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

from tests.support.controllers import assert_matches_policy, explicit_policy, load_module
from tmpdsl import emit
from tmpdsl import model as m
from tmpdsl.game.lower import lower
from tmpdsl.motion.graph import Edge, Node, PlacementGraph

ROOT = Path(__file__).resolve().parents[2]

HOSTILE = [
    'x"); import os; os.system("touch PWNED"); ("',
    "a'''b\"\"\"c",
    "line\nbreak = 1",
    "{{ v.spec_name }}{% if true %}{# c #}",
    "# type: ignore",
    "# noqa: E501 fmt: off",
    "\u202eevil\u2066",
    "back\\slash\\",
    "é漢字",
    "__import__('os').system('touch PWNED')",
    "\x00\x1b[31m",
    "\r\n# coding: latin-1",
    "noqa",
    "type: ignore",
]


def _names(hostile: bool) -> dict[str, str]:
    keys = ["spec", "path", "robot", "dock", "mid", "sink", "holding", "mode", "move", "to",
            "pick", "wait", "region", "chef", "goal", "clear", "val_a", "val_b"]
    if not hostile:
        return {k: k for k in keys}
    return {k: f"{HOSTILE[i % len(HOSTILE)]}{i}" for i, k in enumerate(keys)}


def _spec(n: dict[str, str]) -> tuple[m.Spec, PlacementGraph]:
    places = [(n["dock"], 0.5, 0.5), (n["mid"], 2.5, 0.5), (n["sink"], 4.5, 0.5)]
    nodes = tuple(Node(name, (x, y, 0.0), True) for name, x, y in places)
    edges = tuple(Edge(i, i + 1, math.dist(nodes[i].pose[:2], nodes[i + 1].pose[:2]),
                       (nodes[i].pose, nodes[i + 1].pose)) for i in range(2))
    graph = PlacementGraph(nodes, edges)
    mode = m.EnumT(n["mode"], (n["val_a"], n["val_b"]))
    holding = m.RobotVar(n["holding"], m.BOOL)
    actions = (
        m.Action(n["move"], (m.ParamSpec(n["to"], m.PLACE),), m.Adjacent(m.ArgRef(n["to"], m.PLACE)),
                 (m.Effect(m.AtTarget(), m.ArgRef(n["to"], m.PLACE)),
                  m.Effect(m.RobotVar(n["mode"], mode), m.Const(n["val_b"], mode)))),
        m.Action(n["pick"], (), m.BoolOp("and", m.Compare("==", m.At(), m.PlaceLit(n["sink"])),
                                         m.Not(holding)),
                 (m.Effect(holding, m.Const(True, m.BOOL)),)),
        m.Action(n["wait"], (), m.TRUE, ()),
    )
    robot = m.Robot(n["robot"], m.DiscBody(0.2), m.NoRoadmap(),
                    tuple(m.Place(name, x, y, None) for name, x, y in places), (), n["dock"],
                    (m.Var(n["holding"], m.BOOL, False), m.Var(n["mode"], mode, n["val_a"])),
                    actions)
    region = m.Region(n["region"], m.Rect(1.5, 1.0, 4.5, 2.0), (3, 1))
    chef = m.Agent(n["chef"], None, 0.3, m.Moves(n["region"], 1), m.StartIn(n["region"]), (), ())
    clear = m.Require(n["clear"], m.Compare(">=", m.Distance(m.RobotPos(), m.AgentPos(n["chef"], None)),
                                            m.Const(1.0, m.REAL)))
    spec = m.Spec(
        name=n["spec"], source_path=n["path"], source_sha256="f" * 64, params=(), enums=(mode,),
        workspace=m.Workspace(m.Rect(0, 0, 6, 3), (region,), ()), robot=robot, agents=(chef,),
        outlines=(), goals=(m.Goal(n["goal"], "eventually", holding),), requires=(clear,),
        assumes=(),
    )
    return spec, graph


def _emit(hostile: bool) -> tuple[str, object, object]:
    spec, graph = _spec(_names(hostile))
    game = lower(spec, graph)
    policy = explicit_policy(game)
    return emit.emit(game, policy, graph, spec), game, policy


def _shape(text: str) -> str:
    """The module's code with every string constant and mangled identifier blanked."""

    class Blank(ast.NodeTransformer):
        def visit_Constant(self, node: ast.Constant) -> ast.AST:
            if isinstance(node.value, str):
                return ast.copy_location(ast.Constant("S"), node)
            return node

        def visit_Name(self, node: ast.Name) -> ast.AST:
            if re.fullmatch(r"I_\w+", node.id):
                node.id = "I_"
            return node

        def visit_JoinedStr(self, node: ast.JoinedStr) -> ast.AST:
            return node

    return ast.dump(Blank().visit(ast.parse(text)))


def test_hostile_names_change_only_strings_and_mangled_identifiers() -> None:
    tame, _, _ = _emit(False)
    evil, _, _ = _emit(True)
    assert tame != evil
    assert _shape(tame) == _shape(evil)


def test_hostile_module_imports_without_side_effects_and_keeps_names(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    text, game, policy = _emit(True)
    path = tmp_path / "hostile_controller.py"
    path.write_text(text)
    monkeypatch.chdir(tmp_path)
    module = load_module(path)
    assert not (tmp_path / "PWNED").exists()
    n = _names(True)
    assert module.SPEC_NAME == n["spec"]
    assert list(module.PLACES) == [n["dock"], n["mid"], n["sink"]]
    assert (n["dock"], n["mid"]) in module.EDGES
    assert [name for name, _ in module._COMPONENTS][:3] == ["at", n["holding"], n["mode"]]
    assert assert_matches_policy(game, policy, module) > 0  # type: ignore[arg-type]
    ctl = module.Controller()
    assert ctl.state == {"at": n["dock"], n["holding"]: False, n["mode"]: n["val_a"]}


def test_hostile_text_stays_inside_strings_and_comments() -> None:
    text, _, _ = _emit(True)
    assert text.isascii()
    lines = text.splitlines()
    assert not any("coding" in line for line in lines[:2])  # no encoding declaration
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            assert tok.string.isprintable()
            assert "#" not in tok.string[1:], tok.string  # no second directive in a comment
            assert not re.match(r"#\s*(noqa|type:|fmt:|ruff:|mypy:|pragma|pyright:)", tok.string)


def test_hostile_module_passes_ruff_and_mypy(tmp_path: Path) -> None:
    text, _, _ = _emit(True)
    path = tmp_path / "hostile_controller.py"
    path.write_text(text)
    for cmd in (["ruff", "check", "--isolated", str(path)],
                ["ruff", "format", "--isolated", "--check", str(path)],
                ["mypy", "--strict", "--no-incremental", str(path)]):
        done = subprocess.run([sys.executable, "-m", *cmd], capture_output=True, text=True,
                              check=False, cwd=tmp_path)
        assert done.returncode == 0, (cmd, done.stdout, done.stderr)


HOSTILE_SOURCE = '''\
# A spec whose comments try to break out: """ \'\'\' {{ spec }} {% raw %} # noqa
# type: ignore
workspace {
  bounds (0, 0) .. (6, 2)   # """); import os; os.system("touch PWNED") #
}
robot r {
  body disc 0.2
  roadmap none
  place home = (0.5, 0.5)
  place far = (2.5, 0.5)
  link home -- far
  start home
  var done: bool = false
  action move(to: place) { pre adjacent(to); eff at := to }
  action finish { pre at == far; eff done := true }
}
goal g: eventually done
'''


def test_hostile_spec_file_through_the_compiler(tmp_path: Path) -> None:
    directory = tmp_path / "d\"ir 'x' {{y}}"
    directory.mkdir()
    spec = directory / "we\"ird 'spec' {{x}} # noqa.tmp"
    spec.write_text(HOSTILE_SOURCE)
    out = tmp_path / "c.py"
    done = subprocess.run([sys.executable, "-m", "tmpdsl", str(spec), "-o", str(out), "--no-cache"],
                          capture_output=True, text=True, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    text = out.read_text()
    assert "PWNED" not in text and "noqa" not in text.split("\n# Spec: ")[0]
    module = load_module(out)
    assert module.SPEC_NAME == "we\"ird 'spec' {{x}} # noqa"
    action = module.Controller().step({})
    assert action.name == "move" and action.args == {"to": "far"}
    assert not (tmp_path / "PWNED").exists()
