"""The controller's header lists every requirement it was proven for, the built-in ones too:
an agent with a `body` adds "the robot clear of its body" (tmpdsl.game.bodies), which the
proof covers like a written `require` (issue #11)."""

from __future__ import annotations

from tests.game.test_agent_bodies import ROAD
from tmpdsl.driver import CompileOptions, compile_spec
from tmpdsl.source import Source


def _header(text: str) -> list[str]:
    result = compile_spec(Source(text, "road.tmp"), CompileOptions(engine="exact", use_cache=False))
    assert result.status == "realizable" and result.controller is not None, result.diagnostics
    return [line for line in result.controller.splitlines() if line.startswith("# Requirement:")]


def test_a_solid_agent_is_a_requirement_in_the_header() -> None:
    text = ROAD.replace("RADIUS", "0.5").replace("STEP", "0")
    text += "require apart: always distance(r, cart) >= 0.1\n"
    assert _header(text) == [
        "# Requirement: apart: always distance(r, cart) >= 0.1",
        "# Requirement: cart's body (built in): always r clear of cart's body, and along every move",
    ]


def test_an_agent_without_a_body_adds_none() -> None:
    text = ROAD.replace("  body disc RADIUS\n", "").replace("STEP", "0")
    assert _header(text) == []
