"""Helpers shared by the workstation tests: a CLAMR robot client over a real socket,
registry folders built from the shipped and test domains, and SBCL skip reasons."""

from __future__ import annotations

import asyncio
import shutil
from collections.abc import Coroutine
from pathlib import Path
from typing import Any, TypeVar

import pytest
from shared_dirs import EXAMPLES

import clamr
from workstation.sbcl_image import sbcl_available

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
REPO = HERE.parent.parent
SHOP_DOMAINS = REPO / "shop" / "domains"
SHOP2_EXAMPLES = EXAMPLES

FORKLIFT_STATE = [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
                  ("at", "robot1", "node1")]
FORKLIFT_TASKS = [("unload", "robot1", "block1", "node11")]
FORKLIFT_PLAN = [
    ("!MOVE", "ROBOT1", "NODE1", "NODE6"),
    ("!PICKUP", "ROBOT1", "BLOCK1"),
    ("!MOVE", "ROBOT1", "NODE6", "NODE11"),
    ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
]
ITEMS = [("item", x) for x in "abcdefghij"]

_SBCL_OK, _SBCL_WHY = sbcl_available()
needs_sbcl = pytest.mark.skipif(not _SBCL_OK, reason=f"SBCL backends unavailable: {_SBCL_WHY}")


T = TypeVar("T")


def run(coro: Coroutine[Any, Any, T], timeout_s: float = 60.0) -> T:
    """Run CORO to its end in a new event loop, bounded so that a hung test fails instead of hanging CI."""
    async def bounded() -> T:
        return await asyncio.wait_for(coro, timeout_s)

    return asyncio.run(bounded())


def make_registry(directory: Path, *extra: str) -> Path:
    """A registry with the shipped forklift domain plus named test-data domain files."""
    directory.mkdir(parents=True, exist_ok=True)
    shutil.copy(SHOP_DOMAINS / "forklift.lisp", directory / "forklift.lisp")
    for name in extra:
        shutil.copy(DATA / name, directory / name)
    return directory


class Robot:
    """A CLAMR peer on a real TCP connection, with a timeout on every read."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, name: str = "robot1") -> None:
        self.reader, self.writer, self.name = reader, writer, name
        self.counter = 0

    @classmethod
    async def connect(cls, host: str, port: int, name: str = "robot1") -> Robot:
        reader, writer = await asyncio.open_connection(host, port, limit=8 * 1024 * 1024)
        return cls(reader, writer, name)

    def next_id(self) -> str:
        self.counter += 1
        return f"{self.name}-{self.counter}"

    async def send_raw(self, data: bytes) -> None:
        self.writer.write(data)
        await self.writer.drain()

    async def send(self, message: clamr.AnyMessage) -> None:
        await self.send_raw(clamr.encode(message))

    async def receive(self, timeout_s: float = 60.0) -> clamr.Message:
        line = await asyncio.wait_for(self.reader.readline(), timeout_s)
        assert line, "the workstation closed the connection"
        message = clamr.decode(line)
        assert isinstance(message, clamr.Message)
        return message

    def plan_request(self, domain: str = "forklift", state: Any = FORKLIFT_STATE, tasks: Any = FORKLIFT_TASKS,
                     problem: str = "example") -> clamr.Message:
        return clamr.request_plan(domain=domain, problem=problem, state=state, tasks=tasks, id=self.next_id(),
                                  sender=self.name, receiver="workstation")

    async def ask_plan(self, timeout_s: float = 60.0, **kwargs: Any) -> tuple[clamr.Message, clamr.Message]:
        """Send REQUEST PLAN; return (ACK-LEDGE, final INFORM)."""
        request = self.plan_request(**kwargs)
        await self.send(request)
        ack = await self.receive(timeout_s)
        answer = await self.receive(timeout_s)
        assert ack.performative is clamr.Performative.ACK_LEDGE and ack.in_reply_to == request.id
        assert answer.in_reply_to == request.id
        return ack, answer

    async def close(self) -> None:
        self.writer.close()
        try:
            await self.writer.wait_closed()
        except ConnectionError:
            pass


def failure_code(message: clamr.Message) -> str | None:
    """The :code of an INFORM FAILURE (None for anything else)."""
    if not message.is_failure:
        return None
    code = message.param("code")
    return str(code) if code is not None else None


def steps_of(message: clamr.Message) -> list[tuple[Any, ...]]:
    steps = clamr.plan_steps(message)
    assert steps is not None, f"expected a plan, found {clamr.encode_text(message)}"
    return steps
