"""Running a job: plan, translate, hand POBs to the BBL, re-plan on surprises.

One job is one or more tasks.  Each plan step's POBs go to the BBL as one
queue; when the queue succeeds the step's effects are believed.  When a POB
fails, or a peer tells the robot the world is not what the plan assumed,
the LPL corrects its beliefs, brings the robot back to a node if needed,
and re-plans from the new state instead of stopping (bounded attempts).
What a failure means, and which tasks are left to re-plan, depend on the
planning domain: the runner asks the domain's policy (:mod:`robot.lpl.policy`).

A job may be asked to stop (:class:`~robot.lpl.stop.StopRequest`, set by a
peer's STOP or CANCEL): the runner looks at the request on every tick and
between steps, lets the running POB end, and ends the job cancelled instead
of re-planning.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable, Sequence
from typing import Any

from ..bbl import BehaviourLayer, PobStarted, PobSucceeded, QueueFinished
from ..bbl.status import Event as BblEvent
from ..errors import JobCancelledError, LplError, NoPlanError, TranslationError
from .domains import policy_for
from .job import JobEvent, JobReport, PlanRecord
from .layer import SOURCE_NAMES, LocalPlanningLayer, PlanOutcome
from .pobs import PobName, PobOrder
from .policy import DomainPolicy
from .pose import NodePose
from .stop import StopRequest
from .terms import Atom, Step, format_atom
from .translate import StepPobs
from .world_model import WorldModel

__all__ = ["JobRunner", "MAX_REPLANS"]

#: How many times one job may re-plan before it gives up.
MAX_REPLANS = 3
#: Ticks run between yields to the event loop (comms keep flowing meanwhile).
TICKS_PER_YIELD = 50


class JobRunner:
    """Drives the LPL and the BBL through one job at a time.

    ``policy`` is the planning domain's re-planning and recovery policy;
    by default the one :func:`robot.lpl.domains.policy_for` gives for the
    LPL's domain.
    """

    def __init__(
        self,
        lpl: LocalPlanningLayer,
        bbl: BehaviourLayer,
        on_event: Callable[[JobEvent], None] | None = None,
        realtime_factor: float | None = None,
        max_sim_s_per_step: float = 600.0,
        policy: DomainPolicy | None = None,
    ) -> None:
        self.lpl = lpl
        self.bbl = bbl
        self.on_event = on_event or (lambda event: None)
        self.realtime_factor = realtime_factor
        self.max_sim_s_per_step = max_sim_s_per_step
        self.policy = policy if policy is not None else policy_for(lpl.domain, lpl.bindings)
        #: Bumped by the CPL whenever a peer changes the robot's beliefs.
        self.world_version = 0
        #: Awaited with each plan before its first step (a fleet robot reserves the plan's route here).
        self.before_plan: Callable[[PlanOutcome], Awaitable[None]] | None = None
        #: Control periods between yields to the event loop.
        self.ticks_per_yield = TICKS_PER_YIELD
        self._stop = StopRequest()

    def _emit(self, kind: str, text: str, **kw: Any) -> None:
        self.on_event(JobEvent(kind, text, **kw))

    async def run(self, tasks: Sequence[Atom], stop: StopRequest | None = None) -> JobReport:
        """Carry out ``tasks``; never raises for a job that fails or is stopped, reports it."""
        report = JobReport(tuple(tasks))
        wall0 = time.perf_counter()
        sim0 = self.bbl.robot.time_s()
        self._stop = stop if stop is not None else StopRequest()
        try:
            self.check_stop()
            await self._run(list(tasks), report, wall0)
            report.ok = True
        except JobCancelledError as exc:
            report.cancelled = True
            report.failure = str(exc)
        except LplError as exc:
            report.failure = str(exc)
        finally:
            self.close_report(report, wall0, sim0)
        return report

    def close_report(self, report: JobReport, wall0: float, sim0: float) -> None:
        """Fill in what every report ends with (times, final beliefs) and tell the view."""
        report.wall_time_s = time.perf_counter() - wall0
        report.sim_time_s = self.bbl.robot.time_s() - sim0
        world = self.lpl.world
        report.final_pose = world.pose
        report.holding = world.holding
        report.cargo = dict(world.cargo)
        if report.ok:
            text = "job done"
        elif report.cancelled:
            text = f"job cancelled: {report.failure}"
        else:
            text = f"job failed: {report.failure}" if report.failure else "job stopped"
        self._emit("done", text, data=report)

    def check_stop(self) -> None:
        """Raise :class:`JobCancelledError` when the running job has been asked to stop."""
        if self._stop.reason is not None:
            raise JobCancelledError(self._stop.reason)

    async def run_pobs(
        self, translated: StepPobs, report: JobReport, wall0: float, stop: StopRequest | None = None
    ) -> str | None:
        """Run one step's POBs outside a plan (a peer's action request), with the job's checks.

        The same as a plan step: the BBL's reactive checks, the domain's
        recovery after a failed POB, the pose believed along the POBs that
        succeeded.  Returns None when every POB succeeded, else what failed;
        raises :class:`JobCancelledError` when ``stop`` ended it early.  The
        step's effects are the caller's to believe.
        """
        self._stop = stop if stop is not None else StopRequest()
        self.check_stop()
        self._emit("step", format_atom(translated.step), step_index=0, step_total=1, data=translated)
        return await self._run_step(translated, report, wall0)

    async def _run(self, tasks: list[Atom], report: JobReport, wall0: float) -> None:
        reason = "task"
        current_tasks = tasks
        while True:
            try:
                outcome = await self.lpl.obtain_plan(current_tasks)
            except NoPlanError as exc:
                if reason == "task":
                    raise
                raise NoPlanError(f"re-planning after {reason}: {exc}") from exc
            report.plans.append(PlanRecord(outcome.steps, outcome.source, outcome.robot_cpu_s, reason))
            self._emit(
                "plan",
                f"plan of {len(outcome.steps)} steps from the {SOURCE_NAMES.get(outcome.source, outcome.source)}",
                step_total=len(outcome.steps),
                data=outcome,
            )
            self.check_stop()
            surprise = await self._execute(outcome, report, wall0)
            if surprise is None:
                return
            self.check_stop()  # stopped while recovering: end here rather than re-plan
            report.replans += 1
            if report.replans > MAX_REPLANS:
                raise NoPlanError(f"gave up after {MAX_REPLANS} re-plans; last problem: {surprise}")
            reason = surprise
            current_tasks = self.policy.remaining_tasks(tasks, self.lpl.world)
            self._emit("replan", f"re-planning: {surprise}")

    async def _execute(self, outcome: PlanOutcome, report: JobReport, wall0: float) -> str | None:
        """Run a plan; None when it completed, else why a re-plan is needed."""
        if self.before_plan is not None:
            await self.before_plan(outcome)
        steps = outcome.steps
        version = self.world_version
        for index, step in enumerate(steps):
            self.check_stop()
            if self.world_version != version:
                problem = self._still_applies(steps[index:])
                version = self.world_version
                if problem is not None:
                    return problem
            try:
                translated = self.lpl.translator.translate_step(
                    step, self.lpl.world.pose, index, self.lpl.world.cargo
                )
            except TranslationError as exc:
                return str(exc)
            self._emit(
                "step",
                format_atom(step),
                step_index=index,
                step_total=len(steps),
                data=translated,
            )
            surprise = await self._run_step(translated, report, wall0)
            if surprise is not None:
                return surprise
            self.lpl.world.apply_step(step, translated.pose_after)
            report.steps_done.append(step)
        return None

    def _still_applies(self, rest: Sequence[Step]) -> str | None:
        world = self.lpl.world
        try:
            self.lpl.translator.translate_plan(list(rest), world.pose, world.cargo)
        except TranslationError as exc:
            return f"the world changed: {exc}"
        return None

    async def _run_step(self, translated: StepPobs, report: JobReport, wall0: float) -> str | None:
        names = [p.name for p in translated.pobs]
        finished = await self._run_queue(names, report, wall0, self._stop)
        if finished.ok:
            return None
        assert finished.failure is not None
        failed_index = len(finished.executed)
        if finished.failed_pob is None:  # stopped between POBs: nothing failed, the rest did not start
            self._believe_progress(translated.pobs[:failed_index])
            self._emit("note", f"stopped after {failed_index} of {len(names)} POBs: {finished.failure.detail}")
            raise JobCancelledError(finished.failure.detail)
        order = translated.pobs[failed_index]
        what = f"{order.name} at {order.node} failed: {finished.failure}"
        self._emit("note", what)
        self._believe_progress(translated.pobs[:failed_index])
        await self.policy.recover(order, finished.failure.reason, _Recovery(self, report, wall0))
        return what

    def _believe_progress(self, done: Sequence[PobOrder]) -> None:
        """Move the pose belief along the POBs that did succeed."""
        if done:
            last = done[-1]
            self.lpl.world.observe_pose(NodePose(last.end_node, last.heading))

    async def _run_queue(
        self, names: Sequence[str], report: JobReport, wall0: float, stop: StopRequest | None = None
    ) -> QueueFinished:
        """Run a POB queue to its end; ``stop`` (None for a recovery, which must finish) may end it early."""
        robot = self.bbl.robot
        self.bbl.submit(names)
        start_sim = robot.time_s()
        start_wall = time.perf_counter()
        finished: QueueFinished | None = None
        ticks = 0
        while self.bbl.busy:
            if stop is not None and stop.reason is not None:
                self.bbl.request_stop(stop.reason)
            if robot.time_s() - start_sim > self.max_sim_s_per_step:
                self.bbl.cancel()
            for event in self.bbl.tick():
                finished = self._on_bbl_event(event, report, wall0) or finished
            ticks += 1
            if ticks % self.ticks_per_yield == 0:
                await self._yield(robot.time_s() - start_sim, start_wall)
        for event in self.bbl.tick() if finished is None else ():
            finished = self._on_bbl_event(event, report, wall0) or finished
        if finished is None:
            raise TranslationError("expected the BBL to report the end of its queue, found no report")
        return finished

    def _on_bbl_event(self, event: BblEvent, report: JobReport, wall0: float) -> QueueFinished | None:
        if isinstance(event, PobStarted):
            if report.first_pob_wall_s is None:
                report.first_pob_wall_s = time.perf_counter() - wall0
            self._emit("pob", event.name, data=event)
        elif isinstance(event, PobSucceeded):
            report.pobs.append(event.name)
            self._emit("pob-done", event.name, data=event)
        elif isinstance(event, QueueFinished):
            return event
        else:
            self._emit("bbl", type(event).__name__, data=event)
        return None

    async def _yield(self, sim_elapsed_s: float, start_wall: float) -> None:
        if self.realtime_factor:
            ahead = sim_elapsed_s / self.realtime_factor - (time.perf_counter() - start_wall)
            if ahead > 0:
                await asyncio.sleep(ahead)
                return
        await asyncio.sleep(0)


class _Recovery:
    """The :class:`~robot.lpl.policy.RecoveryActions` of one job, handed to the policy."""

    def __init__(self, runner: JobRunner, report: JobReport, wall0: float) -> None:
        self._runner = runner
        self._report = report
        self._wall0 = wall0

    @property
    def world(self) -> WorldModel:
        return self._runner.lpl.world

    def gripper_holding(self) -> bool:
        return self._runner.bbl.robot.gripper().holding

    def block_track(self, a: str, b: str) -> None:
        self._runner.lpl.translator.blocked.add(frozenset((a, b)))

    async def run_pobs(self, names: Sequence[PobName]) -> QueueFinished:
        return await self._runner._run_queue(names, self._report, self._wall0)
