"""`Node`: the base class of the syntax tree and of the checked model, with one tree walker.

As Jinja2's nodes do, the walk is written once on the base class: a node's children are the
values of its dataclass fields that are nodes, or tuples of nodes, in field order. A `Span`
is not a node, nor is a type annotation of the model (`model.BoolT`, ...), so positions and
types are never walked into; every pass that visits or rebuilds a tree goes through here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

N = TypeVar("N", bound="Node")

_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(f.name for f in dataclasses.fields(cls))
    return names


class Node:
    """A frozen dataclass tree node (subclasses are `@dataclass(frozen=True, slots=True)`)."""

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


__all__ = ["Node", "rebuild"]
