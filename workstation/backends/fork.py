"""``fork``: our ``shop`` CLI started for every request, as the paper forked SHOP2.

The problem file is written, ``python -m shop DOMAIN PROBLEM NAME --format
lisp`` runs on it, and its standard output goes through the same parser as
SHOP2's. The command is a setting so that a site can put any planner with
the same contract behind the workstation (and so that the fault tests can
use deliberately broken planners).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from workstation.backends.base import Backend, PlanJob, PlanOutcome, agreed_outcome
from workstation.backends.data import keeping_data
from workstation.backends.processes import run_bounded
from workstation.errors import PlannerCrashed, PlanRejected
from workstation.shop2_output import parse_planner_stdout

__all__ = ["ForkBackend", "DEFAULT_SHOP_COMMAND"]

DEFAULT_SHOP_COMMAND = (sys.executable, "-m", "shop")
REPO_ROOT = Path(__file__).resolve().parent.parent.parent


class ForkBackend(Backend):
    """One planner process per request; exit 0 plan, 1 no plan, 2 bad input."""

    name = "fork"

    def __init__(self, concurrency: int = 2, command: Sequence[str] = DEFAULT_SHOP_COMMAND,
                 max_output_bytes: int = 16 * 1024 * 1024) -> None:
        super().__init__(concurrency)
        self.command = list(command)
        self.max_output_bytes = max_output_bytes

    async def plan(self, job: PlanJob) -> PlanOutcome:
        return await keeping_data(job, lambda: self._plan(job))

    async def _plan(self, job: PlanJob) -> PlanOutcome:
        argv = self.command + [str(job.domain.path), str(job.problem_file), job.request.problem, "--format", "lisp"]
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p)
        result = await run_bounded(argv, job.timeout_s, self.max_output_bytes, env=env,
                                   cwd=str(job.problem_file.parent))
        if result.returncode == 2:  # our CLI's "bad input": the problem's fault, as in the embedded backend
            raise PlanRejected(f"the planner refused the problem: {result.stderr.strip()[-500:] or 'no message'}")
        if result.returncode not in (0, 1):
            raise PlannerCrashed(f"expected the planner to exit 0, 1 or 2, found exit {result.returncode}; "
                                 f"stderr: {result.stderr.strip()[-300:] or 'empty'}")
        return agreed_outcome(parse_planner_stdout(result.stdout), result.returncode == 0,
                              f"exit {result.returncode}")
