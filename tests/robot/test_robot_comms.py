"""The comms module: backoff, reconnecting, and giving up with a reason (real sockets)."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import socket
from collections.abc import Iterator

import pytest

from clamr import decode
from robot.comms import Backoff, LinkConfig, MessageLog, WorkstationLink, parse_address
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
