"""Strings, characters and symbols.

Strings are immutable :class:`~shop.terms.LispString` values: the functions
that would modify one in place (``(setf char)``, ``nstring-upcase``) are not
provided.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ...terms import LispString
from ..errors import LispRuntimeError
from ..fuel import charge
from ..printer import brief_string, prin1_to_string, princ_to_string
from ..runtime import Runtime
from ..values import NIL, Character, Gensym, T
from .common import index_arg, keywords, type_error
from .registry import builtin

__all__ = ["char", "string_of"]


def string_of(x: Any, who: str) -> str:
    """The string a string designator (string, symbol, character) stands for."""
    t = type(x)
    if t is LispString or t is str:
        return str(x)
    if t is tuple and x == ():
        return "NIL"
    if t is Character:
        return str(x.char)
    if t is Gensym:
        return str(x.name)
    raise type_error(who, "a string designator", x)


def _char(x: Any, who: str) -> str:
    if type(x) is Character:
        return x.char
    raise type_error(who, "a character", x)


def char(s: Any, i: Any) -> Character:
    if type(s) is not LispString:
        raise type_error("char", "a string", s)
    index_arg(i, "char")
    if i >= len(s):
        raise LispRuntimeError(f"char: index {i} is out of bounds for a string of length {len(s)}")
    return Character(s[i])


builtin("CHAR", "SCHAR")(char)


@builtin("STRING")
def string(x: Any) -> LispString:
    return LispString(string_of(x, "string"))


def _slices(a: Any, b: Any, kw: tuple[Any, ...], who: str) -> tuple[str, str, int]:
    opts = keywords(kw, (":START1", ":END1", ":START2", ":END2"), who)
    s, t = string_of(a, who), string_of(b, who)

    def bound(key: str, default: int) -> int:
        v = opts.get(key, NIL)
        return default if v == () and type(v) is tuple else index_arg(v, who)

    s1, e1 = bound(":START1", 0), bound(":END1", len(s))
    s2, e2 = bound(":START2", 0), bound(":END2", len(t))
    return s[s1:e1], t[s2:e2], s1


def _string_compare(name: str, fold: bool, op: str) -> None:
    who = name.lower()

    def compare(a: Any, b: Any, *kw: Any) -> Any:
        x, y, offset = _slices(a, b, kw, who)
        if fold:
            x, y = x.lower(), y.lower()
        if op == "=":
            return T if x == y else NIL
        mismatch = next((i for i, (p, q) in enumerate(zip(x, y)) if p != q), min(len(x), len(y)))
        ok = {"<": x < y, ">": x > y, "<=": x <= y, ">=": x >= y, "/=": x != y}[op]
        return offset + mismatch if ok else NIL

    builtin(name)(compare)


for _name, _fold, _op in (("STRING=", False, "="), ("STRING/=", False, "/="), ("STRING<", False, "<"),
                          ("STRING>", False, ">"), ("STRING<=", False, "<="), ("STRING>=", False, ">="),
                          ("STRING-EQUAL", True, "="), ("STRING-NOT-EQUAL", True, "/="),
                          ("STRING-LESSP", True, "<"), ("STRING-GREATERP", True, ">"),
                          ("STRING-NOT-GREATERP", True, "<="), ("STRING-NOT-LESSP", True, ">=")):
    _string_compare(_name, _fold, _op)


def _case(name: str, fn: Callable[[str], str]) -> None:
    def convert(x: Any, *kw: Any) -> LispString:
        opts = keywords(kw, (":START", ":END"), name.lower())
        s = string_of(x, name.lower())
        start = opts.get(":START", 0)
        end = opts.get(":END", NIL)
        end = len(s) if end == () and type(end) is tuple else end
        charge(len(s), name.lower())
        return LispString(s[:start] + fn(s[start:end]) + s[end:])

    builtin(name)(convert)


def _capitalize(s: str) -> str:
    out = []
    start = True
    for c in s:
        if c.isalnum():
            out.append(c.upper() if start else c.lower())
            start = False
        else:
            out.append(c)
            start = True
    return "".join(out)


_case("STRING-UPCASE", str.upper)
_case("STRING-DOWNCASE", str.lower)
_case("STRING-CAPITALIZE", _capitalize)


def _trim(name: str, left: bool, right: bool) -> None:
    def trim(bag: Any, x: Any) -> LispString:
        from .common import items_of

        chars = "".join(c.char if type(c) is Character else str(c) for c in
                        (items_of(bag, name.lower()) if type(bag) is not LispString else [Character(c) for c in bag]))
        s = string_of(x, name.lower())
        if left:
            s = s.lstrip(chars)
        if right:
            s = s.rstrip(chars)
        return LispString(s)

    builtin(name)(trim)


_trim("STRING-TRIM", True, True)
_trim("STRING-LEFT-TRIM", True, False)
_trim("STRING-RIGHT-TRIM", False, True)


@builtin("MAKE-STRING", rt=True)
def make_string(rt: Runtime, n: Any, *kw: Any) -> LispString:
    opts = keywords(kw, (":INITIAL-ELEMENT", ":ELEMENT-TYPE"), "make-string")
    index_arg(n, "make-string")
    rt.fuel.charge(n * 4, f"make-string of {n} characters")
    c = opts.get(":INITIAL-ELEMENT", Character(" "))
    return LispString(_char(c, "make-string") * n)


def parse_integer_mv(s: Any, *kw: Any) -> tuple[Any, Any]:
    opts = keywords(kw, (":START", ":END", ":RADIX", ":JUNK-ALLOWED"), "parse-integer")
    text = string_of(s, "parse-integer")
    start = opts.get(":START", 0)
    end = opts.get(":END", NIL)
    end = len(text) if end == () and type(end) is tuple else end
    radix = opts.get(":RADIX", 10)
    junk = opts.get(":JUNK-ALLOWED", NIL) != ()
    body = text[start:end]
    stripped = body.strip()
    i = 0
    sign = 1
    if stripped[:1] in ("+", "-"):
        sign = -1 if stripped[0] == "-" else 1
        i = 1
    digits = ""
    while i < len(stripped) and stripped[i].isalnum() and int(stripped[i], 36) < radix:
        digits += stripped[i]
        i += 1
    if not digits or (i < len(stripped) and not junk):
        if junk:
            return NIL, start + len(body) - len(body.lstrip()) + i
        raise LispRuntimeError(f"parse-integer: junk in string {brief_string(s)}")
    return sign * int(digits, radix), end if not junk else start + len(body) - len(body.lstrip()) + i


@builtin("PARSE-INTEGER", mv=parse_integer_mv)
def parse_integer(s: Any, *kw: Any) -> Any:
    return parse_integer_mv(s, *kw)[0]


builtin("STRINGP")(lambda x: T if type(x) is LispString else NIL)
builtin("CHARACTERP")(lambda x: T if type(x) is Character else NIL)


def _char_compare(name: str, fold: bool, op: Callable[[str, str], bool]) -> None:
    def compare(first: Any, *rest: Any) -> Any:
        cs = [_char(c, name.lower()) for c in (first, *rest)]
        if fold:
            cs = [c.lower() for c in cs]
        if name in ("CHAR/=", "CHAR-NOT-EQUAL"):
            return T if len(set(cs)) == len(cs) else NIL
        return T if all(op(a, b) for a, b in zip(cs, cs[1:])) else NIL

    builtin(name)(compare)


for _name, _fold, _fn in (("CHAR=", False, str.__eq__), ("CHAR/=", False, str.__ne__),
                          ("CHAR<", False, str.__lt__), ("CHAR>", False, str.__gt__),
                          ("CHAR<=", False, str.__le__), ("CHAR>=", False, str.__ge__),
                          ("CHAR-EQUAL", True, str.__eq__), ("CHAR-NOT-EQUAL", True, str.__ne__),
                          ("CHAR-LESSP", True, str.__lt__), ("CHAR-GREATERP", True, str.__gt__)):
    _char_compare(_name, _fold, _fn)

builtin("CHAR-CODE", "CHAR-INT")(lambda c: ord(_char(c, "char-code")))
builtin("CODE-CHAR")(lambda n: Character(chr(index_arg(n, "code-char"))))
builtin("CHAR-UPCASE")(lambda c: Character(_char(c, "char-upcase").upper()))
builtin("CHAR-DOWNCASE")(lambda c: Character(_char(c, "char-downcase").lower()))
builtin("UPPER-CASE-P")(lambda c: T if _char(c, "upper-case-p").isupper() else NIL)
builtin("LOWER-CASE-P")(lambda c: T if _char(c, "lower-case-p").islower() else NIL)
builtin("ALPHA-CHAR-P")(lambda c: T if _char(c, "alpha-char-p").isalpha() else NIL)
builtin("ALPHANUMERICP")(lambda c: T if _char(c, "alphanumericp").isalnum() else NIL)
builtin("BOTH-CASE-P")(lambda c: T if _char(c, "both-case-p").upper() != _char(c, "both-case-p").lower() else NIL)


@builtin("DIGIT-CHAR-P")
def digit_char_p(c: Any, radix: Any = 10) -> Any:
    ch = _char(c, "digit-char-p")
    try:
        v = int(ch, 36)
    except ValueError:
        return NIL
    return v if v < radix else NIL


@builtin("DIGIT-CHAR")
def digit_char(n: Any, radix: Any = 10) -> Any:
    if type(n) is not int or not 0 <= n < radix:
        return NIL
    return Character("0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ"[n])


@builtin("SYMBOL-NAME")
def symbol_name(x: Any) -> LispString:
    if type(x) is str:
        return LispString(x[1:] if x.startswith(":") else x)
    if type(x) is tuple and x == ():
        return LispString("NIL")
    if type(x) is Gensym:
        return LispString(x.name)
    raise type_error("symbol-name", "a symbol", x)


builtin("PRIN1-TO-STRING", "WRITE-TO-STRING")(lambda x, *kw: LispString(prin1_to_string(x)))
builtin("PRINC-TO-STRING")(lambda x: LispString(princ_to_string(x)))
