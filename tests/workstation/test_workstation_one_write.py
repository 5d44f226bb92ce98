"""A plan made in the server leaves with its ACK-LEDGE in one write; one that is not waits for nothing.

The workstation side is a real :class:`RobotConnection` of a real server
(embedded backend, real workers) over :func:`clamr.aio.memory.memory_streams`;
its writer is watched, so each test sees the writes themselves, not only
the lines the robot reads (which look the same whether they came in one
write or two).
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
async def watched(tmp_path: Path, **config: Any) -> AsyncIterator[tuple[WorkstationServer, ClamrClient, list[bytes]]]:
    """A started server, one connection to it, the robot's client, and every write of the workstation's side."""
    cfg = WorkstationConfig(domains_dir=make_registry(tmp_path / "domains", "endless.lisp"), concurrency=1,
                            workdir=tmp_path / "work", **config)
    server = WorkstationServer(cfg)
    await server.backend.start()
    robot_side, ws_side = memory_streams()
    writes: list[bytes] = []
    write = ws_side.writer.write

    def recording(data: bytes) -> None:
        writes.append(bytes(data))
        write(data)

    ws_side.writer.write = recording  # type: ignore[method-assign]
    conn = asyncio.ensure_future(RobotConnection(server, ws_side).run())
    client = ClamrClient(robot_side, sender="robot1", id_prefix="r1", keepalive_s=None)
    try:
        yield server, client, writes
    finally:
        await client.aclose()
        await server.close()
        if not conn.done():
            conn.cancel()
        await asyncio.wait({conn})


def forklift() -> clamr.Message:
    return clamr.request_plan(domain="forklift", problem="p1", state=FORKLIFT_STATE, tasks=FORKLIFT_TASKS)


def test_a_plan_made_in_the_server_is_written_with_its_ack_in_one_write(tmp_path: Path) -> None:
    async def body() -> None:
        # A budget no forklift plan overruns on a loaded machine: it is planned in the server.
        async with watched(tmp_path, inline_budget_ms=1000.0) as (server, client, writes):
            for _ in range(3):
                before = len(writes)
                ack, answer = await client.exchange(forklift())
                assert ack.performative is clamr.Performative.ACK_LEDGE
                assert answer.action == clamr.PLAN and answer.param("steps") == 4
                assert writes[before:] == [clamr.encode(ack) + clamr.encode(answer)]
            assert server.backend.status()["in-server-plans"] == 3

    run(body())


def test_a_plan_that_goes_to_a_worker_has_its_ack_at_once_in_a_write_of_its_own(tmp_path: Path) -> None:
    async def body() -> None:
        async with watched(tmp_path, inline_budget_ms=0.0, shutdown_grace_s=0.0) as (server, client, writes):
            ack, answer = await client.exchange(forklift())
            assert writes == [clamr.encode(ack), clamr.encode(answer)]
            # A plan that never ends: its ACK-LEDGE arrives while it is being planned.
            asked = await client.send(clamr.request_plan(domain="endless", problem="p1", state=ITEMS,
                                                         tasks=[("search-forever",)]))
            ack = await client.next_incoming(timeout=10)
            assert isinstance(ack, clamr.Message) and ack.performative is clamr.Performative.ACK_LEDGE
            assert ack.in_reply_to == asked.id and server.pipeline.in_progress == 1
            assert writes[-1] == clamr.encode(ack)

    run(body())
