"""The reader for Lisp programs (helper files, ``defun`` bodies).

It reads the same data as :mod:`shop.reader` (tuples, upper-case symbols,
:class:`~shop.terms.LispString`, numbers, ``(QUASIQUOTE x)``/``(UNQUOTE x)``
for backquote) into the same :class:`~shop.reader.SourceText`, with the
position of every list, but keeps what a program needs and data does not:

* characters (``#\\a``, ``#\\Space``) as :class:`~.values.Character`;
* vector literals ``#(...)``, ``#x``/``#b``/``#o``/``#NNr`` integers, ``#:``;
* the package of a symbol whose package is a system's (``sb-ext:``,
  ``sb-impl::``, ``uiop:``, ``asdf:``...): such a symbol is refused here,
  with its position, as is read-time evaluation ``#.``.  Other package
  prefixes (``cl:``, ``cl-user::``, ``shop2:``, a file's own package) are
  dropped, as the data reader drops them.

Nothing is evaluated while reading.  ``#+``/``#-`` keep the forms meant for
SBCL, as the data reader does.
"""

from __future__ import annotations

import re
from fractions import Fraction
from typing import Any

from ..errors import ShopSyntaxError
from ..reader import SourceText, parse_sexpr
from ..terms import Dotted, LispString
from ..tokens import PROGRAM_TOKEN, feature_true, skip_block_comment
from .errors import LispReadError, LispSandboxError
from .printer import CHAR_NAMES
from .values import Character, VectorLiteral

__all__ = ["read_program", "SYSTEM_PACKAGES", "is_system_package"]

_NUMBER = re.compile(
    r"[+-]?(?:\d+\.?|\d+/\d+|(?:\d*\.\d+|\d+\.\d*|\d+)(?:[eEsSfFdDlL][+-]?\d+)?)\Z")

SYSTEM_PACKAGES = frozenset({
    "SB", "UIOP", "ASDF", "EXT", "SYS", "SYSTEM", "SI", "CCL", "EXCL", "LW", "HCL", "MP",
    "OSI", "QUICKLISP", "QL", "QUICKLISP-CLIENT", "CFFI", "SWANK", "SLYNK", "OS",
})

def is_system_package(name: str) -> bool:
    """A package whose symbols reach the host system (SBCL internals, UIOP, ASDF...)."""
    head = name.split("/", 1)[0]
    return head in SYSTEM_PACKAGES or head.startswith("SB-") or head.startswith("SB!")


class _Reader:
    def __init__(self, text: str, filename: str) -> None:
        self.text = text
        self.src = SourceText(filename, text)
        self.n = len(text)

    def where(self, offset: int) -> tuple[str, int, int]:
        line, col = self.src.position_of_offset(offset)
        return self.src.filename, line, col

    def fail(self, message: str, offset: int) -> LispReadError:
        return LispReadError(message, self.where(offset))

    # -- tokens -------------------------------------------------------------------
    def next_token(self, pos: int) -> tuple[str, re.Match[str], int]:
        """The next meaningful token at or after POS: (kind, match, start)."""
        text = self.text
        while True:
            if pos >= self.n:
                return "eof", None, pos  # type: ignore[return-value]
            m = PROGRAM_TOKEN.match(text, pos)
            if m is None:
                raise self.fail(f"unreadable character {text[pos]!r}", pos)
            kind = m.lastgroup or ""
            if kind in ("ws", "comment"):
                pos = m.end()
                continue
            if kind == "block":
                pos = self.skip_block(pos)
                continue
            return kind, m, pos

    def skip_block(self, start: int) -> int:
        end = skip_block_comment(self.text, start)
        if end < 0:
            raise self.fail("unterminated #| comment", start)
        return end

    # -- forms --------------------------------------------------------------------
    def read(self, pos: int, *, keyword: bool = False) -> tuple[Any, int]:
        """The form starting at or after POS, and the offset after it."""
        kind, m, start = self.next_token(pos)
        if kind == "eof":
            raise self.fail("expected a form, found end of input", start)
        end = m.end()
        if kind == "open":
            return self.read_list(end, start)
        if kind == "close":
            raise self.fail("unbalanced parentheses: ')' without a matching '('", start)
        if kind == "string":
            return LispString(re.sub(r"\\(.)", r"\1", m.group()[1:-1], flags=re.DOTALL)), end
        if kind == "badstring":
            raise self.fail("unterminated string", start)
        if kind in ("quote", "bquote", "unquote", "function"):
            head = {"quote": "QUOTE", "bquote": "QUASIQUOTE", "function": "FUNCTION"}.get(kind)
            if head is None:
                head = "UNQUOTE-SPLICING" if m.group() == ",@" else "UNQUOTE"
            value, after = self.read_after(end, start, m.group())
            form = (head, value)
            self.src.positions[id(form)] = self.where(start)[1:]
            return form, after
        if kind == "vector":
            items, after = self.read_list(end, start)
            if type(items) is not tuple:
                raise self.fail("a dotted list cannot be a vector literal", start)
            return VectorLiteral(items), after
        if kind == "char":
            return self.character(m, start), end
        if kind == "feature":
            return self.feature(m, end, start)
        if kind == "radix":
            return self.radix(m.group(), end, start)
        if kind == "uninterned":
            value, after = self.read(end)
            if type(value) is not str:
                raise self.fail("expected a symbol name after #:", start)
            return value, after
        if kind == "sharp":
            return self.sharp(m.group(), start)
        if kind == "bar":
            raise self.fail("unterminated |symbol|", start)
        return self.atom(m.group(), start, keyword), end

    def read_after(self, pos: int, start: int, what: str) -> tuple[Any, int]:
        kind, _, _ = self.next_token(pos)
        if kind in ("eof", "close"):
            raise self.fail(f"expected a form after {what}, found {'end of input' if kind == 'eof' else ')'}",
                            start)
        return self.read(pos)

    def read_list(self, pos: int, start: int) -> tuple[Any, int]:
        items: list[Any] = []
        tail: Any = None
        while True:
            kind, m, at = self.next_token(pos)
            if kind == "eof":
                raise self.fail("unbalanced parentheses: '(' opened here is never closed (end of input reached)",
                                start)
            if kind == "close":
                pos = m.end()
                break
            if kind == "atom" and m.group() == ".":
                if not items or tail is not None:
                    raise self.fail("misplaced '.'", at)
                tail, pos = self.read_after(m.end(), at, "'.'")
                kind, m, at = self.next_token(pos)
                if kind != "close":
                    raise self.fail("expected ')' after the tail of a dotted list", at)
                pos = m.end()
                break
            value, pos = self.read_element(pos)
            if value is not _SKIP:
                items.append(value)
        if tail is None:
            value = tuple(items)
        elif type(tail) is tuple:
            value = tuple(items) + tail
        else:
            value = Dotted(tuple(items), tail)
        if value != ():
            self.src.positions[id(value)] = self.where(start)[1:]
        return value, pos

    def read_element(self, pos: int) -> tuple[Any, int]:
        return self.read(pos)

    def character(self, m: re.Match[str], start: int) -> Character:
        first, rest = m.group("c1"), m.group("c2")
        if not rest:
            return Character(first)
        name = (first + rest).lower()
        for ch, cname in CHAR_NAMES.items():
            if cname.lower() == name:
                return Character(ch)
        aliases = {"linefeed": "\n", "null": "\x00", "escape": "\x1b", "del": "\x7f", "delete": "\x7f"}
        if name in aliases:
            return Character(aliases[name])
        raise self.fail(f"expected a character name after #\\, found {first + rest}", start)

    def feature(self, m: re.Match[str], pos: int, start: int) -> tuple[Any, int]:
        expr, pos = self.read_after(pos, start, m.group())
        keep = feature_true(expr) == (m.group() == "#+")
        value, pos = self.read_after(pos, start, m.group() + " expression")
        if keep:
            return value, pos
        return _SKIP, pos

    def radix(self, prefix: str, pos: int, start: int) -> tuple[Any, int]:
        kind, m, _ = self.next_token(pos)
        letter = prefix[-1].lower()
        base = {"x": 16, "b": 2, "o": 8}.get(letter) or int(prefix[1:-1])
        if kind != "atom" or not 2 <= base <= 36:
            raise self.fail(f"expected digits after {prefix}", start)
        digits = m.group()
        try:
            if "/" in digits:
                num, den = digits.split("/")
                value: Any = parse_sexpr(f"{int(num, base)}/{int(den, base)}")
            else:
                value = int(digits, base)
        except (ValueError, ShopSyntaxError):
            raise self.fail(f"expected base-{base} digits after {prefix}, found {digits}", start) from None
        return value, m.end()

    def sharp(self, token: str, start: int) -> tuple[Any, int]:
        if token == "#.":
            raise LispSandboxError("read-time evaluation (#.) is refused: the sandbox never evaluates while reading",
                                   self.where(start), "#.")
        if token in ("#p", "#P"):
            raise LispSandboxError("pathnames (#p) are refused: the sandbox does no file I/O",
                                   self.where(start), token)
        raise self.fail(f"unsupported reader macro {token!r}", start)

    def atom(self, tok: str, start: int, keyword: bool) -> Any:
        if tok[0] in "0123456789+-." and "|" not in tok and "\\" not in tok and _NUMBER.match(tok):
            try:
                value = parse_sexpr(tok)
            except ShopSyntaxError as e:
                raise self.fail(e.reason, start) from None
            if type(value) is Fraction and value.denominator == 1:
                return int(value)  # 4/2 reads as the integer 2
            if type(value) is not str:
                return value
        chars: list[tuple[str, bool]] = []  # (char, escaped)
        i = 0
        while i < len(tok):
            c = tok[i]
            if c == "\\" and i + 1 < len(tok):
                chars.append((tok[i + 1], True))
                i += 2
            elif c == "|":
                j = tok.index("|", i + 1)
                chars.extend((ch, True) for ch in tok[i + 1:j])
                i = j + 1
            else:
                chars.append((c.upper(), False))
                i += 1
        colons = [k for k, (c, esc) in enumerate(chars) if c == ":" and not esc]
        name = "".join(c for c, _ in chars)
        if not colons:
            if keyword:
                return ":" + name
            return () if name == "NIL" and not any(e for _, e in chars) else name
        first = colons[0]
        package = "".join(c for c, _ in chars[:first])
        last = colons[-1] if len(colons) < 3 and colons[-1] - first <= 1 else None
        if last is None:
            raise self.fail(f"too many colons in the symbol {tok}", start)
        symbol = "".join(c for c, _ in chars[last + 1:])
        if not symbol:
            raise self.fail(f"expected a symbol name after the colon in {tok}", start)
        if package == "" or package == "KEYWORD":
            return ":" + symbol
        if is_system_package(package):
            raise LispSandboxError(
                f"the symbol {package}:{symbol} of the system package {package} is refused: "
                "the sandbox gives no access to the host Lisp, its programs or its files",
                self.where(start), tok)
        return () if symbol == "NIL" else symbol


class _Skip:
    """A form that a #+/#- feature test dropped."""


_SKIP = _Skip()


def read_program(text: str, filename: str = "<string>") -> SourceText:
    """Read every top-level form of TEXT, a Lisp program, with positions.

    Raises :class:`~.errors.LispReadError` for text that is not Lisp and
    :class:`~.errors.LispSandboxError` for ``#.``, ``#p`` and symbols of
    system packages, each with file, line and column.
    """
    r = _Reader(text, filename)
    forms: list[Any] = []
    positions: list[tuple[int, int]] = []
    pos = 0
    try:
        while True:
            kind, m, start = r.next_token(pos)
            if kind == "eof":
                break
            if kind == "close":
                raise r.fail("unbalanced parentheses: ')' without a matching '('", start)
            value, pos = r.read(start)
            if value is _SKIP:
                continue
            forms.append(value)
            positions.append(r.where(start)[1:])
    except RecursionError:
        raise LispReadError("forms nested too deeply to read", (filename, None, None)) from None
    r.src.forms = forms
    r.src.form_positions = positions
    return r.src
