"""A robot agent in this process, serving peers on a real loopback socket, and a peer to talk to it."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from typing import Any

from clamr import AnyMessage, Message, Performative, decode, encode
from robot.agent import AgentConfig, RobotAgent


class Client:
    """One peer connection: send messages, read the replies one line at a time (60 s per read)."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    async def send(self, message: AnyMessage) -> None:
        self.writer.write(encode(message))
        await self.writer.drain()

    async def receive(self) -> Message:
        line = await asyncio.wait_for(self.reader.readline(), 60)
        got = decode(line)
        assert isinstance(got, Message)
        return got

    async def ask(self, message: AnyMessage) -> Message:
        """Send a request; return its final answer (after the ACK-LEDGE, if one comes)."""
        await self.send(message)
        answer = await self.receive()
        if answer.performative is Performative.ACK_LEDGE:
            answer = await self.receive()
        assert answer.in_reply_to == message.id, answer
        return answer


def with_robot(body: Callable[[RobotAgent, Client], Awaitable[None]], **config: Any) -> None:
    """Run ``body`` against a serving robot (onboard planner, no workstation) and shut it down after."""
    async def scenario() -> None:
        config.setdefault("onboard_fallback", True)
        agent = RobotAgent(AgentConfig(listen="127.0.0.1:0", **config))
        bound = await agent.start()
        assert bound is not None
        reader, writer = await asyncio.open_connection(*bound)
        serving = asyncio.ensure_future(agent.serve(lambda outcome: None, idle_exit_s=30))
        try:
            await body(agent, Client(reader, writer))
        finally:
            agent.cpl.shutdown_requested.set()
            await asyncio.wait_for(serving, 60)
            writer.close()
            await agent.close()

    asyncio.run(asyncio.wait_for(scenario(), 120))
