"""Numbers and equality over the planner's terms, for code outside the interpreter.

The planner adds operator costs (``+``), the prover orders ``:sort-by``
keys (``<``) and compares an ``assign`` to a bound variable (``equalp``,
``eql``), all on terms (tuples, strings, numbers), without starting a run.
The interpreter's own ``<``, ``>``, ``<=``, ``>=``, ``=``, ``/=``, ``max``
and ``min`` are these comparisons too (:mod:`.numbers`), so both agree.
Lisp's number contagion applies: a float meeting a rational converts it;
comparisons are exact.  A non-number is a :class:`~shop.errors.ShopEvalError`
saying which function expected a number and what it found.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from ...errors import ShopEvalError
from ...terms import SingleFloat, format_term

__all__ = ["COMPARISONS", "add", "less", "equalp", "same_term", "truthy"]

_T = "T"
_NIL: tuple[()] = ()
_NUMBER_TYPES = (int, float, SingleFloat, Fraction)


def truthy(x: Any) -> bool:
    """A Lisp value as a condition: everything but NIL (the empty tuple) is true."""
    return bool(x != ())


def _is_num(x: Any) -> bool:
    return type(x) in _NUMBER_TYPES


def _check(args: tuple[Any, ...], name: str) -> None:
    for a in args:
        if not _is_num(a):
            raise ShopEvalError(f"{name}: expected a number, found {format_term(a)}")


def _float(x: Any) -> Any:
    # exact arithmetic for exact numbers; floats as Python floats
    return float(x) if type(x) in (float, SingleFloat) else x


def _contagion(a: Any, b: Any, r: Any) -> Any:
    ta, tb = type(a), type(b)
    if ta is float or tb is float:
        return float(r)
    if ta is SingleFloat or tb is SingleFloat:
        return SingleFloat(float(r))
    if type(r) is Fraction and r.denominator == 1:
        return int(r)
    return r


def add(*args: Any) -> Any:
    """Lisp's ``+``: the sum with number contagion (0 for no arguments)."""
    _check(args, "+")
    if not args:
        return 0
    return functools.reduce(lambda a, b: _contagion(a, b, _float(a) + _float(b)), args)


def _compare(op: Callable[[Any, Any], bool], name: str) -> Callable[..., Any]:
    def compare(*args: Any) -> Any:
        _check(args, name)
        return _T if all(op(args[i], args[i + 1]) for i in range(len(args) - 1)) else _NIL

    return compare


def _not_equal(*args: Any) -> Any:
    _check(args, "/=")
    return _T if len(set(args)) == len(args) else _NIL


def _extreme(pick: Callable[[Any, Any], bool], name: str) -> Callable[..., Any]:
    def extreme(*args: Any) -> Any:
        _check(args, name)
        return functools.reduce(lambda x, y: y if pick(y, x) else x, args)

    return extreme


COMPARISONS: dict[str, Callable[..., Any]] = {
    "<": _compare(lambda a, b: a < b, "<"),
    ">": _compare(lambda a, b: a > b, ">"),
    "<=": _compare(lambda a, b: a <= b, "<="),
    ">=": _compare(lambda a, b: a >= b, ">="),
    "=": _compare(lambda a, b: a == b, "="),
    "/=": _not_equal,
    "MAX": _extreme(lambda y, x: y > x, "max"),
    "MIN": _extreme(lambda y, x: y < x, "min"),
}

_LESS = COMPARISONS["<"]


def less(a: Any, b: Any) -> bool:
    """``(< a b)`` of two terms: ``:sort-by``'s default order."""
    return _LESS(a, b) is _T


def same_term(a: Any, b: Any) -> bool:
    """Two terms equal and of the same type (1 and 1.0 differ; so do a symbol and a string)."""
    return type(a) is type(b) and bool(a == b)


def equalp(a: Any, b: Any) -> bool:
    """Lisp's ``equalp`` of two terms: numbers by value, strings and symbols without case, lists by element."""
    if _is_num(a) and _is_num(b):
        return bool(a == b)
    if isinstance(a, str) and isinstance(b, str) and type(a) is type(b):
        return a.upper() == b.upper()
    if type(a) is tuple and type(b) is tuple:
        return len(a) == len(b) and all(equalp(p, q) for p, q in zip(a, b))
    return bool(a == b)

