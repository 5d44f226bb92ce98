"""One CLAMR connection over a pair of byte streams: :class:`ClamrStream`.

No protocol logic lives here: framing, validation and the conversation
rules are all in the sans-I/O :class:`~clamr.Connection`.  The stream only
moves bytes between it and asyncio, with a timeout on every read, a lock
around writes and a timeout on each write.  It asks of its reader and
writer no more than :class:`ByteReader` and :class:`ByteWriter` say, so a
TCP socket, a TLS socket and the in-memory pair of :mod:`clamr.aio.memory`
all serve.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator, Callable
from types import TracebackType
from typing import Any, Final, Literal, Protocol

from ..codec import DEFAULT_MAX_DEPTH
from ..connection import Connection, ConnectionClosed, Event, NeedData
from ..errors import ClamrConnectionClosed, ClamrTimeout, SlowPeer
from ..framing import DEFAULT_MAX_LINE_BYTES
from ..model import AnyMessage, Conditional, Message, Sequence

__all__ = [
    "ClamrStream",
    "ByteReader",
    "ByteWriter",
    "ByteTransport",
    "Direction",
    "Observer",
    "DEFAULT_READ_CHUNK_BYTES",
]

#: Bytes asked of the socket per read.
DEFAULT_READ_CHUNK_BYTES: Final = 64 * 1024

#: Which way a message crossed the wire, as told to an :data:`Observer`.
Direction = Literal["in", "out"]

#: Called with every message sent (``"out"``, once the Connection accepted
#: it, before the bytes are written) and received (``"in"``, before anyone
#: acts on it); violations and keep-alives are not messages and are not
#: reported.  For message logs and live views.
Observer = Callable[[Direction, AnyMessage], None]


class ByteReader(Protocol):
    """What a stream reads from (``asyncio.StreamReader`` is one)."""

    async def read(self, n: int = -1) -> bytes: ...


class ByteTransport(Protocol):
    """The transport under a :class:`ByteWriter`: asked whether writes are backed up, and aborted."""

    def is_closing(self) -> bool: ...

    def get_write_buffer_size(self) -> int: ...

    def abort(self) -> None: ...


class ByteWriter(Protocol):
    """What a stream writes to (``asyncio.StreamWriter`` is one)."""

    @property
    def transport(self) -> ByteTransport: ...

    def write(self, data: bytes) -> None: ...

    async def drain(self) -> None: ...

    def can_write_eof(self) -> bool: ...

    def write_eof(self) -> None: ...

    def close(self) -> None: ...

    async def wait_closed(self) -> None: ...

    def get_extra_info(self, name: str, default: Any = None) -> Any: ...


def _enable_tcp_keepalive(writer: ByteWriter) -> None:
    sock = writer.get_extra_info("socket")
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)


class ClamrStream:
    """One CLAMR connection over an asyncio reader/writer pair.

    ``next_event()`` reads with ``read_timeout_s`` (None: wait forever) and
    raises :class:`~clamr.ClamrTimeout` when the peer is silent that long;
    any bytes, including keep-alive blank lines, count as activity.
    ``send()`` serialises writes with a lock so concurrent tasks never
    interleave lines.  Use ``async with`` or call :meth:`aclose`.

    ``write_timeout_s`` bounds how long one write may wait for a peer that
    does not read; past it, or on any write error, the connection is
    dropped (:meth:`abort`) and ``send`` raises
    :class:`~clamr.ClamrConnectionClosed`.  ``observer`` (settable later)
    sees every message in and out.

    ``line_deadline_s`` bounds how long a line may take from its first byte
    to its end, whatever the read timeout: a peer that trickles one byte a
    second keeps the read timeout happy but not this, and ``next_event``
    raises :class:`~clamr.SlowPeer`.

    :meth:`send_soon` holds a message back for a moment so that it leaves
    in one write with the next one (a server's ACK-LEDGE with the INFORM
    made right after it): one system call, and one wake-up of the peer,
    instead of two. The bytes on the wire are the same.
    """

    def __init__(
        self,
        reader: ByteReader,
        writer: ByteWriter,
        *,
        read_timeout_s: float | None = None,
        write_timeout_s: float | None = None,
        max_line_bytes: int = DEFAULT_MAX_LINE_BYTES,
        max_depth: int = DEFAULT_MAX_DEPTH,
        read_chunk_bytes: int = DEFAULT_READ_CHUNK_BYTES,
        observer: Observer | None = None,
        line_deadline_s: float | None = None,
    ) -> None:
        self.reader = reader
        self.writer = writer
        self.read_timeout_s = read_timeout_s
        self.write_timeout_s = write_timeout_s
        self.observer = observer
        self.line_deadline_s = line_deadline_s
        self._line_started: float | None = None
        #: Why the last read failed (a reset, a TLS alert), when it did: the stream then reads as ended.
        self.read_error: OSError | None = None
        self.connection = Connection(max_line_bytes=max_line_bytes, max_depth=max_depth)
        self._chunk = read_chunk_bytes
        self._write_lock = asyncio.Lock()
        self._closed = False
        #: Bytes of messages sent with :meth:`send_soon` and not yet written.
        self._held = b""
        self.last_write_time: float = 0.0
        _enable_tcp_keepalive(writer)

    @property
    def peername(self) -> object:
        return self.writer.get_extra_info("peername")

    @property
    def closed(self) -> bool:
        return self._closed

    async def next_event(self) -> Event:
        """The next event from the peer; :class:`ConnectionClosed` at the end (and after)."""
        conn = self.connection
        while True:
            event = conn.next_event()
            if not isinstance(event, NeedData):
                self._line_started = None
                if self.observer is not None and isinstance(event, (Message, Sequence, Conditional)):
                    self.observer("in", event)
                return event
            timeout, slow = self.read_timeout_s, False
            if self.line_deadline_s is not None:
                timeout, slow = self._line_timeout()
            try:
                # asyncio.timeout, not wait_for: no extra task and loop pass per read.
                async with asyncio.timeout(timeout):
                    data = await self.reader.read(self._chunk)
            except TimeoutError:
                if slow:
                    raise self._too_slow() from None
                raise ClamrTimeout(f"expected data within {self.read_timeout_s} s, found silence") from None
            except OSError as exc:  # ConnectionError and ssl.SSLError among them
                self.read_error = exc
                data = b""
            conn.receive_data(data)

    def _line_timeout(self) -> tuple[float | None, bool]:
        """The timeout for the next read, and whether it is the started line's deadline (not the idle one)."""
        assert self.line_deadline_s is not None
        if not self.connection.mid_line:
            self._line_started = None
            return self.read_timeout_s, False
        now = asyncio.get_running_loop().time()
        if self._line_started is None:
            self._line_started = now
        left = self._line_started + self.line_deadline_s - now
        if left <= 0:
            raise self._too_slow()
        if self.read_timeout_s is None or left < self.read_timeout_s:
            return left, True
        return self.read_timeout_s, False

    def _too_slow(self) -> SlowPeer:
        held = self.connection.buffered_bytes
        return SlowPeer(f"expected a started line to end within {self.line_deadline_s:g} s, found "
                        f"{held} bytes and no line feed yet; a peer this slow is cut")

    def __aiter__(self) -> AsyncIterator[Event]:
        return self._iterate()

    async def _iterate(self) -> AsyncIterator[Event]:
        while True:
            event = await self.next_event()
            if isinstance(event, ConnectionClosed):
                return
            yield event

    async def send(self, message: AnyMessage, encoded: bytes | None = None) -> None:
        """Encode (checking the conversation rules) and write one message.

        ``encoded``: the message's line, when the caller has encoded it
        already (it is not encoded again). Bytes held by :meth:`send_soon`
        go first, in the same write.
        """
        async with self._write_lock:
            if self._closed:
                raise ClamrConnectionClosed("expected an open connection to send on, found it closed")
            data = self.connection.send(message, encoded)
            if self.observer is not None:
                self.observer("out", message)
            if self._held:
                data, self._held = self._held + data, b""
            await self._write(data)

    def send_soon(self, message: AnyMessage) -> None:
        """Check and encode ``message`` now; write it with the next :meth:`send`, or two loop passes later.

        Two passes: a task started right after this call (the plan a server
        begins on the ACK-LEDGE it just sent) runs its first step within the
        first, so an answer ready in that step leaves with this message in
        one write; one that is not ready lets this message go alone, after
        that step. The order on the wire is the order of the calls, since
        every message sent later is encoded, and written, after it.
        Raises what :meth:`send` raises for an illegal message, at once.
        """
        if self._closed:
            raise ClamrConnectionClosed("expected an open connection to send on, found it closed")
        data = self.connection.send(message)
        if self.observer is not None:
            self.observer("out", message)
        first = not self._held
        self._held += data
        if first:
            asyncio.get_running_loop().call_soon(self._flush_later)

    def _flush_later(self) -> None:
        asyncio.get_running_loop().call_soon(self._flush_held)

    def _flush_held(self) -> None:
        """Write what :meth:`send_soon` held, unless a send took it (a backed-up peer: the next send drains)."""
        if not self._held or self._closed:
            return
        data, self._held = self._held, b""
        try:
            self.writer.write(data)
        except (ConnectionError, OSError):
            self.abort()
            return
        self.last_write_time = asyncio.get_running_loop().time()

    async def send_keepalive(self) -> None:
        """Write an empty line (ignored by the peer, resets its read timeout)."""
        async with self._write_lock:
            if not self._closed:
                data, self._held = self._held + self.connection.send_keepalive(), b""
                await self._write(data)

    async def _write(self, data: bytes) -> None:
        try:
            self.writer.write(data)
            transport = self.writer.transport
            # Usually the kernel took it all: nothing to wait for, and no timer to arm.
            if transport.is_closing() or transport.get_write_buffer_size() > 0:
                async with asyncio.timeout(self.write_timeout_s):
                    await self.writer.drain()
        except TimeoutError:
            self.abort()
            raise ClamrConnectionClosed(
                f"expected the peer to read within {self.write_timeout_s} s, found it stalled; dropped it"
            ) from None
        except (ConnectionError, OSError) as exc:
            self.abort()
            raise ClamrConnectionClosed(f"expected to write to the peer, found {exc!r}") from exc
        self.last_write_time = asyncio.get_running_loop().time()

    def abort(self) -> None:
        """Drop the connection at once, unsent bytes and all (the peer sees a reset or EOF).

        For a peer that stopped reading, or a server that must end every
        connection now; a reader blocked in :meth:`next_event` gets
        :class:`ConnectionClosed`.
        """
        self._closed = True
        with contextlib.suppress(Exception):
            self.writer.transport.abort()

    async def aclose(self) -> None:
        """Close our side (idempotent); waits briefly for the transport to finish."""
        if self._closed:
            return
        self._closed = True
        async with self._write_lock:
            with contextlib.suppress(Exception):
                if self._held:  # held messages were sent: they go before the end
                    data, self._held = self._held, b""
                    self.writer.write(data)
                if self.writer.can_write_eof():
                    self.writer.write_eof()
            self.writer.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.writer.wait_closed(), 2.0)

    async def __aenter__(self) -> ClamrStream:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.aclose()


