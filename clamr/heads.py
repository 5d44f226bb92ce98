"""The id of a request whose line was refused unread, from the line's first bytes.

A line over the byte or depth cap is skipped without being decoded, yet its
sender still waits for an answer to it.  When the line's start shows a
request (a requesting performative, SEQUENCE or CONDITIONAL) and its
top-level ``:id``, the refusal can name that id in ``:in-reply-to``.  This is
a bounded scan of at most :data:`HEAD_BYTES` bytes that tokenises, tracks
parentheses and strings, and never decodes or evaluates anything.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Final

from .framing import HEAD_BYTES
from .model import Id, Performative
from .symbols import NAME_PATTERN, Symbol

__all__ = ["HEAD_BYTES", "request_id_in_head"]

_OPENERS: Final = frozenset({
    Performative.REQUEST.value, Performative.REQUEST_QUEST_WHEN.value, Performative.QUERY.value,
    Performative.OFFER.value, "SEQUENCE", "CONDITIONAL",
})
_TOKEN: Final = re.compile(rb'\s*(?:(\()|(\))|(")|([^\s()";]+))')
_INT: Final = re.compile(r"-?[0-9]{1,18}")


def request_id_in_head(head: bytes) -> Id | None:
    """The top-level ``:id`` of the request ``head`` begins, or None when it cannot be read for sure.

    A token that reaches the end of ``head`` may be cut short, so it is never taken as the id.
    """
    head = head[:HEAD_BYTES]
    tokens = _tokens(head)
    first = next(tokens, None)
    if first != "(":
        return None
    name = next(tokens, None)
    if name is None or name.upper() not in _OPENERS:
        return None
    depth = 1
    want_id = False
    for token in tokens:
        if token == "(":
            depth += 1
            want_id = False
        elif token == ")":
            depth -= 1
            if depth == 0:
                return None
            want_id = False
        elif token == '"':
            want_id = False
        elif depth == 1 and want_id:
            return _as_id(token)
        elif depth == 1:
            want_id = token.lower() == ":id"
    return None


def _tokens(head: bytes) -> Iterator[str]:
    """Whole tokens of ``head``: ``(``, ``)``, ``"`` for a whole string, or an atom's text; stops at a cut."""
    pos = 0
    end = len(head)
    while pos < end:
        m = _TOKEN.match(head, pos)
        if m is None:
            return
        if m.group(1):
            yield "("
        elif m.group(2):
            yield ")"
        elif m.group(3):
            close = _string_end(head, m.end())
            if close < 0:
                return
            yield '"'
            pos = close
            continue
        else:
            if m.end() >= end:
                return  # may be cut short
            try:
                yield m.group(4).decode("ascii")
            except UnicodeDecodeError:
                return
        pos = m.end()


def _string_end(head: bytes, pos: int) -> int:
    """Offset just after the string whose body starts at ``pos``, or -1 if it runs past ``head``."""
    while pos < len(head):
        c = head[pos]
        if c == 0x5C:
            pos += 2
            continue
        if c == 0x22:
            return pos + 1
        pos += 1
    return -1


def _as_id(text: str) -> Id | None:
    if _INT.fullmatch(text):
        return int(text)
    if NAME_PATTERN.fullmatch(text):
        return Symbol(text)
    return None
