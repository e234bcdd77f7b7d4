"""`$/cancelRequest` is honoured for the long requests: a request waiting for a new version's
analysis (or formatting) is answered RequestCancelled at once, while the analysis goes on off
the event loop and its diagnostics follow (issue #12)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.hostile.test_lsp_hostile import DOOR, Client

pytest.importorskip("pygls")

URI = "file:///tmp/slow.tmp"
# About 0.7 s of checking on an idle machine (each param is folded and checked): hundreds of
# times what reading the cancel takes, so it is read long before the analysis ends.
SLOW = DOOR + "\n" + "".join(f"param P{i} = {i} + 1\n" for i in range(1500))
REQUEST_CANCELLED = -32800


@pytest.fixture
def client() -> Iterator[Client]:
    c = Client.initialized()
    yield c
    c.close()


def _change(version: int, text: str) -> dict[str, object]:
    return {"method": "textDocument/didChange", "params": {
        "textDocument": {"uri": URI, "version": version}, "contentChanges": [{"text": text}]}}


def _published(client: Client, version: int, seconds: float) -> list[dict[str, object]]:
    """Messages up to the diagnostics of `version` (inclusive)."""
    seen = []
    for message in client.messages(seconds):
        seen.append(message)
        if (message.get("method") == "textDocument/publishDiagnostics"
                and message["params"].get("version") == version):
            return seen
    raise AssertionError(f"no diagnostics for version {version} within {seconds} s: {seen}")


@pytest.mark.parametrize("method, params", [
    ("textDocument/hover", {"position": {"line": 0, "character": 0}}),  # waits for the analysis
    ("textDocument/formatting", {"options": {"tabSize": 2, "insertSpaces": True}}),  # runs off it
])
def test_a_cancelled_request_is_answered_before_the_analysis_ends(client: Client, method: str,
                                                                  params: dict[str, object]) -> None:
    client.send({"method": "textDocument/didOpen", "params": {"textDocument": {
        "uri": URI, "languageId": "tmp", "version": 1, "text": SLOW}}})
    _published(client, 1, 120)
    # v2 is checked at once (the server was quiet); v3 comes within the debounce, so its
    # check waits, and the request finds v3 unanalysed: it starts the analysis and waits.
    client.send(_change(2, SLOW + "# two\n"))
    client.send(_change(3, SLOW + "# three\n"))
    client.send({"id": 7, "method": method,
                 "params": {"textDocument": {"uri": URI}, **params}})
    client.send({"method": "$/cancelRequest", "params": {"id": 7}})
    seen = _published(client, 3, 120)
    answers = [m for m in seen if m.get("id") == 7]
    assert answers, "the cancelled request was not answered before v3's diagnostics"
    assert answers[0]["error"]["code"] == REQUEST_CANCELLED, answers[0]
    # causality: the cancel's answer came before the analysis it would have waited for
    assert seen.index(answers[0]) < len(seen) - 1


def test_an_uncancelled_request_waits_for_the_analysis(client: Client) -> None:
    client.send({"method": "textDocument/didOpen", "params": {"textDocument": {
        "uri": URI, "languageId": "tmp", "version": 1, "text": SLOW}}})
    _published(client, 1, 120)
    client.send(_change(2, SLOW + "# two\n"))
    client.send(_change(3, SLOW.replace("param P0 = 0 + 1", "param P0 = nope")))
    client.send({"id": 8, "method": "textDocument/documentSymbol",
                 "params": {"textDocument": {"uri": URI}}})
    answer, diagnostics = None, None
    for message in client.messages(240):
        if message.get("id") == 8:
            answer = message
        elif message.get("method") == "textDocument/publishDiagnostics":
            assert message["params"]["version"] in (2, 3)  # never a stale version after v3
            if message["params"]["version"] == 3:
                diagnostics = message
        if answer is not None and diagnostics is not None:
            break
    assert answer is not None and diagnostics is not None
    assert "error" not in answer and any(s["name"] == "P1" for s in answer["result"])
    assert [d["code"] for d in diagnostics["params"]["diagnostics"]] == ["E0201"]
