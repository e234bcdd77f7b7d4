"""Which state components a grounded expression reads (Game, model.Expr -> component indices).

Geometry counts as reading: `distance(robot, x)` and `adjacent(p)` read the robot's place,
an agent member's position reads its cell (col and row). Every engine that tabulates an
expression over the few components it touches (CEGIS, the ranking, the exports) asks here.
"""

from __future__ import annotations

from tmpdsl import model
from tmpdsl.exhaustive import assert_never
from tmpdsl.game.game import Game


def support(game: Game, expr: model.Expr) -> frozenset[int]:
    """The components `expr` reads. A position of a member that does not move reads nothing
    (lowering has already refused such an expression where it would be evaluated)."""
    out: set[int] = set()
    _collect(game, expr, out)
    return frozenset(out)


def _collect(game: Game, expr: model.Expr | model.Position, out: set[int]) -> None:
    ci = game.component_index
    match expr:
        case model.Const() | model.PlaceLit() | model.RegionArea():
            pass
        case model.At() | model.RobotPos():
            out.add(game.at)
        case model.RobotVar(name=n):
            out.add(ci[n])
        case model.AgentVar(agent=a, index=i, name=n):
            out.add(ci[f"{model.member_name(a, i)}.{n}"])
        case model.AgentCell(agent=a, index=i, axis=ax):
            out.add(ci[f"{model.member_name(a, i)}.{ax}"])
        case model.AgentPos(agent=a, index=i):
            name = model.member_name(a, i)
            if f"{name}.col" in ci:
                out.add(ci[f"{name}.col"])
                out.add(ci[f"{name}.row"])
        case model.Not(operand=x) | model.Neg(operand=x) | model.Floor(operand=x) | model.FloorStep(operand=x):
            _collect(game, x, out)
        case model.BoolOp(left=l, right=r) | model.Compare(left=l, right=r) | model.Arith(left=l, right=r):
            _collect(game, l, out)
            _collect(game, r, out)
        case model.PlacePos(place=p):
            _collect(game, p, out)
        case model.InRegion(subject=s):
            _collect(game, s, out)
        case model.Distance(a=a, b=b):
            _collect(game, a, out)
            _collect(game, b, out)
        case model.Adjacent(place=p) | model.Length(place=p):
            out.add(game.at)
            _collect(game, p, out)
        case model.BodyClear(agent=a, index=i):
            name = model.member_name(a, i)
            out.update((game.at, ci[f"{name}.col"], ci[f"{name}.row"]))
        case model.SelfVar() | model.SelfCell() | model.SelfPos() | model.ArgRef():
            raise ValueError(f"{type(expr).__name__} is not grounded: lower the spec first")
        case _:
            assert_never(expr)


class Supports:
    """`support` for one game, cached per expression object (engines ask about the same
    subexpressions many times)."""

    def __init__(self, game: Game):
        self.game = game
        self._cache: dict[int, tuple[model.Expr, frozenset[int]]] = {}

    def __call__(self, expr: model.Expr) -> frozenset[int]:
        hit = self._cache.get(id(expr))
        if hit is not None and hit[0] is expr:
            return hit[1]
        out = support(self.game, expr)
        self._cache[id(expr)] = (expr, out)
        return out


__all__ = ["Supports", "support"]
