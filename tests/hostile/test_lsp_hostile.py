"""The language server answers every request (invalid parameters, unknown documents,
unknown methods included) and stays responsive on a 7 MB document."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.support import ROOT

pytest.importorskip("pygls")

DOOR = (ROOT / "specs" / "door.tmp").read_text()


class Client:
    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "tmpdsl", "lsp"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL)
        self.buffer = b""
        self.answered: dict[Any, dict[str, Any]] = {}

    @classmethod
    def initialized(cls) -> Client:
        """A server past the LSP handshake (initialize, initialized)."""
        c = cls()
        c.send({"id": 0, "method": "initialize",
                "params": {"capabilities": {}, "processId": None, "rootUri": None}})
        c.response(0, 60)
        c.send({"method": "initialized", "params": {}})
        return c

    def send(self, message: dict[str, Any]) -> None:
        body = json.dumps({"jsonrpc": "2.0", **message}).encode()
        assert self.proc.stdin is not None
        self.proc.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        self.proc.stdin.flush()

    def messages(self, seconds: float) -> Iterator[dict[str, Any]]:
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            while b"\r\n\r\n" in self.buffer:
                head, rest = self.buffer.split(b"\r\n\r\n", 1)
                length = next(int(line.split(b":")[1]) for line in head.split(b"\r\n")
                              if line.lower().startswith(b"content-length"))
                if len(rest) < length:
                    break
                self.buffer = rest[length:]
                yield json.loads(rest[:length])
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                chunk = os.read(fd, 1 << 20)
                if not chunk:
                    return
                self.buffer += chunk

    def response(self, msg_id: int, seconds: float) -> dict[str, Any]:
        """The response to request `msg_id`; responses to others that come first are kept
        for their own call (the server may answer requests out of order)."""
        if msg_id in self.answered:
            return self.answered.pop(msg_id)
        for message in self.messages(seconds):
            if "method" in message or "id" not in message:
                continue
            if message["id"] == msg_id:
                return message
            self.answered[message["id"]] = message
        raise AssertionError(f"no response to request {msg_id} within {seconds} s")

    def cpu_seconds(self) -> float:
        """User + system CPU time the server process has used so far (Linux /proc)."""
        with open(f"/proc/{self.proc.pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()


@pytest.fixture
def client() -> Iterator[Client]:
    c = Client.initialized()
    yield c
    c.close()


def test_every_request_gets_an_answer(client: Client) -> None:
    uri = "file:///tmp/open.tmp"
    client.send({"method": "textDocument/didOpen", "params": {"textDocument": {
        "uri": uri, "languageId": "tmp", "version": 1, "text": DOOR}}})
    position = {"line": 0, "character": 0}
    requests = [
        ("textDocument/hover", {"textDocument": {"uri": uri}}),  # no position
        ("textDocument/hover", "garbage"),
        ("textDocument/definition", {"textDocument": {"uri": uri}, "position": {"line": "x"}}),
        ("textDocument/hover", {"textDocument": {"uri": "file:///not/open.tmp"},
                                "position": position}),
        ("textDocument/formatting", {"textDocument": {"uri": "file:///dev/zero"},
                                     "options": {"tabSize": 2, "insertSpaces": True}}),
        ("textDocument/completion", {"textDocument": {"uri": uri},
                                     "position": {"line": 10**9, "character": 10**9}}),
        ("textDocument/documentSymbol", {"textDocument": {"uri": uri}}),
        ("no/such/method", {}),
    ]
    for i, (method, params) in enumerate(requests, start=1):
        client.send({"id": i, "method": method, "params": params})
    for i in range(1, len(requests) + 1):
        client.response(i, 30)


def test_a_7_mb_document_does_not_block_the_server(client: Client) -> None:
    big = DOOR + "\n" + "# padding padding padding padding padding padding padding\n" * 130_000
    assert len(big) > 7_000_000
    client.send({"method": "textDocument/didOpen", "params": {"textDocument": {
        "uri": "file:///tmp/big.tmp", "languageId": "tmp", "version": 1, "text": big}}})
    t0 = client.cpu_seconds()  # the server's CPU time: what a blocked server burns, any load
    client.send({"id": 1, "method": "textDocument/hover", "params": {
        "textDocument": {"uri": "file:///tmp/big.tmp"}, "position": {"line": 0, "character": 0}}})
    client.response(1, 120)
    assert client.cpu_seconds() - t0 < 5
