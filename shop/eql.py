"""Lisp's EQUAL for planner terms: the keys and the comparison that SHOP2's facts and satisfiers use.

SHOP2 tells facts, goals and satisfiers apart with EQUAL: numbers by EQL
(the same type and value, so 1, 1.0 and 1.0d0 are three values, 1/2 is not
0.5 and -0.0 is not 0.0), strings by their characters (a string is never
the symbol of its name), lists element by element.  Python's ``1 == 1.0``,
``hash(1) == hash(1.0)`` and ``"A" == LispString("A")`` would merge them,
so the state and the satisfier lists key terms by :func:`fact_key`, and
matching compares with :func:`same` where ``==`` is not enough.

Most facts hold only symbols and integers, whose Python equality is
EQUAL's; such a term is its own key, so the common case costs one scan of
its elements and no new object.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, Final

from .terms import Dotted, LispString, SingleFloat, Term

__all__ = ["fact_key", "typed_key", "same", "plain"]

# Markers heading the key of a value that Python's equality would merge with another.  They
# are objects of their own, equal only to themselves, so no term's key can equal such a key.
_DOUBLE: Final[Any] = object()
_SINGLE: Final[Any] = object()
_RATIO: Final[Any] = object()
_STRING: Final[Any] = object()
_DOTTED: Final[Any] = object()
_OTHER: Final[Any] = object()


def plain(t: tuple[Any, ...]) -> bool:
    """Whether the list T holds only symbols, integers and lists of those (its own key)."""
    for e in t:
        te = type(e)
        if te is str or te is int:
            continue
        if te is tuple and plain(e):
            continue
        return False
    return True


def fact_key(t: tuple[Any, ...]) -> Any:
    """The key of the list T (a fact, a goal, a satisfier's row of values): equal keys are
    EQUAL lists.  T itself when it is :func:`plain`."""
    for e in t:
        te = type(e)
        if te is str or te is int:
            continue
        if te is tuple and plain(e):
            continue
        return _tuple_key(t)
    return t


def _tuple_key(t: tuple[Any, ...]) -> tuple[Any, ...]:
    return tuple([e if type(e) is str or type(e) is int else typed_key(e) for e in t])


def typed_key(x: Term) -> Any:
    """The key of any term: equal keys are EQUAL terms."""
    t = type(x)
    if t is str or t is int:
        return x
    if t is tuple:
        return fact_key(x)  # type: ignore[arg-type]
    if t is float:
        return (_DOUBLE, x, math.copysign(1.0, x))  # type: ignore[arg-type]
    if t is SingleFloat:
        return (_SINGLE, float(x), math.copysign(1.0, x))  # type: ignore[arg-type]
    if t is LispString:
        return (_STRING, str(x))
    if t is Fraction:
        return (_RATIO, x)
    if t is Dotted:
        d: Any = x
        return (_DOTTED, _tuple_key(d.items), typed_key(d.tail))
    if t is bool:
        # not a Lisp value (the interpreter hands T and NIL over), but a caller's fact may hold
        # one: it is neither 1 nor 0
        return (_OTHER, t, x)
    return x  # anything else (a hash table in a fact ...) is its own key


def same(a: Any, b: Any) -> bool:
    """EQUAL of two ground terms: the same type and value, lists element by element."""
    if a is b:
        return True
    ta = type(a)
    if ta is not type(b):
        return False
    if ta is tuple:
        if len(a) != len(b):
            return False
        for x, y in zip(a, b):  # noqa: SIM110 - a loop costs less than all() over a generator
            if x is not y and not same(x, y):
                return False
        return True
    if ta is float or ta is SingleFloat:
        return bool(a == b) and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))
    if ta is Dotted:
        return same(a.items, b.items) and same(a.tail, b.tail)
    return bool(a == b)
