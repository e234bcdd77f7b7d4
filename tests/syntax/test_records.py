"""`tmpdsl.tree.record`: the IR classes behave exactly as `@dataclass(frozen=True,
slots=True)` classes (==, hash, repr, frozen, slots, replace), with the methods from one base."""

from __future__ import annotations

import copy
import dataclasses
import inspect
import pickle

import pytest

from tmpdsl import model
from tmpdsl.source import Span
from tmpdsl.syntax import ast
from tmpdsl.tree import Record

RECORD_CLASSES = [c for mod in (ast, model) for _, c in inspect.getmembers(mod, inspect.isclass)
                  if issubclass(c, Record) and c.__module__ == mod.__name__]


def _twin(cls: type) -> type:
    """The same fields as a stdlib frozen slotted dataclass (generated ==, hash, repr)."""
    specs = [(f.name, f.type, dataclasses.field(default=f.default, compare=f.compare, repr=f.repr))
             if f.default is not dataclasses.MISSING else
             (f.name, f.type, dataclasses.field(compare=f.compare, repr=f.repr))
             for f in dataclasses.fields(cls)]
    twin: type = dataclasses.make_dataclass(cls.__name__, specs, frozen=True, slots=True)
    twin.__qualname__ = cls.__qualname__
    return twin


def test_every_ir_class_is_a_frozen_slotted_record() -> None:
    assert len(RECORD_CLASSES) > 100
    for cls in RECORD_CLASSES:
        assert dataclasses.is_dataclass(cls), cls
        assert "__slots__" in vars(cls), cls
        assert cls.__eq__ is Record.__eq__ and cls.__hash__ is Record.__hash__, cls
        assert cls.__repr__ is Record.__repr__, cls


SAMPLES = [
    (ast.Name, ("x", Span(1, 2, 1, 3)), ("x",), ("y",)),
    (ast.Number, (1, "1.0"), (1, "1"), (2, "1")),
    (model.IntT, (0, 3), (0, 3), (0, 4)),
    (model.StepT, (0.0, 1.0, 0.5, 3), (0.0, 1.0, 0.5, 3), (0.0, 1.0, 0.25, 5)),
    (model.BoolT, (), (), None),
]


@pytest.mark.parametrize(("cls", "a", "same", "other"), SAMPLES)
def test_eq_hash_repr_as_a_generated_dataclass(cls: type, a: tuple, same: tuple,
                                               other: tuple | None) -> None:
    twin = _twin(cls)
    x, y = cls(*a), cls(*same)
    tx, ty = twin(*a), twin(*same)
    assert (x == y) == (tx == ty) and (hash(x) == hash(y)) == (hash(tx) == hash(ty))
    assert hash(x) == hash(tx)
    assert repr(x) == repr(tx)
    if other is not None:
        z, tz = cls(*other), twin(*other)
        assert (x == z) == (tx == tz) and repr(z) == repr(tz)
    assert (x == object()) is False and x != 1
    if dataclasses.fields(cls):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(x, dataclasses.fields(cls)[0].name, None)
    assert pickle.loads(pickle.dumps(x)) == x and copy.deepcopy(x) == x


def test_subclass_instances_are_not_equal_to_their_base() -> None:
    assert model.StepT(0.0, 1.0, 0.5, 3) != model.RealT()
    assert model.RealT() != model.StepT(0.0, 1.0, 0.5, 3)
    assert dataclasses.replace(ast.Name("x"), ident="y") == ast.Name("y")
