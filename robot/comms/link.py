"""The robot's link to the workstation: connect, reconnect with backoff, ask.

"Both the INTERRAP architecture and the workstation try to establish a
connection to one another" (paper, Sec. 3): the robot keeps trying, with
exponential backoff, until a deadline; a dropped connection is re-made on
the next request.  Callers see one of three outcomes: the workstation's
answer, WorkstationUnreachableError, or ReplyTimeoutError.
"""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

from clamr import Message

from ..errors import CommsError, ReplyTimeoutError, WorkstationUnreachableError
from .backoff import Backoff
from .log import MessageLog
from .peer import Incoming, Peer

__all__ = ["WorkstationLink", "LinkConfig", "parse_address"]


def parse_address(text: str) -> tuple[str, int]:
    """``"127.0.0.1:7777"`` -> ``("127.0.0.1", 7777)``."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise CommsError(f"expected HOST:PORT such as 127.0.0.1:7777, found {text!r}")
    return host.strip("[]"), int(port)


@dataclass(frozen=True)
class LinkConfig:
    """How hard to try: per-attempt connect timeout, total patience, reply wait."""

    connect_timeout_s: float = 2.0
    give_up_after_s: float = 10.0
    reply_timeout_s: float = 30.0
    backoff: Backoff = field(default_factory=Backoff)


class WorkstationLink:
    """A reconnecting CLAMR client to one workstation."""

    def __init__(
        self,
        address: str,
        robot_id: str,
        config: LinkConfig | None = None,
        log: MessageLog | None = None,
        inbox: asyncio.Queue[Incoming] | None = None,
    ) -> None:
        self.host, self.port = parse_address(address)
        self.address = address
        self.robot_id = robot_id.lower()
        self.config = config or LinkConfig()
        self.log = log or MessageLog()
        self.inbox = inbox
        self.peer: Peer | None = None
        self.connects = 0
        self.failed_attempts = 0
        #: Called as ``listener(failed_attempts, error)`` after each refused or timed-out attempt.
        self.attempt_listeners: list[Callable[[int, str], None]] = []
        self._ids = itertools.count(1)
        self._lock = asyncio.Lock()

    def next_id(self) -> str:
        """A fresh message id, ``r1-1``, ``r1-2`` ... (robot1 -> r1)."""
        digits = "".join(ch for ch in self.robot_id if ch.isdigit()) or "0"
        return f"r{digits}-{next(self._ids)}"

    @property
    def connected(self) -> bool:
        return self.peer is not None and not self.peer.closed

    async def connect(self, give_up_after_s: float | None = None) -> Peer:
        """Connect (or reuse the live connection), retrying with backoff until the deadline."""
        async with self._lock:
            if self.peer is not None and not self.peer.closed:
                return self.peer
            loop = asyncio.get_running_loop()
            patience = self.config.give_up_after_s if give_up_after_s is None else give_up_after_s
            deadline = loop.time() + patience
            last_error = "no attempt made"
            for delay in self.config.backoff.delays():
                try:
                    reader, writer = await asyncio.wait_for(
                        asyncio.open_connection(self.host, self.port), self.config.connect_timeout_s
                    )
                except (TimeoutError, OSError) as exc:
                    self.failed_attempts += 1
                    last_error = str(exc) or type(exc).__name__
                    for listener in self.attempt_listeners:
                        listener(self.failed_attempts, last_error)
                    if loop.time() + delay > deadline:
                        break
                    await asyncio.sleep(delay)
                    continue
                self.connects += 1
                self.peer = Peer.over(reader, writer, f"workstation {self.address}", self.log, self.inbox)
                return self.peer
            raise WorkstationUnreachableError(
                f"expected a workstation at {self.address}, found none after {self.failed_attempts} "
                f"attempts over {patience:g} s (last error: {last_error})"
            )

    async def request(self, message: Message, timeout_s: float | None = None) -> Message:
        """Send a request and return the workstation's final INFORM.

        One retry on a fresh connection when the old one turns out dead (the
        workstation restarted between requests).  Planning has no side
        effects, so asking again is safe.
        """
        timeout = self.config.reply_timeout_s if timeout_s is None else timeout_s
        peer = await self.connect()
        try:
            return await peer.request(message, timeout)
        except ReplyTimeoutError:
            raise
        except CommsError:
            await peer.close()
        peer = await self.connect()
        return await peer.request(message, timeout)

    async def close(self) -> None:
        if self.peer is not None:
            await self.peer.close()
            self.peer = None
