"""Policy + game + placement graph + spec -> the text of a standalone controller module.

Every decision is made in Python before Jinja runs: `view.build_view` decides what the
module contains (`policy` how each tree is written, `tables` how tables are encoded,
`expressions` how spec expressions become Python, `geometry` what is kept of the roadmap),
and `codegen/controller.py.j2` only formats that view model. Spec names never become
code: they reach the module through `filters` (`py_literal`, `py_comment`, `mangle`), so
no spec can inject code into a controller; the emitted code passes `ruff check`,
`ruff format --check` and `mypy --strict` unchanged.
"""

from __future__ import annotations

import jinja2

from tmpdsl import model
from tmpdsl.emit.filters import py_assignment, py_comment, py_identifier, py_literal
from tmpdsl.emit.policy import READABLE_TREE_SIZE
from tmpdsl.emit.view import ControllerView, build_view
from tmpdsl.game.game import Game
from tmpdsl.motion.graph import PlacementGraph
from tmpdsl.resources import data_dir
from tmpdsl.synth import policy as pol


class _CompiledTemplates(jinja2.FileSystemBytecodeCache):
    """The templates' compiled code kept between runs in the user's cache (compiling
    controller.py.j2 is ~45 ms of every compile); jinja checks the source's checksum, and a
    cache that cannot be written is simply not kept."""

    def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            super().dump_bytecode(bucket)
        except OSError:
            pass


def _template_cache() -> jinja2.BytecodeCache | None:
    from tmpdsl.motion.cache import default_cache_dir

    directory = default_cache_dir() / "templates"
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return _CompiledTemplates(str(directory))


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        bytecode_cache=_template_cache(),
        loader=jinja2.FileSystemLoader(str(data_dir("codegen"))),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["lit"] = py_literal
    env.filters["assign"] = py_assignment
    env.filters["ident"] = py_identifier
    env.filters["comment"] = py_comment
    return env


def render(view: ControllerView) -> str:
    """Format a view model with `codegen/controller.py.j2`."""
    return _environment().get_template("controller.py.j2").render(v=view)


def emit(
    game: Game,
    policy: pol.Policy | pol.MemoryPolicy,
    graph: PlacementGraph,
    spec: model.Spec,
    *,
    readable_size: int = READABLE_TREE_SIZE,
) -> str:
    """The controller module's text: byte-identical for identical inputs."""
    return render(build_view(game, policy, graph, spec, readable_size=readable_size))
