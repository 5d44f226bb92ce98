"""Lisp data as Python values.

Symbols are upper-case ``str``; variables are symbols starting with ``?``; lists
are tuples (NIL is the empty tuple); dotted lists are :class:`Dotted`; strings
are :class:`LispString`; numbers are ``int``, ``Fraction``, ``float`` (Lisp
double-float) or :class:`SingleFloat` (Lisp single-float, the reader's default,
so arithmetic rounds like SBCL's).
"""

from __future__ import annotations

import struct
from decimal import ROUND_HALF_UP, Decimal, localcontext
from fractions import Fraction
from typing import Any, TypeAlias, Union

__all__ = [
    "Atom",
    "Dotted",
    "LispString",
    "SingleFloat",
    "Term",
    "is_var",
    "is_ground",
    "format_term",
    "term_variables",
    "goal_variables",
    "FRESH_MARK",
]

# A recursive alias with a forward reference must be spelt with Union on 3.11.
Term: TypeAlias = Union[str, int, float, Fraction, tuple["Term", ...], "Dotted"]  # noqa: UP007
"""A Lisp datum: a symbol (``str``; :class:`LispString` for a string), a number
(``int``, ``Fraction``, ``float``, :class:`SingleFloat`), a list (``tuple``;
NIL is ``()``) or a dotted list (:class:`Dotted`)."""

Atom: TypeAlias = tuple[Term, ...]
"""A list headed by a symbol: a fact, a goal, a task, a plan step."""

_PACK = struct.Struct("<f")


def _round_single(x: float) -> float:
    try:
        return float(_PACK.unpack(_PACK.pack(x))[0])
    except OverflowError:
        return float("inf") if x > 0 else float("-inf")


class SingleFloat(float):
    """A Lisp single-float: a double rounded to 32 bits, printed as SBCL does."""

    __slots__ = ()

    def __new__(cls, value: Any = 0.0) -> SingleFloat:
        return super().__new__(cls, _round_single(float(value)))

    def __repr__(self) -> str:
        return format_single(float(self))

    __str__ = __repr__


def format_single(x: float) -> str:
    """Shortest decimal that reads back as the same single-float, SBCL style.

    When two shortest decimals are equally close (the float lies exactly half
    way), SBCL prints the one farther from zero; so do we.
    """
    if x != x or x in (float("inf"), float("-inf")):
        return repr(x)
    if x == 0.0:
        return "0.0" if str(x)[0] != "-" else "-0.0"
    exact = Decimal(x)
    digits = ""
    for prec in range(1, 12):
        with localcontext() as ctx:
            ctx.prec = prec
            ctx.rounding = ROUND_HALF_UP
            cand = +exact
        if _round_single(float(cand)) == x:
            digits = f"{cand:e}"
            break
    mant, exp_s = digits.split("e")
    exp = int(exp_s)
    neg = mant.startswith("-")
    mant = mant.lstrip("-").replace(".", "")
    mant = mant.rstrip("0") or "0"
    point = exp + 1
    if 1e-3 <= abs(x) < 1e7:
        if point <= 0:
            body = "0." + "0" * (-point) + mant
        elif point >= len(mant):
            body = mant + "0" * (point - len(mant)) + ".0"
        else:
            body = mant[:point] + "." + mant[point:]
    else:
        m = mant[0] + "." + (mant[1:] or "0")
        body = f"{m}e{point - 1}"
    return ("-" if neg else "") + body


def format_double(x: float) -> str:
    """A Lisp double-float as SBCL prints it: fixed from 1e-3 to 1e7, else a d exponent.

    The digits are the shortest that read back (Python's repr); when two
    are equally close, SBCL prints the one farther from zero, and so do we.
    """
    if x != x or x in (float("inf"), float("-inf")):
        return repr(x)
    if x == 0.0:
        return "-0.0d0" if str(x)[0] == "-" else "0.0d0"
    d = Decimal(repr(x))
    exact = Decimal(x)
    if d != exact and abs(d) < abs(exact):
        unit = Decimal(1).scaleb(int(d.as_tuple().exponent))
        other = d + unit if d > 0 else d - unit
        if abs(other - exact) == abs(exact - d) and float(other) == x:
            d = other
    _, digit_tuple, exp = d.as_tuple()
    digits = "".join(map(str, digit_tuple))
    stripped = digits.rstrip("0") or "0"
    point = len(digits) + int(exp)  # where the decimal point falls in DIGITS
    digits = stripped
    if 1e-3 <= abs(x) < 1e7:
        if point <= 0:
            body = "0." + "0" * (-point) + digits
        elif point >= len(digits):
            body = digits + "0" * (point - len(digits)) + ".0"
        else:
            body = digits[:point] + "." + digits[point:]
    else:
        body = digits[0] + "." + (digits[1:] or "0") + f"d{point - 1}"
        return ("-" if x < 0 else "") + body
    return ("-" if x < 0 else "") + body + "d0"


class LispString(str):
    """A Lisp string literal (as opposed to a symbol, which is a plain str)."""

    __slots__ = ()


class Dotted:
    """An improper list ``(a b . tail)``; only appears in patterns."""

    __slots__ = ("items", "tail")

    def __init__(self, items: tuple[Term, ...], tail: Term) -> None:
        self.items = items
        self.tail = tail

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Dotted) and self.items == other.items and self.tail == other.tail

    def __hash__(self) -> int:
        return hash(("Dotted", self.items, self.tail))

    def __repr__(self) -> str:
        return format_term(self)


def is_var(x: Term) -> bool:
    """A SHOP2 variable: a symbol whose name starts with '?'."""
    return type(x) is str and x[:1] == "?"


#: Long lists already found ground (or not), by identity: id -> (the list, ground?).  A
#: long list is passed along a recursion unchanged (SHOP2's blocks domain hands its goal
#: list down one goal at a time), so asking again would cost its length each time.
_KNOWN: dict[int, tuple[tuple[Any, ...], bool]] = {}
_KNOWN_MIN = 16
_KNOWN_MAX = 4096


def _long_ground(t: tuple[Any, ...]) -> bool:
    """:func:`is_ground` of a long list, remembered (the entry keeps the list alive, so its id is its own)."""
    hit = _KNOWN.get(id(t))
    if hit is not None and hit[0] is t:
        return hit[1]
    ground = _scan_ground(t)
    if len(_KNOWN) >= _KNOWN_MAX:
        _KNOWN.clear()
    _KNOWN[id(t)] = (t, ground)
    return ground


def note_ground(t: tuple[Any, ...]) -> None:
    """Remember that the list T, a part of a ground term, is ground (a long one only)."""
    if len(t) >= _KNOWN_MIN:
        if len(_KNOWN) >= _KNOWN_MAX:
            _KNOWN.clear()
        _KNOWN[id(t)] = (t, True)


def _scan_ground(t: tuple[Any, ...]) -> bool:
    for e in t:
        te = type(e)
        if te is str:
            if e[:1] == "?":
                return False
        elif te is tuple:
            if not (_long_ground(e) if len(e) >= _KNOWN_MIN else _scan_ground(e)):
                return False
        elif te is Dotted and not is_ground(e):
            return False
    return True


def is_ground(x: Term) -> bool:
    """Whether X holds no variable.

    Symbols and numbers inside a list are tested in the loop, not by a call
    each: the planner asks this of every task, step and added fact.
    """
    t: Any = x
    tt = type(t)
    if tt is str:
        return bool(t[:1] != "?")
    if tt is tuple:
        return _long_ground(t) if len(t) >= _KNOWN_MIN else _scan_ground(t)
    if tt is Dotted:
        return is_ground(t.items) and is_ground(t.tail)
    return True


def term_variables(x: Term, out: list[str] | None = None) -> list[str]:
    """Variables of a term in first-occurrence order."""
    if out is None:
        out = []
    t: Any = x
    tt = type(t)
    if tt is str:
        if t[:1] == "?" and t not in out:
            out.append(t)
    elif tt is tuple:
        for e in t:
            term_variables(e, out)
    elif tt is Dotted:
        term_variables(t.items, out)
        term_variables(t.tail, out)
    return out


def goal_variables(expr: Term, out: list[str] | None = None) -> list[str]:
    """The variables a logical expression's satisfiers bind, in first-occurrence order.

    :func:`term_variables`, except that a FORALL is not looked into: its
    variables are its own, bound afresh for each of its satisfiers (the
    reader names them apart), so they are not the expression's.
    """
    if out is None:
        out = []
    t: Any = expr
    tt = type(t)
    if tt is str:
        if t[:1] == "?" and t not in out:
            out.append(t)
    elif tt is tuple:
        if t and t[0] == "FORALL":
            return out
        for e in t:
            goal_variables(e, out)
    elif tt is Dotted:
        goal_variables(t.items, out)
        goal_variables(t.tail, out)
    return out


def _escape(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


FRESH_MARK = "#"
"""Marks a variable's copy for one use of an operator, method or axiom.

Standardizing apart gives each use its own copy of the variables, named
``?NAME#123``.  :func:`format_term` prints such a copy as SHOP2 prints the
uninterned symbols it makes for the same purpose: ``#:?NAME123``.
"""


def _format_fresh(x: str) -> str:
    base, _, n = x.rpartition(FRESH_MARK)
    if n.isdigit():
        return f"#:{base}{n}"
    return x


def format_term(term: object) -> str:
    """Print a term the way the Lisp printer does (upper case, ``NIL`` for ())."""
    x: Any = term
    t = type(x)
    if t is str:
        if x[:1] == "?" and FRESH_MARK in x:
            return _format_fresh(x)
        return str(x)
    if t is tuple:
        if not x:
            return "NIL"
        if len(x) == 2 and x[0] == "QUOTE":
            return "'" + format_term(x[1])
        if len(x) == 2 and x[0] == "FUNCTION":
            return "#'" + format_term(x[1])
        return "(" + " ".join(format_term(e) for e in x) + ")"
    if t is Dotted:
        return "(" + " ".join(format_term(e) for e in x.items) + " . " + format_term(x.tail) + ")"
    if t is LispString:
        return _escape(x)
    if t is bool:
        return "T" if x else "NIL"
    if t is int:
        return str(x)
    if t is SingleFloat:
        return repr(x)
    if t is float:
        return format_double(x)
    if t is Fraction:
        return f"{x.numerator}/{x.denominator}"
    return str(x)


Number: TypeAlias = int | float | Fraction
