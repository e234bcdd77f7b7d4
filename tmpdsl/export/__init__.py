"""Export a lowered `Game` to the input formats of established GR(1) synthesizers.

Two targets, one meaning (the reference semantics, `tmpdsl.game.semantics`):

- `export_omega(game)`: a standalone Python module that builds the game with `omega`
  (the GR(1) solver that `tulip` uses, over `dd.cudd` BDDs), solves it and prints
  `realizable` / `unrealizable` (exit status 0 / 3, as `tmpc`).
- `export_slugs(game)`: the game in *structured slugs* (`[INPUT]`, `[OUTPUT]`, ...).

Both are renderings of one formula IR made here from the game: every component is a
bounded integer (its index, 0..size-1; a place is the index of its graph node), and every
expression of the game is *tabulated* exactly over the components it reads (a geometric
atom such as `distance(pr2, chef[0]) >= 1.0` becomes, per place, the set of chef cells at
that distance, written as a decision diagram of value ranges). Nothing is approximated:
the tables come from the vectorized evaluator (`game.vectorize`, which means exactly
`semantics.eval_expr` at every state, and is tested to). Where both targets encode
arithmetic on bits, no table is made: an agent's step `|c' - c| <= step` is written
`c' <= c + step /\\ c <= c' + step`.

How the concurrent reach game is written as a GR(1) game (env: the agents' components;
sys: the robot's components, the outline's state, a `won` latch, and one "shadow" per agent
variable that a robot action may write):

- **Moore, sys moves together with env** (omega: `moore=True`, `plus_one=True`): from the
  current state both choose; the robot's next half (`at'`, its variables', the outline's
  state') depends on the current state only; the agents' next cells and variables on the
  current state too, and the `assume always` invariant is checked on the resulting state,
  so an environment move that breaks it is no move at all (with none left, the robot wins,
  as in the reference).
- **Reach once**: `won` latches "a state satisfying goal and every requirement was
  reached". The system goal is `[]<> (won \\/ (goal /\\ safe))`; while it does not hold,
  the current state must satisfy every requirement (else the robot has no move: lost) and
  the robot must take an enabled move (guard, roadmap edge, outline, effects in range).
- **Initial states**: the robot's start is fixed (sys init); env init is the agents'
  starts with `assume initially` and `assume always`, and realizability requires every
  such state to be winning (`qinit = \\A \\E`).
- **GR(1) objectives** (several goals, `always eventually` goals or assumptions:
  `Game.objective()`): one system flag `fl_i` per reach goal, "goal i held in an earlier
  state" (`ReachFlags`); without recurrence or fairness, `won` latches "every reach goal has
  held, every state so far satisfying every requirement"; otherwise every state must satisfy
  them and the robot take an enabled move, with one system liveness `[]<> G` per
  recurrence goal (and one for "every reach goal has held") and one environment liveness
  `[]<> A` per fairness assumption (`GR1.sys_liveness`, `GR1.env_liveness`). One reach goal
  and no fairness is the reach game above, written exactly as before GR(1).

Structured slugs is Mealy (the system sees the inputs' next values before choosing its
outputs'), so the slugs file makes the robot *commit* its next half one round ahead in
output variables `nx_*`: the move committed in state s is chosen from s alone, the agents
then move, and the new state is (agents', committed half). This is exactly the concurrent
game above, written for a Mealy tool.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar, Union, cast

import numpy as np

from tmpdsl import model
from tmpdsl.emit.filters import py_comment
from tmpdsl.game.game import Game, Objective
from tmpdsl.game.semantics import EvalError
from tmpdsl.game.support import support
from tmpdsl.game.vectorize import Vectorizer

_T = TypeVar("_T")


class ExportError(Exception):
    """The game cannot be written in the target format (e.g. a table too large)."""


# The largest table (product of the domain sizes an expression reads) tabulated exactly.
MAX_TABLE = 50_000_000


# ---------------------------------------------------------------- the formula IR


@dataclass(frozen=True)
class VarRef:
    name: str
    primed: bool = False


@dataclass(frozen=True)
class Const:
    value: bool


TRUE = Const(True)
FALSE = Const(False)


@dataclass(frozen=True)
class Eq:
    var: VarRef
    value: int


@dataclass(frozen=True)
class Range:
    """lo <= var <= hi."""

    var: VarRef
    lo: int
    hi: int


@dataclass(frozen=True)
class Shift:
    """target = source + k."""

    target: VarRef
    source: VarRef
    k: int


@dataclass(frozen=True)
class Le:
    """left <= right + k: arithmetic both targets encode on bits (no table)."""

    left: VarRef
    right: VarRef
    k: int


@dataclass(frozen=True)
class And:
    items: tuple[Formula, ...]
    # Formulas are dict keys and set members all through the export: a dataclass's hash
    # would rehash the whole subtree at every lookup (quadratic on large tables).
    _hash: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_hash", hash(("and", self.items)))

    def __hash__(self) -> int:
        return self._hash


@dataclass(frozen=True)
class Or:
    items: tuple[Formula, ...]
    _hash: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_hash", hash(("or", self.items)))

    def __hash__(self) -> int:
        return self._hash


@dataclass(frozen=True)
class Not:
    item: Formula
    _hash: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_hash", hash(("not", self.item)))

    def __hash__(self) -> int:
        return self._hash


Formula = Union[Const, Eq, Range, Shift, Le, And, Or, Not]  # noqa: UP007 (And/Or refer to it)


def and_(*items: Formula) -> Formula:
    out: list[Formula] = []
    seen: set[Formula] = set()
    for f in items:
        parts = f.items if isinstance(f, And) else (f,)
        for p in parts:
            if p == FALSE:
                return FALSE
            if p == TRUE or p in seen:
                continue
            seen.add(p)
            out.append(p)
    if not out:
        return TRUE
    return out[0] if len(out) == 1 else And(tuple(out))


def or_(*items: Formula) -> Formula:
    out: list[Formula] = []
    seen: set[Formula] = set()
    for f in items:
        parts = f.items if isinstance(f, Or) else (f,)
        for p in parts:
            if p == TRUE:
                return TRUE
            if p == FALSE or p in seen:
                continue
            seen.add(p)
            out.append(p)
    if not out:
        return FALSE
    return out[0] if len(out) == 1 else Or(tuple(out))


def not_(f: Formula) -> Formula:
    if isinstance(f, Const):
        return FALSE if f.value else TRUE
    if isinstance(f, Not):
        return f.item
    return Not(f)


def in_set(var: VarRef, values: Sequence[int], size: int) -> Formula:
    """var ∈ values (a subset of 0..size-1), as a disjunction of ranges."""
    vals = sorted(set(values))
    if len(vals) == size:
        return TRUE
    ranges: list[Formula] = []
    start = prev = vals[0]
    for v in vals[1:] + [None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        if start == prev:
            ranges.append(Eq(var, start))
        elif start == 0 and prev == size - 1:
            ranges.append(TRUE)
        else:
            ranges.append(Range(var, start, prev))
        if v is not None:
            start = prev = v
    return or_(*ranges)


# ---------------------------------------------------------------- tabulation


# A slot is what a table dimension reads: a variable of the exported game, or a constant.
Slot = VarRef | int


@dataclass
class _Tabulator:
    """Tabulates functions of game components into formulas, with memoization.

    Tables come from the vectorized evaluator (`game.vectorize.Vectorizer`, which means
    exactly `semantics.eval_expr` state by state): an expression is evaluated once over
    the axes of the components it reads, then sliced at the constant slots of a view."""

    game: Game
    sizes: tuple[int, ...]
    cache: dict[tuple[object, ...], Formula] = field(default_factory=dict)
    vec: Vectorizer = field(init=False)

    def __post_init__(self) -> None:
        self.vec = Vectorizer(self.game)

    def table(self, values: np.ndarray, comps: Sequence[int],
              view: Callable[[int], Slot]) -> tuple[np.ndarray, list[VarRef], list[int]]:
        """`values` (broadcastable over the state space, one axis per component, reading
        only `comps`) at the view's constant slots: an array with one dimension per
        variable slot, in the order of `comps`."""
        comps = sorted(comps)
        values = np.asarray(values)
        values = values.reshape(values.shape + (1,) * (len(self.sizes) - values.ndim))
        index: list[int | slice] = []
        var_comps = []
        for c in range(len(self.sizes)):
            if c not in comps:
                assert values.shape[c] == 1, (c, values.shape)
                index.append(0)
                continue
            slot = view(c)
            if isinstance(slot, VarRef):
                index.append(slice(None))
                var_comps.append(c)
            else:
                index.append(slot if values.shape[c] > 1 else 0)
        dims = [self.sizes[c] for c in var_comps]
        total = math.prod(dims)
        if total > MAX_TABLE:
            names = ", ".join(self.game.components[c].name for c in var_comps)
            raise ExportError(f"an expression over {names} needs a table of {total} entries "
                              f"(more than {MAX_TABLE})")
        sub = np.broadcast_to(values[tuple(index)], dims)
        refs = [view(c) for c in var_comps]
        return np.ascontiguousarray(sub, dtype=np.int64), refs, dims  # type: ignore[return-value]

    def predicate(self, key: object, values: Callable[[], np.ndarray], comps: Sequence[int],
                  view: Callable[[int], Slot], view_key: object) -> Formula:
        """The formula of a Boolean table (`values()` is only called on a cache miss)."""
        ck = ("pred", key, view_key)
        if ck not in self.cache:
            arr, refs, dims = self.table(values(), comps, view)
            self.cache[ck] = _diagram(arr, refs, dims, lambda v: TRUE if v else FALSE, None)
        return self.cache[ck]

    def assign(self, key: object, target: VarRef, target_size: int,
               values: Callable[[], np.ndarray], comps: Sequence[int],
               view: Callable[[int], Slot], view_key: object) -> Formula:
        """target = the table's value, FALSE where it is -1 (a value outside the domain)."""
        ck = ("assign", key, target, view_key)
        if ck not in self.cache:
            arr, refs, dims = self.table(values(), comps, view)
            self.cache[ck] = _diagram(arr, refs, dims,
                                      lambda v: FALSE if v < 0 else Eq(target, int(v)),
                                      (target, target_size))
        return self.cache[ck]


def _diagram(arr: np.ndarray, refs: list[VarRef], dims: list[int],
             leaf: Callable[[int], Formula], shift_target: tuple[VarRef, int] | None) -> Formula:
    """An exact formula for a table: split on the first dimension, grouping the values
    with equal sub-tables; a 1-D tail of the form `i -> i + k` (in range) becomes a Shift."""
    memo: dict[tuple[int, bytes], Formula] = {}

    def go(a: np.ndarray, depth: int) -> Formula:
        lo, hi = int(a.min()), int(a.max())
        if lo == hi:
            return leaf(lo)
        key = (depth, a.tobytes())
        if key in memo:
            return memo[key]
        if shift_target is not None and a.ndim == 1:
            f = _as_shift(a, refs[depth], shift_target)
            if f is not None:
                memo[key] = f
                return f
        parts = []
        for vals in _equal_rows(a):
            sub = go(a[vals[0]], depth + 1)
            if sub == FALSE:
                continue
            parts.append(and_(in_set(refs[depth], vals, dims[depth]), sub))
        memo[key] = or_(*parts)
        return memo[key]

    if arr.ndim == 0:
        return leaf(int(arr))
    return go(arr, 0)


def _equal_rows(a: np.ndarray) -> list[list[int]]:
    """The indices along the first axis grouped by equal sub-table, in the order of their
    first index (rows compared as raw bytes, read out in one call, not row by row)."""
    if a.ndim == 1:
        keys = a.tolist()
    else:
        rows = np.ascontiguousarray(a.reshape(a.shape[0], -1))
        keys = rows.view(np.dtype((np.void, rows.shape[1] * rows.itemsize))).ravel().tolist()
    groups: dict[object, list[int]] = {}
    for v, k in enumerate(keys):
        groups.setdefault(k, []).append(v)
    return list(groups.values())


def _as_shift(a: np.ndarray, source: VarRef, target: tuple[VarRef, int]) -> Formula | None:
    tref, tsize = target
    n = a.shape[0]
    if n < 3:
        return None
    idx = np.arange(n)
    valid = a >= 0
    if not valid.any():
        return None
    k = int(a[valid][0] - idx[valid][0])
    want = idx + k
    want = np.where((want >= 0) & (want < tsize), want, -1)
    if not np.array_equal(a, want):
        return None
    return and_(Shift(tref, source, k), Range(tref, 0, tsize - 1))


# ---------------------------------------------------------------- the GR(1) game


@dataclass(frozen=True)
class Var:
    name: str
    size: int  # values 0..size-1
    owner: str  # "env" | "sys"
    comment: str = ""


@dataclass(frozen=True)
class GR1:
    """A GR(1) game over bounded integers: realizable iff for every env-initial state the
    system wins: `[]<> G` for every system goal G unless `<>[] ~A` for some environment
    liveness A, under the stated semantics."""

    name: str
    vars: tuple[Var, ...]
    env_init: Formula
    sys_init: Formula
    env_trans: Formula
    sys_trans: Formula
    sys_liveness: tuple[Formula, ...]  # []<> each
    moore: bool  # True: the system's next values may not depend on the env's next values
    env_liveness: tuple[Formula, ...] = ()  # []<> each: the fairness assumptions

    @property
    def is_reach(self) -> bool:
        """One system goal and no environment liveness: the single-goal reach game."""
        return len(self.sys_liveness) == 1 and not self.env_liveness


_RESERVED = {"X", "F", "G", "U", "W", "TRUE", "FALSE", "next", "won", "true", "false",
             "E", "A", "ite", "exists", "forall"}


def _names(game: Game) -> list[str]:
    used: set[str] = set()
    out = []
    for comp in game.components:
        base = re.sub(r"[^A-Za-z0-9_]+", "_", comp.name).strip("_") or "v"
        if base[0].isdigit():
            base = "v" + base
        name = base
        k = 1
        while name in used or name in _RESERVED or name.startswith(("nx_", "sh_")):
            name = f"{base}_{k}"
            k += 1
        used.add(name)
        out.append(name)
    return out


class FormulaBuilder:
    """The pieces common to both encodings."""

    def __init__(self, game: Game):
        self.game = game
        self.sizes = game.shape
        self.names = _names(game)
        self.tab = _Tabulator(game, self.sizes)
        comps = game.components
        self.env_comps = [i for i, c in enumerate(comps) if c.owner == "agent"]
        self.sys_comps = [i for i, c in enumerate(comps) if c.owner != "agent"]
        # Agent components some robot move writes: the robot's write travels in a shadow.
        shadowed = sorted({c for mv in game.robot_moves for c, _ in mv.effects
                           if comps[c].owner == "agent"})
        self.shadow = {c: f"sh_{self.names[c]}" for c in shadowed}
        for c in shadowed:
            assert self.shadow[c] not in self.names

    # -------- views: where a component's value comes from in a formula

    def cur(self, c: int) -> Slot:
        return VarRef(self.names[c])

    def nxt(self, c: int) -> Slot:
        return VarRef(self.names[c], True)

    # -------- predicates and effects

    def expr_pred(self, expr: model.Expr, view: Callable[[int], Slot], vkey: object,
                  where: tuple[object, np.ndarray] | None = None) -> Formula:
        """An exact formula for a Boolean expression: connectives kept, atoms tabulated.

        `where` = (key, places): the formula is only ever conjoined with "the robot is at one
        of `places`" (a bool per place; a move's roadmap edge), so atoms reading the place
        are tabulated as false elsewhere: whatever the connectives, f(atoms) and m equals
        f(atoms and m) and m, and the tables shrink to the places that matter."""
        match expr:
            case model.Const(value=v) if isinstance(v, bool):
                return TRUE if v else FALSE
            case model.Not(operand=e):
                return not_(self.expr_pred(e, view, vkey, where))
            case model.BoolOp(op="and", left=l, right=r):
                return and_(self.expr_pred(l, view, vkey, where),
                            self.expr_pred(r, view, vkey, where))
            case model.BoolOp(op="or", left=l, right=r):
                return or_(self.expr_pred(l, view, vkey, where),
                           self.expr_pred(r, view, vkey, where))
            case model.BoolOp(op="implies", left=l, right=r):
                return or_(not_(self.expr_pred(l, view, vkey, where)),
                           self.expr_pred(r, view, vkey, where))
        game = self.game
        comps = sorted(support(game, expr))
        at = game.at
        if where is not None and at in comps and isinstance(view(at), VarRef):
            places = where[1]
            return self.tab.predicate(
                ("expr", expr, where[0]),
                lambda: self._vector(lambda: self.tab.vec.boolean(expr))
                & self.tab.vec.along(at, places), comps, view, vkey)
        return self.tab.predicate(("expr", expr),
                                  lambda: self._vector(lambda: self.tab.vec.boolean(expr)),
                                  comps, view, vkey)

    def _vector(self, evaluate: Callable[[], _T]) -> _T:
        """A vectorized evaluation; an expression the evaluator cannot read is an
        ExportError (the game is then not exportable), never a traceback."""
        try:
            return evaluate()
        except EvalError as e:
            raise ExportError(str(e)) from None

    def effect(self, comp: int, value: model.Expr, target: VarRef, target_size: int,
               view: Callable[[int], Slot], vkey: object) -> Formula:
        """target = the index of `value` (read through `view`); FALSE where out of range."""
        def table() -> np.ndarray:
            idx, valid = self._vector(lambda: self.tab.vec.effect(comp, value))
            return np.where(valid, idx, -1)

        comps = sorted(support(self.game, value))
        return self.tab.assign(("eff", comp, value), target, target_size, table, comps, view,
                               vkey)

    def enabled_effects(self, effects: Iterable[tuple[int, model.Expr]],
                        view: Callable[[int], Slot], vkey: object) -> Formula:
        """Every effect lands in its component's domain (a state predicate)."""
        parts = []
        for comp, value in effects:
            def table(comp: int = comp, value: model.Expr = value) -> np.ndarray:
                return self._vector(lambda: self.tab.vec.effect(comp, value))[1]

            parts.append(self.tab.predicate(("inrange", comp, value), table,
                                            sorted(support(self.game, value)), view, vkey))
        return and_(*parts)

    def robot_moves(self, view: Callable[[int], Slot], vkey: object,
                    target: Callable[[int], VarRef], shadow_target: Callable[[int], VarRef]
                    ) -> Formula:
        """The disjunction over robot moves of (enabled in the viewed state, and the robot's
        next half, written into `target(c)` / `shadow_target(c)`, is its effect)."""
        game = self.game
        at = game.at
        parts = []
        for mi, mv in enumerate(game.robot_moves):
            conj: list[Formula] = []
            if mv.target_place is None:
                conj.append(self.expr_pred(mv.guard, view, vkey))
            else:
                tp = mv.target_place
                adjacency = game.geometry.adjacency
                sources = np.array([p == tp or (p, tp) in adjacency
                                    for p in range(self.sizes[at])])
                conj.append(self.expr_pred(mv.guard, view, vkey, (("edge", tp), sources)))

                def along(sources: np.ndarray = sources) -> np.ndarray:
                    return self.tab.vec.along(at, sources)

                conj.append(self.tab.predicate(("edge", tp), along, [at], view, vkey))
            written = dict(mv.effects)
            for c in self.sys_comps:
                if game.outline is not None and c == game.outline.component:
                    delta = game.outline.delta

                    def step(mi: int = mi, c: int = c,
                             delta: dict[tuple[int, int], int] = delta) -> np.ndarray:
                        return self.tab.vec.along(c, np.array(
                            [delta.get((v, mi), -1) for v in range(self.sizes[c])]))

                    conj.append(self.tab.assign(("outline", mi), target(c), self.sizes[c], step,
                                                [c], view, vkey))
                elif c in written:
                    conj.append(self.effect(c, written[c], target(c), self.sizes[c], view, vkey))
                else:
                    conj.append(self.copy(target(c), view(c), self.sizes[c]))
            for c in self.shadow:
                if c in written:
                    conj.append(self.effect(c, written[c], shadow_target(c), self.sizes[c] + 1,
                                            view, vkey))
                else:
                    conj.append(Eq(shadow_target(c), self.sizes[c]))  # no write
            parts.append(and_(*conj))
        return or_(*parts)

    @staticmethod
    def copy(target: VarRef, source: Slot, size: int) -> Formula:
        if isinstance(source, VarRef):
            return and_(Shift(target, source, 0), Range(target, 0, size - 1))
        return Eq(target, source)

    def env_moves(self, view: Callable[[int], Slot], vkey: object,
                  robot_next: Callable[[int], Slot], shadow_next: Callable[[int], Slot],
                  next_view: Callable[[int], Slot], nkey: object) -> Formula:
        """Every member's move (cell and action) from the viewed state into the primed
        agent components, and the `assume always` invariant on the next state (agents'
        primed components, the robot's next half from `robot_next`)."""
        game = self.game
        parts: list[Formula] = []
        for c in self.env_comps:
            parts.append(Range(VarRef(self.names[c], True), 0, self.sizes[c] - 1))
        for member in game.members:
            if member.col is not None and member.row is not None:
                for c in (member.col, member.row):
                    parts.append(self._cell_step(c, member.step, view))
            owned = list(member.vars)
            if not owned:
                continue

            def default(c: int) -> Formula:
                tgt = VarRef(self.names[c], True)
                keep = self.copy(tgt, view(c), self.sizes[c])
                if c not in self.shadow:
                    return keep
                sh = shadow_next(c)
                assert isinstance(sh, VarRef)
                return or_(and_(Eq(sh, self.sizes[c]), keep),
                           and_(Range(sh, 0, self.sizes[c] - 1), self.copy(tgt, sh, self.sizes[c])))

            options = []
            enabled = []
            for a in member.actions:
                en = and_(self.expr_pred(a.guard, view, vkey),
                          self.enabled_effects(a.effects, view, vkey))
                enabled.append(en)
                written = dict(a.effects)
                conj = [en]
                for c in owned:
                    if c in written:
                        conj.append(self.effect(c, written[c], VarRef(self.names[c], True),
                                                self.sizes[c], view, vkey))
                    else:
                        conj.append(default(c))
                options.append(and_(*conj))
            options.append(and_(not_(or_(*enabled)), *[default(c) for c in owned]))
            parts.append(or_(*options))

        def inv_view(c: int) -> Slot:
            return next_view(c) if c in self.env_comps else robot_next(c)

        parts.append(self.expr_pred(game.env_invariant, inv_view, nkey))
        return and_(*parts)

    def _cell_step(self, c: int, step: int, view: Callable[[int], Slot]) -> Formula:
        """|c' - c| <= step, c' in the grid."""
        n = self.sizes[c]
        tgt = VarRef(self.names[c], True)
        src = view(c)
        if not isinstance(src, VarRef):
            return Range(tgt, max(0, src - step), min(n - 1, src + step))
        if step >= n - 1:
            return TRUE
        # On bits, not as a table of n cases: c' <= c + step and c <= c' + step (the
        # grid's own bound c' <= n - 1 is stated with the other domains).
        return and_(Le(tgt, src, step), Le(src, tgt, step))

    def env_init(self) -> Formula:
        """The agents' initial cells and variables, `assume initially` and `assume always`,
        with the robot's fixed start substituted."""
        game = self.game
        fixed = dict(game.init_robot)
        allowed = dict(game.init_members)
        parts: list[Formula] = []
        for c in self.env_comps:
            ref = VarRef(self.names[c])
            parts.append(in_set(ref, allowed.get(c, (0,)), self.sizes[c])
                         if c in allowed else Eq(ref, 0))
            if c in allowed:
                parts.append(Range(ref, 0, self.sizes[c] - 1))

        def view(c: int) -> Slot:
            if c in self.env_comps:
                return VarRef(self.names[c])
            return fixed.get(c, 0)

        parts.append(self.expr_pred(game.initially, view, "init"))
        parts.append(self.expr_pred(game.env_invariant, view, "init"))
        return and_(*parts)

    def robot_start(self) -> dict[int, int]:
        fixed = dict(self.game.init_robot)
        return {c: fixed.get(c, 0) for c in self.sys_comps}

    def start_equations(self) -> list[Formula]:
        """The robot's fixed start, and no pending write in any shadow."""
        return [*[Eq(VarRef(self.names[c]), v) for c, v in self.robot_start().items()],
                *[Eq(VarRef(sh), self.sizes[c]) for c, sh in self.shadow.items()]]

    def base_vars(self) -> list[Var]:
        out = []
        for c in self.env_comps + self.sys_comps:
            comp = self.game.components[c]
            labels = ", ".join(f"{i}={comp.labels[i]}" for i in range(min(comp.size, 12)))
            if comp.size > 12:
                labels += ", ..."
            out.append(Var(self.names[c], comp.size, "env" if c in self.env_comps else "sys",
                           f"{comp.name}: {labels}"))
        for c, sh in self.shadow.items():
            out.append(Var(sh, self.sizes[c] + 1, "sys",
                           f"the robot's write to {self.game.components[c].name} "
                           f"({self.sizes[c]} = none)"))
        return out


@dataclass(frozen=True)
class ReachFlags:
    """The memory of the reach goals, as system variables: `fl_i` = "goal i held in an
    earlier state" (`fl_i' = fl_i \\/ R_i`), so goal i has held by the current state when
    `fl_i \\/ R_i`. One reach goal on finite plays needs no flag (the `won` latch is its
    memory), which keeps the single-goal export exactly what it was before GR(1)."""

    refs: tuple[VarRef, ...]
    vars: tuple[Var, ...]

    @staticmethod
    def of(objective: Objective) -> ReachFlags:
        if len(objective.reach) == 1 and not objective.infinite:
            return ReachFlags((), ())
        refs = tuple(VarRef(f"fl_{i}") for i in range(len(objective.reach)))
        return ReachFlags(refs, tuple(
            Var(f.name, 2, "sys", f"1: goal {g.name} held in an earlier state")
            for f, g in zip(refs, objective.reach)))

    def met(self, reach: Sequence[Formula], primed: bool = False) -> list[Formula]:
        """Per reach goal (its body `reach[i]` read in the state the flags describe): it has
        held by that state."""
        if not self.refs:
            return list(reach)
        return [or_(Eq(VarRef(f.name, primed), 1), r) for f, r in zip(self.refs, reach)]

    def update(self, met_now: Sequence[Formula]) -> list[Formula]:
        """fl_i' = "goal i has held by the current state"."""
        return [or_(and_(m, Eq(VarRef(f.name, True), 1)), and_(not_(m), Eq(VarRef(f.name, True), 0)))
                for f, m in zip(self.refs, met_now)]

    def domains(self) -> list[Formula]:
        return [Range(VarRef(f.name, True), 0, 1) for f in self.refs]

    def initial(self) -> list[Formula]:
        return [Eq(f, 0) for f in self.refs]


def _won_var(objective: Objective) -> Var:
    if len(objective.reach) == 1:
        return Var("won", 2, "sys", "1: a goal state satisfying every requirement was reached")
    return Var("won", 2, "sys", "1: every goal has held, every state satisfying every requirement")


def _liveness(b: FormulaBuilder, objective: Objective, met_now: Sequence[Formula]
              ) -> tuple[tuple[Formula, ...], tuple[Formula, ...]]:
    """Infinite plays: the system's `[]<>` goals (each recurrence goal, then "every reach goal
    has held" when there are reach goals) and the environment's (each fairness assumption)."""
    goals = [b.expr_pred(g.body, b.cur, "cur") for g in objective.recurrence]
    if objective.reach:
        goals.append(and_(*met_now))
    fairness = tuple(b.expr_pred(a.body, b.cur, "cur") for a in objective.fairness)
    return tuple(goals), fairness


def to_gr1_moore(game: Game) -> GR1:
    """The game as a Moore GR(1) game (omega: moore, plus_one, qinit = \\A \\E).

    Finite plays (no recurrence, no fairness): the `won` latch of "every reach goal has held
    in a state satisfying every requirement", one system goal `[]<> (won \\/ ...)`. Infinite
    plays: every state satisfies the requirements and the robot takes an enabled move; one
    `[]<>` per recurrence goal (and one for the reach flags), one environment `[]<>` per
    fairness assumption."""
    objective = game.objective()
    b = FormulaBuilder(game)
    flags = ReachFlags.of(objective)
    safe = b.expr_pred(game.safety, b.cur, "cur")
    met = flags.met([b.expr_pred(g.body, b.cur, "cur") for g in objective.reach])
    sys_dom: list[Formula] = [Range(VarRef(b.names[c], True), 0, b.sizes[c] - 1)
                              for c in b.sys_comps]
    sys_dom += [Range(VarRef(sh, True), 0, b.sizes[c]) for c, sh in b.shadow.items()]
    sys_dom += flags.domains()
    moves = b.robot_moves(b.cur, "cur", lambda c: VarRef(b.names[c], True),
                          lambda c: VarRef(b.shadow[c], True))
    env_trans = b.env_moves(b.cur, "cur", b.nxt, lambda c: VarRef(b.shadow[c], True),
                            b.nxt, "nxt")
    init = [*b.start_equations(), *flags.initial()]
    vars_ = b.base_vars() + list(flags.vars)
    if not objective.infinite:
        won, won_n = VarRef("won"), VarRef("won", True)
        goal_reached = or_(Eq(won, 1), and_(*met, safe))
        sys_trans = and_(*sys_dom, or_(and_(goal_reached, Eq(won_n, 1)),
                                       and_(not_(goal_reached), safe, Eq(won_n, 0), moves,
                                            *flags.update(met))))
        return GR1(game.spec_name, (*vars_, _won_var(objective)), b.env_init(),
                   and_(*init, Eq(won, 0)), env_trans, sys_trans, (goal_reached,), moore=True)
    sys_trans = and_(*sys_dom, safe, moves, *flags.update(met))
    goals, fairness = _liveness(b, objective, met)
    return GR1(game.spec_name, tuple(vars_), b.env_init(), and_(*init), env_trans, sys_trans,
               goals, moore=True, env_liveness=fairness)


def to_gr1_mealy(game: Game) -> GR1:
    """The game as a Mealy GR(1) game (slugs' semantics: the system sees the inputs' next
    values), with the robot's next half committed one round ahead in `nx_*` outputs; the
    objective as in `to_gr1_moore`."""
    objective = game.objective()
    b = FormulaBuilder(game)
    flags = ReachFlags.of(objective)
    committed = {c: f"nx_{b.names[c]}" for c in b.sys_comps}
    committed.update({c: f"nx_{sh}" for c, sh in b.shadow.items()})
    sh_commit = {c: f"nx_{sh}" for c, sh in b.shadow.items()}

    def commit(view: Callable[[int], Slot], vkey: object, primed: bool) -> Formula:
        return b.robot_moves(view, vkey, lambda c: VarRef(committed[c], primed),
                             lambda c: VarRef(sh_commit[c], primed))

    start = b.robot_start()

    def init_view(c: int) -> Slot:
        return VarRef(b.names[c]) if c in b.env_comps else start.get(c, 0)

    # The state at the next step, and at the first step.
    safe_n = b.expr_pred(game.safety, b.nxt, "nxt")
    safe_0 = b.expr_pred(game.safety, init_view, "init")
    met = flags.met([b.expr_pred(g.body, b.cur, "cur") for g in objective.reach])
    doms: list[Formula] = []
    for c in b.sys_comps:
        doms.append(Range(VarRef(b.names[c], True), 0, b.sizes[c] - 1))
        doms.append(Range(VarRef(committed[c], True), 0, b.sizes[c] - 1))
    for c, sh in b.shadow.items():
        doms.append(Range(VarRef(sh, True), 0, b.sizes[c]))
        doms.append(Range(VarRef(sh_commit[c], True), 0, b.sizes[c]))
    doms += flags.domains()
    take: list[Formula] = [Shift(VarRef(b.names[c], True), VarRef(committed[c]), 0)
                           for c in b.sys_comps]
    take += [Shift(VarRef(sh, True), VarRef(sh_commit[c]), 0) for c, sh in b.shadow.items()]
    take += flags.update(met)
    init_doms = [Range(VarRef(committed[c]), 0, b.sizes[c] - 1) for c in b.sys_comps]
    init_doms += [Range(VarRef(sh_commit[c]), 0, b.sizes[c]) for c in b.shadow]
    init = [*b.start_equations(), *init_doms, *flags.initial()]

    def robot_next(c: int) -> Slot:
        return VarRef(committed[c])

    env_trans = b.env_moves(b.cur, "cur", robot_next, lambda c: VarRef(sh_commit[c]),
                            b.nxt, "nxt-committed")
    vars_ = b.base_vars()
    for c in b.sys_comps:
        vars_.append(Var(committed[c], b.sizes[c], "sys",
                         f"the robot's committed next value of {game.components[c].name}"))
    for c, sh in b.shadow.items():
        vars_.append(Var(sh_commit[c], b.sizes[c] + 1, "sys", f"committed next {sh}"))
    vars_ += flags.vars
    if not objective.infinite:
        won, won_n = VarRef("won"), VarRef("won", True)
        reach_n = [b.expr_pred(g.body, b.nxt, "nxt") for g in objective.reach]
        reach_0 = [b.expr_pred(g.body, init_view, "init") for g in objective.reach]
        reached_n = and_(*flags.met(reach_n, primed=True), safe_n)
        playing = and_(*take,
                       or_(and_(reached_n, Eq(won_n, 1)),
                           and_(not_(reached_n), Eq(won_n, 0), safe_n,
                                commit(b.nxt, "nxt", True))))
        sys_trans = and_(*doms, or_(and_(Eq(won, 1), Eq(won_n, 1)), and_(Eq(won, 0), playing)))
        reached_0 = and_(*reach_0, safe_0)  # every flag is 0 at the start
        sys_init = and_(*init, or_(and_(reached_0, Eq(won, 1)),
                                   and_(not_(reached_0), Eq(won, 0), safe_0,
                                        commit(init_view, "init", False))))
        return GR1(game.spec_name, (*vars_, _won_var(objective)), b.env_init(), sys_init,
                   env_trans, sys_trans, (Eq(won, 1),), moore=False)
    sys_trans = and_(*doms, *take, safe_n, commit(b.nxt, "nxt", True))
    sys_init = and_(*init, safe_0, commit(init_view, "init", False))
    goals, fairness = _liveness(b, objective, met)
    return GR1(game.spec_name, tuple(vars_), b.env_init(), sys_init, env_trans, sys_trans,
               goals, moore=False, env_liveness=fairness)


# ---------------------------------------------------------------- rendering


def formula_dag(roots: Sequence[Formula]) -> tuple[list[tuple[str, Any]], list[int]]:
    """Hash-consed nodes in dependency order: ("leaf", formula) | ("and"|"or", ids) |
    ("not", id) | ("const", bool)."""
    ids: dict[Formula, int] = {}
    nodes: list[tuple[str, Any]] = []  # the payload's type follows the tag

    def visit(f: Formula) -> int:
        if f in ids:
            return ids[f]
        stack = [(f, False)]
        while stack:
            g, ready = stack.pop()
            if g in ids:
                continue
            node: tuple[str, object]
            if isinstance(g, (And, Or)):
                if not ready:
                    stack.append((g, True))
                    stack.extend((h, False) for h in reversed(g.items) if h not in ids)
                    continue
                node = ("and" if isinstance(g, And) else "or", [ids[h] for h in g.items])
            elif isinstance(g, Not):
                if not ready:
                    stack.append((g, True))
                    if g.item not in ids:
                        stack.append((g.item, False))
                    continue
                node = ("not", ids[g.item])
            elif isinstance(g, Const):
                node = ("const", g.value)
            else:
                node = ("leaf", g)
            ids[g] = len(nodes)
            nodes.append(node)
        return ids[f]

    return nodes, [visit(r) for r in roots]


def _ref(v: VarRef) -> str:
    return v.name + ("'" if v.primed else "")


def omega_leaf(f: Formula) -> str:
    match f:
        case Eq(var=v, value=k):
            return f"{_ref(v)} = {k}"
        case Range(var=v, lo=lo, hi=hi):
            return f"({lo} <= {_ref(v)}) /\\ ({_ref(v)} <= {hi})"
        case Shift(target=t, source=s, k=k):
            if k == 0:
                return f"{_ref(t)} = {_ref(s)}"
            if k > 0:
                return f"{_ref(t)} = {_ref(s)} + {k}"
            return f"{_ref(t)} + {-k} = {_ref(s)}"
        case Le():
            return _le_text(f)
    raise AssertionError(f)


def _le_text(f: Le) -> str:
    """`a <= b + k` with only additions of non-negative constants (slugs' compiler has no
    subtraction), the same text for omega."""
    if f.k == 0:
        return f"{_ref(f.left)} <= {_ref(f.right)}"
    if f.k > 0:
        return f"{_ref(f.left)} <= {_ref(f.right)} + {f.k}"
    return f"{_ref(f.left)} + {-f.k} <= {_ref(f.right)}"


_OMEGA_MODULE = '''\
"""The game `{name}` exported by tmpc {version} for omega (GR(1), BDDs from dd.cudd).

Run `python {file}`: prints `realizable` or `unrealizable` (exit status 0 or 3) and the
times to build and to solve. Semantics (match tmpc's reference semantics):
moore=True, plus_one=True (both players choose from the current state; the environment's
next values may depend on the system's), qinit = \\\\A \\\\E, {objective}

Variables are bounded integers (indices into each component's domain):
{comments}
"""

import contextlib
import io
import sys
import time

from omega.games import gr1
from omega.symbolic import temporal as trl

VARIABLES = {variables!r}
ENV = {env!r}
SYS = {sys_!r}

# Formulas as a hash-consed DAG, in dependency order: ("leaf", "TLA+ text"),
# ("and", [node ids]), ("or", [node ids]), ("not", node id), ("const", bool).
NODES = [
{nodes}]
{roots}


def build():
    aut = trl.Automaton()
    aut.declare_variables(**{{k: (0, max(1, v - 1)) for k, v in VARIABLES.items()}})
    aut.varlist.update(env=ENV, sys=SYS)
    bdds = []
    for node in NODES:
        kind = node[0]
        if kind == "leaf":
            u = aut.add_expr(node[1])
        elif kind == "and":
            u = aut.true
            for i in node[1]:
                u &= bdds[i]
        elif kind == "or":
            u = aut.false
            for i in node[1]:
                u |= bdds[i]
        elif kind == "not":
            u = ~bdds[node[1]]
        else:
            u = aut.true if node[1] else aut.false
        bdds.append(u)
    aut.init["env"] = bdds[ENV_INIT]
    aut.init["sys"] = bdds[SYS_INIT]
    aut.action["env"] = bdds[ENV_ACTION]
    aut.action["sys"] = bdds[SYS_ACTION]
{win}    aut.moore = True
    aut.plus_one = True
    aut.qinit = "\\\\A \\\\E"
    return aut


def solve():
    """(realizable, seconds to build, seconds to solve)"""
    t0 = time.perf_counter()
    aut = build()
    t1 = time.perf_counter()
    z, _, _ = gr1.solve_streett_game(aut)
    with contextlib.redirect_stdout(io.StringIO()):  # omega prints why, when unrealizable
        ok = bool(gr1.is_realizable(z, aut))
    return ok, t1 - t0, time.perf_counter() - t1


def winning_set():
    """(automaton, the BDD of the states from which the system wins)"""
    aut = build()
    z, _, _ = gr1.solve_streett_game(aut)
    return aut, z


if __name__ == "__main__":
    ok, t_build, t_solve = solve()
    print("realizable" if ok else "unrealizable")
    print(f"build {{t_build:.3f}} s, solve {{t_solve:.3f}} s", file=sys.stderr)
    sys.exit(0 if ok else 3)
'''


def _docstring_text(text: str) -> str:
    """Spec or file-name text made safe inside the module's docstring: the controller's
    comment filter (printable ASCII, one line), then no backslash or quote can end or
    escape out of the docstring."""
    return py_comment(text).replace("\\", "\\\\").replace('"', '\\"')


def slugs_comment(text: str) -> str:
    """Spec text made safe inside a slugs `#` comment line (no line break can start a
    section)."""
    return py_comment(text)


def export_omega(game: Game, file_name: str = "game_omega.py") -> str:
    """A standalone Python module (needs `omega` and `dd`) that builds the game with omega,
    solves it and prints its realizability."""
    from tmpdsl import __version__

    g = to_gr1_moore(game)
    nodes, roots = formula_dag([g.env_init, g.sys_init, g.env_trans, g.sys_trans,
                                *g.sys_liveness, *g.env_liveness])
    lines = []
    for node in nodes:
        if node[0] == "leaf":
            leaf = cast(Formula, node[1])  # formula_dag's "leaf" nodes hold a formula
            lines.append(f"    ('leaf', {omega_leaf(leaf)!r}),\n")
        else:
            lines.append(f"    {(node[0], node[1])!r},\n")
    comments = "\n".join(_docstring_text(f"- {v.name} ({v.owner}, 0..{v.size - 1}): {v.comment}")
                         for v in g.vars)
    if g.is_reach:
        objective = "one system goal\n`[]<> GOAL`, no environment liveness (`<>[] FALSE`)."
        roots_text = f"ENV_INIT, SYS_INIT, ENV_ACTION, SYS_ACTION, GOAL = {tuple(roots)!r}"
        win = ('    aut.win["[]<>"] = [bdds[GOAL]]\n'
               '    aut.win["<>[]"] = [aut.false]\n')
    else:
        n_sys = len(g.sys_liveness)
        fair = ("unless the environment breaks\none of its assumptions `[]<> A` (ENV_LIVENESS, "
                "omega's `<>[] ~A` disjuncts)" if g.env_liveness
                else "(no environment\nliveness)")
        objective = ("GR(1)\nliveness: every system goal `[]<> G` (SYS_LIVENESS) "
                     f"{fair}; the fl_*\nflags remember the reach goals met so far.")
        roots_text = (f"ENV_INIT, SYS_INIT, ENV_ACTION, SYS_ACTION = {tuple(roots[:4])!r}\n"
                      f"SYS_LIVENESS = {roots[4:4 + n_sys]!r}  # []<> each\n"
                      f"ENV_LIVENESS = {roots[4 + n_sys:]!r}  # []<> each (assumptions)")
        win = ('    aut.win["[]<>"] = [bdds[i] for i in SYS_LIVENESS]\n'
               '    aut.win["<>[]"] = [~bdds[i] for i in ENV_LIVENESS] or [aut.false]\n')
    return _OMEGA_MODULE.format(
        name=_docstring_text(game.spec_name), version=__version__,
        file=_docstring_text(file_name), comments=comments, objective=objective,
        variables={v.name: v.size for v in g.vars},
        env=[v.name for v in g.vars if v.owner == "env"],
        sys_=[v.name for v in g.vars if v.owner == "sys"],
        nodes="".join(lines), roots=roots_text, win=win)


def slugs_formula(f: Formula, memo: dict[Formula, str]) -> str:
    if f in memo:
        return memo[f]
    match f:
        case Const(value=v):
            s = "TRUE" if v else "FALSE"
        case Eq(var=v, value=k):
            s = f"{_ref(v)} = {k}"
        case Range(var=v, lo=lo, hi=hi):
            s = f"({_ref(v)} >= {lo} & {_ref(v)} <= {hi})" if lo > 0 else f"{_ref(v)} <= {hi}"
        case Shift(target=t, source=src, k=k):
            if k == 0:
                s = f"{_ref(t)} = {_ref(src)}"
            elif k > 0:
                s = f"{_ref(t)} = {_ref(src)} + {k}"
            else:
                s = f"{_ref(t)} + {-k} = {_ref(src)}"
        case Le():
            s = "(" + _le_text(f) + ")"
        case And(items=items):
            s = "(" + " & ".join(slugs_formula(i, memo) for i in items) + ")"
        case Or(items=items):
            s = "(" + " | ".join(slugs_formula(i, memo) for i in items) + ")"
        case Not(item=i):
            s = "!(" + slugs_formula(i, memo) + ")"
        case _:
            raise AssertionError(f)
    memo[f] = s
    return s


def export_slugs(game: Game, file_name: str = "game.slugs") -> str:
    """The game in structured slugs. Each section's lines are conjoined by slugs; a
    top-level conjunction is written one conjunct per line."""
    from tmpdsl import __version__

    g = to_gr1_mealy(game)
    memo: dict[Formula, str] = {}
    file = slugs_comment(file_name)
    out = [(f"# The game `{slugs_comment(game.spec_name)}` exported by tmpc {__version__} "
            "(structured slugs, GR(1))."),
           "#",
           "# Run it with slugs (github.com/VerifiableRobotics/slugs; `make` in its src/):",
           f"#   python3 SLUGS/tools/StructuredSlugsParser/compiler.py {file} > {file}in",
           f"#   SLUGS/src/slugs {file}in",
           "# with slugs' DEFAULT semantics (no option; not --sysInitRoboticsSemantics): the",
           "# spec is realizable iff for every input valuation satisfying ENV_INIT some output",
           "# valuation satisfies SYS_INIT and wins. slugs prints `RESULT: Specification is",
           "# realizable.` or `... unrealizable.`, as tmpc decides (exit status 0 or 3).",
           "#",
           "# Mealy semantics (slugs' own); the robot commits its next move one round ahead",
           "# in the nx_* outputs, which makes this the concurrent game of tmpc. Variables:"]
    if not g.is_reach:
        out[-1:] = [out[-1].removesuffix(" Variables:"),
                    "# GR(1): the system must meet every SYS_LIVENESS line infinitely often unless",
                    "# the environment meets some ENV_LIVENESS line only finitely often; the fl_*",
                    "# outputs remember the reach goals met so far. Variables:"]
    out += [f"#   {v.name} ({'input' if v.owner == 'env' else 'output'}, 0...{v.size - 1}): "
            f"{slugs_comment(v.comment)}" for v in g.vars]

    def section(title: str, f: Formula | None) -> None:
        out.append("")
        out.append(title)
        if f is None:
            return
        items = f.items if isinstance(f, And) else (f,)
        for item in items:
            out.append(slugs_formula(item, memo))

    def declare(owner: str) -> list[str]:
        return [f"{v.name}:0...{max(1, v.size - 1)}" for v in g.vars if v.owner == owner]

    out += ["", "[INPUT]"] + declare("env")
    out += ["", "[OUTPUT]"] + declare("sys")
    section("[ENV_INIT]", g.env_init)
    section("[SYS_INIT]", g.sys_init)
    section("[ENV_TRANS]", g.env_trans)
    section("[SYS_TRANS]", g.sys_trans)
    if g.env_liveness:  # one liveness condition a line: a conjunction is never split here
        out += ["", "[ENV_LIVENESS]", *(slugs_formula(f, memo) for f in g.env_liveness)]
    out += ["", "[SYS_LIVENESS]", *(slugs_formula(f, memo) for f in g.sys_liveness)]
    return "\n".join(out) + "\n"


__all__ = ["GR1", "ExportError", "ReachFlags", "export_omega", "export_slugs", "to_gr1_mealy",
           "to_gr1_moore"]
