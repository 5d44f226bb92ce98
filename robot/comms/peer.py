"""One CLAMR conversation over an asyncio stream pair, either direction.

Bytes go through a sans-I/O :class:`clamr.Connection`, which checks every
line in and out; this object only moves them and routes events: replies to
the request that awaits them, everything else (requests from the peer,
signals) to an inbox the CPL reads.  Writes are serialised by a lock.
"""

from __future__ import annotations

import asyncio
from contextlib import suppress
from dataclasses import dataclass, field

from clamr import (
    AnyMessage,
    Connection,
    ConnectionClosed,
    Id,
    LocalProtocolError,
    Message,
    Performative,
    ProtocolViolation,
)

from ..errors import CommsError, ReplyTimeoutError
from .log import MessageLog

__all__ = ["Peer", "Incoming"]


@dataclass(frozen=True)
class Incoming:
    """A message the peer sent on its own initiative, with the peer to answer."""

    message: AnyMessage
    peer: "Peer"


@dataclass
class _Pending:
    ack: asyncio.Future[Message]
    reply: asyncio.Future[Message]
    acks: list[Message] = field(default_factory=list)


class Peer:
    """A connected CLAMR peer: send messages, await replies, collect the rest."""

    def __init__(
        self,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        name: str,
        log: MessageLog,
        inbox: asyncio.Queue[Incoming] | None = None,
    ) -> None:
        self.reader = reader
        self.writer = writer
        self.name = name
        self.log = log
        self.inbox = inbox
        self.conn = Connection()
        self.violations: list[ProtocolViolation] = []
        self._pending: dict[Id, _Pending] = {}
        self._lock = asyncio.Lock()
        self._closed = asyncio.Event()
        self._task: asyncio.Task[None] | None = None

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def start(self) -> None:
        """Begin reading in the background."""
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._read_loop(), name=f"clamr-{self.name}")

    async def send(self, message: AnyMessage) -> None:
        """Write one message (raises CommsError when the link is down)."""
        if self.closed:
            raise CommsError(f"{self.name}: expected an open connection, found it closed")
        async with self._lock:
            try:
                data = self.conn.send(message)
            except LocalProtocolError as exc:
                raise CommsError(f"{self.name}: refused to send an illegal message: {exc}") from exc
            self.log.note("out", self.name, message)
            try:
                self.writer.write(data)
                await self.writer.drain()
            except (ConnectionError, OSError) as exc:
                self._mark_closed()
                raise CommsError(f"{self.name}: write failed: {exc}") from exc

    async def request(self, message: Message, timeout_s: float, first_answer: bool = False) -> Message:
        """Send a request and wait for its final INFORM (ACK-LEDGE is noted on the way).

        With ``first_answer`` the first reply of either kind is returned: an
        OFFER is accepted by ACK-LEDGE alone.
        """
        if message.id is None:
            raise CommsError("expected a request with an :id, found none")
        loop = asyncio.get_running_loop()
        pending = _Pending(loop.create_future(), loop.create_future())
        self._pending[message.id] = pending
        try:
            await self.send(message)
            try:
                if first_answer:
                    done, _ = await asyncio.wait(
                        {pending.ack, pending.reply}, timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED
                    )
                    if not done:
                        raise asyncio.TimeoutError
                    return done.pop().result()
                return await asyncio.wait_for(asyncio.shield(pending.reply), timeout_s)
            except asyncio.TimeoutError:
                raise ReplyTimeoutError(
                    f"{self.name}: expected an answer to {message.id} within {timeout_s:g} s, found none"
                ) from None
        finally:
            self._pending.pop(message.id, None)

    async def close(self) -> None:
        self._mark_closed()
        with suppress(Exception):
            self.writer.close()
            await self.writer.wait_closed()
        if self._task is not None and self._task is not asyncio.current_task():
            self._task.cancel()
            with suppress(asyncio.CancelledError, Exception):
                await self._task

    async def wait_closed(self) -> None:
        await self._closed.wait()

    def _mark_closed(self) -> None:
        if not self._closed.is_set():
            self._closed.set()
            for pending in self._pending.values():
                for fut in (pending.ack, pending.reply):
                    if not fut.done():
                        fut.set_exception(CommsError(f"{self.name}: connection closed before the answer"))
                        fut.exception()  # mark retrieved: a caller may have given up already

    async def _read_loop(self) -> None:
        try:
            while True:
                try:
                    data = await self.reader.read(65536)
                except (ConnectionError, OSError):
                    data = b""
                self.conn.receive_data(data)
                for event in self.conn.events():
                    if isinstance(event, ConnectionClosed):
                        return
                    if isinstance(event, ProtocolViolation):
                        self.violations.append(event)
                        continue
                    self.log.note("in", self.name, event)
                    self._route(event)
                if not data:
                    return
        finally:
            self._mark_closed()

    def _route(self, message: AnyMessage) -> None:
        if isinstance(message, Message) and message.in_reply_to is not None:
            pending = self._pending.get(message.in_reply_to)
            if pending is not None:
                if message.performative is Performative.ACK_LEDGE:
                    pending.acks.append(message)
                    if not pending.ack.done():
                        pending.ack.set_result(message)
                    return
                if message.performative is Performative.INFORM:
                    if not pending.reply.done():
                        pending.reply.set_result(message)
                    return
        if self.inbox is not None:
            self.inbox.put_nowait(Incoming(message, self))
