"""``sbcl-pool``: N long-lived SBCL processes with SHOP2 loaded, fed over stdin.

The paper's fork costs about 0.4 s a plan, nearly all of it starting SBCL
and loading SHOP2. A warm process pays that once; each request then costs
SHOP2's planning time plus a pipe round trip. Each process keeps the
domains it has loaded (reloading a file that changed), is timed out per
request, and is replaced when it hangs, dies or floods its output.
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Sequence
from pathlib import Path

from workstation.backends.base import Backend, PlanJob, PlanOutcome
from workstation.backends.data import keeping_data
from workstation.backends.sbcl_output import shop2_error, shop2_outcome
from workstation.backends.warm import WarmWorker, WorkerPool, WorkerReply
from workstation.errors import PlannerOutputError, SetupError
from workstation.sbcl_image import SbclSettings, Shop2Image, prepare_image

__all__ = ["SbclPoolBackend", "interpret_reply"]


def interpret_reply(reply: WorkerReply, problem: str) -> PlanOutcome:
    """Turn a warm process's answer into an outcome, checking it agrees with itself."""
    if reply.status == "ERROR":
        raise shop2_error(reply.error)
    if reply.status not in ("PLAN", "NOPLAN"):
        raise PlannerOutputError(f"expected PLAN, NOPLAN or ERROR from the planner, found {reply.status!r}")
    return shop2_outcome(reply.text, problem, reply.status == "PLAN", reply.status)


async def _load(worker: WarmWorker, fields: list[str]) -> WorkerReply:
    return await worker.request(fields, "", 60.0, verb="LOAD")


class SbclPoolBackend(Backend):
    """A pool of warm SHOP2 processes."""

    name = "sbcl-pool"

    def __init__(self, size: int = 2, settings: SbclSettings | None = None,
                 max_output_bytes: int = 16 * 1024 * 1024, preload: Sequence[Path] = ()) -> None:
        super().__init__(size)
        self.preload = list(preload)
        self.settings = settings or SbclSettings()
        self.max_output_bytes = max_output_bytes
        self.image: Shop2Image | None = None
        self.pool: WorkerPool | None = None

    def _worker(self) -> WarmWorker:
        assert self.image is not None
        return WarmWorker(self.image.serve_command(), env=self.image.domain_env(),
                          max_output_bytes=self.max_output_bytes)

    async def start(self) -> None:
        self.image = await asyncio.to_thread(prepare_image, self.settings)
        self.pool = WorkerPool(self._worker, self.concurrency, name=self.name)
        await self.pool.start()
        # Load every registered domain into every process before the first robot asks.
        for _ in range(self.concurrency):
            for path in self.preload:
                fields = [str(path), "-"]
                reply = await self.pool.use(functools.partial(_load, fields=fields))
                if reply.status != "LOADED":
                    raise SetupError(f"expected SHOP2 to load domain file {path}, found: {reply.error or reply.status}")

    async def plan(self, job: PlanJob) -> PlanOutcome:
        return await keeping_data(job, lambda: self._plan(job))

    async def _plan(self, job: PlanJob) -> PlanOutcome:
        assert self.pool is not None, "start() first"
        fields = [str(job.domain.path), job.request.problem]
        reply = await self.pool.use(lambda w: w.request(fields, job.problem_text, job.timeout_s))
        return interpret_reply(reply, job.request.problem)

    async def close(self) -> None:
        if self.pool is not None:
            await self.pool.close()
