"""Lisp values inside the interpreter, and their conversion to and from terms.

The planner's terms (:mod:`shop.terms`) are immutable: lists are tuples.  Lisp
code mutates lists (``setf`` of ``car``, ``nth``, ``cdr``; ``push`` onto a
place; destructive ``sort`` and ``nconc``), and a cons shared by two lists
must stay shared.  So inside the interpreter a list is a chain of
:class:`Cons` cells ending in NIL, and the two worlds meet at one boundary:

* :func:`from_term` turns a term into a value (tuples become fresh cons
  chains, a :class:`~shop.terms.Dotted` list an improper chain); it is applied
  to bindings, to the atoms ``query-current-state`` returns and to what a
  Python override returns;
* :func:`to_term` turns a value back into a term (cons chains become tuples)
  for the planner, and for the arguments of a Python override.

Every other value is the same object on both sides: symbols are upper-case
``str`` (keywords start with ``:``), NIL is ``()``, T is ``"T"``, strings are
:class:`~shop.terms.LispString`, numbers are ``int``, ``Fraction``,
``SingleFloat`` and ``float`` (double-float), and :class:`Character`,
:class:`HashTable` and :class:`LispArray` objects pass through unchanged, so
a hash table bound to a variable and stored in a fact is the same table
when it comes back.  A list that crosses the boundary is copied: it is
``equal`` but not ``eq`` to the one that left.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from fractions import Fraction
from typing import Any

from ..terms import Dotted, LispString, SingleFloat
from .errors import LispRuntimeError
from .fuel import POLL_MASK, SLOT_BYTES, WALK_MASK, charge, poll

__all__ = [
    "NIL",
    "T",
    "Cons",
    "Character",
    "Gensym",
    "HashTable",
    "LispArray",
    "VectorLiteral",
    "Struct",
    "from_term",
    "to_term",
    "literal_value",
    "lisp_list",
    "list_items",
    "walk",
    "is_list",
    "is_symbol",
    "is_number",
    "NUMBER_TYPES",
]

NIL: tuple[()] = ()
T = "T"

NUMBER_TYPES = (int, Fraction, SingleFloat, float)


class Cons:
    """A mutable cons cell.  Identity is ``eq``; never hashed by value."""

    __slots__ = ("car", "cdr")

    def __init__(self, car: Any, cdr: Any) -> None:
        self.car = car
        self.cdr = cdr

    def __iter__(self) -> Iterator[Any]:
        x: Any = self
        _n = 0
        while type(x) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            yield x.car
            x = x.cdr

    def __repr__(self) -> str:
        from .printer import brief_string

        return brief_string(self, 1 << 20)  # bounded: a repr may be asked outside any run, of a circular list


class Character:
    """A Lisp character; compared by value (``eql`` characters are equal)."""

    __slots__ = ("char",)

    def __init__(self, char: str) -> None:
        self.char = char

    def __eq__(self, other: object) -> bool:
        return type(other) is Character and other.char == self.char

    def __hash__(self) -> int:
        return hash(("Character", self.char))

    def __repr__(self) -> str:
        from .printer import brief_string

        return brief_string(self, 1 << 20)  # bounded: a repr may be asked outside any run, of a circular list

    __str__ = __repr__


class Gensym:
    """An uninterned symbol: equal only to itself, printed ``#:NAME``."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return "#:" + self.name

    __str__ = __repr__


class Struct:
    """An instance of a ``defstruct`` type: its type name, slot names and values."""

    __slots__ = ("type_name", "names", "values")

    def __init__(self, type_name: str, names: tuple[str, ...], values: list[Any]) -> None:
        self.type_name = type_name
        self.names = names
        self.values = values

    def __repr__(self) -> str:
        from .printer import brief_string

        return brief_string(self, 1 << 20)  # bounded: a repr may be asked outside any run, of a circular list


class VectorLiteral:
    """What the reader makes of ``#(a b c)``: the items, as terms."""

    __slots__ = ("items",)

    def __init__(self, items: tuple[Any, ...]) -> None:
        self.items = items

    def __eq__(self, other: object) -> bool:
        return type(other) is VectorLiteral and other.items == self.items

    def __hash__(self) -> int:
        return hash(("VectorLiteral", self.items))

    def __repr__(self) -> str:
        return f"VectorLiteral({self.items!r})"


class LispArray:
    """An array of ``dims``; a vector may have a fill pointer.

    A matrix (rank 2) keeps its elements in ``rows``, a list of row lists
    (``rows[i][j]`` is the fastest subscript Python has); any other rank in
    ``data``, a row-major list.  Neither list is ever replaced, only changed
    in place (a vector that grows is extended), so compiled code may keep a
    reference to it.  ``fill`` is None for an array without a fill pointer;
    with one, the active elements are ``data[:fill]``.
    """

    __slots__ = ("data", "rows", "dims", "fill", "adjustable", "element_type")

    def __init__(self, data: list[Any], dims: tuple[int, ...], fill: int | None = None,
                 adjustable: bool = False, element_type: Any = T) -> None:
        self.fill = fill
        self.adjustable = adjustable
        self.element_type = element_type
        self.dims = dims
        if len(dims) == 2:
            r, c = dims
            self.rows: list[list[Any]] | None = [data[i * c:(i + 1) * c] for i in range(r)]
            self.data: list[Any] = []
        else:
            self.rows = None
            self.data = data

    def set_dims(self, dims: tuple[int, ...]) -> None:
        self.dims = dims

    def active(self) -> list[Any]:
        """The elements in row-major order (a vector's up to its fill pointer)."""
        if self.rows is not None:
            return [e for row in self.rows for e in row]
        return self.data if self.fill is None else self.data[: self.fill]

    def flat_get(self, k: int) -> Any:
        if self.rows is not None:
            return self.rows[k // self.dims[1]][k % self.dims[1]]
        return self.data[k]

    def flat_set(self, k: int, value: Any) -> None:
        if self.rows is not None:
            self.rows[k // self.dims[1]][k % self.dims[1]] = value
        else:
            self.data[k] = value

    def __repr__(self) -> str:
        from .printer import brief_string

        return brief_string(self, 1 << 20)  # bounded: a repr may be asked outside any run, of a circular list


_TEST_NAMES = ("EQ", "EQL", "EQUAL", "EQUALP")


class HashTable:
    """A hash table with SBCL's iteration order.

    Entries are ``[key, value, slot]`` lists.  ``index`` maps each key's
    normalised form (see ``keyfn``; a symbol or an integer is its own) to
    its entry; ``slots`` holds the entries (None for a freed slot) in the
    order iteration visits them.  A removed entry's slot is reused, most
    recently freed first, as SBCL reuses them, so that ``maphash`` visits
    entries in the order SBCL does.
    """

    __slots__ = ("test", "keyfn", "index", "slots", "free", "__weakref__")

    def __init__(self, test: str, keyfn: Callable[[Any], Any]) -> None:
        if test not in _TEST_NAMES:
            raise LispRuntimeError(f"make-hash-table: expected a :test of EQ, EQL, EQUAL or EQUALP, found {test}")
        self.test = test
        self.keyfn = keyfn
        self.index: dict[Any, list[Any]] = {}
        self.slots: list[list[Any] | None] = []
        self.free: list[int] = []

    def key(self, key: Any) -> Any:
        t = type(key)
        return key if t is str or t is int else self.keyfn(key)

    def get(self, key: Any, default: Any = NIL) -> tuple[Any, bool]:
        entry = self.index.get(self.key(key))
        if entry is None:
            return default, False
        return entry[1], True

    def put(self, key: Any, value: Any) -> bool:
        """Set KEY's value; True when the key is new."""
        nk = self.key(key)
        entry = self.index.get(nk)
        if entry is not None:
            entry[1] = value
            return False
        if self.free:
            i = self.free.pop()
            entry = self.slots[i] = [key, value, i]
        else:
            entry = [key, value, len(self.slots)]
            self.slots.append(entry)
        self.index[nk] = entry
        return True

    def remove(self, key: Any) -> bool:
        entry = self.index.pop(self.key(key), None)
        if entry is None:
            return False
        self.slots[entry[2]] = None
        self.free.append(entry[2])
        return True

    def clear(self) -> None:
        self.index.clear()
        self.slots.clear()
        self.free.clear()

    def __len__(self) -> int:
        return len(self.index)

    def items(self) -> list[tuple[Any, Any]]:
        """A snapshot of the entries in iteration order (safe to mutate during)."""
        return [(e[0], e[1]) for e in self.slots if e is not None]

    def __repr__(self) -> str:
        from .printer import brief_string

        return brief_string(self, 1 << 20)  # bounded: a repr may be asked outside any run, of a circular list


def is_symbol(x: Any) -> bool:
    return x == () if type(x) is tuple else type(x) is str or type(x) is Gensym


def is_list(x: Any) -> bool:
    return type(x) is Cons or x == () and type(x) is tuple


def is_number(x: Any) -> bool:
    t = type(x)
    return t is int or t is SingleFloat or t is float or t is Fraction


def lisp_list(items: Iterable[Any], tail: Any = NIL) -> Any:
    """A fresh proper (or, with TAIL, dotted) list of ITEMS."""
    out = tail
    for x in reversed(items if isinstance(items, (list, tuple)) else list(items)):
        out = Cons(x, out)
    return out


def walk(x: Any) -> tuple[list[Any], Any]:
    """The elements of the list X and its tail (NIL for a proper list)."""
    out = []
    n = 0
    while type(x) is Cons:
        out.append(x.car)
        x = x.cdr
        n += 1
        if not n & POLL_MASK:
            poll()
    return out, x


def list_items(x: Any, who: str = "list") -> list[Any]:
    """The elements of the proper list X (a type error for anything else)."""
    items, tail = walk(x)
    if tail != () or type(tail) is not tuple:
        from .printer import brief_string

        raise LispRuntimeError(f"{who}: expected a proper list, found {brief_string(x)}",
                               condition_type="TYPE-ERROR")
    return items


def from_term(x: Any) -> Any:
    """A planner term as an interpreter value (fresh conses for its lists)."""
    t = type(x)
    if t is tuple:
        out: Any = NIL
        for e in reversed(x):
            out = Cons(from_term(e), out)
        return out
    if t is Dotted:
        out = from_term(x.tail)
        for e in reversed(x.items):
            out = Cons(from_term(e), out)
        return out
    if t is bool:  # a Python override's answer
        return T if x else NIL
    if t is list:
        return from_term(tuple(x))
    return x


_walked = 0  # conses to_term has converted, in every thread: it polls and charges every WALK_MASK + 1


def to_term(x: Any) -> Any:
    """An interpreter value as a planner term (cons chains become tuples).

    A term is a tree: a cons shared N times becomes N tuples, so the walk
    polls the fuel and charges the tuples it makes (a circular list ends at
    the deadline, a list doubled by sharing at the memory cap).
    """
    if type(x) is not Cons:
        return x
    return _term_of(x)


def _term_of(x: Any) -> Any:
    global _walked
    out = []
    while type(x) is Cons:
        e = x.car
        out.append(_term_of(e) if type(e) is Cons else e)
        x = x.cdr
        _walked += 1
        if not _walked & WALK_MASK:
            charge((WALK_MASK + 1) * SLOT_BYTES, "a list converted to a term")
            poll()
    if x == () and type(x) is tuple:
        return tuple(out)
    return Dotted(tuple(out), x)


def literal_value(x: Any) -> Any:
    """A quoted literal read from source as a value (lists and vectors built)."""
    t = type(x)
    if t is tuple or t is Dotted:
        if t is tuple:
            items, tail = x, NIL
        else:
            items, tail = x.items, literal_value(x.tail)
        out: Any = tail
        for e in reversed(items):
            out = Cons(literal_value(e), out)
        return out
    if t is VectorLiteral:
        data = [literal_value(e) for e in x.items]
        return LispArray(data, (len(data),))
    if t is LispString:
        return x
    return x


def copy_literal(x: Any) -> Any:
    """A deep copy of a literal's conses and vectors (each run gets its own)."""
    t = type(x)
    if t is Cons:
        head = Cons(copy_literal(x.car), NIL)
        last = head
        p = x.cdr
        _n = 0
        while type(p) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            cell = Cons(copy_literal(p.car), NIL)
            last.cdr = cell
            last = cell
            p = p.cdr
        last.cdr = copy_literal(p)
        return head
    if t is LispArray:
        return LispArray([copy_literal(e) for e in x.active()], x.dims, x.fill, x.adjustable, x.element_type)
    return x
