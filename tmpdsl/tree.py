"""`Node`: the base class of the syntax tree and of the checked model, with one tree walker.

As Jinja2's nodes do, the walk is written once on the base class: a node's children are the
values of its dataclass fields that are nodes, or tuples of nodes, in field order. A `Span`
is not a node, nor is a type annotation of the model (`model.BoolT`, ...), so positions and
types are never walked into; every pass that visits or rebuilds a tree goes through here.
"""

from __future__ import annotations

import abc
import builtins
import dataclasses
import functools
import operator
import types
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:  # tells the type checker `@record` makes dataclasses; nothing at run time
    from typing_extensions import dataclass_transform
else:

    def dataclass_transform(**_: object) -> Callable[[T], T]:
        return lambda decorated: decorated


N = TypeVar("N", bound="Node")
T = TypeVar("T")
C = TypeVar("C", bound=type)

# ---------------------------------------------------------------- records


@dataclass_transform(frozen_default=True, eq_default=True, field_specifiers=(dataclasses.field,))
def record(cls: C) -> C:
    """`@dataclass(frozen=True, slots=True)` for the IR classes (syntax tree, model, types),
    at a small part of the import cost: the dataclass machinery only collects the fields and
    makes the slots; `==`, `hash`, `repr`, the frozen `__setattr__` and pickling are
    `Record`'s, written once, and each class's `__init__` is generated the first time the
    class is instantiated (`_first_init`), so the ~115 front-end classes cost no compiled
    method at import (their construction was most of `tmpc check`'s start-up). The class
    must derive from `Record`; fields, `field(default=..., compare=False, repr=False,
    default_factory=..., init=False, kw_only=True)`, `__post_init__`, `dataclasses.replace`,
    `fields` and `match` patterns work as for a frozen dataclass. A class with a
    `functools.cached_property` keeps a `__dict__` (the property stores its value there)
    and gets no slots, as a frozen dataclass without `slots=True`."""
    slots = not any(isinstance(v, functools.cached_property) for v in cls.__dict__.values())
    return _decorate(cls, slots)


@dataclass_transform(frozen_default=False, eq_default=True, field_specifiers=(dataclasses.field,))
def struct(cls: C) -> C:
    """`@dataclass` (mutable, compared by fields, unhashable, with a `__dict__`) at a record's
    import cost: the fields are collected, `==` and `repr` are `Struct`'s and `__init__` is
    generated the first time the class is instantiated. For the working state of a stage
    (the checker's, the exact engine's arrays); the class must derive from `Struct`."""
    return _decorate(cls, False)


def _decorate(cls: C, slots: bool) -> C:
    """What `record` and `struct` share: the fields collected, `__init__` made on first use."""
    if cls.__doc__ is None:  # else dataclass builds one from inspect.signature (slow)
        cls.__doc__ = f"{cls.__name__}: see its fields."
    made: C = _plain_dataclass(cls, slots)
    if "__init__" not in made.__dict__:  # as @dataclass, a class's own __init__ stays
        made.__init__ = _first_init  # type: ignore[misc]
    return made


# Whether `_plain_dataclass` collects the fields itself (False: always through dataclasses;
# tests compare the two).
FAST_FIELDS = True
_PARAMS: dict[bool, object] = {}  # the __dataclass_params__ of each slots value


def _plain_dataclass(cls: C, slots: bool) -> C:
    """`dataclasses.dataclass(init=False, eq=False, repr=False, slots=slots)(cls)`: the fields,
    `__match_args__`, `__dataclass_params__` and the slotted class, without generating a
    method. The fields are collected here as dataclasses does (a third of the cost: its
    ClassVar/InitVar/KW_ONLY tests match each string annotation against regexps); a class
    whose annotations name ClassVar, InitVar or KW_ONLY, or are not strings, goes through
    dataclasses itself."""
    annotations = cls.__dict__.get("__annotations__", {})
    if not FAST_FIELDS or any(not isinstance(a, str) or "ClassVar" in a or "InitVar" in a
                              or "KW_ONLY" in a for a in annotations.values()):
        made: C = dataclasses.dataclass(init=False, eq=False, repr=False, slots=slots)(cls)  # type: ignore[assignment]
        return made
    params = _PARAMS.get(slots)
    if params is None:
        probe: Any = dataclasses.dataclass(init=False, eq=False, repr=False, slots=slots)(
            type("Probe", (), {"__doc__": "-"}))
        params = _PARAMS[slots] = probe.__dataclass_params__
    cls.__dataclass_params__ = params  # type: ignore[attr-defined]
    fields: dict[str, dataclasses.Field[Any]] = {}
    for base in cls.__mro__[-1:0:-1]:
        base_fields = base.__dict__.get("__dataclass_fields__")
        if base_fields is not None:
            fields.update((f.name, f) for f in base_fields.values())
    own = []
    for name, annotation in annotations.items():
        default = getattr(cls, name, dataclasses.MISSING)
        if isinstance(default, dataclasses.Field):
            f = default
        else:
            if isinstance(default, types.MemberDescriptorType):  # a base's slot
                default = dataclasses.MISSING
            f = dataclasses.field(default=default)  # type: ignore[arg-type]
        f.name = name
        f.type = annotation
        f._field_type = dataclasses._FIELD  # type: ignore[attr-defined]
        if f.kw_only is dataclasses.MISSING:
            f.kw_only = False
        if f.default.__class__.__hash__ is None:
            raise ValueError(f"mutable default {type(f.default)} for field {f.name} is not "
                             "allowed: use default_factory")
        own.append(f)
    for f in own:
        fields[f.name] = f
        if isinstance(getattr(cls, f.name, None), dataclasses.Field):
            if f.default is dataclasses.MISSING:
                delattr(cls, f.name)
            else:
                setattr(cls, f.name, f.default)
    for name, value in cls.__dict__.items():
        if isinstance(value, dataclasses.Field) and name not in annotations:
            raise TypeError(f"{name!r} is a field but has no type annotation")
    cls.__dataclass_fields__ = fields  # type: ignore[attr-defined]
    if "__match_args__" not in cls.__dict__:
        cls.__match_args__ = tuple(f.name for f in fields.values()  # type: ignore[misc, attr-defined]
                                   if f.init and not f.kw_only)
    if slots:
        if "__slots__" in cls.__dict__:
            raise TypeError(f"{cls.__name__} already specifies __slots__")
        inherited: set[str] = set()
        for base in cls.__mro__[1:-1]:
            declared = base.__dict__.get("__slots__")
            if declared is not None:
                inherited.update((declared,) if isinstance(declared, str) else declared)
        namespace = dict(cls.__dict__)
        names = tuple(fields)
        namespace["__slots__"] = tuple(n for n in names if n not in inherited)
        for name in names:
            namespace.pop(name, None)
        namespace.pop("__dict__", None)
        namespace.pop("__weakref__", None)
        qualname = cls.__qualname__
        cls = type(cls)(cls.__name__, cls.__bases__, namespace)
        cls.__qualname__ = qualname
    abc.update_abstractmethods(cls)
    return cls


def _first_init(self: Record | Struct, *args: Any, **kwargs: Any) -> None:
    """The `__init__` of a record class until it is first called: it compiles the class's own
    `__init__` (what `@dataclass` would have generated), installs it and runs it."""
    owner = next(c for c in type(self).__mro__ if c.__dict__.get("__init__") is _first_init)
    init = _make_init(owner)
    owner.__init__ = init  # type: ignore[misc]
    init(self, *args, **kwargs)


_NO_ARGUMENT = object()  # the default of a parameter whose field has a default_factory


def _make_init(cls: type) -> Callable[..., None]:
    """A frozen dataclass's `__init__` for `cls`: parameters in field order (keyword-only
    fields after a `*`), defaults and default factories, `object.__setattr__` per field,
    then `__post_init__` if the class has one.

    Compiling it is most of its cost (~0.15 ms, and a check makes ~70), so the code is
    compiled once per *shape* (which fields are parameters, keyword-only, with a factory or
    a default, and whether there is a `__post_init__`) with placeholder names, and each class
    gets a copy with its own parameter and attribute names (`CodeType.replace`): the same
    function the source with the class's names would compile to. Defaults are the
    function's `__defaults__`/`__kwdefaults__`; factories and `init=False` defaults are
    globals of that function."""
    fields = dataclasses.fields(cls)
    shape = (tuple((f.init, f.kw_only is True, f.default_factory is not dataclasses.MISSING,
                    f.default is not dataclasses.MISSING) for f in fields),
             hasattr(cls, "__post_init__"))
    template = _INIT_TEMPLATES.get(shape)
    if template is None:
        template = _INIT_TEMPLATES[shape] = _init_template(shape)
    names = {f"_f{i}_": f.name for i, f in enumerate(fields)}
    code = template.replace(
        co_varnames=tuple(names.get(v, v) for v in template.co_varnames),
        co_consts=tuple(names.get(c, c) if isinstance(c, str) else c for c in template.co_consts))
    namespace: dict[str, Any] = {"_set": object.__setattr__, "_NO_ARGUMENT": _NO_ARGUMENT,
                                 "__builtins__": builtins}
    defaults: list[object] = []  # the positional defaults: the trailing ones, as @dataclass checks
    kwdefaults: dict[str, object] = {}
    for i, f in enumerate(fields):
        has_factory = f.default_factory is not dataclasses.MISSING
        if has_factory:
            namespace[f"_factory_{i}"] = f.default_factory
        default = _NO_ARGUMENT if has_factory else f.default
        if not f.init:
            if not has_factory and f.default is not dataclasses.MISSING:
                namespace[f"_default_{i}"] = f.default
        elif f.kw_only is True:
            if default is not dataclasses.MISSING:
                kwdefaults[f.name] = default
        elif default is not dataclasses.MISSING:
            defaults.append(default)
        elif defaults:
            raise TypeError(f"non-default argument {f.name!r} follows default argument")
    init: Callable[..., None] = types.FunctionType(code, namespace, "__init__", tuple(defaults) or None)
    init.__kwdefaults__ = kwdefaults or None
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    return init


_INIT_TEMPLATES: dict[tuple[object, ...], types.CodeType] = {}


def _init_template(shape: tuple[Any, ...]) -> types.CodeType:
    """The `__init__` code of a shape (see `_make_init`), field i named `_f{i}_`."""
    field_kinds, post_init = shape
    positional: list[str] = []
    keyword: list[str] = []
    body: list[str] = []
    for i, (init, kw_only, has_factory, has_default) in enumerate(field_kinds):
        name = f"_f{i}_"
        if not init:
            if has_factory:
                body.append(f"_set(self, {name!r}, _factory_{i}())")
            elif has_default:
                body.append(f"_set(self, {name!r}, _default_{i})")
            continue
        if has_factory:
            body.append(f"_set(self, {name!r}, _factory_{i}() if {name} is _NO_ARGUMENT else {name})")
        else:
            body.append(f"_set(self, {name!r}, {name})")
        (keyword if kw_only else positional).append(name)
    parameters = ", ".join(["self", *positional, *(["*", *keyword] if keyword else [])])
    if post_init:
        body.append("self.__post_init__()")
    source = f"def __init__({parameters}) -> None:\n    " + "\n    ".join(body or ["pass"])
    namespace: dict[str, Any] = {}
    exec(source, namespace)  # noqa: S102 - generated from placeholder names only
    code: types.CodeType = namespace["__init__"].__code__
    return code


_COMPARE_KEYS: dict[type, Callable[[Any], tuple[Any, ...]]] = {}
_REPR_FIELDS: dict[type, tuple[str, ...]] = {}


def _compare_key(cls: type) -> Callable[[Any], tuple[Any, ...]]:
    """The tuple of a record's compared fields, as the generated `__eq__`/`__hash__` of a
    dataclass build it (always a tuple, so `(nan,) == (nan,)` behaves the same)."""
    key = _COMPARE_KEYS.get(cls)
    if key is None:
        names = tuple(f.name for f in dataclasses.fields(cls) if f.compare)
        if len(names) >= 2:
            key = operator.attrgetter(*names)
        elif len(names) == 1:
            one = operator.attrgetter(names[0])
            key = lambda obj: (one(obj),)
        else:
            key = lambda obj: ()
        _COMPARE_KEYS[cls] = key
    return key


class Record:
    """Base of `@record` classes: `==`, `hash` and `repr` exactly as a frozen dataclass's
    (same class and equal compared fields; the hash of that tuple; `Name(field=value, ...)`
    over the repr fields)."""

    __slots__ = ()

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        key = _compare_key(self.__class__)
        result: bool = key(self) == key(other)
        return result

    def __hash__(self) -> int:
        return hash(_compare_key(self.__class__)(self))

    def __repr__(self) -> str:
        cls = self.__class__
        fields = ", ".join(f"{name}={getattr(self, name)!r}" for name in _repr_fields(cls))
        return f"{cls.__qualname__}({fields})"

    def __setattr__(self, name: str, value: object) -> None:
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")

    # Pickling and copying restore the slots around the frozen `__setattr__`, as a frozen
    # slotted dataclass's generated pair does.
    def __getstate__(self) -> list[object]:
        return [getattr(self, name) for name in _field_names(self.__class__)]

    def __setstate__(self, state: list[object]) -> None:
        for name, value in zip(_field_names(self.__class__), state):
            object.__setattr__(self, name, value)


class Struct:
    """Base of `@struct` classes: `==` and `repr` exactly as a (mutable) dataclass's, and no
    hash, as a dataclass with `eq=True` and no `frozen` has none."""

    __eq__ = Record.__eq__
    __repr__ = Record.__repr__
    __hash__ = None  # type: ignore[assignment]


def _repr_fields(cls: type) -> tuple[str, ...]:
    names = _REPR_FIELDS.get(cls)
    if names is None:
        names = _REPR_FIELDS[cls] = tuple(f.name for f in dataclasses.fields(cls) if f.repr)
    return names

_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(f.name for f in dataclasses.fields(cls))
    return names


class Node(Record):
    """A frozen dataclass tree node (subclasses are `@record` classes)."""

    __slots__ = ()

    def child_fields(self) -> Iterator[tuple[str, Node | tuple[Node, ...]]]:
        """(field name, child or tuple of children) for each field that holds nodes."""
        for name in _field_names(type(self)):
            value = getattr(self, name)
            if isinstance(value, Node):
                yield name, value
            elif isinstance(value, tuple) and any(isinstance(v, Node) for v in value):
                yield name, tuple(v for v in value if isinstance(v, Node))

    def children(self) -> Iterator[Node]:
        """The nodes directly under this one, in field order."""
        for _, value in self.child_fields():
            if isinstance(value, Node):
                yield value
            else:
                yield from value

    def walk(self) -> Iterator[Node]:
        """This node and every node below it, depth first, parents before children."""
        stack: list[Node] = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(list(node.children())))

    def find_all(self, cls: type[N] | tuple[type[N], ...]) -> Iterator[N]:
        """Every node of the given class(es) in this tree, in walk order."""
        for node in self.walk():
            if isinstance(node, cls):
                yield node


def rebuild(node: N, rewrite: Callable[[Node], Node | None]) -> N:
    """`node` rebuilt bottom-up, each node for which `rewrite` returns a value replaced by it
    (and not descended into); untouched subtrees are shared, not copied."""

    def go(current: Node) -> Node:
        replaced = rewrite(current)
        if replaced is not None:
            return replaced
        changes: dict[str, Any] = {}
        for name, value in current.child_fields():
            if isinstance(value, Node):
                new = go(value)
                if new is not value:
                    changes[name] = new
            else:
                whole = getattr(current, name)
                items = tuple(go(v) if isinstance(v, Node) else v for v in whole)
                if any(a is not b for a, b in zip(items, whole)):
                    changes[name] = items
        return dataclasses.replace(current, **changes) if changes else current  # type: ignore[type-var]

    return go(node)  # type: ignore[return-value]


__all__ = ["Node", "Record", "Struct", "rebuild", "record", "struct"]
