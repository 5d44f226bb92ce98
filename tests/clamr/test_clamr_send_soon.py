"""``ClamrStream.send_soon``: a held message leaves with the next send, or alone two loop passes later.

Over a real TCP connection on loopback (the robot's side a plain socket
reader), with the server side's writes watched to see how many there were.
"""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any, TypeVar

import pytest

import clamr
from clamr.aio import ClamrStream

T = TypeVar("T")


def run(coro: Coroutine[Any, Any, T]) -> T:
    async def bounded() -> T:
        return await asyncio.wait_for(coro, 30.0)

    return asyncio.run(bounded())


REQUEST = clamr.request_plan(domain="forklift", problem="p", state=[("at", "r", "n")], tasks=[("go", "r")],
                             id="r1", sender="robot1")


async def pair() -> tuple[ClamrStream, asyncio.StreamReader, asyncio.StreamWriter, list[bytes], asyncio.Server]:
    """A server-side ClamrStream (its writes recorded) and the peer's raw socket, with REQUEST already read."""
    accepted: asyncio.Future[ClamrStream] = asyncio.get_running_loop().create_future()

    async def on_connect(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        accepted.set_result(ClamrStream(reader, writer))

    server = await asyncio.start_server(on_connect, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    stream = await accepted
    writes: list[bytes] = []
    write = stream.writer.write

    def recording(data: bytes) -> None:
        writes.append(bytes(data))
        write(data)

    stream.writer.write = recording  # type: ignore[method-assign]
    writer.write(clamr.encode(REQUEST))
    await writer.drain()
    assert isinstance(await stream.next_event(), clamr.Message)
    return stream, reader, writer, writes, server


def test_a_held_message_goes_with_the_next_send_in_one_write() -> None:
    async def body() -> None:
        stream, reader, writer, writes, server = await pair()
        ack = clamr.acknowledge(REQUEST, id="w1", sender="ws")
        answer = clamr.inform_failure(REQUEST, reason="no-plan: none", id="w2", sender="ws", code="no-plan")
        stream.send_soon(ack)
        assert writes == []  # held
        await stream.send(answer)
        assert writes == [clamr.encode(ack) + clamr.encode(answer)]
        assert await reader.readline() == clamr.encode(ack)
        assert await reader.readline() == clamr.encode(answer)
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        assert len(writes) == 1  # nothing left to flush
        writer.close()
        await stream.aclose()
        server.close()

    run(body())


def test_a_held_message_alone_is_written_two_loop_passes_later() -> None:
    async def body() -> None:
        stream, reader, writer, writes, server = await pair()
        ack = clamr.acknowledge(REQUEST, id="w1", sender="ws")
        stream.send_soon(ack)
        await asyncio.sleep(0)
        assert writes == []
        await asyncio.sleep(0)
        assert writes == [clamr.encode(ack)]
        assert await asyncio.wait_for(reader.readline(), 10) == clamr.encode(ack)
        writer.close()
        await stream.aclose()
        server.close()

    run(body())


def test_closing_writes_what_is_held_first_and_an_illegal_message_is_refused_at_once() -> None:
    async def body() -> None:
        stream, reader, writer, writes, server = await pair()
        with pytest.raises(clamr.LocalProtocolError):
            stream.send_soon(clamr.acknowledge(clamr.query_status(id="never-asked"), id="w0", sender="ws"))
        ack = clamr.acknowledge(REQUEST, id="w1", sender="ws")
        stream.send_soon(ack)
        await stream.aclose()
        assert writes == [clamr.encode(ack)]
        assert await asyncio.wait_for(reader.readline(), 10) == clamr.encode(ack)
        assert await asyncio.wait_for(reader.read(), 10) == b""
        writer.close()
        server.close()

    run(body())
