"""`tmpc explain` in the language server: the cheap causes after every change, the core on
save, in one background thread so that the editor never waits. A newer request for a document
cancels its older one (the oracle stops at its next engine call); results for an outdated
version are dropped. The server only asks (`submit`) and reads (`diagnostics`)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

from tmpdsl.source import Diagnostic, Source

CORE_BUDGET_SECONDS = 20.0  # the core on save; the cheap causes have no engine call
CHEAP_MAX_STATES = 5_000_000  # larger games: no causes while typing (lowering alone is slow)


class Explainer:
    def __init__(self, republish: Callable[[str, int | None], None]):
        """`republish(uri, version)` is called (from the worker thread) when new diagnostics
        for that version of the document are ready; the server schedules its publish on its
        own loop (and drops it if the document has moved on meanwhile)."""
        self.republish = republish
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="tmpc-explain")
        self.results: dict[str, tuple[int, list[Diagnostic]]] = {}
        self.cancels: dict[str, threading.Event] = {}
        self.lock = threading.Lock()

    def diagnostics(self, uri: str, version: int | None) -> list[Diagnostic]:
        with self.lock:
            got = self.results.get(uri)
        return list(got[1]) if got is not None and got[0] == version else []

    def cancel(self, uri: str) -> None:
        with self.lock:
            event = self.cancels.pop(uri, None)
        if event is not None:
            event.set()

    def forget(self, uri: str) -> None:
        self.cancel(uri)
        with self.lock:
            self.results.pop(uri, None)

    def submit(self, uri: str, version: int | None, source: Source, *, core: bool) -> None:
        """Explain `source` (a check without errors) in the background: the causes, and the
        core too when `core` (on save)."""
        self.cancel(uri)
        event = threading.Event()
        with self.lock:
            self.cancels[uri] = event
        self.pool.submit(self._run, uri, version, source, core, event)

    def _run(self, uri: str, version: int | None, source: Source, core: bool,
             cancel: threading.Event) -> None:
        from tmpdsl.explain.run import explain_source

        if cancel.is_set():
            return
        try:
            e = explain_source(source, budget=CORE_BUDGET_SECONDS,
                               parts=("causes", "core") if core else ("causes",),
                               cancel=cancel, max_states=None if core else CHEAP_MAX_STATES)
        except Exception:  # noqa: BLE001 - the check's own diagnostics still stand
            return
        if cancel.is_set():
            return
        # The check's and vacuity's diagnostics are the server's own; only ours are added.
        found = e.core_diagnostics()
        with self.lock:
            before = self.results.get(uri)
            self.results[uri] = (version if version is not None else -1, found)
        if found or (before is not None and before[1]):  # nothing new to show: no publication
            self.republish(uri, version)

    def shutdown(self) -> None:
        for uri in list(self.cancels):
            self.cancel(uri)
        self.pool.shutdown(wait=False, cancel_futures=True)
