"""The comms module: backoff, reconnecting, and giving up with a reason (real sockets)."""

from __future__ import annotations

import asyncio
import itertools
import socket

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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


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
    async def scenario() -> None:
        link = WorkstationLink(f"127.0.0.1:{free_port()}", "robot1",
                               LinkConfig(give_up_after_s=1.0, backoff=Backoff(initial_s=0.01, max_s=0.02, jitter=0)))
        with pytest.raises(WorkstationUnreachableError, match=r"expected a workstation at 127\.0\.0\.1:\d+, found none after \d+ attempts"):
            await link.connect()
        assert link.failed_attempts >= 3

    asyncio.run(scenario())


def test_robot_started_before_the_workstation_connects_when_it_comes_up() -> None:
    port = free_port()

    async def scenario() -> None:
        link = WorkstationLink(f"127.0.0.1:{port}", "robot1",
                               LinkConfig(give_up_after_s=20, backoff=Backoff(initial_s=0.05, max_s=0.2)))
        planner = WorkstationPlanner(link)
        asking = asyncio.ensure_future(planner.plan(REQUEST))
        await asyncio.sleep(0.5)
        assert not asking.done()
        async with running_workstation(WorkstationConfig(planner="embedded", port=port)):
            steps = await asyncio.wait_for(asking, 30)
        assert steps[0] == ("!MOVE", "ROBOT1", "NODE1", "NODE6") and len(steps) == 4
        assert link.failed_attempts >= 1 and link.connects == 1
        await link.close()

    asyncio.run(scenario())


def test_reconnects_after_the_workstation_restarts() -> None:
    port = free_port()

    async def scenario() -> None:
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

    asyncio.run(scenario())
