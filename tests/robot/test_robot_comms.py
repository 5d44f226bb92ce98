"""The comms module: backoff, reconnecting, and giving up with a reason (real sockets)."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import re
import socket
from collections.abc import Iterator

import pytest

from clamr import decode
from robot.comms import Backoff, LinkConfig, MessageLog, WorkstationLink, parse_address, parse_addresses
from robot.errors import CommsError, WorkstationUnreachableError
from robot.lpl.provider import WorkstationPlanner
from robot.lpl.request import PlanRequest
from workstation import WorkstationConfig, running_workstation

REQUEST = PlanRequest(
    "FORKLIFT", "EXAMPLE",
    (("FREE", "NODE11"), ("BLOCKLOC", "BLOCK1", "NODE6"), ("HOLDING", "ROBOT1", "NOTHING"), ("AT", "ROBOT1", "NODE1")),
    (("UNLOAD", "ROBOT1", "BLOCK1", "NODE11"),),
)


@contextlib.contextmanager
def reserved_port() -> Iterator[int]:
    """A loopback port that refuses connections and stays ours for the whole block.

    Probing for a free port and releasing it races with every other test
    binding port 0.  Instead this binds port 0 (the kernel picks, we read the
    real port back) with SO_REUSEADDR and never listens: a connect is
    refused, another process's bind without SO_REUSEADDR fails and bind(0)
    is not handed this port, yet the server under test (asyncio's
    start_server sets SO_REUSEADDR) can listen on it, and listen again after
    a restart, while the placeholder holds it.
    """
    with socket.socket() as held:
        held.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        held.bind(("127.0.0.1", 0))
        yield int(held.getsockname()[1])


def test_backoff_grows_caps_and_is_seeded() -> None:
    b = Backoff(initial_s=0.1, factor=2, max_s=1.0, jitter=0.0)
    assert list(itertools.islice(b.delays(), 6)) == [0.1, 0.2, 0.4, 0.8, 1.0, 1.0]
    j = Backoff(jitter=0.2, seed=7)
    assert list(itertools.islice(j.delays(), 5)) == list(itertools.islice(Backoff(jitter=0.2, seed=7).delays(), 5))
    assert all(0.8 * 0.05 <= d <= 1.2 * 2.0 for d in itertools.islice(j.delays(), 20))


@pytest.mark.parametrize("text", ["nowhere", "host:", ":80", "host:99999", "host:port"])
def test_parse_address_rejects(text: str) -> None:
    with pytest.raises(CommsError, match="expected HOST:PORT"):
        parse_address(text)


def test_unreachable_workstation_gives_up_after_several_attempts() -> None:
    async def scenario(port: int) -> None:
        link = WorkstationLink(f"127.0.0.1:{port}", "robot1",
                               LinkConfig(give_up_after_s=1.0, backoff=Backoff(initial_s=0.01, max_s=0.02, jitter=0)))
        expected = r"expected a workstation at 127\.0\.0\.1:\d+, found none after \d+ attempts"
        with pytest.raises(WorkstationUnreachableError, match=expected):
            await link.connect()
        assert link.failed_attempts >= 3

    with reserved_port() as port:
        asyncio.run(scenario(port))


def test_robot_started_before_the_workstation_connects_when_it_comes_up() -> None:
    async def scenario(port: int) -> None:
        link = WorkstationLink(f"127.0.0.1:{port}", "robot1",
                               LinkConfig(give_up_after_s=20, backoff=Backoff(initial_s=0.05, max_s=0.2)))
        planner = WorkstationPlanner(link)
        refused_twice = asyncio.Event()
        link.attempt_listeners.append(lambda failed, _error: refused_twice.set() if failed >= 2 else None)
        asking = asyncio.ensure_future(planner.plan(REQUEST))
        # The robot is refused and keeps retrying: two failed attempts, and still asking.
        second_refusal = asyncio.ensure_future(refused_twice.wait())
        await asyncio.wait({second_refusal, asking}, timeout=30, return_when=asyncio.FIRST_COMPLETED)
        assert second_refusal.done(), f"expected two refused connection attempts, found {link.failed_attempts}"
        assert not asking.done()
        async with running_workstation(WorkstationConfig(planner="embedded", port=port)):
            steps = await asyncio.wait_for(asking, 30)
        assert steps[0] == ("!MOVE", "ROBOT1", "NODE1", "NODE6") and len(steps) == 4
        assert link.failed_attempts >= 1 and link.connects == 1
        await link.close()

    with reserved_port() as port:
        asyncio.run(scenario(port))


def test_reconnects_after_the_workstation_restarts() -> None:
    async def scenario(port: int) -> None:
        log = MessageLog()
        link = WorkstationLink(f"127.0.0.1:{port}", "robot1",
                               LinkConfig(give_up_after_s=20, backoff=Backoff(initial_s=0.05, max_s=0.2)), log)
        planner = WorkstationPlanner(link)
        async with running_workstation(WorkstationConfig(planner="embedded", port=port)):
            assert len(await planner.plan(REQUEST)) == 4
        async with running_workstation(WorkstationConfig(planner="embedded", port=port)):
            assert len(await planner.plan(REQUEST)) == 4
        assert link.connects == 2
        ids = [decode(r.text).id for r in log.records if r.direction == "out"]
        assert len(ids) >= 2 and len(set(ids)) == len(ids)  # fresh ids, never reused
        await link.close()

    with reserved_port() as port:
        asyncio.run(scenario(port))


@contextlib.contextmanager
def unanswering_port() -> Iterator[int]:
    """A loopback port whose connects hang until they time out, like a dead host's.

    A listening socket with a backlog of 0 takes one connection into its
    queue (made here and never accepted); the kernel drops every later SYN,
    so a client's connect waits until its own timeout.
    """
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(0)
        port = int(listener.getsockname()[1])
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            yield port


def test_parse_addresses_takes_a_comma_separated_list() -> None:
    assert parse_addresses("127.0.0.1:7777, ws2:7778") == [("127.0.0.1", 7777), ("ws2", 7778)]
    with pytest.raises(CommsError, match="comma-separated list"):
        parse_addresses("127.0.0.1:7777,,ws2:7778")
    with pytest.raises(CommsError, match="expected HOST:PORT"):
        parse_addresses("127.0.0.1:7777,ws2")


def test_while_it_waits_the_robot_says_so_and_gives_true_figures_when_it_gives_up() -> None:
    async def scenario(port: int) -> None:
        lines: list[str] = []
        link = WorkstationLink(f"127.0.0.1:{port}", "robot1",
                               LinkConfig(give_up_after_s=1.0, backoff=Backoff(initial_s=0.05, max_s=0.2, jitter=0)),
                               notify=lines.append)
        loop = asyncio.get_running_loop()
        started = loop.time()
        with pytest.raises(WorkstationUnreachableError) as info:
            await link.connect()
        spent = loop.time() - started
        pattern = (rf"workstation 127\.0\.0\.1:{port} unreachable \(connection refused\); "
                   r"retrying, attempt (\d+), next in (\d+\.\d) s")
        progress = [re.fullmatch(pattern, line) for line in lines]
        assert progress and all(progress), lines
        assert [int(m.group(1)) for m in progress if m] == list(range(2, len(progress) + 2))
        message = str(info.value)
        found = re.search(r"found none after (\d+) attempts over (\d+\.\d) s \(last error: connection refused\)",
                          message)
        assert found, message
        assert int(found.group(1)) == len(progress) + 1 == link.failed_attempts
        assert abs(float(found.group(2)) - spent) < 0.2  # the time really spent, not the patience allowed

    with reserved_port() as port:
        asyncio.run(scenario(port))


def test_a_dead_first_workstation_costs_one_connect_timeout_then_the_next_one_answers() -> None:
    async def scenario(dead: int) -> None:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            lines: list[str] = []
            link = WorkstationLink(f"127.0.0.1:{dead},{ws.host}:{ws.port}", "robot1",
                                   LinkConfig(connect_timeout_s=0.5, give_up_after_s=10), notify=lines.append)
            planner = WorkstationPlanner(link)
            loop = asyncio.get_running_loop()
            started = loop.time()
            assert len(await planner.plan(REQUEST)) == 4
            assert loop.time() - started < 0.5 + 3.0  # one connect timeout, and a few seconds at most
            assert lines == [f"workstation 127.0.0.1:{dead} (no answer within 0.5 s) unreachable; "
                             f"using {ws.host}:{ws.port}"]
            # The one that answered is tried first from now on: losing the link costs no timeout again.
            assert link.peer is not None and link.failed_attempts == 1
            await link.peer.close()
            assert len(await planner.plan(REQUEST)) == 4
            assert link.failed_attempts == 1 and len(lines) == 1 and link.connects == 2
            await link.close()

    with unanswering_port() as dead:
        asyncio.run(scenario(dead))


def test_every_workstation_of_the_list_is_tried_in_each_attempt() -> None:
    async def scenario(first: int, second: int) -> None:
        lines: list[str] = []
        link = WorkstationLink(f"127.0.0.1:{first},127.0.0.1:{second}", "robot1",
                               LinkConfig(give_up_after_s=0.3, backoff=Backoff(initial_s=0.05, max_s=0.1, jitter=0)),
                               notify=lines.append)
        with pytest.raises(WorkstationUnreachableError, match=r"expected a workstation at any of 127\.0\.0\.1:\d+,"):
            await link.connect()
        assert lines[0].startswith(f"workstations 127.0.0.1:{first} (connection refused), "
                                   f"127.0.0.1:{second} (connection refused) unreachable; retrying, attempt 2")
        assert link.failed_attempts == 2 * (len(lines) + 1)

    with reserved_port() as first, reserved_port() as second:
        asyncio.run(scenario(first, second))
