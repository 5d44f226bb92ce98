"""Two :class:`~clamr.aio.ClamrStream` objects joined in memory, as hypercorn's tests join theirs.

For testing what a connection *does* (dispatch, replies, timeouts, a peer
that stops reading) without a socket in the way; tests whose subject is the
socket itself keep real loopback TCP.  Each side reads with a real
``asyncio.StreamReader`` fed by the other side's writer, so the stream code
under test is the same code that runs over TCP.
"""

from __future__ import annotations

import asyncio
from typing import Any

from ..errors import ClamrConnectionClosed
from .stream import ClamrStream

__all__ = ["MemoryWriter", "memory_streams"]


class _Pipe:
    """One direction: bytes into a reader, until end of file."""

    def __init__(self) -> None:
        self.reader = asyncio.StreamReader()
        self.ended = False

    def feed(self, data: bytes) -> None:
        if not self.ended:
            self.reader.feed_data(data)

    def end(self) -> None:
        if not self.ended:
            self.ended = True
            self.reader.feed_eof()


class MemoryWriter:
    """A writer into the peer's pipe, and its own transport.

    :meth:`stall` makes it behave like a socket whose peer stopped reading:
    bytes are held back, the write buffer reports them, and ``drain``
    blocks until :meth:`resume`.  Closing or aborting ends both directions,
    as a closed socket does.
    """

    def __init__(self, out: _Pipe, into: _Pipe, peername: str) -> None:
        self._out = out
        self._into = into
        self._peername = peername
        self._closing = False
        self._held: list[bytes] = []
        self._flowing = asyncio.Event()
        self._flowing.set()
        #: Every byte written, in order (what reached the peer or is held for it).
        self.written = bytearray()

    @property
    def transport(self) -> MemoryWriter:
        return self

    def is_closing(self) -> bool:
        return self._closing

    def get_write_buffer_size(self) -> int:
        return sum(len(chunk) for chunk in self._held)

    def write(self, data: bytes) -> None:
        if self._closing:
            return
        self.written += data
        if self._flowing.is_set():
            self._out.feed(bytes(data))
        else:
            self._held.append(bytes(data))

    async def drain(self) -> None:
        if self._closing:
            raise ClamrConnectionClosed("expected an open memory stream, found it closed")
        await self._flowing.wait()
        if self._closing:
            raise ClamrConnectionClosed("expected an open memory stream, found it closed")

    def stall(self) -> None:
        """Hold back what is written from now on, as a peer that does not read would."""
        self._flowing.clear()

    def resume(self) -> None:
        """Let the held bytes through and writes flow again."""
        held, self._held = self._held, []
        for chunk in held:
            self._out.feed(chunk)
        self._flowing.set()

    def can_write_eof(self) -> bool:
        return True

    def write_eof(self) -> None:
        self._out.end()

    def close(self) -> None:
        self._closing = True
        self._out.end()
        self._into.end()
        self._flowing.set()  # a drain waiting on a stalled peer wakes up and sees the close

    def abort(self) -> None:
        self._held.clear()
        self.close()

    async def wait_closed(self) -> None:
        return None

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return {"peername": self._peername}.get(name, default)


def memory_streams(**options: Any) -> tuple[ClamrStream, ClamrStream]:
    """A connected pair ``(a, b)``: what ``a`` sends, ``b`` reads, and back.

    ``options`` are :class:`ClamrStream` keyword arguments, given to both
    sides.  Call from inside a running event loop.
    """
    a_to_b, b_to_a = _Pipe(), _Pipe()
    a = ClamrStream(b_to_a.reader, MemoryWriter(a_to_b, b_to_a, "memory-b"), **options)
    b = ClamrStream(a_to_b.reader, MemoryWriter(b_to_a, a_to_b, "memory-a"), **options)
    return a, b
