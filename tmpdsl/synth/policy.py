"""Policies: one representation for both engines (decision trees over state tests).

A `Policy` holds two trees over game states: `decide` (leaves are robot move indices into
`game.robot_moves`) and `region` (leaves are 0/1: inside the set of states the policy is
proven to win from). Both follow the paper's grammar
    p(s) -> Γr(s)[i] | if test(s) then p(s) else p(s)
with `Switch` as a compact multi-way `if` on a few components (e.g. the robot's place) and
`Table` as an explicit lookup where a tree would be larger. `decide_state` and
`in_region` are the pure functions the emitted controller mirrors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from tmpdsl.exhaustive import assert_never
from tmpdsl.game.game import Game, State

# ---------------------------------------------------------------- tests


@dataclass(frozen=True, slots=True)
class Eq:
    """state[component] == value (indices)."""

    component: int
    value: int


@dataclass(frozen=True, slots=True)
class Le:
    """state[component] <= value, for ordered domains (ranges, grid coordinates)."""

    component: int
    value: int


@dataclass(frozen=True, slots=True)
class RelLe:
    """Relative position: state[component] - offset[state[base]] <= bound.

    E.g. a chef's column minus the robot's column (the column of the robot's place in the
    chef's grid, `offset[at]`), the paper's relative-pose tests."""

    component: int
    base: int
    offset: tuple[int, ...]
    bound: int


@dataclass(frozen=True, slots=True)
class InCells:
    """An agent member's cell (state[col], state[row]) is one of `cells`."""

    col: int
    row: int
    cells: frozenset[tuple[int, int]]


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


@dataclass(frozen=True, slots=True)
class Leaf:
    value: int  # a move index (decide trees) or 0/1 (region trees)


@dataclass(frozen=True, slots=True)
class Branch:
    test: Test
    yes: Tree
    no: Tree


@dataclass(frozen=True, slots=True)
class Switch:
    """Multi-way branch on the values of a few components; `default` for the rest."""

    components: tuple[int, ...]
    cases: tuple[tuple[tuple[int, ...], Tree], ...]  # sorted by key
    default: Tree


@dataclass(frozen=True, slots=True)
class Table:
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
    """Number of nodes (a Table counts its entries), the size the paper's enumeration orders by."""
    match tree:
        case Leaf():
            return 1
        case Branch(yes=y, no=n):
            return 1 + tree_size(y) + tree_size(n)
        case Switch(cases=cases, default=d):
            return 1 + sum(tree_size(t) for _, t in cases) + tree_size(d)
        case Table(entries=entries):
            return 1 + len(entries)
        case _:
            assert_never(tree)


Engine = Literal["cegis", "exact", "ranked", "symbolic"]


@dataclass(frozen=True)
class Policy:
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
