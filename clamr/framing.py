"""Line framing: bytes in, complete lines out, with hard caps per line.

A line longer than the byte cap, or nested deeper than the depth cap, is
refused *without buffering it whole*: as soon as the partial line passes a
cap the buffer is dropped and the rest of that line is skipped up to its
``\\n``.  Memory is bounded by the byte cap whatever the peer sends.
Splitting is incremental (each byte is examined once), so a message fed one
byte at a time costs the same as one fed whole.

The depth pre-scan counts parentheses outside strings as bytes arrive.  It
mostly uses ``bytearray.count`` over each new stretch and only walks the
interesting bytes one by one when a stretch could push the depth past the
cap or holds a string.  It never over-counts, so it refuses nothing the
reader would accept.  The reader still checks depth exactly.
"""

from __future__ import annotations

import re
from typing import Final

from .errors import UsageError

__all__ = ["DEFAULT_MAX_LINE_BYTES", "LineBuffer", "Line", "Overlong", "TooDeep", "Truncated"]

#: Default cap on one line, in bytes (1 MiB).  A 10,000-step forklift plan
#: takes 287,874 bytes (28.8 bytes per step); the cap holds 10,000 steps of
#: up to 103 bytes each.  See docs/clamr.md.
DEFAULT_MAX_LINE_BYTES: Final = 1024 * 1024

_INTERESTING: Final = re.compile(rb'[()"\\]')
_BLOCK_BYTES: Final = 512
#: Bytes of a refused line kept in its marker (enough for the envelope: performative, :id, :sender).
HEAD_BYTES: Final = 256


class Line(bytes):
    """One complete line, without its ``\\n`` (a trailing ``\\r`` is removed too)."""


class Overlong:
    """Marker: a line passed the byte cap and is being (or was) skipped."""

    __slots__ = ("limit", "seen", "head")

    def __init__(self, limit: int, seen: int, head: bytes = b"") -> None:
        self.limit = limit
        self.seen = seen
        #: The line's first bytes (at most HEAD_BYTES), so the refusal can name the request's id.
        self.head = head


class TooDeep:
    """Marker: a line nested deeper than the depth cap and is being (or was) skipped."""

    __slots__ = ("limit", "seen", "head")

    def __init__(self, limit: int, seen: int, head: bytes = b"") -> None:
        self.limit = limit
        self.seen = seen
        #: The line's first bytes (at most HEAD_BYTES), so the refusal can name the request's id.
        self.head = head


class Truncated:
    """Marker: the stream ended in the middle of a line."""

    __slots__ = ("partial_bytes",)

    def __init__(self, partial_bytes: int) -> None:
        self.partial_bytes = partial_bytes


class LineBuffer:
    """Incremental splitter of a byte stream into lines, with per-line caps.

    ``max_depth=None`` turns the depth pre-scan off (the ``watch`` CLI, which
    leaves depth to the decoder).
    """

    __slots__ = (
        "max_line_bytes", "max_depth", "_buf", "_scanned", "_skipping", "_eof",
        "_depth", "_in_string", "_escaped_at",
    )

    def __init__(self, max_line_bytes: int = DEFAULT_MAX_LINE_BYTES, max_depth: int | None = None) -> None:
        if max_line_bytes < 1:
            raise UsageError(f"expected a positive max_line_bytes, found {max_line_bytes}")
        if max_depth is not None and max_depth < 1:
            raise UsageError(f"expected a positive max_depth, found {max_depth}")
        self.max_line_bytes = max_line_bytes
        self.max_depth = max_depth
        self._buf = bytearray()
        self._scanned = 0  # bytes of _buf already known to hold no b"\n" (and depth-scanned)
        self._skipping = False  # inside a refused line, dropping bytes until b"\n"
        self._eof = False
        self._depth = 0  # parenthesis depth of the current line so far (never over-counted)
        self._in_string = False
        self._escaped_at = -1  # offset of a byte escaped by a backslash inside a string

    @property
    def buffered_bytes(self) -> int:
        """Bytes held right now (never more than the cap plus one read)."""
        return len(self._buf)

    @property
    def mid_line(self) -> bool:
        """True while a line has begun and not ended (bytes held, or a refused line being skipped)."""
        return bool(self._buf) or self._skipping

    @property
    def at_eof(self) -> bool:
        return self._eof

    def feed(self, data: bytes) -> None:
        """Add bytes; ``b""`` means end of stream."""
        if not data:
            self._eof = True
            return
        self._buf += data

    def _reset_line(self) -> None:
        self._scanned = 0
        self._depth = 0
        self._in_string = False
        self._escaped_at = -1

    def _too_deep(self, start: int, end: int) -> bool:
        """Advance the depth scan over ``_buf[start:end]``; True once past the cap.

        Works in blocks: a block without quotes whose ``(`` count cannot lift
        the depth past the cap is settled with two ``count`` calls; only the
        other blocks are walked byte by interesting byte.
        """
        limit = self.max_depth
        if limit is None:
            return False
        buf = self._buf
        pos = start
        while pos < end:
            stop = min(end, pos + _BLOCK_BYTES)
            if not self._in_string and buf.find(b'"', pos, stop) < 0:
                opens = buf.count(b"(", pos, stop)
                if self._depth + opens <= limit:
                    # Exact for well-formed input; an under-estimate otherwise (safe).
                    self._depth = max(0, self._depth + opens - buf.count(b")", pos, stop))
                    pos = stop
                    continue
            if self._walk(pos, stop, limit):
                return True
            pos = stop
        return False

    def _walk(self, start: int, end: int, limit: int) -> bool:
        buf = self._buf
        depth, in_string, escaped_at = self._depth, self._in_string, self._escaped_at
        for m in _INTERESTING.finditer(buf, start, end):
            pos = m.start()
            c = buf[pos]
            if in_string:
                if pos == escaped_at:  # the byte right after a backslash
                    escaped_at = -1
                    continue
                escaped_at = -1
                if c == 0x5C:  # backslash: escapes the next byte, whatever it is
                    escaped_at = pos + 1
                elif c == 0x22:
                    in_string = False
            elif c == 0x28:
                depth += 1
                if depth > limit:
                    return True
            elif c == 0x29:
                depth = max(0, depth - 1)
            elif c == 0x22:
                in_string = True
        self._depth, self._in_string, self._escaped_at = depth, in_string, escaped_at
        return False

    def next_line(self) -> Line | Overlong | TooDeep | Truncated | None:
        """The next complete line or marker, or None when more data is needed."""
        buf = self._buf
        while True:
            nl = buf.find(b"\n", self._scanned)
            if self._skipping:
                if nl < 0:
                    buf.clear()
                    self._reset_line()
                    return None
                del buf[: nl + 1]
                self._reset_line()
                self._skipping = False
                continue
            end = nl if nl >= 0 else len(buf)
            if self._too_deep(self._scanned, end):
                seen = end
                head = bytes(buf[: min(end, HEAD_BYTES)])
                if nl >= 0:
                    del buf[: nl + 1]
                else:
                    buf.clear()
                    self._skipping = True
                self._reset_line()
                return TooDeep(self.max_depth or 0, seen, head)
            if nl < 0:
                if len(buf) > self.max_line_bytes:
                    seen = len(buf)
                    head = bytes(buf[:HEAD_BYTES])
                    buf.clear()
                    self._reset_line()
                    self._skipping = True
                    return Overlong(self.max_line_bytes, seen, head)
                self._scanned = len(buf)
                if self._eof and buf:
                    n = len(buf)
                    buf.clear()
                    self._reset_line()
                    return Truncated(n)
                return None
            if nl > self.max_line_bytes:
                head = bytes(buf[: min(nl, HEAD_BYTES)])
                del buf[: nl + 1]
                self._reset_line()
                return Overlong(self.max_line_bytes, nl, head)
            cut = nl - 1 if nl and buf[nl - 1] == 0x0D else nl
            line = Line(buf[:cut])
            del buf[: nl + 1]
            self._reset_line()
            return line
