"""One robot connection's logic over in-memory streams: dispatch, refusals, and who owns a plan.

The socket is not the subject here (the loopback tests in
``test_workstation_server.py`` keep it), so the robot's side is a
:class:`clamr.aio.ClamrClient` over :func:`clamr.aio.memory.memory_streams`
and the workstation side a real :class:`RobotConnection` of a real
server with its real embedded backend.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from ws_testkit import FORKLIFT_STATE, FORKLIFT_TASKS, ITEMS, make_registry, run

import clamr
from clamr.aio import ClamrClient
from clamr.aio.memory import memory_streams
from workstation import WorkstationConfig, WorkstationServer
from workstation.server import RobotConnection


@asynccontextmanager
async def connected(tmp_path: Path, **config: Any) -> AsyncIterator[tuple[WorkstationServer, ClamrClient,
                                                                          asyncio.Task[None]]]:
    """A started server (backend only, no listening socket), one connection to it, and the robot's client."""
    cfg = WorkstationConfig(domains_dir=make_registry(tmp_path / "domains", "endless.lisp"), concurrency=1,
                            workdir=tmp_path / "work", **config)
    server = WorkstationServer(cfg)
    await server.backend.start()
    robot_side, ws_side = memory_streams()
    conn = asyncio.ensure_future(RobotConnection(server, ws_side).run())
    client = ClamrClient(robot_side, sender="robot1", id_prefix="r1", keepalive_s=None)
    try:
        yield server, client, conn
    finally:
        await client.aclose()
        await server.close()
        if not conn.done():
            conn.cancel()
        await asyncio.wait({conn})


def plan(**params: Any) -> clamr.Message:
    params.setdefault("state", FORKLIFT_STATE)
    params.setdefault("tasks", FORKLIFT_TASKS)
    return clamr.request_plan(domain=params.pop("domain", "forklift"), problem="p1", **params)


def test_status_unsupported_acts_and_bad_frames_are_answered_without_a_socket(tmp_path: Path) -> None:
    async def body() -> None:
        async with connected(tmp_path) as (_server, client, _conn):
            status = await client.request(clamr.query_status())
            assert status.action == clamr.STATUS and status.param("backend") == clamr.Symbol("embedded")
            dance = await client.request(clamr.request("DANCE"))
            assert dance.is_failure and dance.param("code") == clamr.Symbol("unsupported")
            client.stream.writer.write(b"(REQUEST :id r1-9 :action\n")
            bad = await client.next_incoming(timeout=10)
            assert isinstance(bad, clamr.Message) and bad.param("code") == clamr.Symbol("bad-request")
            _ack, answer = await client.exchange(plan())
            assert answer.action == clamr.PLAN and answer.param("steps") == 4

    run(body())


def test_a_cancelled_connection_ends_cancelled_and_the_pipeline_still_answers_its_plan(tmp_path: Path) -> None:
    async def body() -> None:
        async with connected(tmp_path, shutdown_grace_s=0.0) as (server, client, conn):
            message = await client.send(plan(domain="endless", state=ITEMS, tasks=[("search-forever",)]))
            ack = await client.next_incoming(timeout=10)
            assert isinstance(ack, clamr.Message) and ack.performative is clamr.Performative.ACK_LEDGE
            assert server.pipeline.in_progress == 1
            conn.cancel()
            await asyncio.wait({conn})
            assert conn.cancelled()  # its finally waited for the plan, and let the cancellation through
            assert server.pipeline.in_progress == 1  # the plan is the pipeline's, not the connection's
            await server.close()  # no grace: the plan is cancelled, and still answered
            answer = await client.next_incoming(timeout=10)
            assert isinstance(answer, clamr.Message) and answer.in_reply_to == message.id
            assert answer.param("code") == clamr.Symbol("shutting-down")
            assert server.pipeline.in_progress == 0

    run(body())
