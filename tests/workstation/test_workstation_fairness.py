"""Planner slots and the queue shared fairly between senders, over real loopback sockets.

A real server in this process, real TCP clients, real worker processes. A
"flooder" sends searches that never end (``endless``) from one ``:sender``,
over more than one connection; another robot then asks for the forklift
plan. Every wait is on an event (an answer, or a STATUS figure reaching a
value), never on a fixed delay.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from ws_testkit import FORKLIFT_PLAN, ITEMS, Robot, failure_code, make_registry, run, steps_of

import clamr
from workstation import WorkstationConfig, running_workstation
from workstation.limits import Dispatcher

HANG: dict[str, Any] = dict(domain="endless", state=ITEMS, tasks=[("search-forever",)])

#: How long one test's event loop may run before it fails instead of hanging (ws_testkit.run).
RUN_BOUND_S = 150.0


@pytest.fixture
def domains(tmp_path: Path) -> Path:
    return make_registry(tmp_path / "domains", "endless.lisp")


def config(domains: Path, **kw: Any) -> WorkstationConfig:
    kw.setdefault("concurrency", 2)
    kw.setdefault("timeout_s", 60.0)
    return WorkstationConfig(domains_dir=domains, **kw)


async def status(robot: Robot) -> clamr.Message:
    query = clamr.query_status(id=robot.next_id(), sender=robot.name)
    await robot.send(query)
    while True:
        reply = await robot.receive()
        if reply.in_reply_to == query.id:
            return reply


async def until_status(robot: Robot, ok: Callable[[clamr.Message], bool], what: str,
                       timeout_s: float = 60.0) -> clamr.Message:
    """Ask STATUS until ``ok`` holds for the answer (polling the server's own figures)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        reply = await status(robot)
        if ok(reply):
            return reply
        assert loop.time() < deadline, f"expected {what} within {timeout_s} s; last STATUS: {clamr.encode_text(reply)}"
        await asyncio.sleep(0.05)  # well inside the 50 messages a second a connection may send


async def flood(robots: list[Robot], count: int, sender: str = "flooder") -> list[clamr.Message]:
    """``count`` endless requests from ``sender``, spread over ``robots``; waits for every ACK-LEDGE."""
    sent = []
    for i in range(count):
        robot = robots[i % len(robots)]
        request = clamr.request_plan(id=f"{sender}-{i}", sender=sender, receiver="workstation", problem="p", **HANG)
        await robot.send(request)
        sent.append(request)
    return sent


async def read_all(robot: Robot, into: list[tuple[str, clamr.Message]], label: str) -> None:
    """Record every message ``robot`` receives, in arrival order, until its connection ends."""
    while True:
        try:
            line = await robot.reader.readline()
        except ConnectionError:
            return
        if not line:
            return
        message = clamr.decode(line)
        assert isinstance(message, clamr.Message)
        into.append((label, message))


def test_one_sender_over_several_connections_holds_at_most_its_share_of_the_slots(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains)) as ws:
            links = [await Robot.connect(ws.host, ws.port, "flooder") for _ in range(3)]
            await flood(links, 6)
            observer = await Robot.connect(ws.host, ws.port, "observer")
            # Two slots; the flooder may hold one (all but one), so five of its six wait.
            reply = await until_status(observer, lambda s: s.param("queued") == 5, "five flood requests queued")
            assert reply.param("in-flight") == 1 and reply.param("senders") == 1
            assert ws.server.dispatcher.holding("robot flooder") == 1
            robot2 = await Robot.connect(ws.host, ws.port, "robot2")
            _, answer = await robot2.ask_plan(timeout_s=30)
            assert steps_of(answer) == FORKLIFT_PLAN  # the free slot was there for it: not busy, not queued
            after = await status(observer)
            assert after.param("queued") == 5 and after.param("in-flight") == 1  # the flood still waits
            for robot in (*links, observer, robot2):
                await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_robot_with_nothing_queued_is_served_before_the_flooders_backlog(domains: Path) -> None:
    async def body() -> None:
        # One slot: the flooder's search holds it until its 1.5 s limit, four more of its requests wait.
        async with running_workstation(config(domains, concurrency=1, timeout_s=1.5, inline_budget_ms=0)) as ws:
            links = [await Robot.connect(ws.host, ws.port, "flooder") for _ in range(2)]
            arrivals: list[tuple[str, clamr.Message]] = []
            readers = [asyncio.ensure_future(read_all(link, arrivals, "flooder")) for link in links]
            await flood(links, 5)
            observer = await Robot.connect(ws.host, ws.port, "observer")
            await until_status(observer, lambda s: s.param("queued") == 4, "four flood requests queued")
            robot2 = await Robot.connect(ws.host, ws.port, "robot2")
            readers.append(asyncio.ensure_future(read_all(robot2, arrivals, "robot2")))
            asked = robot2.plan_request()
            await robot2.send(asked)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 60
            while not any(label == "robot2" and m.in_reply_to == asked.id and m.performative is not
                          clamr.Performative.ACK_LEDGE for label, m in arrivals):
                assert loop.time() < deadline, "expected robot2's plan"
                await asyncio.sleep(0.02)
            finals = [(label, m) for label, m in arrivals if m.performative is not clamr.Performative.ACK_LEDGE]
            # Only the search that held the slot when robot2 asked was answered before robot2.
            assert [label for label, _ in finals] == ["flooder", "robot2"]
            assert failure_code(finals[0][1]) == "timeout"
            assert steps_of(finals[1][1]) == FORKLIFT_PLAN
            for robot in (*links, observer, robot2):
                await robot.close()
            for reader in readers:
                reader.cancel()

    run(body(), RUN_BOUND_S)


def test_a_full_queue_makes_room_for_a_robot_with_nothing_queued(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=1, queue_limit=4, timeout_s=1.5,
                                              inline_budget_ms=0)) as ws:
            flooder = await Robot.connect(ws.host, ws.port, "flooder")
            arrivals: list[tuple[str, clamr.Message]] = []
            readers = [asyncio.ensure_future(read_all(flooder, arrivals, "flooder"))]
            sent = await flood([flooder], 6)  # one runs, four wait, the sixth finds no place
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 60

            def final(request_id: Any) -> clamr.Message | None:
                for _, m in arrivals:
                    if m.in_reply_to == request_id and m.performative is not clamr.Performative.ACK_LEDGE:
                        return m
                return None

            while final(sent[5].id) is None:
                assert loop.time() < deadline, "expected the sixth flood request to be refused"
                await asyncio.sleep(0.02)
            assert failure_code(final(sent[5].id)) == "busy"  # type: ignore[arg-type]
            robot2 = await Robot.connect(ws.host, ws.port, "robot2")
            readers.append(asyncio.ensure_future(read_all(robot2, arrivals, "robot2")))
            asked = robot2.plan_request()
            await robot2.send(asked)
            # The flooder's newest waiting request gives robot2 its place; robot2 is served next.
            while final(sent[4].id) is None:
                assert loop.time() < deadline, "expected the flooder's newest request to give up its place"
                await asyncio.sleep(0.02)
            displaced = final(sent[4].id)
            assert displaced is not None and failure_code(displaced) == "busy"
            assert "another robot" in str(displaced.param("reason"))
            while final(asked.id) is None:
                assert loop.time() < deadline, "expected robot2's plan"
                await asyncio.sleep(0.02)
            assert steps_of(final(asked.id)) == FORKLIFT_PLAN  # type: ignore[arg-type]
            assert ws.server.dispatcher.displaced == 1
            for robot in (flooder, robot2):
                await robot.close()
            for reader in readers:
                reader.cancel()

    run(body(), RUN_BOUND_S)


def test_closing_a_connection_drops_its_queued_requests_and_frees_its_worker(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=1, inline_budget_ms=0)) as ws:
            pool = ws.server.backend.pool  # type: ignore[attr-defined]
            (pid,) = pool.pids()
            flooder = await Robot.connect(ws.host, ws.port, "flooder")
            await flood([flooder], 3)
            observer = await Robot.connect(ws.host, ws.port, "observer")
            await until_status(observer, lambda s: s.param("queued") == 2 and s.param("in-flight") == 1,
                               "one flood request running and two queued")
            await flooder.close()
            # Queued ones at once, the running one after the resend window: its worker is killed, not waited for.
            reply = await until_status(observer, lambda s: s.param("dropped") == 3, "the three requests dropped")
            assert reply.param("queued") == 0
            await until_status(observer, lambda s: s.param("in-flight") == 0, "the slot free again")
            # The one slot is free: a plan that must go to a worker comes well inside the 60 s limit.
            _, answer = await observer.ask_plan(timeout_s=30)
            assert steps_of(answer) == FORKLIFT_PLAN
            assert pid not in pool.pids()  # the worker of the cancelled search was killed and replaced
            assert ws.server.stats.failures == 0  # nothing was sent for the dropped requests
            await observer.close()

    run(body(), RUN_BOUND_S)


def test_a_request_dropped_with_its_connection_is_planned_when_asked_again(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=1, inline_budget_ms=0)) as ws:
            lost = await Robot.connect(ws.host, ws.port, "robot1")
            await flood([lost], 1, sender="robot1")  # holds the slot
            asked = lost.plan_request()
            await lost.send(asked)
            observer = await Robot.connect(ws.host, ws.port, "observer")
            await until_status(observer, lambda s: s.param("queued") == 1, "the forklift request queued")
            await lost.close()
            await until_status(observer, lambda s: s.param("dropped") == 2 and s.param("in-flight") == 0,
                               "both requests dropped")
            again = await Robot.connect(ws.host, ws.port, "robot1")
            await again.send(asked)  # the same :sender and :id on a new connection
            ack = await again.receive()
            assert ack.performative is clamr.Performative.ACK_LEDGE
            answer = await again.receive(timeout_s=30)
            assert steps_of(answer) == FORKLIFT_PLAN
            assert ws.server.status()["answers-joined"] == 0  # planned anew: nothing stale was kept for it
            await again.close()
            await observer.close()

    run(body(), RUN_BOUND_S)


def _connect_from(source: str, host: str, port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind((source, 0))
    sock.settimeout(30)
    sock.connect((host, port))
    return sock


def _read_line(sock: socket.socket) -> bytes:
    data = b""
    while not data.endswith(b"\n"):
        chunk = sock.recv(4096)
        if not chunk:
            break
        data += chunk
    return data


def test_connections_are_capped_across_all_addresses(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, max_connections=3)) as ws:
            loop = asyncio.get_running_loop()
            # Three connections from two loopback addresses: the per-address cap (16) is far away.
            kept = [await loop.run_in_executor(None, _connect_from, source, ws.host, ws.port)
                    for source in ("127.0.0.1", "127.0.0.2", "127.0.0.2")]
            for sock in kept:  # each is being served: a STATUS is answered on it
                sock.sendall(clamr.encode(clamr.query_status(id="q", sender="robot1")))
                assert b":action status" in (await loop.run_in_executor(None, _read_line, sock)).lower()
            extra = await loop.run_in_executor(None, _connect_from, "127.0.0.3", ws.host, ws.port)
            line = await loop.run_in_executor(None, _read_line, extra)
            refusal = clamr.decode(line)
            assert isinstance(refusal, clamr.Message) and failure_code(refusal) == "limit"
            assert "at most 3 connections" in str(refusal.param("reason"))
            assert await loop.run_in_executor(None, extra.recv, 100) == b""  # then closed
            extra.close()
            assert ws.server.over_cap == 1
            kept.pop().close()
            await until_open(ws, 2)
            again = await Robot.connect(ws.host, ws.port, "robot2")
            _, answer = await again.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN
            await again.close()
            for sock in kept:
                sock.close()

    run(body(), RUN_BOUND_S)


async def until_open(ws: Any, count: int) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + 30
    while ws.server.open_connections != count:
        assert loop.time() < deadline, f"expected {count} open connections, found {ws.server.open_connections}"
        await asyncio.sleep(0.01)


def test_the_dispatcher_leaves_one_slot_to_other_senders_and_serves_the_one_holding_fewest() -> None:
    async def body() -> None:
        dispatcher = Dispatcher(concurrency=4, queue_limit=10)
        assert dispatcher.sender_slots == 3
        started: list[str] = []
        gates: dict[str, asyncio.Event] = {}

        async def job(name: str) -> str:
            started.append(name)
            gates[name] = asyncio.Event()
            await gates[name].wait()
            return name

        tasks: dict[str, asyncio.Task[str]] = {}

        def submit(sender: str, name: str) -> None:
            tasks[name] = asyncio.ensure_future(dispatcher.run(lambda: job(name), sender))

        async def finish(name: str) -> None:
            gates[name].set()
            await tasks[name]
            await asyncio.sleep(0)  # the task a freed slot went to starts its job

        for i in range(5):
            submit("a", f"a{i}")
        await asyncio.sleep(0)
        assert started == ["a0", "a1", "a2"] and dispatcher.queued == 2  # a holds three of four slots
        for i in range(3):
            submit("b", f"b{i}")
        await asyncio.sleep(0)
        assert started[-1] == "b0" and dispatcher.queued == 4  # the fourth slot was there for b
        await finish("a0")
        assert started[-1] == "b1"  # b holds fewer slots (1 against 2): served before a's backlog
        await finish("a1")
        assert started[-1] == "a3"  # now a holds fewer (1 against 2)
        tasks["a4"].cancel()  # a queued request whose task is cancelled leaves the queue
        await asyncio.sleep(0)
        await finish("a2")
        assert started[-1] == "b2" and dispatcher.queued == 0
        for task in tasks.values():
            task.cancel()
        await asyncio.gather(*tasks.values(), return_exceptions=True)
        assert dispatcher.running == 0 and dispatcher.queued == 0 and dispatcher.senders() == 0

    run(body(), RUN_BOUND_S)


def test_the_sharing_options_have_defaults_and_are_checked() -> None:
    from workstation.cli import build_parser, config_from_args
    from workstation.errors import SetupError

    default = config_from_args(build_parser().parse_args([]))
    assert default.max_connections == 256 and default.sender_slots is None
    given = config_from_args(build_parser().parse_args(["--max-connections", "5", "--sender-slots", "2"]))
    assert given.max_connections == 5 and given.sender_slots == 2
    for flag in ("--max-connections", "--sender-slots"):
        with pytest.raises(SetupError, match=f"expected {flag} of at least 1, found 0"):
            config_from_args(build_parser().parse_args([flag, "0"]))
    assert Dispatcher(1, 4).sender_slots == 1 and Dispatcher(2, 4).sender_slots == 1
    assert Dispatcher(4, 4, sender_slots=9).sender_slots == 4


def test_a_newcomer_with_a_free_slot_starts_at_once_even_when_the_queue_is_full() -> None:
    async def body() -> None:
        dispatcher = Dispatcher(concurrency=2, queue_limit=2)
        gate = asyncio.Event()

        async def job() -> None:
            await gate.wait()

        flood = [asyncio.ensure_future(dispatcher.run(job, "a")) for _ in range(3)]
        await asyncio.sleep(0)
        assert dispatcher.running == 1 and dispatcher.queued == 2  # a at its share, the queue full
        newcomer = asyncio.ensure_future(dispatcher.run(job, "b"))
        await asyncio.sleep(0)
        assert dispatcher.running == 2 and dispatcher.queued == 2 and dispatcher.displaced == 0
        gate.set()
        await asyncio.gather(newcomer, *flood)
        assert dispatcher.running == 0 and dispatcher.senders() == 0

    run(body(), RUN_BOUND_S)
