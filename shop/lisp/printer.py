"""The Lisp printer for interpreter values: ``princ`` and ``prin1`` as SBCL prints.

Numbers go through :func:`shop.terms.format_term` (SBCL's shortest
single-float digits, ``d0`` doubles, ratios).  ``(quote x)`` prints ``'X``
and ``(function f)`` ``#'F``, as SBCL's pretty printer prints them; long
lines are not broken (SBCL breaks them at ``*print-right-margin*``).
Objects without a readable form print as ``#<...>`` with an identity in
braces, like SBCL's, which no test compares.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from ..terms import LispString, SingleFloat, format_term
from .fuel import poll
from .values import Character, Cons, Gensym, HashTable, LispArray, Struct

__all__ = ["princ_to_string", "prin1_to_string", "write_value", "CHAR_NAMES", "char_name"]

CHAR_NAMES = {
    " ": "Space",
    "\n": "Newline",
    "\t": "Tab",
    "\r": "Return",
    "\f": "Page",
    "\b": "Backspace",
    "\x7f": "Rubout",
    "\x00": "Nul",
    "\x1b": "Esc",
    "\x07": "Bel",
}

# A symbol name prints without bars when it has only these characters and
# cannot be read as a number.
_PLAIN_SYMBOL = re.compile(r"[A-Z0-9!$%&*+\-./<=>?@\[\]^_{}~]+\Z")
_NUMBERISH = re.compile(r"[+-]?(\d+\.?|\d*\.\d+([eEsSfFdDlL][+-]?\d+)?|\d+/\d+|\d+[eEsSfFdDlL][+-]?\d+)\Z")


_READER_PREFIXES = {"QUASIQUOTE": "`", "UNQUOTE": ",", "UNQUOTE-SPLICING": ",@"}


def char_name(c: str) -> str:
    """The name SBCL prints after ``#\\`` for the character C."""
    if c in CHAR_NAMES:
        return CHAR_NAMES[c]
    if ord(c) < 32:
        return "^" + chr(ord(c) + 64)
    return c


def _symbol(name: str, escape: bool) -> str:
    if not escape:
        return name
    if name.startswith(":"):
        return ":" + _symbol(name[1:], True)
    if name and _PLAIN_SYMBOL.match(name) and not _NUMBERISH.match(name) and name != ".":
        return name
    return "|" + name.replace("\\", "\\\\").replace("|", "\\|") + "|"


def _string(s: str, escape: bool) -> str:
    if not escape:
        return s
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _function_name(f: Any) -> str:
    name = getattr(f, "lisp_name", None)
    if name is None:
        return f"(LAMBDA ()) {{{id(f):X}}}"
    if isinstance(name, str):
        return name
    return str(name)


def write_value(x: Any, escape: bool, out: list[str], tick: Callable[[], None] | None = None) -> None:
    """Append the printed representation of X to OUT."""
    t = type(x)
    if t is str:
        out.append(_symbol(x, escape))
    elif t is tuple:
        if x == ():
            out.append("NIL")
        else:  # a term tuple that reached the printer: print it as a list
            out.append(format_term(x))
    elif t is Cons:
        _write_list(x, escape, out, tick)
    elif t is LispString:
        out.append(_string(x, escape))
    elif t is int or t is SingleFloat or t is float or t is Fraction:
        out.append(format_term(x))
    elif t is Character:
        out.append("#\\" + char_name(x.char) if escape else x.char)
    elif t is LispArray:
        _write_array(x, escape, out, tick)
    elif t is HashTable:
        out.append(f"#<HASH-TABLE :TEST {x.test} :COUNT {len(x)} {{{id(x):X}}}>")
    elif t is Struct:
        out.append(f"#S({_symbol(x.type_name, escape)}")
        for name, value in zip(x.names, x.values):
            out.append(f" :{_symbol(name, escape)} ")
            write_value(value, escape, out, tick)
        out.append(")")
    elif t is Gensym:
        out.append(("#:" if escape else "") + _symbol(x.name, escape))
    elif callable(x):
        out.append(f"#<FUNCTION {_function_name(x)}>")
    else:
        out.append(format_term(x))


def _write_list(x: Cons, escape: bool, out: list[str], tick: Callable[[], None] | None) -> None:
    head = x.car
    rest = x.cdr
    if type(head) is str and type(rest) is Cons and rest.cdr == () and type(rest.cdr) is tuple:
        if head == "QUOTE":
            out.append("'")
            write_value(rest.car, escape, out, tick)
            return
        if head == "FUNCTION":
            out.append("#'")
            write_value(rest.car, escape, out, tick)
            return
        prefix = _READER_PREFIXES.get(head)
        if prefix is not None:
            out.append(prefix)
            write_value(rest.car, escape, out, tick)
            return
    out.append("(")
    p: Any = x
    n = 0
    while True:
        write_value(p.car, escape, out, tick)
        p = p.cdr
        n += 1
        if n & 1023 == 0:
            (tick or poll)()
        if type(p) is Cons:
            out.append(" ")
            continue
        if p != () or type(p) is not tuple:
            out.append(" . ")
            write_value(p, escape, out, tick)
        break
    out.append(")")


def _write_array(a: LispArray, escape: bool, out: list[str], tick: Callable[[], None] | None) -> None:
    data = a.active()
    if a.element_type == "CHARACTER" and len(a.dims) == 1:
        out.append(_string("".join(c.char if type(c) is Character else "?" for c in data), escape))
        return
    rank = len(a.dims)
    if rank == 1:
        out.append("#(")
        for i, e in enumerate(data):
            if i:
                out.append(" ")
            write_value(e, escape, out, tick)
        out.append(")")
        return
    out.append(f"#{rank}A")
    if rank == 0:
        out.append(" ")
        write_value(data[0], escape, out, tick)
        return

    def rows(offset: int, dim: int) -> None:
        size = 1
        for d in a.dims[dim + 1:]:
            size *= d
        out.append("(")
        for i in range(a.dims[dim]):
            if i:
                out.append(" ")
            if dim == rank - 1:
                write_value(data[offset + i], escape, out, tick)
            else:
                rows(offset + i * size, dim + 1)
        out.append(")")

    rows(0, 0)


def princ_to_string(x: Any, tick: Callable[[], None] | None = None) -> str:
    """X as ``princ`` (and ``~a``) prints it: no quotes, no escapes."""
    if type(x) is str:
        return x
    out: list[str] = []
    write_value(x, False, out, tick)
    return "".join(out)


def prin1_to_string(x: Any, tick: Callable[[], None] | None = None) -> str:
    """X as ``prin1`` (and ``~s``) prints it: readably where it can be read."""
    out: list[str] = []
    write_value(x, True, out, tick)
    return "".join(out)
