"""Load dd.cudd without networkx: `dd`'s package imports networkx for graph dumps the engine
never makes, and that import was ~0.35 s CPU of every symbolic compile (0.06 s without it).

Imported first by the package's `__init__` (every module of the engine loads it first), so
the first load of dd in the process goes through here. networkx is hidden only while dd
loads and only when nobody has loaded it yet; a later `import networkx` elsewhere works as usual (dd's own graph helpers,
which we do not call, then raise their ImportError).
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType


def load_cudd() -> ModuleType:
    hide = "dd" not in sys.modules and "networkx" not in sys.modules
    if hide:
        sys.modules["networkx"] = None  # type: ignore[assignment]  # import networkx -> ImportError
    try:
        return importlib.import_module("dd.cudd")
    finally:
        if hide:
            del sys.modules["networkx"]


load_cudd()
