"""Policies: one representation for both engines (decision trees over state tests).

A `Policy` holds two trees over game states: `decide` (leaves are robot move indices into
`game.robot_moves`) and `region` (leaves are 0/1: inside the set of states the policy is
proven to win from). Both follow the paper's grammar
    p(s) -> Γr(s)[i] | if test(s) then p(s) else p(s)
with `Switch` as a compact multi-way `if` on a few components (e.g. the robot's place) and
`Table` as an explicit lookup where a tree would be larger. `decide_state` and
`in_region` are the pure functions the emitted controller mirrors.

A `MemoryPolicy` is the same for GR(1) games (several goals, recurrence, fairness): one
decide/region pair per memory mode, the memory being (reach flags met, recurrence goal
pursued) and its update plain data (`MemoryMode.advance`), so that every engine can produce
it and the emitter and checkers read it without knowing the engine.
"""

from __future__ import annotations

from collections.abc import Iterator
from collections.abc import Set as AbstractSet
from dataclasses import field
from typing import TYPE_CHECKING, Literal

from tmpdsl.exhaustive import assert_never
from tmpdsl.game import semantics
from tmpdsl.game.game import Game, State
from tmpdsl.tree import Record, record

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

# ---------------------------------------------------------------- tests


@record
class Eq(Record):
    """state[component] == value (indices)."""

    component: int
    value: int


@record
class Le(Record):
    """state[component] <= value, for ordered domains (ranges, grid coordinates)."""

    component: int
    value: int


@record
class RelLe(Record):
    """Relative position: state[component] - offset[state[base]] <= bound.

    E.g. a chef's column minus the robot's column (the column of the robot's place in the
    chef's grid, `offset[at]`), the paper's relative-pose tests."""

    component: int
    base: int
    offset: tuple[int, ...]
    bound: int


@record
class InCells(Record):
    """An agent member's cell (state[col], state[row]) is one of `cells`."""

    col: int
    row: int
    cells: AbstractSet[tuple[int, int]]  # a frozenset, or a CellSet (a mask's dense keys)


class CellSet(AbstractSet[tuple[int, int]]):
    """The cells of a (cols, rows) bool mask, kept as its sorted dense keys `col * rows + row`:
    the emitter writes those runs without a tuple per cell, and the frozenset of (col, row)
    pairs, for membership, is built only when a reader asks (the ranked engine's trees test
    ~150,000 cells at kitchen N = 40, and the compile only encodes them). Equal to, and
    hashed as, the plain frozenset of its cells."""

    __slots__ = ("_frozen", "dense", "rows")

    def __init__(self, dense: npt.NDArray[np.int64], rows: int):
        self.dense = dense
        self.rows = rows
        self._frozen: frozenset[tuple[int, int]] | None = None

    @classmethod
    def from_mask(cls, mask: npt.NDArray[np.bool_]) -> CellSet:
        import numpy

        # C order: the flat index of (col, row) is col * rows + row, ascending.
        return cls(numpy.flatnonzero(mask.reshape(-1)).astype(numpy.int64), int(mask.shape[1]))

    @property
    def frozen(self) -> frozenset[tuple[int, int]]:
        if self._frozen is None:
            keys = self.dense.tolist()
            self._frozen = frozenset(zip([k // self.rows for k in keys], [k % self.rows for k in keys]))
        return self._frozen

    def __contains__(self, cell: object) -> bool:
        return cell in self.frozen

    def __iter__(self) -> Iterator[tuple[int, int]]:
        return iter(self.frozen)

    def __len__(self) -> int:
        return len(self.dense)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, CellSet):
            if self is other:
                return True
            if self.rows == other.rows:  # sorted distinct keys: equal sets, equal arrays
                return len(self.dense) == len(other.dense) and bool((self.dense == other.dense).all())
            return self.frozen == other.frozen
        if isinstance(other, AbstractSet):
            return self.frozen == other
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.frozen)

    def __reduce__(self) -> tuple[type[CellSet], tuple[npt.NDArray[np.int64], int]]:
        return CellSet, (self.dense, self.rows)

    def __repr__(self) -> str:
        return f"CellSet({sorted(self.frozen)!r})"


Test = Eq | Le | RelLe | InCells


def evaluate_test(test: Test, state: State) -> bool:
    match test:
        case Eq(component=c, value=v):
            return state[c] == v
        case Le(component=c, value=v):
            return state[c] <= v
        case RelLe(component=c, base=b, offset=off, bound=k):
            return state[c] - off[state[b]] <= k
        case InCells(col=c, row=r, cells=cells):
            return (state[c], state[r]) in cells
        case _:
            assert_never(test)


# ---------------------------------------------------------------- trees


@record
class Leaf(Record):
    value: int  # a move index (decide trees) or 0/1 (region trees)


@record
class Branch(Record):
    test: Test
    yes: Tree
    no: Tree


@record
class Switch(Record):
    """Multi-way branch on the values of a few components; `default` for the rest."""

    components: tuple[int, ...]
    cases: tuple[tuple[tuple[int, ...], Tree], ...]  # sorted by key
    default: Tree


@record
class Table(Record):
    """An explicit lookup on the values of `components` (leaf values); `default` otherwise."""

    components: tuple[int, ...]
    entries: tuple[tuple[tuple[int, ...], int], ...]  # sorted by key
    default: int


Tree = Leaf | Branch | Switch | Table


def evaluate(tree: Tree, state: State) -> int:
    while True:
        match tree:
            case Leaf(value=v):
                return v
            case Branch(test=t, yes=y, no=n):
                tree = y if evaluate_test(t, state) else n
            case Switch(components=comps, cases=cases, default=d):
                key = tuple(state[c] for c in comps)
                tree = dict(cases).get(key, d)
            case Table(components=comps, entries=entries, default=d):
                return dict(entries).get(tuple(state[c] for c in comps), d)
            case _:
                raise TypeError(tree)


def tree_size(tree: Tree) -> int:
    """Number of nodes (a Table counts its entries), the size the paper's enumeration orders by.
    A subtree shared by several parents (policies can be DAGs) counts once per parent; each
    is measured once, so the cost follows the DAG, not the tree it unfolds to."""
    sizes: dict[int, int] = {}

    def size(t: Tree) -> int:
        known = sizes.get(id(t))
        if known is not None:
            return known
        match t:
            case Leaf():
                n = 1
            case Branch(yes=y, no=no):
                n = 1 + size(y) + size(no)
            case Switch(cases=cases, default=d):
                n = 1 + sum(size(sub) for _, sub in cases) + size(d)
            case Table(entries=entries):
                n = 1 + len(entries)
            case _:
                assert_never(t)
        sizes[id(t)] = n
        return n

    return size(tree)


Engine = Literal["cegis", "exact", "ranked", "symbolic"]


@record
class Policy(Record):
    decide: Tree
    region: Tree
    engine: Engine
    region_size: int  # number of states in the winning region (as proven)
    stats: dict[str, object] = field(default_factory=dict, compare=False)

    def decide_state(self, game: Game, state: State) -> int | None:
        """The move to play in `state`, or None outside the winning region."""
        if not self.in_region(state):
            return None
        return evaluate(self.decide, state)

    def in_region(self, state: State) -> bool:
        return bool(evaluate(self.region, state))


# ---------------------------------------------------------------- policies with memory

# The memory of a GR(1) policy, engine-neutral: (flags, pursued).
# - flags: a bitmask over `Game.objective().reach` (spec order): bit i is set once reach
#   goal i has held in some state of the play so far (the current state included when the
#   memory is the one a decision returns);
# - pursued: the index into `Game.objective().recurrence` of the recurrence goal the policy
#   is heading for (0 when there are none).
# The emitted controller shows it by name (docs/controller.md): ((met reach goals), pursued
# goal or None).
Memory = tuple[int, int]
INITIAL_MEMORY: Memory = (0, 0)


@record
class MemoryMode(Record):
    """The policy while its memory is `memory` (flags including the current state's goals):
    a decide tree (move indices) and a region tree (0/1) over game states, like a `Policy`.

    `advance` is the memory update: when True and the pursued recurrence goal holds in the
    state, the next memory pursues the next goal (cyclically); otherwise `pursued` stays."""

    memory: Memory
    decide: Tree
    region: Tree
    advance: bool


@record
class MemoryPolicy(Record):
    """A winning policy with memory for a GR(1) game (several goals, recurrence, fairness),
    one decision tree per reachable memory mode.

    A decision in `state` with memory m = (flags, pursued): the current flags are
    flags | (the reach goals holding in `state`); the mode is (current flags, pursued); the
    state must be in that mode's region; the move is the mode's decide tree; the next memory
    is (current flags, pursued advanced if the mode says so and goal `pursued` holds).
    On finite plays (no recurrence goals, no fairness) the play is over once every flag is
    set: there is nothing left to decide. Every engine that decides GR(1) produces this."""

    modes: tuple[MemoryMode, ...]  # sorted by memory
    engine: Engine
    reach_goals: tuple[str, ...]  # names, `Objective.reach` order (the flag bits)
    recurrence_goals: tuple[str, ...]  # names, `Objective.recurrence` order
    infinite: bool  # plays go on forever (recurrence or fairness)
    region_size: int  # states won from the start of a play (flags: the goals holding there)
    stats: dict[str, object] = field(default_factory=dict, compare=False)
    initial_memory: Memory = INITIAL_MEMORY

    @property
    def full_flags(self) -> int:
        return (1 << len(self.reach_goals)) - 1

    def mode(self, memory: Memory) -> MemoryMode | None:
        for m in self.modes:
            if m.memory == memory:
                return m
        return None

    def decide_state(self, game: Game, state: State, memory: Memory) -> tuple[int, Memory] | None:
        """The move to play in `state` with `memory` and the memory after it, or None
        outside the current mode's region or once a finite play is over."""
        objective = game.objective()
        flags = memory[0] | semantics.reach_flags(game, state)
        if not self.infinite and flags == self.full_flags:
            return None
        mode = self.mode((flags, memory[1]))
        if mode is None or not evaluate(mode.region, state):
            return None
        pursued = memory[1]
        recurrence = objective.recurrence
        if mode.advance and recurrence and semantics.holds(game, recurrence[pursued].body, state):
            pursued = (pursued + 1) % len(recurrence)
        return evaluate(mode.decide, state), (flags, pursued)

    def starts_in_region(self, game: Game, state: State) -> bool:
        """Whether a play starting in `state` (with the initial memory) is won."""
        flags = self.initial_memory[0] | semantics.reach_flags(game, state)
        if not self.infinite and flags == self.full_flags:
            return True
        mode = self.mode((flags, self.initial_memory[1]))
        return mode is not None and bool(evaluate(mode.region, state))


AnyPolicy = Policy | MemoryPolicy
