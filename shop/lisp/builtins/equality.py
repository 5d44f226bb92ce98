"""``eq``, ``eql``, ``equal``, ``equalp`` and the hash keys that agree with them.

A hash table keys its entries by a normalised key that is equal (in
Python's sense) exactly when the table's test holds: symbols and integers
key as themselves; floats and ratios carry their type (``eql`` tells 1 from
1.0 and 0.0 from -0.0); strings, conses and arrays key by identity for
``eql``, by content for ``equal`` (strings, conses) and ``equalp``
(case-insensitive, numbers by value, arrays by element).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from ...terms import LispString, SingleFloat
from ..fuel import SLOT_BYTES, WALK_MASK, charge, poll
from ..values import NIL, Character, Cons, HashTable, LispArray, Struct, T
from .registry import builtin

__all__ = ["eq", "eql", "equal", "equalp", "key_function", "make_table", "sxhash"]


def eq(a: Any, b: Any) -> bool:
    """``eql`` but for numbers other than fixnums, which SBCL boxes (two floats are never eq)."""
    if a is b:
        return True
    ta = type(a)
    return (ta is str or ta is int or ta is Character or ta is tuple) and eql(a, b)


def _float_eql(a: float, b: Any) -> bool:
    return type(b) is type(a) and a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def eql(a: Any, b: Any) -> bool:
    if a is b:
        return True
    ta = type(a)
    if ta is str:
        return type(b) is str and a == b
    if ta is int:
        return type(b) is int and a == b
    if ta is SingleFloat or ta is float:
        return _float_eql(a, b)
    if ta is Fraction:
        return type(b) is Fraction and a == b
    if ta is Character:
        return type(b) is Character and a.char == b.char
    if ta is tuple:
        return type(b) is tuple and a == b
    return False


_walked = 0
"""Conses (and elements) compared or keyed, in every thread: a walk polls every WALK_MASK + 1.

One counter for every level of a walk: ``equal`` recurses on the car, and
a per-call counter would restart at each level (never polling on a list
shared 24 levels deep, which is 2**24 conses in two calls a level).
"""


def _spend(n: int) -> None:
    """Count N elements walked at once (an array's); poll when a multiple of the mask is passed."""
    global _walked
    before = _walked
    _walked += n
    if (before ^ _walked) & ~WALK_MASK:
        poll()


def equal(a: Any, b: Any) -> bool:
    if a is b:
        return True
    ta = type(a)
    if ta is Cons:
        return type(b) is Cons and _equal_conses(a, b)
    if ta is LispString:
        return type(b) is LispString and str.__eq__(a, b)
    return eql(a, b)


def _equal_conses(a: Cons, b: Cons) -> bool:
    """``equal`` of two conses: a loop on the cdr, a recursion on the car, polling as it goes."""
    global _walked
    while True:
        _walked += 1
        if not _walked & WALK_MASK:
            poll()
        x = a.car
        y = b.car
        if x is not y:
            tx = type(x)
            if tx is Cons:
                if type(y) is not Cons or not _equal_conses(x, y):
                    return False
            elif tx is LispString:
                if type(y) is not LispString or not str.__eq__(x, y):
                    return False
            elif not eql(x, y):
                return False
        a = a.cdr
        b = b.cdr
        if a is b:
            return True
        if type(a) is not Cons:
            return equal(a, b)
        if type(b) is not Cons:
            return False


def _is_number(x: Any) -> bool:
    t = type(x)
    return t is int or t is SingleFloat or t is float or t is Fraction


def equalp(a: Any, b: Any) -> bool:
    global _walked
    while True:
        _walked += 1
        if not _walked & WALK_MASK:
            poll()
        if a is b:
            return True
        ta = type(a)
        if _is_number(a):
            return _is_number(b) and a == b
        if ta is Character:
            return type(b) is Character and a.char.lower() == b.char.lower()
        if ta is LispString:
            return type(b) is LispString and len(a) == len(b) and a.lower() == b.lower()
        if ta is Cons:
            if type(b) is not Cons or not equalp(a.car, b.car):
                return False
            a, b = a.cdr, b.cdr
            continue
        if ta is LispArray:
            if type(b) is not LispArray or a.dims != b.dims:
                return False
            x, y = a.active(), b.active()
            _spend(len(x))
            return len(x) == len(y) and all(equalp(p, q) for p, q in zip(x, y))
        if ta is Struct:
            return type(b) is Struct and a.type_name == b.type_name and all(
                equalp(p, q) for p, q in zip(a.values, b.values))
        if ta is HashTable:
            if type(b) is not HashTable or a.test != b.test or len(a) != len(b):
                return False
            entries = a.items()
            _spend(len(entries))
            for k, v in entries:
                w, found = b.get(k)
                if not found or not equalp(v, w):
                    return False
            return True
        return eql(a, b)


class _Identity:
    """A key by identity for an object Python would compare by value."""

    __slots__ = ("obj",)

    def __init__(self, obj: Any) -> None:
        self.obj = obj

    def __eq__(self, other: object) -> bool:
        return type(other) is _Identity and other.obj is self.obj

    def __hash__(self) -> int:
        return id(self.obj)


def _eql_key(x: Any) -> Any:
    t = type(x)
    if t is str or t is int or t is Character or t is tuple:
        return x
    if t is SingleFloat or t is float:
        return ("f", t is float, x, math.copysign(1.0, x))
    if t is Fraction:
        return ("r", x)
    if t is LispString:
        return _Identity(x)
    return x  # conses, arrays, tables, functions: their own identity


def _list_key(x: Any, key: Callable[[Any], Any]) -> tuple[Any, ...]:
    """The key of a list: a tree of tuples as big as the list printed, so it is charged and polled."""
    global _walked
    items = []
    while type(x) is Cons:
        e = x.car
        items.append(e if type(e) is str or type(e) is int else key(e))
        x = x.cdr
        _walked += 1
        if not _walked & WALK_MASK:
            charge((WALK_MASK + 1) * SLOT_BYTES, "a hash key")
            poll()
    return ("l", tuple(items), key(x))


def _equal_key(x: Any) -> Any:
    t = type(x)
    if t is Cons:
        return _list_key(x, _equal_key)
    if t is LispString:
        return ("s", str(x))
    return _eql_key(x)


def _equalp_key(x: Any) -> Any:
    t = type(x)
    if t is int:
        return x
    if t is SingleFloat or t is float or t is Fraction:
        return int(x) if x == int(x) else Fraction(x)
    if t is Character:
        return ("c", x.char.lower())
    if t is LispString:
        return ("s", x.lower())
    if t is Cons:
        return _list_key(x, _equalp_key)
    if t is LispArray:
        data = x.active()
        _spend(len(data))
        charge(len(data) * SLOT_BYTES, "a hash key")
        return ("a", x.dims, tuple(_equalp_key(e) for e in data))
    return _eql_key(x)


_KEYS = {"EQ": _eql_key, "EQL": _eql_key, "EQUAL": _equal_key, "EQUALP": _equalp_key}


def key_function(test: str) -> Any:
    return _KEYS[test]


def make_table(test: str = "EQL") -> HashTable:
    return HashTable(test, _KEYS.get(test, _eql_key))


def _b(x: bool) -> Any:
    return T if x else NIL


builtin("EQ")(lambda a, b: T if eq(a, b) else NIL)
builtin("EQL")(lambda a, b: T if eql(a, b) else NIL)
builtin("EQUAL")(lambda a, b: T if equal(a, b) else NIL)
builtin("EQUALP")(lambda a, b: T if equalp(a, b) else NIL)


MOST_POSITIVE_FIXNUM = (1 << 62) - 1
_SXHASH_DEPTH = 4
_SXHASH_BREADTH = 16


def sxhash(x: Any) -> int:
    """A fixnum that ``equal`` objects share, from a bounded part of X.

    Like SBCL's, it looks only a few levels deep and a few elements along,
    so it takes the same small time on a list shared 24 levels deep or a
    circular one as on any other.
    """
    return hash(_sxhash_key(x, _SXHASH_DEPTH)) & MOST_POSITIVE_FIXNUM


def _sxhash_key(x: Any, depth: int) -> Any:
    t = type(x)
    if t is Cons:
        if depth == 0:
            return "l"
        items: list[Any] = []
        while type(x) is Cons and len(items) < _SXHASH_BREADTH:
            items.append(_sxhash_key(x.car, depth - 1))
            x = x.cdr
        return ("l", tuple(items), _sxhash_key(x, depth - 1) if type(x) is not Cons else "l")
    if t is LispString:
        return ("s", str(x))
    if t is LispArray:
        return ("a", x.dims)  # arrays are equal only when eq: their identity must not change the hash
    if t is HashTable or t is Struct or (callable(x) and t is not str):
        return ("o", t.__name__)
    return _eql_key(x)


builtin("SXHASH")(sxhash)
