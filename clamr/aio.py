"""Thin asyncio wrappers over :class:`clamr.Connection`.

No protocol logic lives here: framing, validation and the conversation
rules are all in the sans-I/O :class:`~clamr.Connection`.  This module only
moves bytes between it and asyncio streams, with a timeout on every read, a
lock around writes, keep-alives, and correlation of replies with the
futures waiting for them.

- :class:`ClamrStream`: one object per TCP connection (either side), in the
  hypercorn style; the workstation's server uses it through :func:`serve`.
- :class:`ClamrClient`: ``await client.request(msg) -> reply``.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import logging
import socket
from collections.abc import AsyncIterator, Awaitable, Callable
from types import TracebackType
from typing import Final, Literal

from .codec import DEFAULT_MAX_DEPTH
from .connection import Connection, ConnectionClosed, Event, NeedData, ProtocolViolation
from .errors import ClamrConnectionClosed, ClamrTimeout, RemoteProtocolError, RequestFailed
from .framing import DEFAULT_MAX_LINE_BYTES
from .model import AnyMessage, Conditional, Id, Message, Sequence
from .states import request_kind
from .symbols import Symbol

__all__ = [
    "ClamrStream",
    "ClamrClient",
    "ClamrServer",
    "serve",
    "open_client",
    "Direction",
    "Observer",
    "DEFAULT_READ_CHUNK_BYTES",
]

_log = logging.getLogger("clamr.aio")

#: Bytes asked of the socket per read.
DEFAULT_READ_CHUNK_BYTES: Final = 64 * 1024

#: Which way a message crossed the wire, as told to an :data:`Observer`.
Direction = Literal["in", "out"]

#: Called with every message sent (``"out"``, once the Connection accepted
#: it, before the bytes are written) and received (``"in"``, before anyone
#: acts on it); violations and keep-alives are not messages and are not
#: reported.  For message logs and live views.
Observer = Callable[[Direction, AnyMessage], None]


def _enable_tcp_keepalive(writer: asyncio.StreamWriter) -> None:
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
    """

    def __init__(
        self,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        *,
        read_timeout_s: float | None = None,
        write_timeout_s: float | None = None,
        max_line_bytes: int = DEFAULT_MAX_LINE_BYTES,
        max_depth: int = DEFAULT_MAX_DEPTH,
        read_chunk_bytes: int = DEFAULT_READ_CHUNK_BYTES,
        observer: Observer | None = None,
    ) -> None:
        self.reader = reader
        self.writer = writer
        self.read_timeout_s = read_timeout_s
        self.write_timeout_s = write_timeout_s
        self.observer = observer
        self.connection = Connection(max_line_bytes=max_line_bytes, max_depth=max_depth)
        self._chunk = read_chunk_bytes
        self._write_lock = asyncio.Lock()
        self._closed = False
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
                if self.observer is not None and isinstance(event, (Message, Sequence, Conditional)):
                    self.observer("in", event)
                return event
            try:
                # asyncio.timeout, not wait_for: no extra task and loop pass per read.
                async with asyncio.timeout(self.read_timeout_s):
                    data = await self.reader.read(self._chunk)
            except TimeoutError:
                raise ClamrTimeout(f"expected data within {self.read_timeout_s} s, found silence") from None
            except (ConnectionError, OSError):
                data = b""
            conn.receive_data(data)

    def __aiter__(self) -> AsyncIterator[Event]:
        return self._iterate()

    async def _iterate(self) -> AsyncIterator[Event]:
        while True:
            event = await self.next_event()
            if isinstance(event, ConnectionClosed):
                return
            yield event

    async def send(self, message: AnyMessage) -> None:
        """Encode (checking the conversation rules) and write one message."""
        async with self._write_lock:
            if self._closed:
                raise ClamrConnectionClosed("expected an open connection to send on, found it closed")
            data = self.connection.send(message)
            if self.observer is not None:
                self.observer("out", message)
            await self._write(data)

    async def send_keepalive(self) -> None:
        """Write an empty line (ignored by the peer, resets its read timeout)."""
        async with self._write_lock:
            if not self._closed:
                await self._write(self.connection.send_keepalive())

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


class ClamrServer:
    """A listening CLAMR server: one handler task per connection, closed as a whole.

    ``aclose()`` (or leaving ``async with``) stops listening, cancels the
    handlers still running and waits for them, so no connection outlives
    the server.
    """

    def __init__(self) -> None:
        self.server: asyncio.base_events.Server | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self._streams: set[ClamrStream] = set()

    @property
    def sockets(self) -> tuple[socket.socket, ...]:
        assert self.server is not None
        return tuple(self.server.sockets)

    @property
    def host(self) -> str:
        return str(self.sockets[0].getsockname()[0])

    @property
    def port(self) -> int:
        """The real port (useful when started with port 0)."""
        return int(self.sockets[0].getsockname()[1])

    @property
    def connections(self) -> int:
        """Connections being served right now."""
        return len(self._tasks)

    @property
    def streams(self) -> tuple[ClamrStream, ...]:
        """The streams of the connections being served right now (e.g. to :meth:`ClamrStream.abort` them)."""
        return tuple(self._streams)

    async def serve_forever(self) -> None:
        assert self.server is not None
        await self.server.serve_forever()

    def close(self) -> None:
        """Stop accepting connections; the ones being served go on (see :meth:`aclose`)."""
        if self.server is not None:
            self.server.close()

    async def aclose(self, *, grace_s: float = 0.0) -> None:
        """Stop listening, give the handlers ``grace_s`` to finish on their own, cancel the rest, wait."""
        self.close()
        if grace_s > 0 and self._tasks:
            await asyncio.wait(list(self._tasks), timeout=grace_s)
        tasks = list(self._tasks)
        for task in tasks:
            task.cancel()
        if tasks:
            await asyncio.gather(*tasks, return_exceptions=True)
        if self.server is not None:
            await self.server.wait_closed()

    async def __aenter__(self) -> ClamrServer:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.aclose()


async def serve(
    handler: Callable[[ClamrStream], Awaitable[None]],
    host: str = "127.0.0.1",
    port: int = 0,
    *,
    read_timeout_s: float | None = 300.0,
    write_timeout_s: float | None = None,
    max_line_bytes: int = DEFAULT_MAX_LINE_BYTES,
    max_depth: int = DEFAULT_MAX_DEPTH,
) -> ClamrServer:
    """Start a TCP server calling ``await handler(stream)`` once per connection.

    The stream is always closed when the handler returns or raises
    (``finally: close``).  ``port=0`` picks a free port: read ``server.port``.
    An exception escaping the handler ends that connection only.
    """
    srv = ClamrServer()

    async def on_connect(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        srv._tasks.add(task)  # noqa: SLF001
        stream = ClamrStream(
            reader, writer, read_timeout_s=read_timeout_s, write_timeout_s=write_timeout_s,
            max_line_bytes=max_line_bytes, max_depth=max_depth,
        )
        srv._streams.add(stream)  # noqa: SLF001
        try:
            await handler(stream)
        except asyncio.CancelledError:
            # The server is closing: end the connection task quietly
            # (asyncio's stream callback would otherwise log the cancellation).
            pass
        except Exception:  # one bad connection must not take the server down
            _log.exception("CLAMR handler for %s failed", stream.peername)
        finally:
            with contextlib.suppress(asyncio.CancelledError):
                await stream.aclose()
            srv._streams.discard(stream)  # noqa: SLF001
            srv._tasks.discard(task)  # noqa: SLF001

    srv.server = await asyncio.start_server(on_connect, host, port, limit=max_line_bytes + 2)
    return srv


@dataclasses.dataclass
class _Pending:
    future: asyncio.Future[Message]
    replies: list[Message]


class ClamrClient:
    """A CLAMR client connection: ``await client.request(msg)`` returns the final reply.

    Replies are correlated by ``:in-reply-to``; the state machine decides
    which reply is final (the INFORM after an ACK-LEDGE, an INFORM FAILURE,
    ...).  Messages the peer sends that answer nothing of ours (signals,
    its own requests, violations, the final ``ConnectionClosed``) go to
    :meth:`next_incoming`, or, when ``on_incoming`` is given, to that
    callback instead (called in the read loop; it must not block).  Requests
    without an id get ``<id_prefix>-<n>``; missing ``sender``/``receiver``
    are filled from the client's defaults.

    The client works over any :class:`ClamrStream`, so a server handler can
    wrap the stream it is given to ask its peer things too (CLAMR peers are
    symmetric).
    """

    def __init__(
        self,
        stream: ClamrStream,
        *,
        sender: str | Symbol | None = None,
        receiver: str | Symbol | None = None,
        id_prefix: str = "c",
        keepalive_s: float | None = 30.0,
        on_incoming: Callable[[Event], None] | None = None,
    ) -> None:
        self.stream = stream
        self.on_incoming = on_incoming
        self.sender = Symbol(sender) if isinstance(sender, str) else sender
        self.receiver = Symbol(receiver) if isinstance(receiver, str) else receiver
        self.id_prefix = id_prefix
        Symbol(f"{id_prefix}-1")  # validate the prefix early
        self._counter = itertools.count(1)
        self._pending: dict[Id, _Pending] = {}
        self.incoming: asyncio.Queue[Event] = asyncio.Queue()
        self._reader_task = asyncio.ensure_future(self._read_loop())
        self._keepalive_task = (
            asyncio.ensure_future(self._keepalive_loop(keepalive_s)) if keepalive_s else None
        )
        self._closed = False

    @classmethod
    async def connect(
        cls,
        host: str,
        port: int,
        *,
        sender: str | Symbol | None = None,
        receiver: str | Symbol | None = None,
        id_prefix: str = "c",
        keepalive_s: float | None = 30.0,
        connect_timeout_s: float = 10.0,
        max_line_bytes: int = DEFAULT_MAX_LINE_BYTES,
        max_depth: int = DEFAULT_MAX_DEPTH,
        write_timeout_s: float | None = None,
        observer: Observer | None = None,
        on_incoming: Callable[[Event], None] | None = None,
    ) -> ClamrClient:
        """Open a TCP connection and wrap it."""
        try:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection(host, port, limit=max_line_bytes + 2), connect_timeout_s
            )
        except TimeoutError:
            raise ClamrTimeout(f"expected to connect to {host}:{port} within {connect_timeout_s} s") from None
        stream = ClamrStream(reader, writer, read_timeout_s=None, write_timeout_s=write_timeout_s,
                             max_line_bytes=max_line_bytes, max_depth=max_depth, observer=observer)
        return cls(stream, sender=sender, receiver=receiver, id_prefix=id_prefix, keepalive_s=keepalive_s,
                   on_incoming=on_incoming)

    @property
    def connection(self) -> Connection:
        return self.stream.connection

    @property
    def closed(self) -> bool:
        """True once we closed, the stream was dropped, or the peer's side ended."""
        return self._closed or self.stream.closed or self._reader_task.done()

    async def wait_closed(self) -> None:
        """Wait until the connection ends (the read loop is over); never raises."""
        await asyncio.wait({self._reader_task})

    def next_id(self) -> Symbol:
        """A fresh id ``<prefix>-<n>``."""
        return Symbol._trusted(f"{self.id_prefix}-{next(self._counter)}")

    def _complete(self, message: AnyMessage) -> AnyMessage:
        changes: dict[str, object] = {}
        if message.sender is None and self.sender is not None:
            changes["sender"] = self.sender
        if message.receiver is None and self.receiver is not None:
            changes["receiver"] = self.receiver
        if message.id is None and request_kind(message) is not None:
            changes["id"] = self.next_id()
        return dataclasses.replace(message, **changes) if changes else message  # type: ignore[arg-type]

    async def send(self, message: AnyMessage) -> AnyMessage:
        """Send without waiting for replies (an INFORM, a signal, a reply). Returns what was sent."""
        message = self._complete(message)
        await self.stream.send(message)
        return message

    async def exchange(self, message: AnyMessage, *, timeout: float | None = 30.0) -> list[Message]:
        """Send a request and return every reply to it, in order, ending with the final one."""
        message = self._complete(message)
        if request_kind(message) is None:
            raise ValueError(f"expected a request (REQUEST, QUERY, OFFER, ...), found {type(message).__name__}")
        assert message.id is not None
        if self._closed or self.stream.connection.peer_closed:
            raise ClamrConnectionClosed("expected an open connection, found it closed")
        pending = _Pending(asyncio.get_running_loop().create_future(), [])
        self._pending[message.id] = pending
        try:
            await self.stream.send(message)
            try:
                async with asyncio.timeout(timeout):  # the future is ours alone: no shield, no extra task
                    await pending.future
            except TimeoutError:
                raise ClamrTimeout(
                    f"expected the final reply to {message.id} within {timeout} s, found "
                    f"{len(pending.replies)} replies so far"
                ) from None
        finally:
            self._pending.pop(message.id, None)
            if not pending.future.done():
                pending.future.cancel()
        return pending.replies

    async def request(
        self, message: AnyMessage, *, timeout: float | None = 30.0, raise_on_failure: bool = False
    ) -> Message:
        """Send a request and return its final reply (e.g. the INFORM PLAN after the ACK-LEDGE).

        With ``raise_on_failure``, an ``INFORM :action FAILURE`` raises
        :class:`~clamr.RequestFailed` instead of being returned.
        """
        replies = await self.exchange(message, timeout=timeout)
        final = replies[-1]
        if raise_on_failure and final.is_failure:
            reason = final.params.get("reason")
            raise RequestFailed(final, reason if isinstance(reason, str) else "no reason given")
        return final

    async def next_incoming(self, timeout: float | None = None) -> Event:
        """The next message from the peer that was not a reply to our requests."""
        try:
            return await asyncio.wait_for(self.incoming.get(), timeout)
        except TimeoutError:
            raise ClamrTimeout(f"expected a message from the peer within {timeout} s, found none") from None

    async def _read_loop(self) -> None:
        conn = self.stream.connection
        try:
            while True:
                event = await self.stream.next_event()
                if isinstance(event, Message) and event.is_reply:
                    pending = self._pending.get(event.in_reply_to)  # type: ignore[arg-type]
                    if pending is not None:
                        pending.replies.append(event)
                        if event.in_reply_to not in conn.awaiting and not pending.future.done():
                            pending.future.set_result(event)
                        continue
                if isinstance(event, ProtocolViolation) and isinstance(event.message, Message):
                    target = event.message.in_reply_to
                    pending = self._pending.get(target) if target is not None else None
                    if pending is not None and not pending.future.done():
                        pending.future.set_exception(RemoteProtocolError(str(event)))
                        continue
                self._deliver(event)
                if isinstance(event, ConnectionClosed):
                    break
        except MemoryError as exc:  # not the connection's fault: the waiters learn what really happened
            self._deliver(ConnectionClosed())
            self._fail_all(exc)
            return
        except Exception as exc:  # the stream broke: wake everyone up with the reason
            self._deliver(ConnectionClosed())
            self._fail_all(ClamrConnectionClosed(f"expected the connection to stay open, found {exc!r}"))
            return
        self._fail_all(ClamrConnectionClosed("expected a reply, found the connection closed by the peer"))

    def _deliver(self, event: Event) -> None:
        if self.on_incoming is not None:
            self.on_incoming(event)
        else:
            self.incoming.put_nowait(event)

    def _fail_all(self, exc: Exception) -> None:
        for pending in self._pending.values():
            if not pending.future.done():
                pending.future.set_exception(exc)

    async def _keepalive_loop(self, interval_s: float) -> None:
        loop = asyncio.get_running_loop()
        with contextlib.suppress(ClamrConnectionClosed, asyncio.CancelledError):
            while True:
                await asyncio.sleep(interval_s)
                if loop.time() - self.stream.last_write_time >= interval_s:
                    await self.stream.send_keepalive()

    async def aclose(self) -> None:
        """Close cleanly: stop the keep-alive, close our side, fail what is still pending."""
        if self._closed:
            return
        self._closed = True
        self._fail_all(ClamrConnectionClosed("expected a reply, found the connection closed by us"))
        if self._keepalive_task is not None:
            self._keepalive_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._keepalive_task
        await self.stream.aclose()
        self._reader_task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await self._reader_task

    async def __aenter__(self) -> ClamrClient:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.aclose()


async def open_client(host: str, port: int, **kwargs: object) -> ClamrClient:
    """Shorthand for :meth:`ClamrClient.connect`."""
    return await ClamrClient.connect(host, port, **kwargs)  # type: ignore[arg-type]

