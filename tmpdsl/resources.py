"""Locate the data directories (grammar/, codegen/) in a wheel install or a source checkout."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """Return the directory `name` ("grammar" or "codegen").

    A wheel carries them inside the package (hatchling force-include); a source
    checkout or an editable install keeps them at the repository's top level.
    """
    packaged = _PACKAGE_DIR / name
    if packaged.is_dir():
        return packaged
    in_checkout = _PACKAGE_DIR.parent / name
    if in_checkout.is_dir():
        return in_checkout
    raise FileNotFoundError(f"tmpc data directory {name!r} is missing from this installation")
