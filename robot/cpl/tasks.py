"""Reading the task(s) a peer's message asks for, before anything is queued.

A peer names its work as ``:task (unload robot1 block1 node11)`` or
``:tasks ((unload ...) (load ...))``.  Everything is checked here on the
CLAMR values themselves, not on their plain form, because the plain form
no longer tells a symbol from a string: ``("unload" robot1 block1 node11)``
would otherwise pass for a task.  A task is a list whose head is a symbol
naming a task of the domain (one of its methods or operators) and whose
arguments are symbols; ``nil`` and ``t`` are Lisp constants, never task
names.  A message carrying both ``:task`` and ``:tasks`` is ambiguous and
refused rather than one silently winning.

Every refusal is a :class:`~robot.errors.BadTaskError` whose message says
what was expected and what was found; the CPL answers it with
``INFORM FAILURE`` and code ``bad-request``.
"""

from __future__ import annotations

from collections.abc import Collection

from clamr import Keyword, Message, Symbol, Value, encode_value, to_plain

from ..errors import BadTaskError
from ..lpl.terms import Atom, normalise_atom

__all__ = ["read_tasks", "TASKS_SYNTAX", "describe_value", "show_value"]

#: How a message names its work, for error messages.
TASKS_SYNTAX = ":task (head args...) or :tasks ((head args...) ...)"

_CONSTANTS = frozenset({"NIL", "T"})
_SHOW_CHARS = 80


def show_value(value: Value) -> str:
    """A value as it travels, cut short for an error message."""
    text = encode_value(value)
    return text if len(text) <= _SHOW_CHARS else text[: _SHOW_CHARS - 3] + "..."


def describe_value(value: Value) -> str:
    """Name a CLAMR value for a person: ``the string "unload"``, ``the constant nil``."""
    if isinstance(value, Symbol):
        if value.upper in _CONSTANTS:
            return f"the constant {value.name}"
        return f"the symbol {value.name}"
    if isinstance(value, Keyword):
        return f"the keyword {show_value(value)}"
    if isinstance(value, str):
        return f"the string {show_value(value)}"
    if isinstance(value, (int, float)):
        return f"the number {show_value(value)}"
    if value == ():
        return "the empty list ()"
    return f"the list {show_value(value)}"


def _expected(domain: str, names: Collection[str] | None) -> str:
    text = f"a task is a list whose head is a symbol naming a task of domain {domain.lower()}"
    if names:
        text += " (" + ", ".join(sorted(n.lower() for n in names)) + ")"
    return text


def _task(value: Value, domain: str, names: Collection[str] | None) -> Atom:
    expected = _expected(domain, names)
    if not isinstance(value, tuple):
        raise BadTaskError(f"expected a task: {expected}; found {describe_value(value)}, which is not a list")
    if not value:
        raise BadTaskError(f"expected a task: {expected}; found {describe_value(value)}")
    head, args = value[0], value[1:]
    if not isinstance(head, Symbol) or head.upper in _CONSTANTS:
        raise BadTaskError(
            f"expected a task: {expected}; found {describe_value(head)} as the head of {show_value(value)}"
        )
    if names is not None and head.upper not in names:
        raise BadTaskError(
            f"expected a task: {expected}; found {describe_value(head)} as the head of {show_value(value)}, "
            f"which is not a task of domain {domain.lower()}"
        )
    for arg in args:
        if not isinstance(arg, Symbol):
            raise BadTaskError(
                f"expected the arguments of task {show_value(value)} to be symbols like robot1 or node11, "
                f"found {describe_value(arg)}"
            )
    plain = to_plain(value)
    assert isinstance(plain, tuple)  # a tuple of symbols stays a tuple of str
    return normalise_atom(plain, "task")


def read_tasks(message: Message, domain: str, names: Collection[str] | None) -> tuple[Atom, ...]:
    """The tasks ``message`` asks for, upper-cased; raise :class:`BadTaskError` otherwise.

    ``names`` are the upper-case task names of ``domain`` (None: not known
    on board, so only the shape is checked).  Symbols are not checked
    against the map here: that is the world model's job.
    """
    one, many = message.param("task"), message.param("tasks")
    if one is not None and many is not None:
        raise BadTaskError(
            f"expected {TASKS_SYNTAX}, not both, found :task {show_value(one)} and :tasks {show_value(many)}"
        )
    if one is not None:
        return (_task(one, domain, names),)
    if many is None:
        raise BadTaskError(f"expected {TASKS_SYNTAX}, found none")
    if not isinstance(many, tuple):
        raise BadTaskError(f"expected {TASKS_SYNTAX}; :tasks is a list of tasks, found {describe_value(many)}")
    if not many:
        raise BadTaskError(f"expected {TASKS_SYNTAX}; :tasks is a list of tasks, found the empty list ()")
    return tuple(_task(item, domain, names) for item in many)
