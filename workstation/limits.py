"""Caps: a token bucket for each connection's message rate, a fair dispatcher for the planner slots.

The slots and the queue are shared between *senders* (the authenticated
robot, or with authentication off the request's ``:sender``), not between
connections or requests, so that one robot flooding the workstation, over
as many connections as it likes, cannot starve another:

- one sender holds at most ``sender_slots`` slots at once (by default all
  but one), so a slot is left for a robot that has nothing running;
- a free slot goes to the waiting sender that holds the fewest slots, ties
  to the one whose turn came longest ago (round robin), so a robot with
  nothing queued is served before a flooding sender's backlog;
- when the queue is full, a newcomer takes the place of the newest request
  of the sender with the longest queue, if that queue is longer than the
  newcomer's by two or more (that request is answered ``busy``); else the
  newcomer is refused ``busy``. Under contention every sender's share of
  the queue thus tends to the same size.
"""

from __future__ import annotations

import asyncio
import collections
import itertools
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


class _Waiter:
    """One queued request: its sender and the future that starts it (or refuses it)."""

    __slots__ = ("sender", "future")

    def __init__(self, sender: str, future: asyncio.Future[None]) -> None:
        self.sender = sender
        self.future = future


class Dispatcher:
    """Runs at most ``concurrency`` jobs at once, shared fairly between senders (see the module docstring).

    A job that can neither start nor be queued is refused at once with
    :class:`BusyError` rather than left to wait without bound. A queued job
    whose task is cancelled leaves the queue; a running one frees its slot.
    """

    def __init__(self, concurrency: int, queue_limit: int, sender_slots: int | None = None) -> None:
        self.concurrency = concurrency
        self.queue_limit = queue_limit
        #: Slots one sender may hold at once.
        self.sender_slots = max(1, min(concurrency, sender_slots if sender_slots is not None else concurrency - 1))
        self.running = 0
        self.queued = 0
        #: Requests refused busy to make room for another sender's (counted for STATUS).
        self.displaced = 0
        self._running: collections.Counter[str] = collections.Counter()
        self._queues: dict[str, collections.deque[_Waiter]] = {}
        self._turns = itertools.count()
        self._last_turn: dict[str, int] = {}

    def holding(self, sender: str) -> int:
        """Slots ``sender`` holds now."""
        return self._running[sender]

    def waiting(self, sender: str) -> int:
        """Requests of ``sender`` in the queue now."""
        queue = self._queues.get(sender)
        return len(queue) if queue else 0

    def senders(self) -> int:
        """Senders with a request running or queued."""
        return len(set(self._running) | set(self._queues))

    def _busy(self, what: str) -> BusyError:
        return BusyError(f"expected a free planner slot or queue place, found {what}; retry in a moment")

    def _admit(self, sender: str) -> None:
        """Make a queue place for ``sender`` (displacing a longer queue's newest request) or raise BusyError."""
        if self.queued < self.queue_limit:
            return
        mine = self.waiting(sender)
        longest = max(self._queues, key=lambda s: len(self._queues[s]), default=None)
        if longest is None or longest == sender or len(self._queues[longest]) < mine + 2:
            raise self._busy(f"all {self.concurrency} slots busy and {self.queued} requests queued "
                             f"(limit {self.queue_limit}, {mine} of them this sender's)")
        victim = self._queues[longest].pop()
        if not self._queues[longest]:
            del self._queues[longest]
        self.queued -= 1
        self.displaced += 1
        victim.future.set_exception(self._busy(
            f"the queue full (limit {self.queue_limit}) and this sender holding the most places in it, "
            f"{len(self._queues.get(longest, ())) + 1}; its newest request gave its place to another robot's"))

    def _dispatch(self) -> None:
        """Start waiting requests while a slot is free and some sender may take one."""
        while self.running < self.concurrency and self._queues:
            eligible = [s for s in self._queues if self._running[s] < self.sender_slots]
            if not eligible:
                return
            sender = min(eligible, key=lambda s: (self._running[s], self._last_turn.get(s, -1)))
            queue = self._queues[sender]
            waiter = queue.popleft()
            if not queue:
                del self._queues[sender]
            self.queued -= 1
            if waiter.future.done():
                continue  # its task was cancelled and has not run since: it gives up its place
            self._take(sender)
            waiter.future.set_result(None)

    def _take(self, sender: str) -> None:
        self.running += 1
        self._running[sender] += 1
        self._last_turn[sender] = next(self._turns)

    def _release(self, sender: str) -> None:
        self.running -= 1
        self._running[sender] -= 1
        if self._running[sender] <= 0:
            del self._running[sender]
            if sender not in self._queues:
                self._last_turn.pop(sender, None)
        self._dispatch()

    async def run(self, job: Callable[[], Awaitable[T]], sender: str = "") -> T:
        """Run ``job`` in a slot when ``sender``'s turn comes; BusyError if it can neither start nor wait."""
        if self.running < self.concurrency and self._running[sender] < self.sender_slots:
            # A free slot it may take. Nobody waiting could take it instead: each release hands free slots
            # to the waiters that may hold one, so whoever still waits is at its share already.
            self._take(sender)
        else:
            self._admit(sender)
            waiter = _Waiter(sender, asyncio.get_running_loop().create_future())
            self._queues.setdefault(sender, collections.deque()).append(waiter)
            self.queued += 1
            self._dispatch()
            try:
                await waiter.future
            except asyncio.CancelledError:
                if waiter.future.done() and not waiter.future.cancelled() and waiter.future.exception() is None:
                    self._release(sender)  # granted a slot just as it was cancelled: hand the slot on
                else:
                    self._unqueue(waiter)
                raise
        try:
            return await job()
        finally:
            self._release(sender)

    def _unqueue(self, waiter: _Waiter) -> None:
        queue = self._queues.get(waiter.sender)
        if queue is None:
            return
        try:
            queue.remove(waiter)
        except ValueError:
            return  # already displaced
        self.queued -= 1
        if not queue:
            del self._queues[waiter.sender]
            if waiter.sender not in self._running:
                self._last_turn.pop(waiter.sender, None)
