"""Parameter values: the data that travels inside a CLAMR message.

A value is a :class:`~clamr.Symbol`, a :class:`~clamr.Keyword`, an ``int``,
a ``float``, a ``str`` or a tuple of values (a list on the wire: a fact, a
plan step, a task list).  Values are immutable so messages can be frozen and
hashed.  :func:`from_plain` / :func:`to_plain` convert to and from the
planner's representation, plain tuples of upper-case ``str`` symbols such as
``('!MOVE', 'ROBOT1', 'NODE1', 'NODE6')``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Final, TypeAlias

from .errors import ValidationError
from .symbols import KEYWORD_PATTERN, Keyword, Symbol

__all__ = [
    "Value",
    "PlainValue",
    "MAX_INT_DIGITS",
    "MAX_VALUE_DEPTH",
    "Params",
    "check_value",
    "coerce_value",
    "from_plain",
    "to_plain",
    "Text",
    "fact",
    "facts",
    "normalize_key",
]

Value: TypeAlias = Symbol | Keyword | int | float | str | tuple["Value", ...]
PlainValue: TypeAlias = str | int | float | tuple["PlainValue", ...] | list["PlainValue"]

#: Integers on the wire have at most this many digits (no bignum bombs).
MAX_INT_DIGITS: Final = 60
_INT_LIMIT: Final = 10**MAX_INT_DIGITS
#: Deepest value nesting a message may be *built* with (the decoder has its
#: own, smaller, configurable limit).
MAX_VALUE_DEPTH: Final = 200


def _check_str(value: str) -> None:
    if "\n" in value or "\r" in value:
        raise ValidationError(f"expected a string without CR or LF (one message per line), found {value[:60]!r}")
    if not value.isascii():
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise ValidationError(f"expected a string UTF-8 can encode, found {value[:60]!r}") from None


def check_value(value: object, _depth: int = 0) -> None:
    """Raise :class:`~clamr.ValidationError` unless ``value`` is a valid :data:`Value`."""
    if isinstance(value, (Symbol, Keyword)):
        return
    if isinstance(value, bool):
        raise ValidationError(f"expected a Symbol, Keyword, int, float, str or tuple, found bool {value!r}")
    if isinstance(value, int):
        if not -_INT_LIMIT < value < _INT_LIMIT:
            raise ValidationError(f"expected an integer of at most {MAX_INT_DIGITS} digits, found one too large")
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValidationError(f"expected a finite float, found {value!r}")
        return
    if isinstance(value, str):
        _check_str(value)
        return
    if isinstance(value, tuple):
        if _depth >= MAX_VALUE_DEPTH:
            raise ValidationError(f"expected values nested at most {MAX_VALUE_DEPTH} deep, found deeper")
        for item in value:
            check_value(item, _depth + 1)
        return
    raise ValidationError(
        f"expected a Symbol, Keyword, int, float, str or tuple, found {type(value).__name__} {value!r:.80}"
    )


def coerce_value(value: object, _depth: int = 0) -> Value:
    """Like :func:`check_value`, but lists become tuples.  Returns the value."""
    if isinstance(value, (list, tuple)):
        if _depth >= MAX_VALUE_DEPTH:
            raise ValidationError(f"expected values nested at most {MAX_VALUE_DEPTH} deep, found deeper")
        return tuple([coerce_value(v, _depth + 1) for v in value])
    check_value(value, _depth)
    return value  # type: ignore[return-value]  # check_value proved it is a Value


class Text(str):
    """A CLAMR *string* inside plain data, where a bare ``str`` means a symbol's name.

    A planner's plan may hold Lisp strings (SHOP2 steps can carry ``"fragile"``);
    wrapping them as ``Text`` lets :func:`from_plain` send them as strings.
    """

    __slots__ = ()


#: Names already turned into symbols by from_plain (immutable, so shared); bounded.
_PLAIN_CACHE: Final[dict[str, Value]] = {}
_PLAIN_CACHE_MAX: Final = 4096


def from_plain(value: object, _depth: int = 0) -> Value:
    """Convert the planner's plain form to a value.

    ``str`` becomes a :class:`Symbol` (``':name'`` a :class:`Keyword`),
    :class:`Text` a CLAMR string, lists and tuples become tuples, numbers
    stay.  Already-built Symbols and Keywords pass through.

    >>> from_plain(('!MOVE', 'ROBOT1', 'NODE1', 'NODE6'))
    (Symbol('!MOVE'), Symbol('ROBOT1'), Symbol('NODE1'), Symbol('NODE6'))
    """
    if isinstance(value, str):
        if type(value) is Text:
            text = str(value)
            check_value(text, _depth)
            return text
        hit = _PLAIN_CACHE.get(value)
        if hit is not None:
            return hit
        built: Value = Keyword._trusted(value[1:]) if KEYWORD_PATTERN.fullmatch(value) else Symbol(value)
        if len(_PLAIN_CACHE) >= _PLAIN_CACHE_MAX:
            _PLAIN_CACHE.clear()
        _PLAIN_CACHE[value] = built
        return built
    if isinstance(value, (list, tuple)):
        if _depth >= MAX_VALUE_DEPTH:
            raise ValidationError(f"expected values nested at most {MAX_VALUE_DEPTH} deep, found deeper")
        return tuple([from_plain(v, _depth + 1) for v in value])
    check_value(value, _depth)
    return value  # type: ignore[return-value]  # check_value proved it is a Value


def to_plain(value: Value) -> PlainValue:
    """Convert a value to the planner's plain form: upper-case ``str`` symbols.

    Keywords become ``':NAME'``; CLAMR strings stay ``str`` (so strings and
    symbols are no longer told apart: use it for facts and plan steps).

    >>> to_plain((Symbol('!move'), Symbol('robot1'), 3))
    ('!MOVE', 'ROBOT1', 3)
    """
    if isinstance(value, Symbol):
        return value.upper
    if isinstance(value, tuple):
        return tuple([to_plain(v) for v in value])
    if isinstance(value, Keyword):
        return ":" + value.upper
    return value


def fact(*items: object) -> tuple[Value, ...]:
    """Build one fact or step from plain items: ``fact('at', 'robot1', 'node1')``."""
    return tuple(from_plain(item) for item in items)


def facts(items: Iterable[object]) -> tuple[Value, ...]:
    """Build a tuple of facts, steps or tasks from plain tuples."""
    return tuple(from_plain(item) for item in items)


def normalize_key(key: str) -> str:
    """Canonical parameter name: lower case, without a leading colon."""
    if not isinstance(key, str):
        raise ValidationError(f"expected a keyword name (str), found {type(key).__name__} {key!r:.60}")
    name = key[1:] if key.startswith(":") else key
    if KEYWORD_PATTERN.fullmatch(":" + name) is None:
        raise ValidationError(
            f"expected a keyword name (a letter, then letters, digits, '_' or '-'), found {key[:60]!r}"
        )
    return name.lower()


class Params(Mapping[str, Value]):
    """An immutable, ordered, hashable mapping of keyword names to values.

    Keys are stored lower case without the colon (``'domain'``), so lookups
    are case-insensitive: ``params['DOMAIN']`` and ``params[':domain']``
    work too.  Order is kept because it is part of the encoding; equality
    with another ``Params`` is order-sensitive.
    """

    __slots__ = ("_items", "_index", "_hash")

    def __init__(self, items: Mapping[str, object] | Iterable[tuple[str, object]] = ()) -> None:
        pairs = items.items() if isinstance(items, Mapping) else items
        built: list[tuple[str, Value]] = []
        index: dict[str, Value] = {}
        for key, value in pairs:
            name = normalize_key(key)
            if name in index:
                raise ValidationError(f"expected each keyword once, found :{name} twice")
            v = coerce_value(value)
            built.append((name, v))
            index[name] = v
        self._items: tuple[tuple[str, Value], ...] = tuple(built)
        self._index = index
        self._hash: int | None = None

    @classmethod
    def _trusted(cls, items: list[tuple[str, Value]], index: dict[str, Value]) -> Params:
        self = object.__new__(cls)
        self._items = tuple(items)
        self._index = index
        self._hash = None
        return self

    def __getitem__(self, key: str) -> Value:
        try:
            return self._index[key]
        except KeyError:
            pass
        return self._index[normalize_key(key)]

    def __contains__(self, key: object) -> bool:
        if not isinstance(key, str):
            return False
        if key in self._index:
            return True
        try:
            return normalize_key(key) in self._index
        except ValidationError:
            return False

    def __iter__(self) -> Iterator[str]:
        return (k for k, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def items_tuple(self) -> tuple[tuple[str, Value], ...]:
        """The (name, value) pairs in order."""
        return self._items

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Params):
            return self._items == other._items
        if isinstance(other, Mapping):
            return dict(self._items) == dict(other)
        return NotImplemented

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(self._items)
        return self._hash

    def __repr__(self) -> str:
        inner = ", ".join(f"{k!r}: {v!r}" for k, v in self._items)
        return f"Params({{{inner}}})"

    def __reduce__(self) -> tuple[type[Params], tuple[tuple[tuple[str, Value], ...]]]:
        return (Params, (self._items,))

    def updated(self, changes: Mapping[str, object]) -> Params:
        """A copy with the given keys replaced (in place) or appended (at the end)."""
        new: dict[str, object] = dict(self._items)
        for key, value in changes.items():
            new[normalize_key(key)] = value
        return Params(new)
