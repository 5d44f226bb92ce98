"""``embedded`` (the default): our ``shop`` planner, in warm worker processes.

The planner is ours and pure Python; running it in the server's own thread
would let one slow plan stall every robot, and a thread cannot be stopped.
So each worker is a separate Python process (started once, domains kept
parsed) that is asked to stop cooperatively at the time limit and killed
and replaced if it has not answered shortly after.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from workstation.backends.base import Backend, PlanJob, PlanOutcome, outcome_from_plans
from workstation.backends.warm import WarmWorker, WorkerPool
from workstation.errors import PlanRejected, PlannerCrashed, PlannerOutputError, PlannerTimeout, SetupError
from workstation.shop2_output import Plan, SExpr, parse_shop2_output

__all__ = ["EmbeddedBackend", "default_worker_count"]

#: Extra time a worker gets past the time limit to stop by itself before it is killed.
STOP_GRACE_S = 0.5
REPO_ROOT = Path(__file__).resolve().parent.parent.parent
JSON_PREFIX = ";;WS-JSON "


def _as_tuple(value: Any) -> SExpr:
    """JSON lists back as the tuples the Lisp-printout parser gives; symbols stay ``str``."""
    if isinstance(value, list):
        return tuple(_as_tuple(v) for v in value)
    if isinstance(value, (str, int)) and not isinstance(value, bool):
        return value
    raise PlannerOutputError(f"expected symbols, integers and lists in the worker's plan, found {value!r}")


def _compact_outcome(line: str) -> PlanOutcome:
    """A worker's ``;;WS-JSON`` plan line (see :mod:`workstation.shop_worker`) as an outcome."""
    try:
        data = json.loads(line[len(JSON_PREFIX):])
        steps = tuple(_as_tuple(s) for s in data["steps"])
        costs = tuple(float(c) for c in data["costs"])
        expansions, inferences = int(data["expansions"]), int(data["inferences"])
    except (ValueError, KeyError, TypeError) as exc:
        raise PlannerOutputError(f"expected a JSON plan from the worker, found {line[:200]!r} ({exc})") from None
    if len(costs) != len(steps) or not all(isinstance(s, tuple) and s for s in steps):
        raise PlannerOutputError(f"expected non-empty steps, each with a cost, from the worker, found {line[:200]!r}")
    plan = Plan(steps=steps, step_costs=costs)  # type: ignore[arg-type]  # checked above: every step is a tuple
    return outcome_from_plans((plan,), plan.cost, expansions, inferences)


def default_worker_count() -> int:
    return max(1, min(4, os.cpu_count() or 1))


class EmbeddedBackend(Backend):
    """Our shop planner in ``workers`` warm processes."""

    name = "embedded"

    def __init__(self, workers: int | None = None, preload: Sequence[Path] = (),
                 max_output_bytes: int = 16 * 1024 * 1024) -> None:
        super().__init__(workers or default_worker_count())
        self.preload = list(preload)
        self.max_output_bytes = max_output_bytes
        self.pool: WorkerPool | None = None

    def _worker(self) -> WarmWorker:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p)
        return WarmWorker([sys.executable, "-m", "workstation.shop_worker"], env=env,
                          max_output_bytes=self.max_output_bytes)

    async def start(self) -> None:
        self.pool = WorkerPool(self._worker, self.concurrency, name=self.name)
        await self.pool.start()
        for _ in range(self.concurrency):
            for path in self.preload:
                reply = await self.pool.use(lambda w: w.request([str(path), "-", "60"], "", 60.0, verb="LOAD"))
                if reply.status != "LOADED":
                    raise SetupError(f"expected our planner to read domain file {path}, found: {reply.error or reply.status}")

    async def plan(self, job: PlanJob) -> PlanOutcome:
        assert self.pool is not None, "start() first"
        fields = [str(job.domain.path), job.request.problem, f"{job.timeout_s:g}"]
        reply = await self.pool.use(lambda w: w.request(fields, job.problem_text, job.timeout_s + STOP_GRACE_S))
        if reply.status == "TIMEOUT":
            raise PlannerTimeout(f"expected a plan within {job.timeout_s:g} s, found the search still going (stopped)")
        if reply.status == "ERROR":
            raise PlannerCrashed(f"the planner stopped with an error: {reply.error[:500] or 'no message'}")
        if reply.status == "REJECTED":
            raise PlanRejected(f"the planner refused the problem: {reply.error[:500] or 'no message'}")
        if reply.status not in ("PLAN", "NOPLAN"):
            raise PlannerOutputError(
                f"expected PLAN, NOPLAN, TIMEOUT, ERROR or REJECTED from the worker, found {reply.status!r}")
        if reply.status == "PLAN" and reply.text.startswith(JSON_PREFIX) and "\n" not in reply.text:
            return _compact_outcome(reply.text)  # the usual case: no Lisp reader on the hot path
        expansions = inferences = None
        for line in reply.text.splitlines():
            if line.startswith(";;WS-STATS "):
                parts = line.split()
                expansions, inferences = int(parts[1]), int(parts[2])
        run = parse_shop2_output(reply.text).runs[-1]
        if (reply.status == "PLAN") != run.found:
            raise PlannerOutputError(f"expected the plan list to agree with {reply.status}, found {len(run.plans)} plans")
        return outcome_from_plans(run.plans, run.cost, expansions, inferences)

    async def close(self) -> None:
        if self.pool is not None:
            await self.pool.close()
