"""A minimal unrealizable core: the fewest statements (requirements, goals, agents, the
outline) that keep the spec unrealizable, by delta debugging (Zeller's ddmin) over the
statements with the complete engine as the test, then a last pass that tries leaving out
each member alone, so that no member is removable (1-minimality)."""

from __future__ import annotations

from dataclasses import dataclass

from tmpdsl.explain.variants import Oracle, Statement


@dataclass(frozen=True)
class Core:
    members: tuple[Statement, ...]
    minimal: bool  # False when the time budget ran out before minimality was shown
    engine_calls: int


def _unrealizable(oracle: Oracle, kept: frozenset[int]) -> bool:
    return oracle.verdict(kept) == "unrealizable"


def _split(items: list[int], n: int) -> list[list[int]]:
    size, extra = divmod(len(items), n)
    out, i = [], 0
    for k in range(n):
        j = i + size + (1 if k < extra else 0)
        out.append(items[i:j])
        i = j
    return [p for p in out if p]


def minimal_core(oracle: Oracle) -> Core:
    """ddmin over `oracle.statements` (the whole set is unrealizable), then each member left
    out alone once more: no member of the result is removable."""
    complete = True
    current = list(range(len(oracle.statements)))
    if _unrealizable(oracle, frozenset()):
        current = []
    n = 2
    while len(current) >= 2:
        if oracle.out_of_time():
            complete = False
            break
        parts = _split(current, n)
        for part in parts:
            if _unrealizable(oracle, frozenset(part)):
                current, n = part, 2
                break
        else:
            for part in parts:
                rest = [k for k in current if k not in part]
                if len(parts) > 2 and _unrealizable(oracle, frozenset(rest)):
                    current, n = rest, max(n - 1, 2)
                    break
            else:
                if n >= len(current):
                    break
                n = min(len(current), 2 * n)
    changed = complete
    while changed:
        changed = False
        for k in list(current):
            if oracle.out_of_time():
                complete = False
                break
            rest = [j for j in current if j != k]
            if _unrealizable(oracle, frozenset(rest)):
                current, changed = rest, True
                break
    members = tuple(oracle.statements[k] for k in sorted(current))
    return Core(members, complete and not oracle.undecided, oracle.calls)
