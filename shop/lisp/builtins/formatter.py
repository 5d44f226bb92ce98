"""``format``'s control strings: directives parsed once, then run on arguments.

Supported directives: ``~A ~S ~D ~B ~O ~X ~R ~F ~E ~$ ~C ~P ~% ~& ~| ~~ ~T ~*
~{ ~} ~^ ~[ ~; ~] ~( ~) ~?`` and ``~`` followed by a newline, with their
parameters (numbers, ``'c``, ``v``, ``#``) and ``:``/``@`` modifiers as the
standard describes them.  ``~F`` rounds as SBCL does: the float's shortest
digits when they are few enough, else its exact value rounded half up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from decimal import ROUND_HALF_UP, Decimal
from fractions import Fraction
from typing import Any

from ...terms import SingleFloat, format_double, format_single
from ..errors import LispRuntimeError
from ..fuel import charge, poll
from ..printer import brief_string, char_name, prin1_to_string, princ_to_string
from ..values import Character, walk

__all__ = ["format_to_string", "parse_control"]

Printer = Callable[[Any], str]


@dataclass
class Directive:
    char: str
    params: list[Any]
    colon: bool
    at: bool
    body: list[Any] = field(default_factory=list)  # ~{ ~[ ~( : sub-parts
    clauses: list[list[Any]] = field(default_factory=list)  # ~[ : clauses
    default: int | None = None  # ~[ : index of the ~:; clause
    close_colon: bool = False  # ~:} : iterate at least once


class _Escape(Exception):
    """``~^``: stop the enclosing iteration or the whole format."""


_CACHE: dict[str, list[Any]] = {}


def parse_control(control: str) -> list[Any]:
    """The parsed control string: literal text and :class:`Directive` objects."""
    parsed = _CACHE.get(control)
    if parsed is None:
        parsed, pos, closer = _parse(control, 0, None)
        if closer is not None:
            raise LispRuntimeError(f"format: unmatched ~{closer} in {control!r}")
        if len(_CACHE) > 2000:
            _CACHE.clear()
        _CACHE[control] = parsed
    return parsed


_CLOSERS = {"{": "}", "[": "]", "(": ")", "<": ">"}


def _parse(s: str, pos: int, until: str | None) -> tuple[list[Any], int, Directive | None]:
    out: list[Any] = []
    text: list[str] = []
    n = len(s)
    while pos < n:
        c = s[pos]
        if c != "~":
            text.append(c)
            pos += 1
            continue
        if text:
            out.append("".join(text))
            text = []
        pos += 1
        params: list[Any] = []
        while True:
            if pos < n and s[pos] == "'":
                params.append(s[pos + 1])
                pos += 2
            elif pos < n and s[pos] in "vV":
                params.append("v")
                pos += 1
            elif pos < n and s[pos] == "#":
                params.append("#")
                pos += 1
            else:
                start = pos
                if pos < n and s[pos] in "+-":
                    pos += 1
                while pos < n and s[pos].isdigit():
                    pos += 1
                params.append(int(s[start:pos]) if pos > start and s[start:pos] not in "+-" else None)
            if pos < n and s[pos] == ",":
                pos += 1
                continue
            break
        if params == [None]:
            params = []
        colon = at = False
        while pos < n and s[pos] in ":@":
            if s[pos] == ":":
                colon = True
            else:
                at = True
            pos += 1
        if pos >= n:
            raise LispRuntimeError(f"format: the control string {s!r} ends inside a directive")
        d = Directive(s[pos].upper() if s[pos] != "\n" else "\n", params, colon, at)
        pos += 1
        if d.char == "\n":
            if not colon:
                while pos < n and s[pos] in " \t":
                    pos += 1
            if at:
                out.append("\n")
            continue
        if d.char in _CLOSERS:
            closing = _CLOSERS[d.char]
            if d.char == "[":
                clauses: list[list[Any]] = []
                while True:
                    part, pos, end = _parse(s, pos, "]")
                    clauses.append(part)
                    if end is None:
                        raise LispRuntimeError(f"format: ~[ without ~] in {s!r}")
                    if end.char == ";":
                        if end.colon:
                            d.default = len(clauses)
                        continue
                    break
                d.clauses = clauses
            else:
                part, pos, end = _parse(s, pos, closing)
                if end is None or end.char != closing:
                    raise LispRuntimeError(f"format: ~{d.char} without ~{closing} in {s!r}")
                d.body = part
                d.close_colon = end.colon
            out.append(d)
            continue
        if d.char in ("}", "]", ")", ">", ";"):
            if until is None:
                raise LispRuntimeError(f"format: ~{d.char} without its opening directive in {s!r}")
            if text:
                out.append("".join(text))
            return out, pos, d
        out.append(d)
    if text:
        out.append("".join(text))
    if until is not None:
        return out, pos, None
    return out, pos, None


class _Args:
    def __init__(self, items: list[Any]) -> None:
        self.items = items
        self.i = 0

    def next(self) -> Any:
        if self.i >= len(self.items):
            raise LispRuntimeError("format: not enough arguments for the control string")
        v = self.items[self.i]
        self.i += 1
        return v

    def left(self) -> int:
        return len(self.items) - self.i


class _Out:
    """What one ``format`` writes: charged to the memory cap and polled as it grows."""

    def __init__(self, at_line_start: bool) -> None:
        self.parts: list[str] = []
        self.start = at_line_start
        self.pending = 0  # characters written since the last charge

    def write(self, s: str) -> None:
        self.parts.append(s)
        n = self.pending + len(s) + 8
        if n > 65536:  # (iterations poll on their own: ~{ ticks every round)
            charge(n, "format output")
            n = 0
        self.pending = n

    def column(self) -> int:
        text = "".join(self.parts)
        nl = text.rfind("\n")
        return len(text) - nl - 1 if nl >= 0 else len(text)

    def fresh(self) -> bool:
        for p in reversed(self.parts):
            if p:
                return p.endswith("\n")
        return self.start

    def value(self) -> str:
        return "".join(self.parts)


def format_to_string(control: str, args: list[Any], at_line_start: bool = True,
                     tick: Callable[[], None] | None = None) -> str:
    out = _Out(at_line_start)
    try:
        _run(parse_control(control), _Args(args), out, tick)
    except _Escape:
        pass
    return out.value()


_BIG_PARAM = 4096


def _param(d: Directive, i: int, args: _Args, default: Any) -> Any:
    """Parameter I of D.  A big number is a width or a count of what will be written, so it is
    charged to the memory cap first: ``~100000000A`` is refused before it pads."""
    if i >= len(d.params):
        return default
    p = d.params[i]
    if p == "v":
        p = args.next()
        if p == () and type(p) is tuple:
            return default
    elif p == "#":
        return args.left()
    if type(p) is int and p > _BIG_PARAM:
        charge(p, f"format ~{d.char} with a parameter of {p}")
    return default if p is None else p


def _pad_params(d: Directive, args: _Args) -> tuple[Any, Any, Any, Any]:
    """~A's and ~S's mincol, colinc, minpad and padchar (read before the argument, as ``v`` asks)."""
    return _param(d, 0, args, 0), _param(d, 1, args, 1), _param(d, 2, args, 0), _param(d, 3, args, " ")


def _pad(s: str, d: Directive, params: tuple[Any, Any, Any, Any], left: bool) -> str:
    mincol, colinc, minpad, padchar = params
    if isinstance(padchar, Character):
        padchar = padchar.char
    if type(mincol) is not int or type(colinc) is not int or type(minpad) is not int:
        raise LispRuntimeError(f"format ~{d.char}: expected integer parameters, found "
                               f"{brief_string(mincol)}, {brief_string(colinc)}, {brief_string(minpad)}")
    colinc = max(1, colinc)
    minpad = max(0, minpad)
    short = mincol - len(s) - minpad
    n = minpad + (-(-short // colinc) * colinc if short > 0 else 0)  # whole steps of colinc past mincol
    pad = str(padchar) * n
    return str(pad + s if left else s + pad)


def _run(parts: list[Any], args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    for part in parts:
        if isinstance(part, str):
            out.write(part)
            continue
        _DIRECTIVES[part.char](part, args, out, tick)


def _aesthetic(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    params = _pad_params(d, args) if d.params else None
    x = args.next()
    if d.colon and x == () and type(x) is tuple:
        s = "()"
    else:
        s = princ_to_string(x, tick) if d.char == "A" else prin1_to_string(x, tick)
    out.write(_pad(s, d, params, d.at) if params is not None else s)


def _integer(base: int) -> Callable[..., None]:
    def run(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
        mincol = _param(d, 0, args, 0)
        padchar = _param(d, 1, args, " ")
        comma = _param(d, 2, args, ",")
        interval = _param(d, 3, args, 3)
        x = args.next()
        if type(x) is not int:
            s = princ_to_string(x, tick)
        else:
            digits = _digits(abs(x), base)
            if d.colon:
                groups: list[str] = []
                while len(digits) > interval:
                    groups.insert(0, digits[-interval:])
                    digits = digits[:-interval]
                groups.insert(0, digits)
                digits = (comma.char if isinstance(comma, Character) else comma).join(groups)
            s = ("-" if x < 0 else "+" if d.at else "") + digits
        if isinstance(padchar, Character):
            padchar = padchar.char
        out.write(s.rjust(mincol, padchar))

    return run


_DIGITS = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ"


def _digits(n: int, base: int) -> str:
    """N (non-negative) in BASE: Python's own conversions where it has them, else by chunks (polled)."""
    if type(base) is not int or not 2 <= base <= 36:
        raise LispRuntimeError(f"format: expected a radix from 2 to 36, found {brief_string(base)}")
    if base == 10:
        return str(n)
    if base in (2, 8, 16):
        return format(n, {2: "b", 8: "o", 16: "X"}[base])
    per = 1
    while base ** (per + 1) < 1 << 60:
        per += 1
    chunk = base ** per
    pieces: list[str] = []
    while True:
        n, r = divmod(n, chunk)
        piece = ""
        for _ in range(per):
            r, d = divmod(r, base)
            piece = _DIGITS[d] + piece
        pieces.append(piece)
        if not len(pieces) & 255:
            poll()
        if n == 0:
            break
    return "".join(reversed(pieces)).lstrip("0") or "0"


_ONES = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven",
         "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen", "eighteen", "nineteen"]
_TENS = ["", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety"]
_SCALES = ["", " thousand", " million", " billion", " trillion", " quadrillion", " quintillion"]


def _cardinal(n: int) -> str:
    if n < 0:
        return "negative " + _cardinal(-n)
    if n < 20:
        return _ONES[n]
    if n < 100:
        return _TENS[n // 10] + ("-" + _ONES[n % 10] if n % 10 else "")
    if n < 1000:
        return _ONES[n // 100] + " hundred" + (" " + _cardinal(n % 100) if n % 100 else "")
    groups: list[str] = []
    i = 0
    while n:
        n, g = divmod(n, 1000)
        if g:
            if i >= len(_SCALES):
                raise LispRuntimeError("format ~R: the number is too large to spell")
            groups.insert(0, _cardinal(g) + _SCALES[i])
        i += 1
    return " ".join(groups)


def _ordinal(n: int) -> str:
    words = _cardinal(n)
    irregular = {"one": "first", "two": "second", "three": "third", "five": "fifth", "eight": "eighth",
                 "nine": "ninth", "twelve": "twelfth"}
    head, sep, last = words.rpartition(" ")
    pre, dash, tail = last.rpartition("-")
    if tail in irregular:
        tail = irregular[tail]
    elif tail.endswith("y"):
        tail = tail[:-1] + "ieth"
    else:
        tail += "th"
    return head + sep + pre + dash + tail


def _roman(n: int) -> str:
    if not 0 < n < 4000:
        raise LispRuntimeError(f"format ~@R: {n} has no Roman numeral")
    out = ""
    for value, sym in ((1000, "M"), (900, "CM"), (500, "D"), (400, "CD"), (100, "C"), (90, "XC"),
                       (50, "L"), (40, "XL"), (10, "X"), (9, "IX"), (5, "V"), (4, "IV"), (1, "I")):
        while n >= value:
            out += sym
            n -= value
    return out


def _radix(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    if d.params and d.params[0] is not None:
        base = _param(d, 0, args, 10)
        shifted = Directive("D", d.params[1:], d.colon, d.at)
        _integer(base)(shifted, args, out, tick)
        return
    x = args.next()
    if type(x) is not int:
        raise LispRuntimeError(f"format ~R: expected an integer, found {brief_string(x)}")
    out.write(_roman(x) if d.at else _ordinal(x) if d.colon else _cardinal(x))


def _as_float(x: Any) -> float | None:
    if type(x) in (SingleFloat, float):
        return x  # type: ignore[no-any-return]
    if type(x) in (int, Fraction):
        from .numbers import to_single

        return to_single(x)
    return None


def _shortest(x: float) -> str:
    """The float's shortest digits in fixed notation, without a d0 marker."""
    r = format_single(x) if type(x) is SingleFloat else format_double(x)
    r = r.replace("d", "e")
    if "e" not in r:
        return r
    mant, exp = r.split("e")
    e = int(exp)
    neg = mant.startswith("-")
    mant = mant.lstrip("-")
    whole, _, frac = mant.partition(".")
    digits = (whole + frac).rstrip("0") or "0"
    point = len(whole) + e
    if point <= 0:
        s = "0." + "0" * -point + digits
    elif point >= len(digits):
        s = digits + "0" * (point - len(digits)) + ".0"
    else:
        s = digits[:point] + "." + digits[point:]
    return ("-" if neg else "") + s


def fixed(x: float, d: int | None, w: int | None = None) -> str:
    """X with D digits after the point (SBCL's ~F rounding); None: as needed."""
    short = _shortest(x)
    neg = short.startswith("-")
    body = short.lstrip("-")
    whole, _, frac = body.partition(".")
    if d is None and w is not None:
        d = max(w - len(whole) - 1 - (1 if neg else 0), 0)
    if d is None:
        return short
    if len(frac.rstrip("0")) <= d:
        frac = frac.rstrip("0").ljust(d, "0")
    else:
        q = Decimal(abs(x)).quantize(Decimal(1).scaleb(-d), rounding=ROUND_HALF_UP)
        whole, _, frac = f"{q:f}".partition(".")
    if whole == "0" and w is not None and d > 0 and len(whole) + 1 + d + (1 if neg else 0) > w:
        whole = ""
    return ("-" if neg else "") + whole + "." + frac


def _fixed(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    w = _param(d, 0, args, None)
    digits = _param(d, 1, args, None)
    padchar = _param(d, 4, args, " ")
    x = args.next()
    f = _as_float(x)
    if f is None:
        s = princ_to_string(x, tick)
    else:
        s = fixed(f, digits, w)
        if d.at and not s.startswith("-"):
            s = "+" + s
    if isinstance(padchar, Character):
        padchar = padchar.char
    out.write(s.rjust(w, padchar) if w else s)


def _exponent(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    digits = _param(d, 1, args, None)
    x = args.next()
    f = _as_float(x)
    if f is None:
        out.write(princ_to_string(x, tick))
        return
    if f == 0:
        out.write("0.0e+0")
        return
    exp = Decimal(abs(f)).adjusted()
    mant = f / (10.0 ** exp)
    if type(f) is SingleFloat:
        mant = SingleFloat(mant)
    s = fixed(mant, digits)
    if s.lstrip("-").startswith("10"):
        exp += 1
        s = fixed(type(f)(f / 10.0 ** exp), digits)
    out.write(("+" if d.at and f > 0 else "") + s + "e" + ("+" if exp >= 0 else "-") + str(abs(exp)))


def _money(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    digits = _param(d, 0, args, 2)
    mindig = _param(d, 1, args, 1)
    w = _param(d, 2, args, 0)
    x = args.next()
    f = _as_float(x)
    if f is None:
        out.write(princ_to_string(x, tick))
        return
    s = fixed(f, digits)
    neg = s.startswith("-")
    whole, _, frac = s.lstrip("-").partition(".")
    s = ("-" if neg else "+" if d.at else "") + whole.rjust(mindig, "0") + "." + frac
    out.write(s.rjust(w))


def _character(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    c = args.next()
    if type(c) is not Character:
        raise LispRuntimeError(f"format ~C: expected a character, found {brief_string(c)}")
    if d.at:
        out.write(prin1_to_string(c))
    elif d.colon:
        out.write(char_name(c.char))
    else:
        out.write(c.char)


def _plural(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    if d.colon:
        args.i -= 1
    x = args.next()
    one = type(x) is int and x == 1
    out.write(("y" if one else "ies") if d.at else ("" if one else "s"))


def _newline(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    out.write("\n" * _param(d, 0, args, 1))


def _fresh(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    n = _param(d, 0, args, 1)
    if n > 0:
        out.write("\n" * (n if not out.fresh() else n - 1))


def _literal(ch: str) -> Callable[..., None]:
    def run(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
        out.write(ch * _param(d, 0, args, 1))

    return run


def _tab(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    colnum = _param(d, 0, args, 1)
    colinc = _param(d, 1, args, 1)
    col = out.column()
    if d.at:
        out.write(" " * colnum)
        col += colnum
        if colinc > 1 and col % colinc:
            out.write(" " * (colinc - col % colinc))
        return
    if col < colnum:
        out.write(" " * (colnum - col))
    elif colinc > 0:
        out.write(" " * (colinc - (col - colnum) % colinc))


def _skip(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    n = _param(d, 0, args, 0 if d.at else 1)
    if d.at:
        args.i = n
    elif d.colon:
        args.i -= n
    else:
        args.i += n
    if not 0 <= args.i <= len(args.items):
        raise LispRuntimeError("format ~*: moved outside the arguments")


def _list_items(x: Any) -> list[Any]:
    return walk(x)[0]


def _iterate(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    limit = _param(d, 0, args, None)
    body = d.body
    if not body:
        control = args.next()
        body = parse_control(str(control))
    if d.at:
        source = args
    else:
        source = _Args(_list_items(args.next()))
    count = 0
    first = True
    while source.left() > 0 or (first and d.close_colon):
        if limit is not None and count >= limit:
            break
        first = False
        count += 1
        (tick or poll)()
        if d.colon:
            sub = _Args(_list_items(source.next()))
            try:
                _run(body, sub, out, tick)
            except _Escape as e:
                if e.args and e.args[0] == "outer":
                    break
                continue
        else:
            try:
                _run(body, source, out, tick)
            except _Escape:
                break


def _escape(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    if d.params:
        if _param(d, 0, args, 0) == 0:
            raise _Escape()
        return
    if args.left() == 0:
        raise _Escape("outer" if d.colon else None)


def _conditional(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    if d.at:
        x = args.next()
        if not (x == () and type(x) is tuple):
            args.i -= 1
            _run(d.clauses[0], args, out, tick)
        return
    if d.colon:
        x = args.next()
        _run(d.clauses[1 if not (x == () and type(x) is tuple) else 0], args, out, tick)
        return
    n = _param(d, 0, args, None)
    if n is None:
        n = args.next()
    if type(n) is not int:
        raise LispRuntimeError(f"format ~[: expected an integer, found {brief_string(n)}")
    if 0 <= n < len(d.clauses) and (d.default is None or n < d.default):
        _run(d.clauses[n], args, out, tick)
    elif d.default is not None:
        _run(d.clauses[d.default], args, out, tick)


def _case(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    sub = _Out(out.fresh())
    try:
        _run(d.body, args, sub, tick)
    finally:
        s = sub.value()
        if d.colon and d.at:
            s = s.upper()
        elif d.colon:
            s = "".join(w.capitalize() if w.isalnum() else w for w in _words(s))
        elif d.at:
            s = s.lower()
            for i, c in enumerate(s):
                if c.isalnum():
                    s = s[:i] + c.upper() + s[i + 1:]
                    break
        else:
            s = s.lower()
        out.write(s)


def _words(s: str) -> list[str]:
    out: list[str] = []
    for c in s:
        if out and out[-1][-1:].isalnum() == c.isalnum():
            out[-1] += c
        else:
            out.append(c)
    return out


def _recursive(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    control = str(args.next())
    if d.at:
        _run(parse_control(control), args, out, tick)
    else:
        try:
            _run(parse_control(control), _Args(_list_items(args.next())), out, tick)
        except _Escape:
            pass


def _ignored(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    pass


def _write(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    out.write(prin1_to_string(args.next(), tick))


def _unsupported(d: Directive, args: _Args, out: _Out, tick: Callable[[], None] | None) -> None:
    raise LispRuntimeError(f"format: the directive ~{d.char} is not supported")


_DIRECTIVES: dict[str, Callable[[Directive, _Args, _Out, Callable[[], None] | None], None]] = {
    "A": _aesthetic, "S": _aesthetic, "D": _integer(10), "B": _integer(2), "O": _integer(8),
    "X": _integer(16), "R": _radix, "F": _fixed, "E": _exponent, "G": _fixed, "$": _money,
    "C": _character, "P": _plural, "%": _newline, "&": _fresh, "|": _literal("\f"), "~": _literal("~"),
    "T": _tab, "*": _skip, "{": _iterate, "^": _escape, "[": _conditional, "(": _case, "?": _recursive,
    "W": _write, "_": _ignored, "I": _ignored, "<": _unsupported,
}
