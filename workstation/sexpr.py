"""A small reader for the s-expressions SHOP2 prints and our domain files hold.

The workstation reads Lisp text in two places: SHOP2's standard output (plans)
and the registry's domain files (only to learn each domain's name). Neither
needs a full Common Lisp reader; both need exact positions in error messages.
Symbols come back as ``str`` (case kept as written), numbers as ``int`` or
``float``, string literals as :class:`LispString`, lists as ``tuple``.
Nothing read is ever evaluated.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Union

from workstation.errors import WorkstationError

__all__ = ["LispString", "SExpr", "SExprSyntaxError", "read_all", "read_from", "to_text"]


class LispString(str):
    """A string literal, kept apart from symbols (which are plain ``str``)."""


SExpr = Union[str, int, float, LispString, tuple["SExpr", ...]]

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*([eEdD][+-]?\d+)?|\.\d+([eEdD][+-]?\d+)?)\Z")
_DELIMITERS = frozenset("()\"; \t\r\n\f'`,")


class SExprSyntaxError(WorkstationError):
    """Text that is not a well-formed s-expression; says where and why."""

    reason = "syntax"

    def __init__(self, message: str, line: int, column: int, source: str = "<text>") -> None:
        super().__init__(f"{source}:{line}:{column}: {message}")
        self.line = line
        self.column = column
        self.source = source


@dataclass
class _Cursor:
    text: str
    pos: int = 0
    source: str = "<text>"

    def where(self, pos: int | None = None) -> tuple[int, int]:
        at = self.pos if pos is None else pos
        line = self.text.count("\n", 0, at) + 1
        column = at - (self.text.rfind("\n", 0, at) + 1) + 1
        return line, column

    def fail(self, message: str, pos: int | None = None) -> SExprSyntaxError:
        line, column = self.where(pos)
        return SExprSyntaxError(message, line, column, self.source)


def _skip_blank(cur: _Cursor) -> None:
    text = cur.text
    while cur.pos < len(text):
        ch = text[cur.pos]
        if ch in " \t\r\n\f":
            cur.pos += 1
        elif ch == ";":
            end = text.find("\n", cur.pos)
            cur.pos = len(text) if end < 0 else end + 1
        elif text.startswith("#|", cur.pos):
            depth, i = 1, cur.pos + 2
            while depth and i < len(text):
                if text.startswith("|#", i):
                    depth, i = depth - 1, i + 2
                elif text.startswith("#|", i):
                    depth, i = depth + 1, i + 2
                else:
                    i += 1
            if depth:
                raise cur.fail("expected |# to close the #| comment, found end of text")
            cur.pos = i
        else:
            return


def _read_string(cur: _Cursor) -> LispString:
    start = cur.pos
    cur.pos += 1
    chars: list[str] = []
    while cur.pos < len(cur.text):
        ch = cur.text[cur.pos]
        if ch == "\\" and cur.pos + 1 < len(cur.text):
            chars.append(cur.text[cur.pos + 1])
            cur.pos += 2
        elif ch == '"':
            cur.pos += 1
            return LispString("".join(chars))
        else:
            chars.append(ch)
            cur.pos += 1
    raise cur.fail('expected " to close the string, found end of text', start)


def _read_atom(cur: _Cursor) -> str | int | float:
    start = cur.pos
    chars: list[str] = []
    text = cur.text
    while cur.pos < len(text) and text[cur.pos] not in _DELIMITERS:
        ch = text[cur.pos]
        if ch == "|":
            end = text.find("|", cur.pos + 1)
            if end < 0:
                raise cur.fail("expected | to close the symbol, found end of text", cur.pos)
            chars.append(text[cur.pos + 1 : end])
            cur.pos = end + 1
        else:
            chars.append(ch)
            cur.pos += 1
    token = "".join(chars)
    if not token:
        raise cur.fail(f"expected an atom, found {text[start]!r}", start)
    if _NUMBER.match(token):
        if re.fullmatch(r"[+-]?\d+\.?", token):
            return int(token.rstrip("."))
        return float(re.sub("[dD]", "e", token))
    return token


def _read(cur: _Cursor) -> SExpr:
    _skip_blank(cur)
    if cur.pos >= len(cur.text):
        raise cur.fail("expected an s-expression, found end of text")
    ch = cur.text[cur.pos]
    if ch == "(":
        open_at = cur.pos
        cur.pos += 1
        items: list[SExpr] = []
        while True:
            _skip_blank(cur)
            if cur.pos >= len(cur.text):
                raise cur.fail("expected ) to close this list, found end of text", open_at)
            if cur.text[cur.pos] == ")":
                cur.pos += 1
                return tuple(items)
            items.append(_read(cur))
    if ch == ")":
        raise cur.fail("expected an s-expression, found an unmatched )")
    if ch == '"':
        return _read_string(cur)
    if ch in "'`,":
        raise cur.fail(f"expected a plain s-expression, found the reader macro {ch!r}")
    if ch == "#":
        raise cur.fail("expected a plain s-expression, found a # dispatch form")
    return _read_atom(cur)


def read_from(text: str, pos: int = 0, source: str = "<text>") -> tuple[SExpr, int]:
    """Read one s-expression of ``text`` starting at ``pos``; return it and the end."""
    cur = _Cursor(text, pos, source)
    value = _read(cur)
    return value, cur.pos


def read_all(text: str, source: str = "<text>") -> list[SExpr]:
    """Read every top-level s-expression of ``text``."""
    cur = _Cursor(text, 0, source)
    values: list[SExpr] = []
    while True:
        _skip_blank(cur)
        if cur.pos >= len(text):
            return values
        values.append(_read(cur))


def to_text(value: SExpr) -> str:
    """Print ``value`` back as Lisp text (symbols and numbers as they are)."""
    if isinstance(value, tuple):
        return "(" + " ".join(to_text(v) for v in value) + ")"
    if isinstance(value, LispString):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return str(value)
