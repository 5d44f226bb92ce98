"""STOP and CANCEL: a peer stops the robot's work, whatever and however long it is.

Work (tasks, actions, sequences, conditionals) waits in the CPL's job queue
and runs one job at a time; commands never wait there.  The CPL's dispatcher
answers STOP and CANCEL the moment they arrive, even while a long sequence
runs, because running work yields to the event loop on every few control
ticks and between the members of a sequence.  Stopping is cooperative: a
command only marks a job's :class:`~robot.lpl.stop.StopRequest`; the job
runner, which looks at it as it runs, ends the job when the running POB has
ended (:mod:`robot.lpl.stop`), so the robot rests on a node and drops
nothing.  A job that is asked to stop before it starts ends ``cancelled`` as
soon as it is taken from the queue.  Each stopped job is answered through
its usual path, with ``:status cancelled``.

* ``STOP``: stop the running job and every queued one.
* ``CANCEL :id X``: stop the job a peer asked for with id ``X``, running or
  queued; ``CANCEL`` alone stops the running one.

The command itself is acknowledged at once and answered when the work it
stopped has come to rest.  :class:`WorkControl` holds what both need: which
job runs now, the queue, and what to send when the running job ends.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager

from clamr import Id, Symbol

from .jobs import Job

__all__ = ["WorkControl"]


class WorkControl:
    """Which job runs, which wait, and who is owed an answer when the running one ends."""

    def __init__(self, jobs: asyncio.Queue[Job]) -> None:
        self.jobs = jobs
        self.current: Job | None = None
        # Jobs put in the queue and not yet running.  Kept here, not read off the queue: a job the
        # agent has just taken from the queue is in neither until it starts, and must still be stoppable.
        self._pending: list[Job] = []
        self._at_end: list[Callable[[], Awaitable[None]]] = []

    def enqueue(self, job: Job) -> None:
        """Queue ``job`` for the agent to run."""
        self._pending.append(job)
        self.jobs.put_nowait(job)

    @asynccontextmanager
    async def running(self, job: Job) -> AsyncIterator[Job]:
        """Mark ``job`` as the running one; when it ends, send what STOP or CANCEL owe."""
        if job in self._pending:
            self._pending.remove(job)
        self.current = job
        try:
            yield job
        finally:
            self.current = None
            owed, self._at_end = self._at_end, []
            for answer in owed:
                await answer()

    def queued(self) -> list[Job]:
        """The jobs waiting to run, in order."""
        return list(self._pending)

    def stop_all(self, reason: str) -> int:
        """Ask the running job and every queued one to stop; how many were not stopping already."""
        jobs = ([self.current] if self.current is not None else []) + self.queued()
        jobs = [job for job in jobs if not job.stop.requested]
        for job in jobs:
            job.stop.request(reason)
        return len(jobs)

    def find(self, ident: Id, sender: Symbol | None) -> list[Job]:
        """Running or queued jobs a peer asked for with id ``ident``; the asking sender's first."""
        jobs = ([self.current] if self.current is not None else []) + self.queued()
        found = [j for j in jobs if j.origin is not None and j.origin.message.id == ident]
        mine = [j for j in found if sender is not None and j.origin is not None and j.origin.message.sender == sender]
        return mine or found

    def after_current(self, answer: Callable[[], Awaitable[None]]) -> bool:
        """Send ``answer`` when the running job ends; False (nothing queued) when none runs."""
        if self.current is None:
            return False
        self._at_end.append(answer)
        return True

    def describe(self) -> str:
        """``running s1; queued t2, t3`` for a refusal that names what could be cancelled."""
        def name(job: Job) -> str:
            ident = job.origin.message.id if job.origin is not None else None
            return str(ident) if ident is not None else f"job {job.number} (no id)"

        running = name(self.current) if self.current is not None else "nothing"
        queued = ", ".join(name(j) for j in self.queued()) or "nothing"
        return f"running {running}; queued {queued}"
