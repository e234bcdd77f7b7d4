"""Verify a controller file in a child process that must report its verdict back.

A controller module is arbitrary Python. Imported in tmpc's own process, a module that runs
`raise SystemExit(0)` or `os._exit(0)` at import (or inside `decide`) would end tmpc with
status 0 and no output: a false pass. Here the parent forks (the game it has already built
is inherited, nothing is re-checked), the child imports the controller and runs
`verify_controller`, and sends JSON messages over a pipe: `loaded` (with the module's
SPEC_SHA256), `progress`, and finally `verdict`. The parent accepts only a well-formed
`verdict` followed by the child's exit status 0; a child that exits, is killed or
crashes without one is a failed verification, with the reason.

JSON, not pickle, so nothing the child writes can run code in the parent. This guards
against controllers that end the process or crash it; it is not a sandbox: the child runs
the controller with the user's rights, as running the controller would.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import traceback
from collections.abc import Callable
from dataclasses import dataclass

from tmpdsl.forked import fork_reporting, send
from tmpdsl.game.game import Game
from tmpdsl.verify.states import ControllerLoadError, Method, Step, Verdict

_MAX_MESSAGE = 256 * 1024 * 1024  # a verdict's losing play is at most a few MB


@dataclass(frozen=True)
class ChildReport:
    """What the child reported: the verdict (None when it reported none), the module's
    SPEC_SHA256 if it has one, and why there is no verdict (a load error or the way the
    child ended)."""

    verdict: Verdict | None
    spec_sha256: str | None = None
    load_error: str | None = None
    problem: str | None = None


def _verdict_to_json(v: Verdict) -> dict[str, object]:
    return {"status": v.status, "states": v.states, "initial": v.initial, "failure": v.failure,
            "message": v.message, "seconds": v.seconds,
            "play": [[list(s.state), s.move] + ([s.memory] if s.memory is not None else [])
                     for s in v.play],
            "details": {k: val for k, val in v.details.items()
                        if isinstance(val, (str, int, float, bool)) or val is None}}


def _verdict_from_json(d: dict[str, object]) -> Verdict:
    status = d["status"]
    if status not in ("verified", "failed", "limit"):
        raise ValueError(f"unknown status {status!r}")
    play = tuple(Step(tuple(int(x) for x in step[0]), None if step[1] is None else int(step[1]),
                      None if len(step) < 3 else str(step[2]))
                 for step in d["play"])  # type: ignore[attr-defined]  # JSON
    details = d.get("details") or {}
    assert isinstance(details, dict)
    return Verdict(status, int(d["states"]), int(d["initial"]),  # type: ignore[call-overload]
                   d.get("failure"), str(d.get("message", "")), play,  # type: ignore[arg-type]
                   float(d.get("seconds", 0.0)), dict(details))  # type: ignore[arg-type]


def _child(fd: int, game: Game, controller_path: str, options: dict[str, object]) -> int:
    from tmpdsl.verify.states import load_controller, verify_controller

    try:
        module = load_controller(controller_path)
    except ControllerLoadError as e:
        send(fd, {"kind": "load_error", "message": str(e)})
        return 0
    digest = getattr(module, "SPEC_SHA256", None)
    send(fd, {"kind": "loaded", "spec_sha256": digest if isinstance(digest, str) else None})

    def progress(states: int) -> None:
        send(fd, {"kind": "progress", "states": int(states)})

    try:
        verdict = verify_controller(game, module, progress=progress, **options)  # type: ignore[arg-type]
    except MemoryError:  # the check's own sets outgrew the memory budget: a limit, not a fault
        verdict = Verdict("limit", 0, 0, None, "out of memory: the closed loop's sets outgrew the "
                          "memory budget (--memory)")
    send(fd, {"kind": "verdict", "verdict": _verdict_to_json(verdict)})
    return 0


def verify_file(game: Game, controller_path: str, *, max_states: int | None = None,
                deadline: float | None = None, method: Method = "auto",
                step_every_state: bool = True,
                progress: Callable[[int], None] | None = None) -> ChildReport:
    """Run `verify_controller` on the controller file in a forked child; see the module
    docstring for what counts as a report."""
    from tmpdsl import limits

    if deadline is None:
        deadline = limits.budget().deadline  # the child stops by itself at the deadline
    options: dict[str, object] = {"max_states": max_states, "deadline": deadline,
                                  "method": method, "step_every_state": step_every_state}

    def run(write_fd: int) -> int:
        try:
            return _child(write_fd, game, controller_path, options)
        except BaseException as e:  # noqa: BLE001 - anything the controller raises is reported
            with contextlib.suppress(BaseException):  # else the parent reports no verdict
                what = "".join(traceback.format_exception_only(type(e), e)).strip()
                send(write_fd, {"kind": "crash", "message": what})
            return 70

    pid, read_fd = fork_reporting(run)
    limits.register_child(pid)
    try:
        report = _read_reports(read_fd, progress)
        os.close(read_fd)
        _, wait_status = os.waitpid(pid, 0)
    except BaseException:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        raise
    finally:
        limits.unregister_child(pid)
    return _judge(report, wait_status)


def _read_reports(fd: int, progress: Callable[[int], None] | None) -> dict[str, object]:
    """Every message the child sent, keeping the last of each kind; a malformed stream is
    recorded as `garbled`."""
    seen: dict[str, object] = {}
    total = 0
    with os.fdopen(os.dup(fd), "rb") as stream:
        for line in stream:
            total += len(line)
            if total > _MAX_MESSAGE:
                seen["garbled"] = "the controller's process sent too much data"
                break
            try:
                message = json.loads(line)
                kind = message["kind"]
            except (ValueError, KeyError, TypeError):
                seen["garbled"] = "the controller's process sent something that is not a report"
                continue
            if kind == "progress":
                if progress is not None and isinstance(message.get("states"), int):
                    progress(message["states"])
                continue
            if kind in seen:
                seen["garbled"] = f"the controller's process reported {kind!r} twice"
            seen[kind] = message
    return seen


def _judge(seen: dict[str, object], wait_status: int) -> ChildReport:
    if os.WIFSIGNALED(wait_status):
        sig = os.WTERMSIG(wait_status)
        name = signal.Signals(sig).name if sig in signal.valid_signals() else str(sig)
        ended = f"was killed by signal {name}"
    else:
        ended = f"exited with status {os.WEXITSTATUS(wait_status)}"
    loaded = seen.get("loaded")
    digest = loaded.get("spec_sha256") if isinstance(loaded, dict) else None
    digest = digest if isinstance(digest, str) else None
    if "garbled" in seen:
        return ChildReport(None, digest, problem=str(seen["garbled"]))
    load_error = seen.get("load_error")
    if isinstance(load_error, dict):
        return ChildReport(None, load_error=str(load_error.get("message", "cannot import")))
    crash = seen.get("crash")
    if isinstance(crash, dict):
        where = "while being imported" if loaded is None else "during the check"
        return ChildReport(None, digest, problem=f"the controller raised {crash.get('message')} "
                                                 f"{where}")
    verdict = seen.get("verdict")
    if not isinstance(verdict, dict) or not os.WIFEXITED(wait_status) or \
            os.WEXITSTATUS(wait_status) != 0:
        where = "while being imported" if loaded is None else "before reporting a verdict"
        return ChildReport(None, digest, problem=f"the controller's process {ended} {where}")
    try:
        return ChildReport(_verdict_from_json(verdict["verdict"]), digest)
    except (KeyError, ValueError, TypeError, AssertionError) as e:
        return ChildReport(None, digest, problem=f"the controller's process sent a malformed "
                                                 f"verdict ({e})")
