"""``serve(handed_from=...)``: connections accepted by someone else, handed over as descriptors, over real sockets.

The test is the other process: it listens on loopback, accepts, and sends
each accepted socket down a real Unix socket pair with :func:`hand_over`;
the server serves it as one it accepted itself (caps, TLS handshake) and
counts it (handed, ended) through ``on_tally``.
"""

from __future__ import annotations

import asyncio
import socket

from test_clamr_aio import run
from tls_certs import Pki

import clamr
from clamr import Message
from clamr.aio import ClamrServer, ClamrStream, serve
from clamr.aio.server import hand_over, handoff_channel
from clamr.aio.tls import client_context, server_context
from clamr.testing import fill_handoff_channel


async def acknowledge_all(stream: ClamrStream) -> None:
    """Every message is answered with an ACK-LEDGE (enough to see that the connection is served)."""
    async for event in stream:
        if isinstance(event, Message):
            await stream.send(clamr.acknowledge(event, id=f"ack-{event.id}", sender="ws"))


class Acceptor:
    """The handing side: a real listening socket, each connection it accepts sent down the channel."""

    def __init__(self) -> None:
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.setblocking(False)
        self.port = int(self.listener.getsockname()[1])
        self.ours, self.theirs = handoff_channel()

    async def hand_next(self) -> None:
        connection, _ = await asyncio.get_running_loop().sock_accept(self.listener)
        with connection:
            assert hand_over(self.ours, connection)

    def close(self) -> None:
        for sock in (self.listener, self.ours, self.theirs):
            sock.close()


class Tally:
    """``on_tally``'s figures, with an event to wait for a given one."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, int]] = []
        self.changed = asyncio.Event()

    def __call__(self, handed: int, ended: int) -> None:
        self.seen.append((handed, ended))
        self.changed.set()

    async def reach(self, figures: tuple[int, int]) -> None:
        while not self.seen or self.seen[-1] != figures:
            self.changed.clear()
            await self.changed.wait()


async def ask(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, request_id: str) -> Message:
    writer.write(clamr.encode(clamr.query_status(id=request_id, sender="tester")))
    await writer.drain()
    answer = clamr.decode(await reader.readline())
    assert isinstance(answer, Message)
    return answer


def test_a_handed_socket_is_served_as_an_accepted_one_capped_and_counted() -> None:
    async def body() -> None:
        acceptor, tally = Acceptor(), Tally()
        server: ClamrServer = await serve(acknowledge_all, "127.0.0.1", acceptor.port, handed_from=acceptor.theirs,
                                          on_tally=tally, max_per_host=1, name="ws")
        try:
            assert server.sockets == () and (server.host, server.port) == ("127.0.0.1", acceptor.port)
            first = await asyncio.open_connection("127.0.0.1", acceptor.port)
            await acceptor.hand_next()
            answer = await ask(*first, "q-1")
            assert answer.performative is clamr.Performative.ACK_LEDGE and str(answer.id) == "ack-q-1"
            await tally.reach((1, 0))
            # A second connection from the same address is over max_per_host: refused with a reason, counted ended.
            second_reader, second_writer = await asyncio.open_connection("127.0.0.1", acceptor.port)
            await acceptor.hand_next()
            refusal = clamr.decode(await second_reader.readline())
            assert isinstance(refusal, Message) and refusal.is_failure and str(refusal.param("code")) == "limit"
            assert await second_reader.read() == b""
            second_writer.close()
            await tally.reach((2, 1))
            assert server.refused == 1
            first[1].close()
            await tally.reach((2, 2))
        finally:
            await server.aclose()
            acceptor.close()

    run(body())


def test_the_end_of_the_channel_stops_the_taking_and_the_server_closes_cleanly() -> None:
    async def body() -> None:
        acceptor = Acceptor()
        server = await serve(acknowledge_all, "127.0.0.1", acceptor.port, handed_from=acceptor.theirs)
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", acceptor.port)
            await acceptor.hand_next()
            assert (await ask(reader, writer, "q-1")).performative is clamr.Performative.ACK_LEDGE
            acceptor.ours.close()  # the handing process gone: the connection already here goes on
            assert (await ask(reader, writer, "q-2")).performative is clamr.Performative.ACK_LEDGE
            closer = asyncio.ensure_future(server.serve_forever())
            await server.aclose()
            await asyncio.wait_for(closer, 5)
            assert await reader.read() == b""
            writer.close()
        finally:
            acceptor.listener.close()

    run(body())


def test_hand_over_never_waits_for_a_full_or_closed_channel() -> None:
    ours, theirs = handoff_channel()
    try:
        assert fill_handoff_channel(ours) > 0  # nobody reads: the channel fills, and the send says so at once
        theirs.close()
        assert fill_handoff_channel(ours) == 0  # the reader gone
    finally:
        ours.close()
        theirs.close()


def test_the_tls_handshake_of_a_handed_socket_happens_in_the_server(pki: Pki) -> None:
    """A TLS client is served; a plain one's failed handshake never reaches the handler and is counted ended."""
    async def body() -> None:
        acceptor, tally = Acceptor(), Tally()
        server = await serve(acknowledge_all, "127.0.0.1", acceptor.port, handed_from=acceptor.theirs,
                             on_tally=tally, ssl=server_context(pki.server_cert, pki.server_key),
                             ssl_handshake_timeout_s=5.0)
        try:
            plain_reader, plain_writer = await asyncio.open_connection("127.0.0.1", acceptor.port)
            await acceptor.hand_next()
            plain_writer.write(clamr.encode(clamr.query_status(id="plain", sender="tester")))
            await plain_writer.drain()
            try:
                leftover = await plain_reader.read()  # at most a TLS alert, then the end
            except ConnectionError:
                leftover = b""
            assert b"ACK-LEDGE" not in leftover
            plain_writer.close()
            await tally.reach((1, 1))
            assert server.connections == 0
            secure, _ = await asyncio.gather(  # the handshake needs the server: hand over meanwhile
                asyncio.open_connection("127.0.0.1", acceptor.port, ssl=client_context(pki.ca),
                                        server_hostname="localhost"),
                acceptor.hand_next())
            assert (await ask(*secure, "q-tls")).performative is clamr.Performative.ACK_LEDGE
            assert tally.seen[-1] == (2, 1)
            secure[1].close()
            await tally.reach((2, 2))
        finally:
            await server.aclose()
            acceptor.close()

    run(body())
