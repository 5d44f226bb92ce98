"""The client side of a CLAMR connection: ``await client.request(msg) -> reply``.

:class:`ClamrClient` correlates replies with the futures waiting for them
(by ``:in-reply-to``, with the state machine saying which reply is final),
keeps the connection alive with blank lines, and hands everything else the
peer sends to its reader.  It works over any :class:`~clamr.aio.ClamrStream`.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
from collections.abc import Callable
from ssl import SSLContext
from types import TracebackType

from ..codec import DEFAULT_MAX_DEPTH
from ..connection import Connection, ConnectionClosed, Event, ProtocolViolation
from ..errors import ClamrConnectionClosed, ClamrTimeout, LocalProtocolError, RemoteProtocolError, RequestFailed
from ..framing import DEFAULT_MAX_LINE_BYTES
from ..model import AnyMessage, Id, Message
from ..states import request_kind
from ..symbols import Symbol
from .stream import ClamrStream, Observer

__all__ = ["ClamrClient", "open_client"]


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
        ssl: SSLContext | None = None,
        server_hostname: str | None = None,
    ) -> ClamrClient:
        """Open a TCP connection (TLS with ``ssl``, see :mod:`clamr.aio.tls`) and wrap it.

        Over TLS the server's certificate must name ``server_hostname``
        (default: ``host``); the timeout covers the handshake too.
        """
        tls = {"ssl": ssl, "server_hostname": server_hostname or host} if ssl is not None else {}
        try:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection(host, port, limit=max_line_bytes + 2, **tls),  # type: ignore[arg-type]
                connect_timeout_s,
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
            raise LocalProtocolError(f"expected a request (REQUEST, QUERY, OFFER, ...), found {type(message).__name__}")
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
            elif not pending.future.cancelled():
                # Failed while the send itself failed (the peer closed as we wrote): the send's error is the
                # one raised; marking this one retrieved keeps asyncio from printing it at exit.
                pending.future.exception()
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
        with contextlib.suppress(ClamrConnectionClosed):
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
        # The helper tasks are cancelled and waited for with asyncio.wait, which
        # never raises their outcome: a cancellation of *this* task still gets through.
        if self._keepalive_task is not None:
            self._keepalive_task.cancel()
            await asyncio.wait({self._keepalive_task})
        await self.stream.aclose()
        self._reader_task.cancel()
        await asyncio.wait({self._reader_task})

    async def __aenter__(self) -> ClamrClient:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.aclose()


async def open_client(host: str, port: int, **kwargs: object) -> ClamrClient:
    """Shorthand for :meth:`ClamrClient.connect`."""
    return await ClamrClient.connect(host, port, **kwargs)  # type: ignore[arg-type]

