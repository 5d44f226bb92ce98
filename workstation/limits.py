"""Per-connection caps: a token bucket for the message rate, a dispatcher for concurrency."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from typing import TypeVar

from workstation.errors import BusyError

__all__ = ["TokenBucket", "Dispatcher"]

T = TypeVar("T")


class TokenBucket:
    """Allows ``rate_per_s`` messages a second on average, ``burst`` at once."""

    def __init__(self, rate_per_s: float, burst: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.rate_per_s = rate_per_s
        self.burst = float(burst)
        self.tokens = float(burst)
        self.clock = clock
        self.stamp = clock()

    def allow(self) -> bool:
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate_per_s)
        self.stamp = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class Dispatcher:
    """Runs at most ``concurrency`` jobs at once with at most ``queue_limit`` waiting.

    A job that finds every slot and every queue place taken is refused at
    once with :class:`BusyError` rather than left to wait without bound.
    """

    def __init__(self, concurrency: int, queue_limit: int) -> None:
        self.concurrency = concurrency
        self.queue_limit = queue_limit
        self._slots = asyncio.Semaphore(concurrency)
        self.running = 0
        self.queued = 0

    async def run(self, job: Callable[[], Awaitable[T]]) -> T:
        if self.running >= self.concurrency and self.queued >= self.queue_limit:
            raise BusyError(
                f"expected a free planner slot or queue place, found all {self.concurrency} slots busy and "
                f"{self.queued} requests queued (limit {self.queue_limit}); retry in a moment"
            )
        self.queued += 1
        try:
            await self._slots.acquire()
        finally:
            self.queued -= 1
        self.running += 1
        try:
            return await job()
        finally:
            self.running -= 1
            self._slots.release()
