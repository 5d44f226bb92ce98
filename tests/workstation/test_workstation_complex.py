"""The workstation refuses complex messages, saying why, in reply to them (real loopback sockets).

A SEQUENCE or CONDITIONAL is work for a robot: the workstation drives no
robot and holds no beliefs to test a condition against.  The refusal answers
the message's own id, so a peer waiting on it (``python -m clamr send``) gets
the reason instead of a timeout, and the connection stays up.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from ws_testkit import Robot, failure_code, make_registry

import clamr
from workstation import WorkstationConfig, running_workstation


def test_sequence_and_conditional_are_refused_in_reply_with_the_reason(tmp_path: Path) -> None:
    async def body() -> None:
        config = WorkstationConfig(domains_dir=make_registry(tmp_path / "domains"), concurrency=1)
        async with running_workstation(config) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            status = clamr.query_status(id="q-in")
            for message in (clamr.Sequence((status,), id="s-1", sender="robot1"),
                            clamr.Conditional(clamr.from_plain(("holding", "robot1", "nothing")), status,
                                              id="c-1", sender="robot1")):
                await robot.send(message)
                answer = await robot.receive()
                assert answer.in_reply_to == message.id and failure_code(answer) == "unsupported", answer
                reason = str(answer.param("reason"))
                assert f"found a {type(message).__name__.upper()}" in reason
                assert "holds no beliefs to test a CONDITIONAL against" in reason
                assert "send complex messages to a robot" in reason
            # Without an id there is nothing to reply to: the same reason comes unsolicited.
            await robot.send(clamr.Sequence((status,), sender="robot1"))
            unsolicited = await robot.receive()
            assert unsolicited.in_reply_to is None and failure_code(unsolicited) == "unsupported"
            _, plan = await robot.ask_plan()  # the connection is still up
            assert clamr.plan_steps(plan) is not None
            await robot.close()

    asyncio.run(asyncio.wait_for(body(), 120))
