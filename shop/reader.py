"""Hand-written reader for the Lisp syntax of SHOP2 files.

Turns text into nested tuples (see :mod:`shop.terms`) and remembers where each
list started, so later stages can report file, line and column.  It reads only
data: nothing is evaluated.  One regular expression (:mod:`shop.tokens`, shared
with the program reader) tokenises the whole text;
the parser is an explicit stack, so deeply nested input does not recurse.
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

from .errors import ShopSyntaxError, ShopUsageError
from .terms import Dotted, LispString, SingleFloat
from .tokens import DATA_TOKEN, feature_true, skip_block_comment

__all__ = ["SourceText", "read_all", "read_form", "parse_sexpr", "Position"]

_INT = re.compile(r"[+-]?\d+\.?\Z")
_RATIO = re.compile(r"[+-]?\d+/\d+\Z")
_FLOAT = re.compile(r"[+-]?(?:\d+\.\d*|\.\d+|\d+)(?:([eEsSfFdDlL])([+-]?\d+))?\Z")

Position = tuple[int, int]


@dataclass
class SourceText:
    """Forms read from one text, with the start position of every list."""

    filename: str
    text: str
    forms: list[Any] = field(default_factory=list)
    positions: dict[int, Position] = field(default_factory=dict)
    form_positions: list[Position] = field(default_factory=list)
    _lines: list[int] = field(default_factory=list)

    def position_of_offset(self, offset: int) -> Position:
        if not self._lines:
            self._lines = [m.start() for m in re.finditer("\n", self.text)]
        line = bisect.bisect_left(self._lines, offset)
        start = self._lines[line - 1] + 1 if line > 0 else 0
        return line + 1, offset - start + 1

    def where(self, node: Any, default: Position | None = None) -> Position | None:
        return self.positions.get(id(node), default)

    def error(self, message: str, node: Any = None, default: Position | None = None,
              cls: type[ShopSyntaxError] = ShopSyntaxError) -> ShopSyntaxError:
        pos = self.where(node, default) if node is not None else default
        line, col = pos if pos else (None, None)
        return cls(message, self.filename, line, col)


def _atom(tok: str) -> Any:
    c = tok[0]
    if c.isdigit() or c in "+-." and len(tok) > 1:
        if _INT.match(tok):
            return int(tok.rstrip("."))
        if _RATIO.match(tok):
            ratio = Fraction(tok)
            # Lisp reads a ratio in lowest terms: 4/2 is the integer 2, not a ratio equal to it
            return int(ratio) if ratio.denominator == 1 else ratio
        m = _FLOAT.match(tok)
        if m and ("." in tok or m.group(1)):
            marker = (m.group(1) or "e").lower()
            text = tok
            if m.group(1):
                text = tok[: m.start(1)] + "e" + m.group(2)
            if marker in "dl":
                return float(text)
            return SingleFloat(float(text))
    if "|" in tok:
        out = []
        parts = tok.split("|")
        for i, part in enumerate(parts):
            out.append(part if i % 2 else part.upper())
        name = "".join(out)
    else:
        name = tok.upper()
    # drop a package prefix (shop2::foo, cl-user:bar) but keep keywords (:foo)
    if ":" in name[1:]:
        idx = name.rfind(":")
        if name[0] != ":":
            name = name[idx + 1 :]
    if name == "NIL":
        return ()
    return name


_PREFIX = {"quote": "QUOTE", "bquote": "QUASIQUOTE", "function": "FUNCTION"}


def read_all(text: str, filename: str = "<string>") -> SourceText:
    """Read every top-level form of TEXT."""
    src = _read_plain(text, filename)
    if src is not None:
        return src
    return _read(text, filename, 0, False, _atom)[0]


# Text without strings, quotes, reader macros (#...), |symbols| or escapes
# is only parentheses, atoms and line comments: the common case of a problem
# written by the planning server, which _read_plain reads without the
# general tokeniser's per-token dispatch.
_NOT_PLAIN = re.compile(r"""["'`,#|\\]""")
_PLAIN_TOKENS = re.compile(r"[()]|[^\s()]+")
_LINE_COMMENT = re.compile(r";[^\n]*")
_ATOM_CACHE: dict[str, Any] = {}  # token -> value (all immutable)
_NO_ATOM = object()


def _read_plain(text: str, filename: str) -> SourceText | None:
    """:func:`read_all` for plain text (see ``_NOT_PLAIN``), or None.

    None also for anything the general reader treats specially or reports
    (a dot, an atom outside a list, unbalanced parentheses, a bad ratio), so
    that the general reader handles it with its own results and messages.
    Lists get the same recorded positions as the general reader gives them.
    """
    source = text
    if ";" in text:
        # Blank the comments out, keeping every offset (a comment never holds
        # its newline).  A ';' inside a string, |symbol|, #| comment or after
        # an escape is blanked wrongly, but the '"', '|', '#' or '\\' that
        # opened it stays and sends the text to the general reader.
        text = _LINE_COMMENT.sub(lambda m: " " * len(m.group()), text)
    if _NOT_PLAIN.search(text) is not None:
        return None
    src = SourceText(filename, source)
    positions = src.positions
    lines = [m.start() for m in re.finditer("\n", text)]
    src._lines = lines
    find = text.find
    bisect_left = bisect.bisect_left
    cache = _ATOM_CACHE
    top: list[Any] = []
    top_pos: list[Position] = []
    stack: list[tuple[list[Any], int]] = []
    items: list[Any] = top
    opened = 0  # offset after the last '(' matched to a token
    for tok in _PLAIN_TOKENS.findall(text):
        if tok == "(":
            off = find("(", opened)
            opened = off + 1
            stack.append((items, off))
            items = []
        elif tok == ")":
            if not stack:
                return None
            value = tuple(items)
            items, off = stack.pop()
            line = bisect_left(lines, off)
            pos = (line + 1, off - (lines[line - 1] + 1 if line > 0 else 0) + 1)
            if value:
                positions[id(value)] = pos
            items.append(value)
            if not stack:
                top_pos.append(pos)
        else:
            if not stack or tok == ".":
                return None
            value = cache.get(tok, _NO_ATOM)
            if value is _NO_ATOM:
                try:
                    value = _atom(tok)
                except ZeroDivisionError:
                    return None
                if len(cache) > 50000:
                    cache.clear()
                cache[tok] = value
            items.append(value)
    if stack:
        return None
    src.forms = top
    src.form_positions = top_pos
    return src


_NO_TAIL: Any = object()  # a list's '.' was read, its tail not yet


def _read(text: str, filename: str, pos: int, one: bool,
          atom: Callable[[str], Any]) -> tuple[SourceText, int]:
    """The reader loop: the forms from offset POS on, and where it stopped.

    With ONE, the first complete top-level form ends the loop (by lowering its
    bound ``n``), so the text after that form is never tokenised: it may be
    anything, e.g. the rest of a planner's log.
    """
    src = SourceText(filename, text)
    positions = src.positions
    # The lists being read: their items so far, and the offsets they opened at.
    # A dotted list's tail (rare) is kept by depth: _NO_TAIL once its '.' is read.
    stack: list[list[Any]] = []
    starts: list[int] = []
    tails: dict[int, Any] = {}
    top: list[Any] = []
    top_pos: list[Position] = []
    pending: list[tuple[str, int]] = []  # reader macros waiting for their next form
    pending_depth: list[int] = []
    n = len(text)
    match = DATA_TOKEN.match

    def deliver(value: Any, offset: int) -> None:
        nonlocal n
        # apply pending reader macros that belong to the current depth
        while pending and pending_depth[-1] == len(stack):
            kind, off = pending.pop()
            pending_depth.pop()
            if kind == "unquote":
                value = ("UNQUOTE", value)
            elif kind == "unquote-splicing":
                value = ("UNQUOTE-SPLICING", value)
            else:
                value = (_PREFIX[kind], value)
            offset = off
        if stack:
            if tails and len(stack) in tails:
                if tails[len(stack)] is not _NO_TAIL:
                    raise src.error("more than one form after '.' in a dotted list",
                                    default=src.position_of_offset(offset))
                tails[len(stack)] = value
            else:
                stack[-1].append(value)
        else:
            top.append(value)
            top_pos.append(src.position_of_offset(offset))
            if one:
                n = 0  # the form is complete: stop before the next token

    # feature expressions: '#+' reads the feature, then the next form is kept or dropped
    feature_state: list[tuple[int, bool | None, int]] = []  # (depth, keep?, offset)

    def emit(value: Any, offset: int) -> None:
        # handle #+/#- : first form delivered is the feature expression
        if feature_state and feature_state[-1][0] == len(stack):
            depth, keep, off = feature_state[-1]
            if keep is None:
                feature_state[-1] = (depth, feature_true(value) ^ (text[off + 1] == "-"), off)
                return
            feature_state.pop()
            if not keep:
                return
            emit(value, offset)
            return
        deliver(value, offset)

    while pos < n:
        m = match(text, pos)
        if m is None:
            raise src.error(f"unreadable character {text[pos]!r}", default=src.position_of_offset(pos))
        kind = m.lastgroup
        start = pos
        pos = m.end()
        if kind == "ws" or kind == "comment":
            continue
        if kind == "block":
            pos = skip_block_comment(text, start)
            if pos < 0:
                raise src.error("unterminated #| comment", default=src.position_of_offset(start))
            continue
        if kind == "open":
            stack.append([])
            starts.append(start)
            continue
        if kind == "close":
            if not stack:
                raise src.error("unbalanced parentheses: ')' without a matching '('",
                                default=src.position_of_offset(start))
            tail = tails.pop(len(stack), None) if tails else None
            items = stack.pop()
            off = starts.pop()
            if tail is _NO_TAIL:
                raise src.error("nothing after '.' in a dotted list", default=src.position_of_offset(start))
            if tail is not None:
                if type(tail) is tuple:
                    value: Any = tuple(items) + tail
                else:
                    value = Dotted(tuple(items), tail)
            else:
                value = tuple(items)
            if value != ():
                positions[id(value)] = src.position_of_offset(off)
            emit(value, off)
            continue
        if kind == "string":
            body = m.group()[1:-1]
            emit(LispString(re.sub(r"\\(.)", r"\1", body)), start)
            continue
        if kind == "badstring":
            raise src.error("unterminated string", default=src.position_of_offset(start))
        if kind in ("quote", "bquote", "function"):
            pending.append((kind, start))
            pending_depth.append(len(stack))
            continue
        if kind == "unquote":
            pending.append(("unquote-splicing" if m.group().endswith("@") else "unquote", start))
            pending_depth.append(len(stack))
            continue
        if kind == "feature":
            feature_state.append((len(stack), None, start))
            continue
        if kind == "char":
            emit(LispString(m.group()[2:]), start)
            continue
        if kind == "bar":
            raise src.error("unterminated |symbol|", default=src.position_of_offset(start))
        tok = m.group()
        if tok == "." and stack:
            if not stack[-1] or len(stack) in tails:
                raise src.error("misplaced '.'", default=src.position_of_offset(start))
            tails[len(stack)] = _NO_TAIL
            continue
        try:
            value = atom(tok)
        except ZeroDivisionError:
            raise src.error(f"expected a ratio with a non-zero denominator, found {tok}",
                            default=src.position_of_offset(start)) from None
        emit(value, start)
    if one and not top:
        raise _no_form(src, starts, pending, pos)
    if stack:
        hint = _unclosed_item(src)
        if hint is not None:
            raise hint
        line, col = src.position_of_offset(starts[-1])
        raise ShopSyntaxError(
            "unbalanced parentheses: '(' opened here is never closed (end of input reached)",
            filename, line, col)
    if pending:
        raise src.error("quote at end of input", default=src.position_of_offset(pending[-1][1]))
    src.forms = top
    src.form_positions = top_pos
    return src, pos


_ITEM_HEADS = (":OPERATOR", ":METHOD", ":-")


def _unclosed_item(src: SourceText) -> ShopSyntaxError | None:
    """Find the domain item that swallowed its successors (for a helpful position)."""
    text = src.text
    depth = 0
    pos = 0
    items: list[tuple[int, int]] = []  # (depth, offset) of item openers
    open_at: int | None = None
    while pos < len(text):
        m = DATA_TOKEN.match(text, pos)
        if m is None:
            break
        kind = m.lastgroup
        start, pos = pos, m.end()
        if kind == "block":
            end = text.find("|#", pos)
            pos = len(text) if end < 0 else end + 2
            continue
        if kind == "open":
            depth += 1
            open_at = start
            continue
        if kind == "close":
            depth -= 1
            open_at = None
            continue
        if kind == "atom" and open_at is not None and m.group().upper() in _ITEM_HEADS:
            items.append((depth, open_at))
        open_at = None if kind not in ("ws", "comment") else open_at
    for i in range(1, len(items)):
        d0, off0 = items[i - 1]
        d1, off1 = items[i]
        if d1 > d0:
            line, col = src.position_of_offset(off0)
            nl, nc = src.position_of_offset(off1)
            return ShopSyntaxError(
                f"unbalanced parentheses: the item opened here is not closed before the next item "
                f"at line {nl}, column {nc}", src.filename, line, col)
    return None


def parse_sexpr(text: str) -> Any:
    """Read exactly one s-expression from TEXT."""
    src = read_all(text)
    if len(src.forms) != 1:
        raise ShopSyntaxError(f"expected one s-expression, found {len(src.forms)}")
    return src.forms[0]


_NOT_GIVEN: Any = object()


def read_form(text: str, start: int = 0, filename: str = "<string>", *, upcase: bool = True,
              float_format: Literal["single", "double"] = "single",
              eof: Any = _NOT_GIVEN) -> tuple[Any, int]:
    """Read the one form of TEXT that begins at offset START; return it and its end offset.

    For reading Lisp data embedded in a larger text (a plan list after
    ``Plans:`` in SHOP2's standard output, one form after another from a
    file) without copying or tokenising the rest: the text after the form is
    never looked at, and ``text[end:]`` is what follows it.  Errors are
    :class:`ShopSyntaxError` with FILENAME, line and column counted in the
    whole TEXT, as :func:`read_all` gives them.

    The options follow the Common Lisp reader's settings:

    * ``upcase=False`` is ``readtable-case :preserve``: symbols keep their
      letters as written, and so ``NIL`` is returned as the symbol ``"NIL"``
      (not ``()``), leaving its meaning to the caller.
    * ``float_format="double"`` is ``*read-default-float-format*``
      ``double-float``: ``1.5`` and ``1.5e3`` become ``float`` rather than
      :class:`SingleFloat` (explicit ``f``/``s`` markers stay single).
    * ``eof``: returned (with ``len(text)``) when only blanks and comments
      are left after START; without it, that raises :class:`ShopSyntaxError`.
    """
    if not 0 <= start <= len(text):
        raise ShopUsageError(f"expected a start offset from 0 to {len(text)}, found {start}")
    atom = _atom if upcase and float_format == "single" else _atom_reader(upcase, float_format)
    try:
        src, end = _read(text, filename, start, True, atom)
    except _NoForm:
        if eof is _NOT_GIVEN:
            raise
        return eof, len(text)
    return src.forms[0], end


class _NoForm(ShopSyntaxError):
    """Only blanks and comments from the start offset to the end of the text."""


def _no_form(src: SourceText, starts: list[int], pending: list[tuple[str, int]],
             pos: int) -> ShopSyntaxError:
    """The error for a one-form read that reached the end of the text."""
    if starts:
        return src.error("unbalanced parentheses: expected ) to close this list, found end of input",
                         default=src.position_of_offset(starts[-1]))
    if pending:
        return src.error("quote at end of input", default=src.position_of_offset(pending[-1][1]))
    return src.error("expected a form, found end of input", default=src.position_of_offset(pos),
                     cls=_NoForm)


def _atom_reader(upcase: bool, float_format: str) -> Callable[[str], Any]:
    """:func:`_atom` with the symbol case and default float format of :func:`read_form`."""
    double = float_format == "double"
    if not double and float_format != "single":
        raise ShopUsageError(f"expected float_format 'single' or 'double', found {float_format!r}")

    def atom(tok: str) -> Any:
        value = _atom(tok)
        kind = type(value)
        if kind is SingleFloat:
            marker = _FLOAT.match(tok).group(1)  # type: ignore[union-attr]
            if double and marker in (None, "e", "E"):
                return float(tok)
        elif not upcase and (kind is str or kind is tuple):  # a symbol, or NIL read as ()
            name = tok.replace("|", "")
            if ":" in name[1:] and name[0] != ":":
                name = name[name.rfind(":") + 1 :]
            return name
        return value

    return atom
