"""The asyncio helpers over real loopback TCP."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any, TypeVar

import pytest

import clamr
from clamr import ClamrConnectionClosed, ClamrTimeout, ConnectionClosed, Message, ProtocolViolation, RemoteProtocolError
from clamr.aio import ClamrClient, ClamrServer, ClamrStream, serve

T = TypeVar("T")
STEPS = [("!MOVE", "ROBOT1", "NODE1", "NODE6"), ("!PICKUP", "ROBOT1", "BLOCK1")]


def run(coro: Coroutine[Any, Any, T]) -> T:
    async def bounded() -> T:
        return await asyncio.wait_for(coro, 20.0)

    return asyncio.run(bounded())


async def handlers_end(server: ClamrServer) -> None:
    """Wait until every connection the server is serving has ended (closed, streams forgotten)."""
    if server.handlers:
        await asyncio.wait(server.handlers)


async def start(handler: Callable[[ClamrStream], Awaitable[None]], **kwargs: Any) -> tuple[ClamrServer, int]:
    server = await serve(handler, "127.0.0.1", 0, **kwargs)
    return server, server.port


async def planner(stream: ClamrStream, hold: asyncio.Event | None = None) -> None:
    """A tiny workstation: ACK every REQUEST PLAN, then INFORM its plan; answer the rest with FAILURE.

    A PLAN with ``:hold t`` is answered only once ``hold`` is set, in its own task, so later requests
    overtake it.
    """
    n = 0
    held: set[asyncio.Task[None]] = set()

    async def answer_when_released(event: Message, reply_id: str) -> None:
        assert hold is not None
        await hold.wait()
        await stream.send(clamr.inform_plan(event, STEPS, id=reply_id))

    async for event in stream:
        if isinstance(event, ProtocolViolation):
            await stream.send(clamr.inform_failure(None, reason=str(event), sender="workstation"))
            continue
        assert isinstance(event, Message)
        n += 1
        if event.action_name == "PLAN":
            await stream.send(clamr.acknowledge(event, id=f"ws-{n}a"))
            if event.param("hold") is not None:
                held.add(asyncio.ensure_future(answer_when_released(event, f"ws-{n}b")))
                continue
            await stream.send(clamr.inform_plan(event, STEPS, id=f"ws-{n}b"))
        elif clamr.states.request_kind(event) is not None:
            await stream.send(clamr.inform_failure(event, reason=f"cannot {event.action_name}", id=f"ws-{n}f"))
    for task in held:
        task.cancel()


def plan_request(**extra: Any) -> Message:
    return clamr.request_plan(domain="forklift", problem="example", state=[("at", "robot1", "node1")],
                              tasks=[("unload", "robot1", "block1", "node11")], **extra)


def test_request_returns_the_final_reply_correlated_by_id() -> None:
    async def main() -> None:
        hold = asyncio.Event()
        server, port = await start(lambda stream: planner(stream, hold))
        async with server, await ClamrClient.connect("127.0.0.1", port, sender="robot1", receiver="workstation",
                                             id_prefix="r1") as client:
            replies = await client.exchange(plan_request())
            assert [r.performative.value for r in replies] == ["ACK-LEDGE", "INFORM"]
            assert replies[1].in_reply_to == clamr.Symbol("r1-1")
            assert replies[1].receiver == clamr.Symbol("robot1")
            assert clamr.plan_steps(replies[1]) == STEPS
            # Three at once, answered out of order (the held one first in, last out).
            slow = asyncio.ensure_future(client.request(plan_request(hold=clamr.Symbol("t"))))
            fast1, fast2 = await asyncio.gather(client.request(plan_request()), client.request(plan_request()))
            assert not slow.done()
            hold.set()
            assert [r.in_reply_to for r in (await slow, fast1, fast2)] == [clamr.Symbol(f"r1-{i}") for i in (2, 3, 4)]
            assert not client.connection.awaiting

    run(main())


def test_failures_are_returned_or_raised() -> None:
    async def main() -> None:
        server, port = await start(planner)
        async with server, await ClamrClient.connect("127.0.0.1", port) as client:
            reply = await client.request(clamr.request("DANCE"))
            assert reply.is_failure and reply.params["reason"] == "cannot DANCE"
            with pytest.raises(clamr.RequestFailed, match="cannot DANCE") as info:
                await client.request(clamr.request("DANCE"), raise_on_failure=True)
            assert isinstance(info.value.reply, Message)
            with pytest.raises(ValueError, match="expected a request"):
                await client.exchange(Message("INFORM"))

    run(main())


def test_a_request_times_out_and_the_connection_stays_usable() -> None:
    async def ack_only(stream: ClamrStream) -> None:
        async for event in stream:
            if isinstance(event, Message) and event.action_name == "SLOW":
                await stream.send(clamr.acknowledge(event))
            elif isinstance(event, Message):
                await stream.send(clamr.acknowledge(event))
                await stream.send(Message("INFORM", in_reply_to=event.id, action="DONE"))

    async def main() -> None:
        server, port = await start(ack_only)
        async with server, await ClamrClient.connect("127.0.0.1", port) as client:
            with pytest.raises(ClamrTimeout, match=r"final reply to c-1 within 0.2 s, found 1 replies"):
                await client.request(clamr.request("SLOW"), timeout=0.2)
            done = await client.request(clamr.request("QUICK"))
            assert done.action_name == "DONE"

    run(main())


def test_a_peer_breaking_the_order_fails_the_request_with_the_reason() -> None:
    async def rude(stream: ClamrStream) -> None:
        async for event in stream:
            if isinstance(event, Message):
                # INFORM before ACK-LEDGE: write raw bytes, our own Connection would refuse it.
                stream.writer.write(clamr.encode(Message("INFORM", in_reply_to=event.id, action="DONE")))

    async def main() -> None:
        server, port = await start(rude)
        async with server, await ClamrClient.connect("127.0.0.1", port) as client:
            with pytest.raises(RemoteProtocolError, match="OUT_OF_ORDER.*expects ACK-LEDGE or FAILURE"):
                await client.request(clamr.request("X"))

    run(main())


def test_unsolicited_messages_go_to_incoming() -> None:
    async def chatty(stream: ClamrStream) -> None:
        await stream.send(clamr.signal("block-arrived", sender="ramp"))
        stream.writer.write(b"(garbage\n")
        await stream.send(clamr.query_status(id="ws-1"))
        async for _event in stream:
            pass

    async def main() -> None:
        server, port = await start(chatty)
        async with server, await ClamrClient.connect("127.0.0.1", port, sender="robot1") as client:
            sig = await client.next_incoming(timeout=5)
            assert isinstance(sig, Message) and sig.action_name == "SIGNAL"
            bad = await client.next_incoming(timeout=5)
            assert isinstance(bad, ProtocolViolation) and bad.kind is clamr.ViolationKind.MALFORMED
            query = await client.next_incoming(timeout=5)
            assert isinstance(query, Message) and query.id == clamr.Symbol("ws-1")
            sent = await client.send(clamr.inform_status(query, {"at": "node1"}))
            assert sent.sender == clamr.Symbol("robot1")
            assert not client.connection.owed
            with pytest.raises(ClamrTimeout):
                await client.next_incoming(timeout=0.05)

    run(main())


def test_keepalive_holds_an_idle_connection_open_past_the_read_timeout() -> None:
    outcome: list[str] = []
    ended = asyncio.Queue[str]()

    async def watch(stream: ClamrStream) -> None:
        try:
            async for _ in stream:
                pass
            ended.put_nowait("closed")
        except ClamrTimeout as exc:
            ended.put_nowait(f"timeout: {exc}")

    async def main() -> None:
        server, port = await start(watch, read_timeout_s=0.5)
        async with server:
            async with await ClamrClient.connect("127.0.0.1", port, keepalive_s=0.05):
                # Idle, but keep-alives flow: the handler must not end within 2.4 read timeouts.
                with pytest.raises(TimeoutError):
                    outcome.append(await asyncio.wait_for(ended.get(), 1.2))
            outcome.append(await asyncio.wait_for(ended.get(), 10))
            assert outcome == ["closed"]
            async with await ClamrClient.connect("127.0.0.1", port, keepalive_s=None):
                # Idle and silent: the server gives up on its own.
                outcome.append(await asyncio.wait_for(ended.get(), 10))
            assert outcome[1] == "timeout: expected data within 0.5 s, found silence"

    run(main())


def test_close_fails_pending_requests_both_ways() -> None:
    async def hang_up(stream: ClamrStream) -> None:
        await stream.next_event()
        await stream.aclose()

    arrived = asyncio.Event()

    async def silent(stream: ClamrStream) -> None:
        async for _ in stream:
            arrived.set()

    async def main() -> None:
        server, port = await start(hang_up)
        async with server, await ClamrClient.connect("127.0.0.1", port) as client:
            with pytest.raises(ClamrConnectionClosed, match="closed by the peer"):
                await client.request(clamr.request("X"))
            with pytest.raises(ClamrConnectionClosed):
                await client.request(clamr.request("Y"))
            assert isinstance(await client.next_incoming(timeout=1), ConnectionClosed)
        server, port = await start(silent)
        async with server:
            client = await ClamrClient.connect("127.0.0.1", port)
            pending = asyncio.ensure_future(client.request(clamr.request("X")))
            await arrived.wait()  # the request is out and read: only its reply is pending
            await client.aclose()
            await client.aclose()  # idempotent
            with pytest.raises(ClamrConnectionClosed, match="closed by us"):
                await pending
            with pytest.raises(ClamrConnectionClosed):
                await client.stream.send(Message("INFORM"))

    run(main())


def test_concurrent_writers_never_interleave_lines() -> None:
    big = "x" * 100_000

    async def flood(stream: ClamrStream) -> None:
        await asyncio.gather(*(stream.send(Message("INFORM", id=i, params={"s": big})) for i in range(40)))
        await stream.aclose()

    async def main() -> None:
        server, port = await start(flood)
        async with server:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            data = await reader.read()
            writer.close()
            await writer.wait_closed()
        lines = data.split(b"\n")
        assert lines[-1] == b"" and len(lines) == 41
        ids = sorted(clamr.decode(line).id for line in lines[:-1])  # type: ignore[type-var]
        assert ids == list(range(40))

    run(main())


def test_server_reports_bad_frames_and_keeps_serving() -> None:
    async def main() -> None:
        server, port = await start(planner, max_line_bytes=1000)
        async with server:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(b"x" * 5000 + b"\n" + b"#.(evil)\n" + clamr.encode(plan_request(id="r9")))
            got = [clamr.decode(await reader.readline()) for _ in range(4)]
            writer.close()
            await writer.wait_closed()
        reasons = [m.params.get("reason", "") for m in got if isinstance(m, Message)]
        assert "LINE_TOO_LONG" in str(reasons[0]) and "reader macros" in str(reasons[1])
        assert [m.performative.value for m in got[2:]] == ["ACK-LEDGE", "INFORM"]  # type: ignore[union-attr]

    run(main())


def test_server_close_ends_every_connection_and_survives_bad_handlers(caplog: pytest.LogCaptureFixture) -> None:
    waiting = asyncio.Event()

    async def broken(stream: ClamrStream) -> None:
        event = await stream.next_event()
        if isinstance(event, Message) and event.action_name == "CRASH":
            raise RuntimeError("handler bug")
        waiting.set()
        await asyncio.Event().wait()  # never set: the handler waits until the server cancels it

    async def main() -> None:
        server, port = await start(broken)
        crash = await ClamrClient.connect("127.0.0.1", port)
        with pytest.raises(ClamrConnectionClosed):
            await crash.request(clamr.request("CRASH"))
        await crash.aclose()
        await handlers_end(server)
        idle = await ClamrClient.connect("127.0.0.1", port)
        await idle.send(Message("INFORM"))
        await waiting.wait()
        assert server.connections == 1 and server.host == "127.0.0.1"

        await server.aclose()
        assert server.connections == 0
        assert isinstance(await idle.next_incoming(timeout=5), ConnectionClosed)
        await idle.aclose()

    with caplog.at_level("ERROR", logger="clamr.aio"):
        run(main())
    assert "handler bug" in caplog.text


def test_connect_failures_are_errors() -> None:
    async def main() -> None:
        server, port = await start(planner)
        await server.aclose()
        with pytest.raises(OSError):
            await ClamrClient.connect("127.0.0.1", port)

    run(main())


def test_observer_sees_every_message_in_and_out_but_no_violations_or_keepalives() -> None:
    async def noisy(stream: ClamrStream) -> None:
        stream.writer.write(b"\n(garbage\n")  # a keep-alive and a bad frame: not messages
        await stream.send(clamr.signal("ramp-free", sender="ramp"))
        await planner(stream)

    async def main() -> None:
        server, port = await start(noisy)
        seen: list[tuple[str, str, str | None]] = []

        def observe(direction: str, message: clamr.AnyMessage) -> None:
            assert isinstance(message, Message)
            seen.append((direction, message.performative.value, message.action_name))

        async with server, await ClamrClient.connect("127.0.0.1", port, observer=observe) as client:
            assert isinstance(await client.next_incoming(timeout=5), ProtocolViolation)
            await client.request(plan_request())
        assert seen == [("in", "INFORM", "SIGNAL"), ("out", "REQUEST", "PLAN"), ("in", "ACK-LEDGE", None),
                        ("in", "INFORM", "PLAN")]

    run(main())


def test_a_peer_that_stops_reading_is_dropped_after_the_write_timeout() -> None:
    outcome: list[str] = []
    big = "x" * 500_000

    gave_up = asyncio.Event()

    async def pusher(stream: ClamrStream) -> None:
        try:
            for i in range(200):  # bounded: the socket buffers fill long before this
                await stream.send(Message("INFORM", id=i, params={"s": big}))
            outcome.append("never blocked")
        except ClamrConnectionClosed as exc:
            outcome.append(str(exc))
        outcome.append(f"closed={stream.closed}")
        gave_up.set()

    async def main() -> None:
        server, port = await start(pusher, write_timeout_s=0.3)
        async with server:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            await asyncio.wait_for(gave_up.wait(), 10)  # never read; wait for the server to give up
            writer.close()
        assert outcome[0] == "expected the peer to read within 0.3 s, found it stalled; dropped it"
        assert outcome[1] == "closed=True"

    run(main())


def test_abort_wakes_a_blocked_reader_and_server_lists_its_streams() -> None:
    ended: list[object] = []
    entered = asyncio.Event()

    async def waiter(stream: ClamrStream) -> None:
        entered.set()
        ended.append(await stream.next_event())

    async def main() -> None:
        server, port = await start(waiter)
        async with server:
            client = await ClamrClient.connect("127.0.0.1", port, keepalive_s=None)
            await entered.wait()
            (stream,) = server.streams
            stream.abort()
            assert stream.closed
            assert isinstance(await client.next_incoming(timeout=5), ConnectionClosed)
            assert client.closed
            await client.aclose()
            await handlers_end(server)
            assert server.streams == () and server.connections == 0
        assert len(ended) == 1 and isinstance(ended[0], ConnectionClosed)

    run(main())


def test_close_stops_listening_and_aclose_grace_lets_handlers_finish() -> None:
    outcome: list[str] = []

    async def tracked(stream: ClamrStream) -> None:
        try:
            await planner(stream)
            outcome.append("finished")
        except asyncio.CancelledError:
            outcome.append("cancelled")
            raise

    async def main() -> None:
        server, port = await start(tracked)
        client = await ClamrClient.connect("127.0.0.1", port)
        server.close()
        with pytest.raises(OSError):
            await ClamrClient.connect("127.0.0.1", port)
        assert clamr.plan_steps(await client.request(plan_request())) == STEPS  # still served

        # The client hangs up while aclose() is in its grace period (gather starts aclose first).
        await asyncio.gather(server.aclose(grace_s=10), client.aclose())
        assert outcome == ["finished"]
        server, port = await start(tracked)
        client = await ClamrClient.connect("127.0.0.1", port)
        await client.request(plan_request())
        await server.aclose(grace_s=0.1)  # the client stays: its handler is cancelled
        assert outcome == ["finished", "cancelled"]
        await client.aclose()

    run(main())


def test_on_incoming_callback_and_a_client_over_a_server_stream() -> None:
    """CLAMR peers are symmetric: the server side wraps its stream in a ClamrClient to ask the robot."""
    server_got: list[object] = []
    answers: list[Message] = []
    got_two = asyncio.Event()

    def server_incoming(event: object) -> None:
        server_got.append(event)
        if len(server_got) == 2:
            got_two.set()

    async def asker(stream: ClamrStream) -> None:
        peer = ClamrClient(stream, sender="workstation", id_prefix="ws", keepalive_s=None,
                           on_incoming=server_incoming)
        try:
            answers.append(await peer.request(clamr.query_status(), timeout=5))
            await peer.wait_closed()
            assert peer.closed
        finally:
            await peer.aclose()

    async def main() -> None:
        server, port = await start(asker)
        client_got: asyncio.Queue[object] = asyncio.Queue()
        async with server:
            client = await ClamrClient.connect("127.0.0.1", port, sender="robot1", on_incoming=client_got.put_nowait)
            query = await asyncio.wait_for(client_got.get(), 5)
            assert isinstance(query, Message) and query.id == clamr.Symbol("ws-1")
            assert query.sender == clamr.Symbol("workstation")
            await client.send(clamr.inform_status(query, {"at": "node1"}))
            await client.send(clamr.signal("ramp-free"))
            assert client.incoming.empty()  # the callback took everything
            assert not client.closed
            await client.aclose()
            assert client.closed
            await asyncio.wait_for(got_two.wait(), 10)
        assert answers[0].action_name == "STATUS" and answers[0].param("at") == clamr.Symbol("node1")
        signal, closed = server_got
        assert isinstance(signal, Message) and signal.action_name == "SIGNAL"
        assert isinstance(closed, ConnectionClosed)

    run(main())
