"""``embedded`` (the default): our ``shop`` planner, in the server for small plans, else in warm workers.

A request is first planned on the spot by
:class:`~workstation.backends.inline.InlinePlanner`, in the event loop, for a
budget of a few milliseconds at which the planner stops itself: the forklift
plan and most robot requests finish there without crossing a process (or
even a thread) boundary, whose wake-ups cost as much as the plan. Whatever
the budget cannot finish goes, with the rest of its time limit, to a pool of
worker processes (started once, domains kept parsed) whose planner stops
itself at the time limit too; a worker that has not answered shortly after
is killed and replaced. Both places read and classify through
:mod:`workstation.backends.shop_run`, and a plan reaches the server through the same
conversions from either, so the robot cannot tell which one made it.
"""

from __future__ import annotations

import asyncio
import functools
import json
import logging
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import shop
from workstation.backends.base import Backend, PlanJob, PlanOutcome, agreed_outcome, outcome_from_plans
from workstation.backends.data import keeping_data
from workstation.backends.direct_problem import problem_of
from workstation.backends.inline import DEFAULT_BUDGET_S, InlinePlanner
from workstation.backends.shop_run import (
    DIAGNOSIS_CHARS,
    JSON_PREFIX,
    STATS_PREFIX,
    WHY_PREFIX,
    DomainCache,
    ShopRun,
    plain_costs,
    printout_lines,
)
from workstation.backends.warm import WarmWorker, WorkerPool, WorkerReply
from workstation.errors import PlannerCrashed, PlannerOutputError, PlannerTimeout, PlanRejected, SetupError
from workstation.shop2_output import Plan, SExpr, parse_shop2_output

__all__ = ["EmbeddedBackend", "default_worker_count"]

#: Extra time a worker gets past the time limit to stop by itself before it is killed.
STOP_GRACE_S = 0.5
#: The least time a request passed on from the server still gets in a worker.
MIN_WORKER_TIME_S = 0.05
REPO_ROOT = Path(__file__).resolve().parent.parent.parent
log = logging.getLogger(__name__)


def _as_tuple(value: Any) -> SExpr:
    """JSON lists back as the tuples the Lisp-printout parser gives; symbols stay ``str``."""
    if isinstance(value, list):
        return tuple(_as_tuple(v) for v in value)
    if isinstance(value, (str, int)) and not isinstance(value, bool):
        return value
    raise PlannerOutputError(f"expected symbols, integers and lists in the worker's plan, found {value!r}")


def _compact_outcome(line: str) -> PlanOutcome:
    """A worker's ``;;WS-JSON`` plan line (see :mod:`workstation.backends.shop_worker`) as an outcome."""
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


def _printout_outcome(status: str, text: str) -> PlanOutcome:
    """A ``Plans:`` printout (plus our ``;;WS-STATS`` line) as an outcome, read like SHOP2's."""
    expansions = inferences = None
    why = None
    for line in text.splitlines():
        if line.startswith(STATS_PREFIX):
            parts = line.split()
            expansions, inferences = int(parts[1]), int(parts[2])
        elif line.startswith(WHY_PREFIX):
            why = line[len(WHY_PREFIX):][:DIAGNOSIS_CHARS]
    outcome = agreed_outcome(parse_shop2_output(text).runs[-1], status == "PLAN", status, expansions, inferences)
    return replace(outcome, diagnosis=why) if why and not outcome.found else outcome


def _failure(status: str, error: str, timeout_s: float) -> Exception:
    if status == "TIMEOUT":
        return PlannerTimeout(f"expected a plan within {timeout_s:g} s, found the search still going (stopped)")
    if status == "ERROR":
        return PlannerCrashed(f"the planner stopped with an error: {error[:500] or 'no message'}")
    if status == "REJECTED":
        return PlanRejected(f"the planner refused the problem: {error[:500] or 'no message'}")
    return PlannerOutputError(f"expected PLAN, NOPLAN, TIMEOUT, ERROR or REJECTED from the planner, found {status!r}")


def _run_outcome(run: ShopRun, timeout_s: float) -> PlanOutcome:
    """An in-process run as the outcome a worker's answer for it would give, conversion for conversion."""
    if run.status == "PLAN" and run.plan is not None:
        costs = plain_costs(run.plan)
        if costs is not None:  # what the worker's JSON line carries, without the round trip
            plan = Plan(steps=run.plan.full_steps, step_costs=tuple(costs))
            return outcome_from_plans((plan,), plan.cost, run.expansions, run.inferences)
        return _printout_outcome(run.status, "\n".join(printout_lines(run)))
    if run.status == "NOPLAN":
        outcome = _printout_outcome(run.status, "\n".join(printout_lines(run)))
        return replace(outcome, diagnosis=run.diagnosis or None)
    raise _failure(run.status, run.error, timeout_s)


async def _load(worker: WarmWorker, fields: list[str]) -> WorkerReply:
    return await worker.request(fields, "", 60.0, verb="LOAD")


def default_worker_count() -> int:
    return max(1, min(4, os.cpu_count() or 1))


class EmbeddedBackend(Backend):
    """Our shop planner: in the server within a budget for small plans, ``workers`` warm processes for the rest.

    ``inline_budget_s`` is the in-server budget per request (the longest one
    request can hold up the others); 0 sends every request to the workers.
    """

    name = "embedded"

    def __init__(self, workers: int | None = None, preload: Sequence[Path] = (),
                 max_output_bytes: int = 16 * 1024 * 1024, inline_budget_s: float = DEFAULT_BUDGET_S,
                 lisp_files: Sequence[Path] = (), strict: bool = False) -> None:
        if inline_budget_s < 0:
            raise SetupError(f"expected an in-process planning budget of 0 s or more, found {inline_budget_s:g}")
        # ``workers`` requests are planned at once; one planned in the server holds a slot too.
        self.workers = workers or default_worker_count()
        super().__init__(self.workers)
        self.preload = list(preload)
        self.max_output_bytes = max_output_bytes
        self.inline_budget_s = inline_budget_s
        self.lisp_files = [str(p) for p in lisp_files]
        self.strict = strict
        self.pool: WorkerPool | None = None
        self.inline: InlinePlanner | None = None
        self._reading: set[str] = set()  # domain files being read for the in-server planner

    def _worker(self) -> WarmWorker:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p)
        lisp = [arg for path in self.lisp_files for arg in ("--lisp", path)] + (["--strict"] if self.strict else [])
        return WarmWorker([sys.executable, "-m", "workstation.backends.shop_worker", *lisp], env=env,
                          max_output_bytes=self.max_output_bytes)

    async def start(self) -> None:
        self.pool = WorkerPool(self._worker, self.workers, name=self.name)
        await self.pool.start()
        for _ in range(self.workers):
            for path in self.preload:
                reply = await self.pool.use(functools.partial(_load, fields=[str(path), "-", "60"]))
                if reply.status != "LOADED":
                    raise SetupError(f"expected our planner to read domain file {path}, "
                                     f"found: {reply.error or reply.status}")
        if self.inline_budget_s > 0:
            domains = DomainCache(lisp_files=self.lisp_files, strict=self.strict)
            for path in self.preload:  # the workers have read these files already: they are readable
                await asyncio.to_thread(domains.get, str(path))
            self.inline = InlinePlanner(domains, self.inline_budget_s)

    async def plan(self, job: PlanJob) -> PlanOutcome:
        return await keeping_data(job, lambda: self._plan(job))

    async def _plan(self, job: PlanJob) -> PlanOutcome:
        assert self.pool is not None, "start() first"
        timeout_s = job.timeout_s
        library = self._domain_ready(str(job.domain.path)) if self.inline is not None else None
        if self.inline is not None and library is not None:
            started = time.monotonic()
            run = self.inline.plan_now(str(job.domain.path), job.request.problem, job.problem_text,
                                       problem_of(job.request), library)
            if run is not None:
                return _run_outcome(run, job.timeout_s)
            # Not small after all: the rest of the time limit goes to a worker, which can be stopped for certain.
            timeout_s = max(MIN_WORKER_TIME_S, job.timeout_s - (time.monotonic() - started))
        return await self._plan_in_worker(job, timeout_s)

    def _domain_ready(self, path: str) -> shop.Library | None:
        """The library if the in-server planner has ``path`` parsed; else read it in a thread, and use a worker now.

        Reading a large domain file is not planning: it must not stall the
        loop or eat the budget (and be passed on, again on every request).
        """
        assert self.inline is not None
        library = self.inline.domains.current(path)
        if library is not None:
            return library
        if path not in self._reading:
            self._reading.add(path)
            task = asyncio.ensure_future(asyncio.to_thread(self.inline.domains.get, path))
            task.add_done_callback(lambda t: self._read_done(path, t))
        return None

    def _read_done(self, path: str, task: asyncio.Future[Any]) -> None:
        self._reading.discard(path)
        if not task.cancelled() and task.exception() is not None:
            # The workers report what is wrong with the file; the next request tries again.
            log.debug("could not read %s for the in-server planner: %s", path, task.exception())

    async def _plan_in_worker(self, job: PlanJob, timeout_s: float) -> PlanOutcome:
        assert self.pool is not None
        fields = [str(job.domain.path), job.request.problem, f"{timeout_s:g}"]
        reply = await self.pool.use(lambda w: w.request(fields, job.problem_text, timeout_s + STOP_GRACE_S))
        if reply.status not in ("PLAN", "NOPLAN"):
            raise _failure(reply.status, reply.error, job.timeout_s)
        if reply.status == "PLAN" and reply.text.startswith(JSON_PREFIX) and "\n" not in reply.text:
            return _compact_outcome(reply.text)  # the usual case: no Lisp reader on the hot path
        return _printout_outcome(reply.status, reply.text)

    def status(self) -> dict[str, object]:
        if self.inline is None:
            return {"in-server-plans": 0}
        return {"in-server-plans": self.inline.planned, "passed-to-workers": self.inline.passed_on,
                "in-server-longest-ms": round(self.inline.longest_s * 1000.0, 3)}

    async def close(self) -> None:
        if self.pool is not None:
            await self.pool.close()
