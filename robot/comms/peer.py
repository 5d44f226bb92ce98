"""One CLAMR conversation with a peer, either direction, in the robot's terms.

The stream handling (read loop, write lock, reply correlation) is
:class:`clamr.aio.ClamrClient`'s; this adapter only adds what the robot
needs on top: a name for the logs, every message in and out noted in the
:class:`MessageLog`, unsolicited messages (requests from the peer,
signals) put in the inbox the CPL reads together with the peer to answer,
and the robot's error types (:class:`CommsError`, :class:`ReplyTimeoutError`).
A peer that authenticated carries its :class:`~clamr.identity.Identity`,
which the CPL checks every message's ``:sender`` against.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from clamr import (
    AnyMessage,
    ClamrConnectionClosed,
    ClamrTimeout,
    Conditional,
    LocalProtocolError,
    Message,
    ProtocolViolation,
    RemoteProtocolError,
    Sequence,
)
from clamr.aio import ClamrClient, ClamrStream, Direction
from clamr.aio.stream import ByteReader
from clamr.aio.tls import tls_failure
from clamr.connection import Event
from clamr.identity import Identity

from ..errors import CommsError, ReplyTimeoutError
from .log import MessageLog

__all__ = ["Peer", "Incoming", "LinkLostError", "ReadRecord"]


class LinkLostError(CommsError):
    """The connection closed (or was found closed) before the answer came: asking again may work."""


@dataclass(frozen=True)
class Incoming:
    """A message the peer sent on its own initiative, with the peer to answer.

    A line the peer got wrong arrives as the :class:`ProtocolViolation` the
    connection made of it, so that the CPL can answer it with an error.
    """

    message: AnyMessage | ProtocolViolation
    peer: Peer


class ReadRecord:
    """The connection's reader, recording what it read: how many reads returned bytes, and when the last did.

    It stands between the CLAMR stream and the asyncio reader and passes
    every read through unchanged.  Whoever judges a peer by its silence
    (the fleet's leases) compares :attr:`reads` before and after letting
    the event loop turn: a peer whose bytes were waiting anywhere (in the
    kernel, in the asyncio reader) has been read in between, one that was
    silent has not.  Nothing here peeks at the asyncio reader's internals
    or at the socket, so it behaves the same on every platform.
    """

    def __init__(self, reader: ByteReader) -> None:
        self._reader = reader
        #: Reads that returned bytes so far (end of stream is no read).
        self.reads = 0
        #: The event loop's time of the last read that returned bytes; None before the first.
        self.last_read_at: float | None = None

    async def read(self, n: int = -1) -> bytes:
        data = await self._reader.read(n)
        if data:
            self.reads += 1
            self.last_read_at = asyncio.get_running_loop().time()
        return data


class Peer:
    """A connected CLAMR peer: send messages, await replies, collect the rest in the inbox.

    Reading starts at once.  Messages and protocol violations from the peer
    (lines the :class:`clamr.Connection` refused) reach the inbox; a bad line
    is answered there, never silently dropped.
    """

    def __init__(
        self,
        stream: ClamrStream,
        name: str,
        log: MessageLog,
        inbox: asyncio.Queue[Incoming] | None = None,
        identity: Identity | None = None,
    ) -> None:
        self.name = name
        #: The robots this peer proved it speaks for (its token or its client certificate); None: unbound,
        #: any ``:sender`` is taken at its word.  The CPL refuses a message claiming anyone else.
        self.identity = identity
        self.log = log
        self.inbox = inbox
        #: Messages received on this connection so far (a link that answered once was working).
        self.messages_in = 0
        #: Messages put in the inbox so far (its reader compares it with what it has taken out).
        self.messages_queued = 0
        #: What this connection's reader has read (see :class:`ReadRecord`).
        self.record = ReadRecord(stream.reader)
        stream.reader = self.record
        stream.observer = self._observe
        self.client = ClamrClient(stream, keepalive_s=None, on_incoming=self._incoming)

    @classmethod
    def over(
        cls,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        name: str,
        log: MessageLog,
        inbox: asyncio.Queue[Incoming] | None = None,
    ) -> Peer:
        """A peer over a freshly opened reader/writer pair."""
        return cls(ClamrStream(reader, writer), name, log, inbox)

    @property
    def closed(self) -> bool:
        return self.client.closed

    @property
    def tls_failure(self) -> str | None:
        """Why the connection's TLS ended it (a refused client certificate, ...), if that is what happened."""
        error = self.client.stream.read_error
        return tls_failure(error) if error is not None else None

    def _observe(self, direction: Direction, message: AnyMessage) -> None:
        if direction == "in":
            self.messages_in += 1
        self.log.note(direction, self.name, message)

    def _incoming(self, event: Event) -> None:
        if self.inbox is not None and isinstance(event, (Message, Sequence, Conditional, ProtocolViolation)):
            self.inbox.put_nowait(Incoming(event, self))
            self.messages_queued += 1

    async def send(self, message: AnyMessage) -> None:
        """Write one message (raises CommsError when the link is down)."""
        if self.closed:
            raise CommsError(f"{self.name}: expected an open connection, found it closed")
        try:
            await self.client.send(message)
        except LocalProtocolError as exc:
            raise CommsError(f"{self.name}: refused to send an illegal message: {exc}") from exc
        except ClamrConnectionClosed as exc:
            raise CommsError(f"{self.name}: write failed: {exc}") from exc

    async def request(self, message: Message, timeout_s: float) -> Message:
        """Send a request and return the reply that closes it.

        The conversation rules decide which reply that is: the INFORM after
        the ACK-LEDGE for a REQUEST, the ACK-LEDGE (accepted) or an INFORM
        (declined) for an OFFER, an INFORM FAILURE at any point.
        """
        return (await self.exchange(message, timeout_s))[-1]

    async def exchange(self, message: Message, timeout_s: float) -> list[Message]:
        """Send a request and return every reply to it, in order, the closing one last (see :meth:`request`)."""
        if message.id is None:
            raise CommsError("expected a request with an :id, found none")
        if self.closed:
            raise LinkLostError(f"{self.name}: expected an open connection, found it closed")
        try:
            return await self.client.exchange(message, timeout=timeout_s)
        except ClamrTimeout:
            raise ReplyTimeoutError(
                f"{self.name}: expected an answer to {message.id} within {timeout_s:g} s, found none"
            ) from None
        except LocalProtocolError as exc:
            raise CommsError(f"{self.name}: refused to send an illegal message: {exc}") from exc
        except ClamrConnectionClosed as exc:
            raise LinkLostError(f"{self.name}: connection closed before the answer: {exc}") from exc
        except RemoteProtocolError as exc:
            raise CommsError(f"{self.name}: the peer broke the conversation rules: {exc}") from exc

    async def close(self) -> None:
        await self.client.aclose()

    async def wait_closed(self) -> None:
        await self.client.wait_closed()
