"""Controller modules with memory for tests of `verify` and `simulate`, written from any
policy over game states (`closed_loop.reference_strategy`, `Gr1Strategy`, a hand-made
one): a small module that follows the controller contract (`INITIAL_MEMORY`,
`decide(state, memory) -> (action, next_memory)`, `Controller(robot_state)`, `step`
updating `state` and `memory`, `OutsideWinningRegion`) over a lookup table of every
(state, memory) the policy's closed loop reaches."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from pathlib import Path

from tmpdsl.game import semantics as sem
from tmpdsl.game.game import Game, State

Decide = Callable[[State, Hashable], "tuple[int, Hashable] | None"]

MODULE = '''\
"""A table controller with memory (tests)."""

INITIAL_MEMORY = {initial!r}
ROBOT = {robot!r}
TABLE = {table!r}


class OutsideWinningRegion(Exception):
    def __init__(self, state):
        super().__init__(f"outside the winning region: {{state!r}}")
        self.state = state


class Action:
    def __init__(self, name, args):
        self.name, self.args, self.path = name, dict(args), ()

    def __eq__(self, other):
        return (self.name, self.args) == (getattr(other, "name", None), getattr(other, "args", None))

    def __repr__(self):
        return f"Action({{self.name!r}}, {{self.args!r}})"


def _key(state):
    return tuple(sorted(state.items()))


class Controller:
    INITIAL_MEMORY = INITIAL_MEMORY

    def __init__(self, state=None):
        self.state = dict(ROBOT if state is None else state)
        self.memory = INITIAL_MEMORY

    @staticmethod
    def decide(state, memory=None):
        entry = TABLE.get((_key(state), memory))
        if entry is None:
            raise OutsideWinningRegion(dict(state))
        name, args, next_memory, _ = entry
        if INITIAL_MEMORY is None:  # memoryless: the action alone
            return Action(name, args)
        return Action(name, args), next_memory

    def step(self, observation):
        full = {{**self.state, **observation}}
        self.decide(full, self.memory)
        name, args, next_memory, after = TABLE[(_key(full), self.memory)]
        self.state = dict(after)
        self.memory = next_memory
        return Action(name, args)
'''


def table_controller_text(game: Game, decide: Decide, initial_memory: Hashable,
                          cap: int = 200_000) -> str:
    """The module's text: `decide` tabulated on every (state, memory) its closed loop
    reaches from the initial states (at most `cap` entries)."""
    robot = [c.name for c in game.components if c.owner in ("robot", "outline")]
    start = game.state_mapping(sem.initial_states(game)[0])
    table: dict[tuple[object, Hashable], tuple[str, tuple[tuple[str, object], ...], Hashable, dict[str, object]]] = {}
    seen: set[tuple[State, Hashable]] = set()
    stack = [(s, initial_memory) for s in sem.initial_states(game)]
    while stack and len(table) < cap:
        state, memory = stack.pop()
        if (state, memory) in seen:
            continue
        seen.add((state, memory))
        choice = decide(state, memory)
        if choice is None:
            continue
        move, next_memory = choice
        half = sem.robot_step(game, state, move)
        mapping = game.state_mapping(state)
        after = game.state_mapping(tuple(half)) if half is not None else mapping
        m = game.robot_moves[move]
        table[(tuple(sorted(mapping.items())), memory)] = (
            m.action, tuple(m.args), next_memory, {k: after[k] for k in robot})
        if half is not None and sem.is_safe(game, state):
            stack.extend((t, next_memory) for t in sem.successors(game, state, move))
    return MODULE.format(initial=initial_memory, robot={k: start[k] for k in robot}, table=table)


def write_table_controller(path: Path, game: Game, decide: Decide, initial_memory: Hashable) -> Path:
    path.write_text(table_controller_text(game, decide, initial_memory))
    return path


__all__ = ["table_controller_text", "write_table_controller"]
