"""Compile an outline (a regular expression over robot actions) into a deterministic
automaton over the game's grounded robot moves (model.Outline, moves -> transition table).

`?x` unknowns bind on first use and must take the same value at every later use; the
automaton tracks the bindings in its states. Only moves that keep the word a prefix of the
outline's language are kept: states that cannot reach acceptance are dropped.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from tmpdsl import limits, model
from tmpdsl.exhaustive import assert_never
from tmpdsl.game.game import RobotMove

Binding = tuple[object, ...]  # one entry per unknown; None while unbound


@dataclass
class _Nfa:
    eps: list[list[int]] = field(default_factory=list)
    letters: list[list[tuple[model.OAction, int]]] = field(default_factory=list)

    def new(self) -> int:
        self.eps.append([])
        self.letters.append([])
        return len(self.eps) - 1

    def build(self, r: model.Regex) -> tuple[int, int]:
        match r:
            case model.OAction():
                s, t = self.new(), self.new()
                self.letters[s].append((r, t))
                return s, t
            case model.OSeq(items=items):
                start, end = self.build(items[0])
                for item in items[1:]:
                    s, t = self.build(item)
                    self.eps[end].append(s)
                    end = t
                return start, end
            case model.OAlt(items=items):
                s, t = self.new(), self.new()
                for item in items:
                    a, b = self.build(item)
                    self.eps[s].append(a)
                    self.eps[b].append(t)
                return s, t
            case model.ORepeat(body=body, op=op):
                a, b = self.build(body)
                s, t = self.new(), self.new()
                self.eps[s].append(a)
                self.eps[b].append(t)
                if op in ("*", "?"):
                    self.eps[s].append(t)
                if op in ("*", "+"):
                    self.eps[b].append(a)
                return s, t
            case _:
                assert_never(r)


def _match(letter: model.OAction, move: RobotMove, binding: Binding,
           unknowns: Sequence[str]) -> Binding | None:
    """The binding after `letter` reads `move`, or None if it does not match."""
    if letter.name != move.action:
        return None
    if letter.args is None:
        return binding
    new = list(binding)
    for arg, (_, value) in zip(letter.args, move.args):
        if arg is None:
            continue
        if isinstance(arg, model.UnknownArg):
            k = unknowns.index(arg.name)
            if new[k] is None:
                new[k] = value
            elif new[k] != value:
                return None
        elif isinstance(arg, model.PlaceLit):
            if value != arg.name:
                return None
        elif value != arg.value:
            return None
    return tuple(new)


OUTLINE = "lowering the outline to an automaton"  # the stage, in limit messages


def compile_outline(outline: model.Outline, moves: Sequence[RobotMove]
                    ) -> tuple[dict[tuple[int, int], int], int]:
    """(delta, number of states): delta[(q, move index)] = q'; state 0 is initial."""
    nfa = _Nfa()
    start, accept = nfa.build(outline.regex)
    unknowns = [name for name, _ in outline.unknowns]

    def closure(items: set[tuple[int, Binding]]) -> frozenset[tuple[int, Binding]]:
        todo = list(items)
        seen = set(items)
        while todo:
            s, b = todo.pop()
            for t in nfa.eps[s]:
                if (t, b) not in seen:
                    seen.add((t, b))
                    todo.append((t, b))
        return frozenset(seen)

    initial = closure({(start, tuple(None for _ in unknowns))})
    ids = {initial: 0}
    order = [initial]
    raw: dict[tuple[int, int], int] = {}
    queue = deque([initial])
    while queue:
        limits.checkpoint(OUTLINE)
        current = queue.popleft()
        for mi, move in enumerate(moves):
            nxt: set[tuple[int, Binding]] = set()
            for s, b in current:
                for letter, t in nfa.letters[s]:
                    nb = _match(letter, move, b, unknowns)
                    if nb is not None:
                        nxt.add((t, nb))
            if not nxt:
                continue
            target = closure(nxt)
            if target not in ids:
                ids[target] = len(order)
                order.append(target)
                queue.append(target)
            raw[(ids[current], mi)] = ids[target]

    # Keep the states that can still complete a word of the language.
    live = {i for i, st in enumerate(order) if any(s == accept for s, _ in st)}
    changed = True
    while changed:
        changed = False
        for (q, _), q2 in raw.items():
            if q2 in live and q not in live:
                live.add(q)
                changed = True
    if 0 not in live:  # the outline's language is empty: no move is ever allowed
        return {}, 1
    kept = {(q, m): q2 for (q, m), q2 in raw.items() if q in live and q2 in live}
    return _minimize(kept, sorted(live))


def _minimize(delta: dict[tuple[int, int], int], states: list[int]
              ) -> tuple[dict[tuple[int, int], int], int]:
    """Merge states that allow the same moves to equivalent states (Moore's partition
    refinement; every kept state is accepting for prefix closure), numbered in BFS order
    from the initial state 0. A smaller automaton is a smaller game."""
    out: dict[int, list[tuple[int, int]]] = {q: [] for q in states}
    for (q, m), q2 in sorted(delta.items()):
        out[q].append((m, q2))
    block = {q: 0 for q in states}
    while True:
        limits.checkpoint(OUTLINE)
        signature = {q: (block[q], tuple((m, block[q2]) for m, q2 in out[q])) for q in states}
        ids: dict[object, int] = {}
        new_block = {q: ids.setdefault(signature[q], len(ids)) for q in states}
        if len(ids) == len(set(block.values())):
            break
        block = new_block
    order: dict[int, int] = {}
    queue = deque([block[0]])
    order[block[0]] = 0
    representative: dict[int, int] = {}  # block -> its first state
    for q in states:
        representative.setdefault(block[q], q)
    while queue:
        b = queue.popleft()
        for _, q2 in out[representative[b]]:
            if block[q2] not in order:
                order[block[q2]] = len(order)
                queue.append(block[q2])
    minimal = {}
    for b, q in representative.items():
        if b not in order:
            continue
        for m, q2 in out[q]:
            minimal[(order[b], m)] = order[block[q2]]
    return dict(sorted(minimal.items())), len(order)
