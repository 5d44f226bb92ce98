"""The robot's beliefs as a peer may test them: ``CONDITIONAL :if`` and ``QUERY HOLDS``.

The beliefs are the LPL's world model, as the very facts the robot would put
in a ``REQUEST PLAN`` (``(free node11) (blockloc block1 node6) (holding
robot1 nothing) (at robot1 node1)``): nothing else is believed, so nothing
else can be tested.  A condition is data, never code: a ground literal over
those facts, ``(not C)`` or ``(and C1 C2 ...)``, read once when the message
arrives (every predicate, arity and symbol checked against the beliefs'
vocabulary and the map, so a typo is refused rather than silently false)
and evaluated when its turn comes, against the beliefs as they are then.
The world is closed: a literal the robot does not believe is false.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TypeAlias

from clamr import Symbol, Value

from ..errors import BadActionError, ComplexLimitError
from ..lpl.routing import MapIndex
from ..lpl.terms import Atom
from ..lpl.world_model import NOTHING, WorldModel
from .tasks import describe_value, show_value

__all__ = [
    "Beliefs",
    "Condition",
    "Literal",
    "Not",
    "And",
    "BELIEF_ARITY",
    "MAX_CONDITION_DEPTH",
    "MAX_CONDITION_LITERALS",
    "read_condition",
    "format_condition",
    "facts_value",
]

#: The predicates of the robot's beliefs (:meth:`WorldModel.facts`) and how many arguments each takes.
BELIEF_ARITY: dict[str, int] = {"FREE": 1, "BLOCKLOC": 2, "HOLDING": 2, "AT": 2}
#: ``(not (and (not ...)))`` nesting a condition may have.
MAX_CONDITION_DEPTH = 8
#: Literals one condition may test.
MAX_CONDITION_LITERALS = 32

_CONNECTIVES = ("AND", "NOT")
_SYNTAX = "a literal such as (holding robot1 block1), (not C) or (and C1 C2 ...)"


@dataclass(frozen=True)
class Literal:
    """A ground fact, upper-case as the world model holds it."""

    atom: Atom


@dataclass(frozen=True)
class Not:
    operand: Condition


@dataclass(frozen=True)
class And:
    operands: tuple[Condition, ...]


Condition: TypeAlias = Literal | Not | And


class Beliefs:
    """What one robot believes now, read from its world model at each question."""

    def __init__(self, world: WorldModel) -> None:
        self.world = world

    def facts(self) -> list[Atom]:
        """Every belief, in the order of a REQUEST PLAN's state (free, blockloc, holding, at)."""
        return self.world.facts()

    def holds(self, condition: Condition) -> bool:
        """Whether ``condition`` is true of the beliefs now (closed world)."""
        return _holds(condition, set(self.world.facts()))

    def read(self, value: Value) -> Condition:
        """``value`` as a condition over these beliefs; :class:`BadActionError` when it is not one."""
        return read_condition(value, self.world)


def _holds(condition: Condition, facts: set[Atom]) -> bool:
    if isinstance(condition, Literal):
        return condition.atom in facts
    if isinstance(condition, Not):
        return not _holds(condition.operand, facts)
    return all(_holds(c, facts) for c in condition.operands)


def read_condition(value: Value, world: WorldModel) -> Condition:
    """Read a condition, checked against the beliefs' predicates and the map; raise on anything else."""
    counter = [0]
    return _read(value, world, MapIndex(world.map), 1, counter)


def _read(value: Value, world: WorldModel, index: MapIndex, depth: int, count: list[int]) -> Condition:
    if depth > MAX_CONDITION_DEPTH:
        raise ComplexLimitError(f"expected a condition nested at most {MAX_CONDITION_DEPTH} deep, found deeper")
    if not isinstance(value, tuple) or not value:
        raise BadActionError(f"expected a condition, {_SYNTAX}; found {describe_value(value)}")
    head = value[0]
    if not isinstance(head, Symbol):
        raise BadActionError(
            f"expected a condition, {_SYNTAX}; found {describe_value(head)} as the head of {show_value(value)}"
        )
    if head.upper == "NOT":
        if len(value) != 2:
            raise BadActionError(f"expected (not C) with one condition, found {show_value(value)}")
        return Not(_read(value[1], world, index, depth + 1, count))
    if head.upper == "AND":
        if len(value) < 2:
            raise BadActionError(f"expected (and C1 C2 ...) with at least one condition, found {show_value(value)}")
        return And(tuple(_read(item, world, index, depth + 1, count) for item in value[1:]))
    count[0] += 1
    if count[0] > MAX_CONDITION_LITERALS:
        raise ComplexLimitError(f"expected a condition of at most {MAX_CONDITION_LITERALS} literals, found more")
    return Literal(_literal(value, head, world, index))


def _literal(value: tuple[Value, ...], head: Symbol, world: WorldModel, index: MapIndex) -> Atom:
    predicates = ", ".join(p.lower() for p in BELIEF_ARITY)
    arity = BELIEF_ARITY.get(head.upper)
    if arity is None:
        connectives = ", ".join(c.lower() for c in _CONNECTIVES)
        raise BadActionError(
            f"expected a literal over the robot's beliefs ({predicates}) or {connectives}; found "
            f"{describe_value(head)} as the head of {show_value(value)}"
        )
    if len(value) - 1 != arity:
        raise BadActionError(
            f"expected {head.name.lower()} with {arity} argument{'s' * (arity != 1)}, found {show_value(value)}"
        )
    boxes = set(world.cargo) | {box.id.upper() for box in world.map.cargo} | {world.holding}
    robots = {world.robot} | {r.id.upper() for r in world.map.robots}
    out = [head.upper]
    for arg in value[1:]:
        if not isinstance(arg, Symbol):
            raise BadActionError(f"expected the arguments of {show_value(value)} to be symbols, found "
                                 f"{describe_value(arg)}")
        if arg.name.startswith("?"):
            raise BadActionError(f"expected a ground literal, found the variable {arg.name} in {show_value(value)}: "
                                 "a condition is tested against beliefs, not solved")
        name = arg.upper
        if not (name in robots or name == NOTHING or name in boxes or index.has_node(name)):
            raise BadActionError(
                f"expected {show_value(value)} to name robots, nodes or boxes of map {world.map.name!r}, "
                f"found {arg.name}"
            )
        out.append(name)
    return tuple(out)


def format_condition(condition: Condition) -> str:
    """A condition as a person would write it, lower case."""
    if isinstance(condition, Literal):
        return "(" + " ".join(part.lower() for part in condition.atom) + ")"
    if isinstance(condition, Not):
        return f"(not {format_condition(condition.operand)})"
    return "(and " + " ".join(format_condition(c) for c in condition.operands) + ")"


def facts_value(facts: Iterable[Atom]) -> tuple[tuple[Symbol, ...], ...]:
    """Facts as a CLAMR list, lower case like a REQUEST PLAN's state."""
    return tuple(tuple(Symbol(part.lower()) for part in fact) for fact in facts)
