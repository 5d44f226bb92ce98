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
from itertools import islice
from typing import Any

from ..terms import LispString, SingleFloat, format_term
from .errors import LispSandboxError
from .fuel import SLOT_BYTES, WALK_MASK, charge, poll, print_circle
from .values import Character, Cons, Gensym, HashTable, LispArray, Struct

__all__ = ["princ_to_string", "prin1_to_string", "brief_string", "write_value", "CHAR_NAMES", "char_name"]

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


_FLAT = 64
"""A list of at most this many atoms is printed without looking for shared structure."""

_BRIEF = 2000
"""How many characters an error message gives a value (then ``...``)."""


class _Enough(Exception):
    """A brief print has written enough."""


class _Printer:
    """A print with labels: ``*print-circle*`` true and shared parts, or a brief print (an error message).

    The value is scanned for sharing first; shared objects print as
    ``#n=`` the first time and ``#n#`` after, as SBCL prints them.  The walk
    polls the fuel every :data:`WALK_MASK` nodes and charges what it writes;
    a brief print stops (:class:`_Enough`) after its number of characters.
    Prints without labels take :func:`_write_plain` instead, which is
    leaner; this class also lends it its layout of arrays.
    """

    __slots__ = ("escape", "out", "tick", "labels", "next_label", "pending", "nodes", "brief", "size")

    def __init__(self, escape: bool, out: list[str], tick: Callable[[], None] | None, brief: int) -> None:
        self.escape = escape
        self.out = out
        self.tick = tick or poll
        self.labels: dict[int, int] | None = None  # id -> label (0: not printed yet), with *print-circle*
        self.next_label = 1
        self.pending = 0  # characters written since the last charge
        self.nodes = 0
        self.brief = brief  # 0, or how many characters a brief print writes
        self.size = 0

    def start(self, x: Any) -> None:
        if _needs_scan(x):
            shared, cyclic = _scan(x, self.tick)
            if self.brief or print_circle():
                if shared:
                    self.labels = dict.fromkeys(shared, 0)
            elif cyclic:
                raise LispSandboxError("printing circular structure is refused unless *print-circle* is true "
                                       "(it would never end)")
        self.value(x)
        self.account()

    def put(self, text: str) -> None:
        self.out.append(text)
        self.pending += len(text)
        if self.pending > 65536:
            self.account()

    def account(self) -> None:
        """Charge what was written since the last time (and stop a brief print that has enough)."""
        n, self.pending = self.pending, 0
        self.size += n
        if self.brief:
            if self.size > self.brief:
                raise _Enough
            return
        charge(n + SLOT_BYTES * self.nodes, "printing")
        self.nodes = 0

    def step(self) -> None:
        global _walked
        self.nodes += 1
        _walked += 1
        if not _walked & WALK_MASK:
            self.account()
            self.tick()
        elif self.brief and self.pending > 256:
            self.account()

    def label(self, x: Any) -> bool:
        """Write X's label; True when X was printed before (its ``#n#`` is all there is to write)."""
        labels = self.labels
        if labels is None:
            return False
        n = labels.get(id(x))
        if n is None:
            return False
        if n:
            self.put(f"#{n}#")
            return True
        labels[id(x)] = self.next_label
        self.put(f"#{self.next_label}=")
        self.next_label += 1
        return False

    def value(self, x: Any) -> None:
        t = type(x)
        if t is Cons:
            self.step()
            if not self.label(x):
                self.list(x)
        elif t is LispArray:
            self.step()
            if not self.label(x):
                self.array(x)
        elif t is Struct:
            self.step()
            if not self.label(x):
                self.put(f"#S({_symbol(x.type_name, self.escape)}")
                for name, value in zip(x.names, x.values):
                    self.put(f" :{_symbol(name, self.escape)} ")
                    self.value(value)
                self.put(")")
        else:
            self.put(_atom(x, self.escape))

    def list(self, x: Cons) -> None:
        head = x.car
        rest = x.cdr
        if type(head) is str and type(rest) is Cons and rest.cdr == () and type(rest.cdr) is tuple and (
                self.labels is None or id(rest) not in self.labels):
            prefix = "'" if head == "QUOTE" else "#'" if head == "FUNCTION" else _READER_PREFIXES.get(head)
            if prefix is not None:
                self.put(prefix)
                self.value(rest.car)
                return
        self.put("(")
        p: Any = x
        labels = self.labels
        while True:
            self.value(p.car)
            p = p.cdr
            if type(p) is Cons:
                if labels is not None and id(p) in labels:  # a shared tail prints as a dotted label
                    self.put(" . ")
                    self.value(p)
                    break
                self.step()
                self.put(" ")
                continue
            if p != () or type(p) is not tuple:
                self.put(" . ")
                self.value(p)
            break
        self.put(")")

    def array(self, a: LispArray, write: Callable[[Any], None] | None = None) -> None:
        value = write or self.value
        data = a.active()
        escape = self.escape
        if a.element_type == "CHARACTER" and len(a.dims) == 1:
            self.put(_string("".join(c.char if type(c) is Character else "?" for c in data), escape))
            return
        rank = len(a.dims)
        if rank == 1:
            self.put("#(")
            for i, e in enumerate(data):
                if i:
                    self.put(" ")
                value(e)
            self.put(")")
            return
        self.put(f"#{rank}A")
        if rank == 0:
            self.put(" ")
            value(data[0])
            return

        def rows(offset: int, dim: int) -> None:
            size = 1
            for d in a.dims[dim + 1:]:
                size *= d
            self.put("(")
            for i in range(a.dims[dim]):
                if i:
                    self.put(" ")
                if dim == rank - 1:
                    value(data[offset + i])
                else:
                    rows(offset + i * size, dim + 1)
            self.put(")")

        rows(0, 0)


_walked = 0  # nodes printed or scanned, in every thread (polls every WALK_MASK + 1)

_PRINT_MASK = 0x3FF
"""The plain printer accounts every 1024 nodes: its first accounting scans for a cycle, and a
vector that holds itself nests three Python frames a level, so 1024 levels stay under the stack."""


def _is_container(x: Any) -> bool:
    t = type(x)
    return t is Cons or t is Struct or (t is LispArray and not (x.element_type == "CHARACTER" and len(x.dims) == 1))


def _needs_scan(x: Any) -> bool:
    """False for an atom and for a short flat list of atoms (which cannot share or circle)."""
    if type(x) is not Cons:
        return _is_container(x)
    n = 0
    while type(x) is Cons:
        n += 1
        if n > _FLAT or _is_container(x.car):
            return True
        x = x.cdr
    return _is_container(x)


def _children(x: Any) -> list[Any]:
    t = type(x)
    if t is Cons:
        return [x.car, x.cdr]
    if t is Struct:
        return list(x.values)
    return list(x.active())


def _scan(x: Any, tick: Callable[[], None]) -> tuple[set[int], bool]:
    """The ids of the containers reachable from X more than once, and whether any is its own descendant.

    Each object is visited once (a DAG costs its size, not its paths): a
    loop on the cdr, a recursion on the car; a cons stays on the path
    until the whole chain it starts is done.
    """
    seen: set[int] = set()
    shared: set[int] = set()
    path: set[int] = set()
    cyclic = False

    def visit(o: Any) -> None:
        nonlocal cyclic
        global _walked
        chain: list[int] = []
        while True:
            t = type(o)
            if t is not Cons and not _is_container(o):
                break
            i = id(o)
            if i in seen:
                shared.add(i)
                if i in path:
                    cyclic = True
                break
            seen.add(i)
            path.add(i)
            chain.append(i)
            _walked += 1
            if not _walked & WALK_MASK:
                tick()
            if t is Cons:
                c = o.car
                if type(c) is Cons or _is_container(c):
                    visit(c)
                o = o.cdr
                continue
            for c in _children(o):
                if type(c) is Cons or _is_container(c):
                    visit(c)
            break
        path.difference_update(chain)

    visit(x)
    return shared, cyclic


def _atom(x: Any, escape: bool) -> str:
    t = type(x)
    if t is str:
        return _symbol(x, escape)
    if t is tuple:
        return "NIL" if x == () else format_term(x)  # a term tuple that reached the printer: print it as a list
    if t is LispString:
        return _string(x, escape)
    if t is int or t is SingleFloat or t is float or t is Fraction:
        return format_term(x)
    if t is Character:
        return "#\\" + char_name(x.char) if escape else x.char
    if t is HashTable:
        return f"#<HASH-TABLE :TEST {x.test} :COUNT {len(x)} {{{id(x):X}}}>"
    if t is Gensym:
        return ("#:" if escape else "") + _symbol(x.name, escape)
    if callable(x):
        return f"#<FUNCTION {_function_name(x)}>"
    return format_term(x)


def write_value(x: Any, escape: bool, out: list[str], tick: Callable[[], None] | None = None) -> None:
    """Append the printed representation of X to OUT (polling, charging; see :class:`_Printer`).

    Structure without labels to print (the usual case) goes the lean way,
    :func:`_write_plain`; labels (``*print-circle*`` and shared parts) take
    the :class:`_Printer`.
    """
    if not _is_container(x):
        out.append(_atom(x, escape))
        if len(out[-1]) > 65536:
            charge(len(out[-1]), "printing")
        return
    poll_ = tick or poll
    if print_circle() and _needs_scan(x):
        shared, _ = _scan(x, poll_)
        if shared:
            _Printer(escape, out, tick, 0).start(x)
            return
    mark = [len(out), 0]  # what is charged so far; whether X was scanned for a cycle

    def account(done: bool = False) -> None:
        """Charge what was written since the last time, and look at the clock.

        The first time (after at most 4096 nodes), X is scanned: only a
        circular X prints for ever, and most prints end before this is asked.
        """
        if not done and not mark[1]:
            mark[1] = 1
            if _scan(x, poll_)[1]:
                raise LispSandboxError("printing circular structure is refused unless *print-circle* is true "
                                       "(it would never end)")
        start, mark[0] = mark[0], len(out)
        n = sum(map(len, islice(out, start, None))) + SLOT_BYTES * (mark[0] - start)
        charge(n, "printing")
        if not done:
            poll_()

    _write_plain(x, escape, out, account)
    account(True)


def _write_plain(x: Any, escape: bool, out: list[str], account: Callable[[], None]) -> None:
    global _walked
    t = type(x)
    if t is Cons:
        head = x.car
        rest = x.cdr
        if type(head) is str and type(rest) is Cons and rest.cdr == () and type(rest.cdr) is tuple:
            prefix = "'" if head == "QUOTE" else "#'" if head == "FUNCTION" else _READER_PREFIXES.get(head)
            if prefix is not None:
                out.append(prefix)
                _write_plain(rest.car, escape, out, account)
                return
        out.append("(")
        p: Any = x
        while True:
            _walked += 1  # before the car: a car-circular list descends without coming back
            if not _walked & _PRINT_MASK:
                account()
            e = p.car
            te = type(e)
            if te is str:
                out.append(_symbol(e, escape) if escape else e)
            elif te is int:
                out.append(str(e))
            elif te is Cons or te is LispArray or te is Struct:
                _write_plain(e, escape, out, account)
            else:
                out.append(_atom(e, escape))
            p = p.cdr
            if type(p) is Cons:
                out.append(" ")
                continue
            if p != () or type(p) is not tuple:
                out.append(" . ")
                _write_plain(p, escape, out, account)
            break
        out.append(")")
    elif t is LispArray or t is Struct:
        _walked += 1
        if not _walked & _PRINT_MASK:
            account()
        if t is LispArray:  # the Printer's layout of arrays, with the plain writer inside
            _Printer(escape, out, None, 0).array(x, lambda v: _write_plain(v, escape, out, account))
        else:
            out.append(f"#S({_symbol(x.type_name, escape)}")
            for name, value in zip(x.names, x.values):
                out.append(f" :{_symbol(name, escape)} ")
                _write_plain(value, escape, out, account)
            out.append(")")
    else:
        out.append(_atom(x, escape))


def princ_to_string(x: Any, tick: Callable[[], None] | None = None) -> str:
    """X as ``princ`` (and ``~a``) prints it: no quotes, no escapes."""
    t = type(x)
    if t is str or t is int or t is LispString:
        return str(x)
    out: list[str] = []
    write_value(x, False, out, tick)
    return "".join(out)


def prin1_to_string(x: Any, tick: Callable[[], None] | None = None) -> str:
    """X as ``prin1`` (and ``~s``) prints it: readably where it can be read."""
    out: list[str] = []
    write_value(x, True, out, tick)
    return "".join(out)


def brief_string(x: Any, limit: int = _BRIEF) -> str:
    """X as an error message shows it: ``prin1`` cut after LIMIT characters (``repr`` allows a mebibyte).

    Shared and circular structure is labelled (never refused), so a message
    about a hostile value is short and always ends, in a run or outside one.
    """
    if not _is_container(x):
        text = _atom(x, True)
    else:
        out: list[str] = []
        try:
            _Printer(True, out, None, limit).start(x)
        except _Enough:
            out.append(" ...")
        text = "".join(out)
    return text if len(text) <= limit + 200 else text[:limit] + " ..."
