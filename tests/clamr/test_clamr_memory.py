"""Connection logic over the in-memory stream pair, where a socket is not the subject.

The same :class:`~clamr.aio.ClamrStream` code runs as over TCP (its reader
is a real ``asyncio.StreamReader``); what is tested here is what the stream,
the client and the server's per-connection task *do*: timeouts, a peer that
stops reading, aborts, and cancellation that reaches its owner.
"""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any, TypeVar

import pytest

import clamr
from clamr import ClamrConnectionClosed, ClamrTimeout, ConnectionClosed, Message
from clamr.aio import ClamrClient, ClamrServer, ClamrStream
from clamr.aio.memory import MemoryWriter, memory_streams

T = TypeVar("T")


def run(coro: Coroutine[Any, Any, T]) -> T:
    async def bounded() -> T:
        return await asyncio.wait_for(coro, 20.0)

    return asyncio.run(bounded())


def test_messages_cross_both_ways_and_a_client_correlates_replies() -> None:
    async def answer(stream: ClamrStream) -> None:
        async for event in stream:
            assert isinstance(event, Message)
            await stream.send(clamr.acknowledge(event, id="ws-1"))
            await stream.send(clamr.inform_status(event, {"at": "node1"}, id="ws-2"))

    async def main() -> None:
        robot, ws = memory_streams()
        served = asyncio.ensure_future(answer(ws))
        async with ClamrClient(robot, sender="robot1", keepalive_s=None) as client:
            replies = await client.exchange(clamr.query_status())
        assert [r.performative.value for r in replies] == ["ACK-LEDGE", "INFORM"]
        assert replies[1].param("at") == clamr.Symbol("node1")
        await asyncio.wait_for(served, 5)  # the client's close reached the other side as end of file
        assert ws.peername == "memory-a" and robot.peername == "memory-b"

    run(main())


def test_a_silent_peer_times_the_read_out() -> None:
    async def main() -> None:
        a, _b = memory_streams(read_timeout_s=0.05)
        with pytest.raises(ClamrTimeout, match="expected data within 0.05 s, found silence"):
            await a.next_event()

    run(main())


def test_a_peer_that_stops_reading_is_dropped_after_the_write_timeout() -> None:
    async def main() -> None:
        a, b = memory_streams(write_timeout_s=0.05)
        assert isinstance(a.writer, MemoryWriter)
        a.writer.stall()
        with pytest.raises(ClamrConnectionClosed, match="read within 0.05 s, found it stalled"):
            await a.send(Message("INFORM", params={"s": "x" * 1000}))
        assert a.closed
        assert isinstance(await b.next_event(), ConnectionClosed)  # aborted: what was held back never arrives
        with pytest.raises(ClamrConnectionClosed):
            await a.send(Message("INFORM"))

    run(main())


def test_a_stalled_peer_that_resumes_in_time_gets_everything() -> None:
    async def main() -> None:
        a, b = memory_streams(write_timeout_s=10)
        assert isinstance(a.writer, MemoryWriter)
        a.writer.stall()
        sending = asyncio.ensure_future(a.send(Message("INFORM", id=1)))
        await asyncio.sleep(0)  # one loop pass: the write is held, the drain waits
        assert not sending.done() and a.writer.get_write_buffer_size() > 0
        a.writer.resume()
        await sending
        event = await b.next_event()
        assert isinstance(event, Message) and event.id == 1

    run(main())


def test_abort_wakes_readers_on_both_sides() -> None:
    async def main() -> None:
        a, b = memory_streams()
        waiting = [asyncio.ensure_future(s.next_event()) for s in (a, b)]
        await asyncio.sleep(0)
        a.abort()
        assert [type(await w) for w in waiting] == [ConnectionClosed, ConnectionClosed]

    run(main())


def test_closing_the_server_cancels_a_handler_and_the_cancellation_is_not_swallowed() -> None:
    entered = asyncio.Event()
    saw: list[str] = []

    async def forever(stream: ClamrStream) -> None:
        entered.set()
        try:
            await asyncio.Event().wait()
        except asyncio.CancelledError:
            saw.append("cancelled")
            raise

    async def main() -> None:
        server = ClamrServer()
        robot, ws = memory_streams()
        task = server.accept(forever, ws)
        await entered.wait()
        assert server.connections == 1 and server.streams == (ws,)
        await server.aclose()
        assert task.cancelled()  # the task ends cancelled: the finally blocks let it through
        assert saw == ["cancelled"] and ws.closed and server.connections == 0
        assert isinstance(await robot.next_event(), ConnectionClosed)

    run(main())


def test_a_client_closing_while_its_own_task_is_cancelled_ends_cancelled() -> None:
    async def main() -> None:
        a, _b = memory_streams()
        client = ClamrClient(a, keepalive_s=0.01)

        async def close_slowly() -> None:
            # Cancelled while aclose() waits for the helper tasks: the caller must see its cancellation.
            await client.aclose()
            await asyncio.Event().wait()

        closer = asyncio.ensure_future(close_slowly())
        await asyncio.sleep(0)
        closer.cancel()
        with pytest.raises(asyncio.CancelledError):
            await closer
        assert client.closed

    run(main())
