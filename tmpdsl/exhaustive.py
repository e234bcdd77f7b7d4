"""`assert_never` for the end of every `match` over a closed union (Python 3.10 has none).

`typing.assert_never` arrived in 3.11 and typing_extensions is not a dependency, so the
project keeps this one definition; mypy treats a `NoReturn` parameter of type `Never` the
same way, so a union member left unhandled is reported at the `case _:` line.
"""

from __future__ import annotations

from typing import NoReturn


def assert_never(value: NoReturn) -> NoReturn:
    """Unreachable when every member of the matched union has its own case."""
    raise AssertionError(f"unhandled case: {type(value).__name__}")


__all__ = ["assert_never"]
