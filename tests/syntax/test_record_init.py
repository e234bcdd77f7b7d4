"""`tmpdsl.tree.record`'s `__init__`, generated when a class is first instantiated: it takes
and rejects the same arguments as the `__init__` a frozen slotted dataclass generates
(defaults, factories, `init=False`, keyword-only fields, `__post_init__`, subclasses), and
no record class of the front end compiles one at import."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from tmpdsl import tree
from tmpdsl.tree import Record, record


@record
class Base(Record):
    a: int
    b: str = "b"


@record
class Derived(Base):
    c: tuple[int, ...] = dataclasses.field(default_factory=tuple)
    hidden: int = dataclasses.field(default=7, init=False)
    d: int = dataclasses.field(default=0, kw_only=True)


@record
class Checked(Record):
    n: int

    def __post_init__(self) -> None:
        if self.n < 0:
            raise ValueError("negative")


def _twins() -> tuple[type, type]:
    """Base and Derived as stdlib frozen slotted dataclasses."""

    @dataclasses.dataclass(frozen=True, slots=True)
    class TwinBase:
        a: int
        b: str = "b"

    @dataclasses.dataclass(frozen=True, slots=True)
    class TwinDerived(TwinBase):
        c: tuple[int, ...] = dataclasses.field(default_factory=tuple)
        hidden: int = dataclasses.field(default=7, init=False)
        d: int = dataclasses.field(default=0, kw_only=True)

    return TwinBase, TwinDerived


CALLS = [((1,), {}), ((1, "x"), {}), ((), {"a": 2, "b": "y"}), ((1, "x", (3,)), {"d": 4}),
         ((1,), {"c": (5, 6)}), ((), {}), ((1, "x", (), 9), {}), ((1,), {"hidden": 3}),
         ((1,), {"e": 1}), ((1,), {"a": 1})]


@pytest.mark.parametrize(("args", "kwargs"), CALLS)
def test_arguments_as_a_generated_dataclass(args: tuple, kwargs: dict) -> None:
    twin_base, twin_derived = _twins()
    for cls, twin in ((Base, twin_base), (Derived, twin_derived)):
        try:
            expected = dataclasses.astuple(twin(*args, **kwargs))
        except TypeError:
            with pytest.raises(TypeError):
                cls(*args, **kwargs)
            continue
        assert dataclasses.astuple(cls(*args, **kwargs)) == expected


def test_each_class_gets_its_own_init_whichever_is_made_first() -> None:
    @record
    class Parent(Record):
        x: int

    @record
    class Child(Parent):
        y: int = 1

    assert Child(1, 2).y == 2 and Parent(3).x == 3  # the child first, then its base
    assert Child(4).y == 1
    assert Parent.__init__ is not Child.__init__
    assert Child.__init__.__qualname__.endswith("Child.__init__")


def test_a_class_of_its_own_init_keeps_it() -> None:
    @record
    class Scaled(Record):
        value: int

        def __init__(self, raw: int) -> None:
            object.__setattr__(self, "value", raw * 10)

    assert Scaled(2).value == 20 and Scaled(2) == Scaled(2)


def test_post_init_runs_and_factories_are_fresh() -> None:
    assert Checked(1).n == 1
    with pytest.raises(ValueError, match="negative"):
        Checked(-1)

    @record
    class Holder(Record):
        items: list[int] = dataclasses.field(default_factory=list)

    assert Holder().items is not Holder().items


def test_frozen_and_picklable() -> None:
    import pickle

    x = Derived(1, "x", (2,), d=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        x.a = 2  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        del x.a  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(x)) == x
    assert dataclasses.replace(x, b="z") == Derived(1, "z", (2,), d=3)
    match x:
        case Derived(1, "x", (2,)):
            pass
        case _:
            pytest.fail("positional match pattern")


def test_importing_the_front_end_compiles_few_inits() -> None:
    """The front end's ~115 record classes: only those the modules instantiate themselves
    (constants such as model.TRUE) have a generated `__init__` after import."""
    code = ("import tmpdsl.model, tmpdsl.syntax.ast, tmpdsl.tree as t\n"
            "from tmpdsl.tree import Record\n"
            "classes = [c for m in (tmpdsl.model, tmpdsl.syntax.ast) for c in vars(m).values()\n"
            "           if isinstance(c, type) and issubclass(c, Record) and c.__module__ == m.__name__]\n"
            "lazy = [c for c in classes if c.__dict__.get('__init__') is t._first_init]\n"
            "print(len(classes), len(lazy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    total, lazy = map(int, out.stdout.split())
    assert total > 100 and lazy > total - 20, (total, lazy)
    assert tree.record is record
