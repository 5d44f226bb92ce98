"""``sbcl``: the real SHOP2 under SBCL, one fresh process per request, as in the paper.

The paper's workstation wrote the problem to a file, forked SHOP2 on it and
parsed its standard output. We do the same; the only change is that SHOP2
is compiled once into a cached core (``mode="core"``), or loaded from its
compiled files on every fork exactly as the paper did (``mode="fasl"``, the
benchmark's baseline).
"""

from __future__ import annotations

import asyncio

from workstation.backends.base import Backend, PlanJob, PlanOutcome
from workstation.backends.data import keeping_data
from workstation.backends.processes import run_bounded
from workstation.backends.sbcl_output import shop2_error, shop2_outcome
from workstation.errors import PlannerCrashed
from workstation.sbcl_image import SbclSettings, Shop2Image, prepare_image

__all__ = ["SbclForkBackend", "interpret_run_once"]

MAX_OUTPUT_BYTES = 16 * 1024 * 1024


def interpret_run_once(returncode: int, stdout: str, stderr: str, problem: str) -> PlanOutcome:
    """Turn one SHOP2 process's exit code and output into an outcome or an error."""
    if returncode == 2 or "SHOP2 ERROR:" in stderr:
        raise shop2_error(stderr.split("SHOP2 ERROR:", 1)[-1])
    if returncode not in (0, 1):
        raise PlannerCrashed(f"expected SHOP2 to exit 0 or 1, found exit {returncode}; "
                             f"stderr: {stderr.strip()[-300:] or 'empty'}")
    return shop2_outcome(stdout, problem, returncode == 0, f"exit {returncode}")


class SbclForkBackend(Backend):
    """Fork SBCL + SHOP2 for every request."""

    name = "sbcl"

    def __init__(self, concurrency: int = 2, settings: SbclSettings | None = None,
                 mode: str = "core") -> None:
        super().__init__(concurrency)
        self.settings = settings or SbclSettings()
        self.mode = mode
        self.image: Shop2Image | None = None

    async def start(self) -> None:
        self.image = await asyncio.to_thread(prepare_image, self.settings)

    async def plan(self, job: PlanJob) -> PlanOutcome:
        return await keeping_data(job, lambda: self._plan(job))

    async def _plan(self, job: PlanJob) -> PlanOutcome:
        assert self.image is not None, "start() first"
        argv = self.image.run_once_command(job.domain.path, job.problem_file, job.request.problem, self.mode)
        env = self.image.loader_env() if self.mode == "fasl" else self.image.domain_env()
        result = await run_bounded(argv, job.timeout_s, MAX_OUTPUT_BYTES, env=env, cwd=str(job.problem_file.parent))
        return interpret_run_once(result.returncode, result.stdout, result.stderr, job.request.problem)
