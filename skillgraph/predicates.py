"""Typed predicates over a symbolic world state.

A predicate is a small frozen value, ``Holding("right", "fanta")``, whose arguments are named and
typed. A :class:`State` is a set of true ground predicates (closed world: what is not in it is
false). Skills state preconditions and effects with them; worlds evaluate them live.

Users add predicates by subclassing :class:`Predicate`; subclasses are registered by class name
so graphs and states can be read back from JSON.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from typing import Any, ClassVar

from skillgraph.errors import GraphError, UnknownNameError


@dataclasses.dataclass(frozen=True)
class Predicate:
    """Base of every predicate. Subclass as a frozen dataclass with ``str`` fields."""

    kinds: ClassVar[dict[str, type[Predicate]]] = {}

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if cls.__name__ in Predicate.kinds and Predicate.kinds[cls.__name__] is not cls:
            other = Predicate.kinds[cls.__name__]
            raise GraphError(
                f"predicate {cls.__name__!r} is defined twice: {other.__module__} and {cls.__module__}"
            )
        Predicate.kinds[cls.__name__] = cls

    @property
    def args(self) -> tuple[str, ...]:
        return tuple(getattr(self, f.name) for f in dataclasses.fields(self))

    def __str__(self) -> str:
        return f"{type(self).__name__}({', '.join(self.args)})"

    def to_json(self) -> list[str]:
        return [type(self).__name__, *self.args]

    @staticmethod
    def from_json(data: list[str]) -> Predicate:
        if not data or not isinstance(data, list):
            raise GraphError(f"a predicate is written [name, *args]; got {data!r}")
        name, *args = data
        if name not in Predicate.kinds:
            raise UnknownNameError("predicate", name, Predicate.kinds)
        cls = Predicate.kinds[name]
        try:
            return cls(*args)
        except TypeError as e:
            raise GraphError(f"{name}{tuple(args)}: {e}") from None


@dataclasses.dataclass(frozen=True)
class Not:
    """Negation, for preconditions only: holds when ``of`` is false."""

    of: Predicate

    def __str__(self) -> str:
        return f"not {self.of}"

    def to_json(self) -> list:
        return ["Not", self.of.to_json()]


Literal_ = Predicate | Not


def literal_from_json(data: list) -> Literal_:
    if isinstance(data, list) and data and data[0] == "Not":
        return Not(Predicate.from_json(data[1]))
    return Predicate.from_json(data)


# --- the built-in vocabulary -----------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class HandEmpty(Predicate):
    arm: str


@dataclasses.dataclass(frozen=True)
class Holding(Predicate):
    arm: str
    obj: str


@dataclasses.dataclass(frozen=True)
class OnTable(Predicate):
    obj: str


@dataclasses.dataclass(frozen=True)
class Upright(Predicate):
    obj: str


@dataclasses.dataclass(frozen=True)
class ShapeIs(Predicate):
    """The object's perceived shape: cylindrical, crushed, thin_flat, hand, container, unknown."""

    obj: str
    shape: str


@dataclasses.dataclass(frozen=True)
class ApproachClear(Predicate):
    """Nothing blocks approaching ``obj`` from ``direction`` (side or top)."""

    obj: str
    direction: str


@dataclasses.dataclass(frozen=True)
class Lifted(Predicate):
    obj: str


@dataclasses.dataclass(frozen=True)
class Delivered(Predicate):
    """``obj`` was released into ``to`` (a recipient, e.g. the human hand)."""

    obj: str
    to: str


@dataclasses.dataclass(frozen=True)
class Shaken(Predicate):
    """The ``arm``'s hand held the human hand ``hand`` in a handshake: the thumb and two fingers
    (a gripper: both jaws) touching it throughout a one-second hold."""

    hand: str
    arm: str


@dataclasses.dataclass(frozen=True)
class Poured(Predicate):
    """The contents of ``src`` are in ``dst``."""

    src: str
    dst: str


@dataclasses.dataclass(frozen=True)
class Inside(Predicate):
    """``obj`` rests inside the open container ``container`` (a can dropped in a bin)."""

    obj: str
    container: str


@dataclasses.dataclass(frozen=True)
class Present(Predicate):
    """``obj`` is in the scene (recipients too: the human hand is present when held out)."""

    obj: str


class State:
    """A set of true ground predicates (closed world)."""

    def __init__(self, facts: Iterable[Predicate] = ()):
        self._facts = frozenset(facts)

    def holds(self, lit: Literal_) -> bool:
        if isinstance(lit, Not):
            return lit.of not in self._facts
        return lit in self._facts

    def apply(self, add: Iterable[Predicate], delete: Iterable[Predicate]) -> State:
        return State((self._facts - frozenset(delete)) | frozenset(add))

    def __iter__(self) -> Iterator[Predicate]:
        return iter(sorted(self._facts, key=str))

    def __len__(self) -> int:
        return len(self._facts)

    def __contains__(self, p: object) -> bool:
        return p in self._facts

    def __eq__(self, other: object) -> bool:
        return isinstance(other, State) and self._facts == other._facts

    def __hash__(self) -> int:
        return hash(self._facts)

    def __repr__(self) -> str:
        return "State{" + ", ".join(map(str, self)) + "}"

    def to_json(self) -> list[list[str]]:
        return [p.to_json() for p in self]

    @staticmethod
    def from_json(data: list) -> State:
        return State(Predicate.from_json(d) for d in data)
