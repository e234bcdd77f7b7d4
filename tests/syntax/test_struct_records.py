"""`tmpdsl.tree.struct` (mutable records) and records with a `cached_property`: each behaves
exactly as the stdlib dataclass it replaces (==, hash, repr, mutability, defaults, pickling),
and the classes of the compile's later stages (game, policy, view model, exact engine) are
records or structs, not stdlib dataclasses built at import (issue #13's start-up)."""

from __future__ import annotations

import copy
import dataclasses
import inspect
import pickle
from functools import cached_property

import pytest

from tmpdsl.tree import Record, Struct, record, struct


@struct
class Box(Struct):
    name: str
    items: list[int] = dataclasses.field(default_factory=list)
    count: int = 0
    note: str = dataclasses.field(default="", repr=False, compare=False)


@dataclasses.dataclass
class BoxTwin:
    name: str
    items: list[int] = dataclasses.field(default_factory=list)
    count: int = 0
    note: str = dataclasses.field(default="", repr=False, compare=False)


def test_struct_is_a_mutable_dataclass() -> None:
    a, ta = Box("a", [1], 2, "x"), BoxTwin("a", [1], 2, "x")
    assert repr(a).replace("Box(", "") == repr(ta).replace("BoxTwin(", "")
    assert a == Box("a", [1], 2, "other note") and a != Box("a", [1], 3)
    assert (a == ta) is False and (a == object()) is False
    with pytest.raises(TypeError):
        hash(a)
    assert Box.__hash__ is None and BoxTwin.__hash__ is None
    a.count = 5  # mutable, and has a __dict__ as a plain dataclass
    a.extra = 1  # type: ignore[attr-defined]
    assert a.count == 5 and vars(a)["extra"] == 1
    b, c = Box("b"), Box("c")
    b.items.append(1)
    assert c.items == []  # each instance its own factory value
    assert [f.name for f in dataclasses.fields(Box)] == ["name", "items", "count", "note"]
    assert dataclasses.replace(a, name="z").name == "z"
    assert pickle.loads(pickle.dumps(Box("p", [3]))) == Box("p", [3])
    assert copy.deepcopy(a) == a
    with pytest.raises(TypeError):
        Box()  # type: ignore[call-arg]


@record
class Labelled(Record):
    labels: tuple[str, ...]
    name: str = "x"

    @cached_property
    def index_of(self) -> dict[str, int]:
        return {v: i for i, v in enumerate(self.labels)}


@dataclasses.dataclass(frozen=True)
class LabelledTwin:
    labels: tuple[str, ...]
    name: str = "x"


def test_a_record_with_a_cached_property_is_a_frozen_dataclass_with_a_dict() -> None:
    a, ta = Labelled(("p", "q")), LabelledTwin(("p", "q"))
    assert "__slots__" not in vars(Labelled)
    assert a.index_of == {"p": 0, "q": 1} and a.index_of is a.index_of
    assert hash(a) == hash(ta) and a == Labelled(("p", "q")) and a != Labelled(("p",))
    assert repr(a).replace("Labelled(", "") == repr(ta).replace("LabelledTwin(", "")
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.name = "y"  # type: ignore[misc]
    copied = pickle.loads(pickle.dumps(a))
    assert copied == a and copied.index_of == a.index_of


def _stage_modules() -> list[object]:
    from tmpdsl.check import state
    from tmpdsl.emit import expressions, recorded, view
    from tmpdsl.game import game
    from tmpdsl.synth import policy
    from tmpdsl.synth.exact import check, extract, fixpoint, gr1, layout

    return [state, expressions, recorded, view, game, policy, check, extract, fixpoint, gr1,
            layout]


def test_the_later_stages_classes_are_records_or_structs() -> None:
    seen = 0
    for mod in _stage_modules():
        for _, cls in inspect.getmembers(mod, inspect.isclass):
            if cls.__module__ != mod.__name__ or not dataclasses.is_dataclass(cls):
                continue
            seen += 1
            assert issubclass(cls, (Record, Struct)), cls
    assert seen >= 40


def test_policy_trees_compare_and_hash_as_before() -> None:
    from tmpdsl.synth import policy as P

    tree = P.Branch(P.Eq(0, 1), P.Leaf(2), P.Switch((1,), (((0,), P.Leaf(3)),), P.Leaf(0)))
    same = P.Branch(P.Eq(0, 1), P.Leaf(2), P.Switch((1,), (((0,), P.Leaf(3)),), P.Leaf(0)))
    assert tree == same and hash(tree) == hash(same) and tree != P.Leaf(2)
    assert hash(P.Leaf(2)) == hash((2,)) and hash(P.Eq(0, 1)) == hash((0, 1))
    assert repr(P.Le(1, 2)) == "Le(component=1, value=2)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.Leaf(1).value = 2  # type: ignore[misc]
    match tree:
        case P.Branch(P.Eq(c, v), P.Leaf(m), _):
            assert (c, v, m) == (0, 1, 2)
        case _:
            pytest.fail("positional match patterns")
    pol = P.Policy(tree, P.Leaf(1), "exact", 3, {"x": 1})
    assert pol == P.Policy(same, P.Leaf(1), "exact", 3)  # stats are not compared
    assert pickle.loads(pickle.dumps(pol)) == pol


def _all_record_classes() -> list[type]:
    from tmpdsl import model
    from tmpdsl.syntax import ast

    out = []
    for mod in [ast, model, *_stage_modules()]:
        for _, cls in inspect.getmembers(mod, inspect.isclass):
            if cls.__module__ == getattr(mod, "__name__", None) and issubclass(cls, (Record, Struct)) \
                    and dataclasses.is_dataclass(cls):
                out.append(cls)
    return out


def test_generated_inits_take_the_dataclass_parameters_and_set_every_field() -> None:
    """Each class's `__init__` (one compiled code per shape, renamed per class): the
    parameters, kinds and defaults a dataclass `__init__` has, and each argument lands in
    its own field."""
    from tmpdsl import tree

    classes = _all_record_classes()
    assert len(classes) > 150
    for cls in classes:
        init = tree._make_init(cls)
        params = list(inspect.signature(init).parameters.values())[1:]
        wanted = [f for f in dataclasses.fields(cls) if f.init]
        assert [p.name for p in params] == [f.name for f in wanted], cls
        for p, f in zip(params, wanted):
            kind = p.KEYWORD_ONLY if f.kw_only is True else p.POSITIONAL_OR_KEYWORD
            assert p.kind == kind, (cls, f.name)
            if f.default is not dataclasses.MISSING:
                assert p.default is f.default, (cls, f.name)
            else:
                assert (p.default is p.empty) == (f.default_factory is dataclasses.MISSING), cls
        if hasattr(cls, "__post_init__") or "__init__" in vars(cls) and vars(cls)["__init__"] \
                is not tree._first_init:
            continue
        values = {f.name: object() for f in wanted}
        obj = cls.__new__(cls)
        init(obj, **values)
        for f in dataclasses.fields(cls):
            if f.init:
                assert getattr(obj, f.name) is values[f.name], (cls, f.name)
            elif f.default is not dataclasses.MISSING:
                assert getattr(obj, f.name) is f.default, (cls, f.name)


_DUMP = """
import json, sys
import tmpdsl.tree as t
t.FAST_FIELDS = sys.argv[1] == "fast"
import importlib, inspect, dataclasses
out = {}
for name in sys.argv[2:]:
    mod = importlib.import_module(name)
    for _, cls in inspect.getmembers(mod, inspect.isclass):
        if cls.__module__ != name or not issubclass(cls, (t.Record, t.Struct)):
            continue
        fields = [(f.name, f.type, "MISSING" if f.default is dataclasses.MISSING else repr(f.default),
                   getattr(f.default_factory, "__qualname__", None),
                   f.init, f.repr, f.compare, f.hash, f.kw_only, dict(f.metadata),
                   f._field_type is dataclasses._FIELD) for f in dataclasses.fields(cls)]
        out[cls.__qualname__ + "@" + name] = [
            fields, list(cls.__match_args__), list(cls.__dict__.get("__slots__", ["<dict>"])),
            sorted(k for k in vars(cls) if k not in ("__init__", "__doc__")),
            repr(cls.__dataclass_params__), [b.__qualname__ for b in cls.__mro__]]
print(json.dumps(out, sort_keys=True))
"""
_MODULES = ["tmpdsl.syntax.ast", "tmpdsl.model", "tmpdsl.source", "tmpdsl.driver", "tmpdsl.limits",
            "tmpdsl.check.state", "tmpdsl.game.game", "tmpdsl.synth.policy", "tmpdsl.emit.view",
            "tmpdsl.emit.expressions", "tmpdsl.synth.exact.layout", "tmpdsl.synth.exact.extract",
            "tmpdsl.synth.exact.gr1", "tests.syntax.test_record_init"]


def test_fields_collected_by_tree_are_those_of_dataclasses() -> None:
    """`tree._plain_dataclass` collects the fields itself; in a fresh interpreter each way,
    every record and struct class of the compile gets the same fields (all their flags),
    match args, slots, class attributes, params and bases as through dataclasses."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    runs = [subprocess.run([sys.executable, "-c", _DUMP, mode, *_MODULES], cwd=root,
                           capture_output=True, text=True, check=True) for mode in ("fast", "dataclasses")]
    fast, reference = (json.loads(r.stdout) for r in runs)
    assert len(fast) > 150 and fast.keys() == reference.keys()
    for name in fast:
        assert fast[name] == reference[name], name


def test_a_non_default_field_after_a_default_one_is_refused() -> None:
    @record
    class Bad(Record):
        a: int = 1
        b: int = dataclasses.field(default_factory=int)
        c: str  # type: ignore[misc]

    with pytest.raises(TypeError, match="non-default argument 'c' follows default argument"):
        Bad()
