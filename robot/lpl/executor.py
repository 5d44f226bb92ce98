"""Running a job: plan, translate, hand POBs to the BBL, re-plan on surprises.

One job is one or more tasks.  Each plan step's POBs go to the BBL as one
queue; when the queue succeeds the step's effects are believed.  When a POB
fails, or a peer tells the robot the world is not what the plan assumed,
the LPL corrects its beliefs, brings the robot back to a node if needed,
and re-plans from the new state instead of stopping (bounded attempts).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..bbl import BehaviourLayer, FailureReason, QueueFinished
from ..bbl.status import Event as BblEvent
from ..errors import LplError, NoPlanError, TranslationError
from .heading import turn_right
from .layer import SOURCE_NAMES, LocalPlanningLayer, PlanOutcome
from .pobs import PobOrder
from .terms import Atom, Step, format_atom
from .translate import Pose, StepPobs
from .world_model import NOTHING

__all__ = ["JobRunner", "JobReport", "PlanRecord", "JobEvent"]

#: How many times one job may re-plan before it gives up.
MAX_REPLANS = 3
#: Ticks run between yields to the event loop (comms keep flowing meanwhile).
TICKS_PER_YIELD = 50


@dataclass(frozen=True)
class PlanRecord:
    """A plan the job used, and where it came from."""

    steps: tuple[Step, ...]
    source: str
    robot_cpu_s: float
    reason: str  # why this plan was needed: "task", or what forced a re-plan


@dataclass
class JobReport:
    """What a job did: the summary the robot prints at the end of it."""

    tasks: tuple[Atom, ...]
    ok: bool = False
    plans: list[PlanRecord] = field(default_factory=list)
    steps_done: list[Step] = field(default_factory=list)
    pobs: list[str] = field(default_factory=list)
    failure: str | None = None
    replans: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    first_pob_wall_s: float | None = None
    final_pose: Pose | None = None
    holding: str = NOTHING
    cargo: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class JobEvent:
    """Progress for the live view: kind is plan, step, pob, pob-done, replan, note, done."""

    kind: str
    text: str
    step_index: int = -1
    step_total: int = 0
    data: Any = None


class JobRunner:
    """Drives the LPL and the BBL through one job at a time."""

    def __init__(
        self,
        lpl: LocalPlanningLayer,
        bbl: BehaviourLayer,
        on_event: Callable[[JobEvent], None] | None = None,
        realtime_factor: float | None = None,
        max_sim_s_per_step: float = 600.0,
    ) -> None:
        self.lpl = lpl
        self.bbl = bbl
        self.on_event = on_event or (lambda event: None)
        self.realtime_factor = realtime_factor
        self.max_sim_s_per_step = max_sim_s_per_step
        #: Bumped by the CPL whenever a peer changes the robot's beliefs.
        self.world_version = 0

    def _emit(self, kind: str, text: str, **kw: Any) -> None:
        self.on_event(JobEvent(kind, text, **kw))

    async def run(self, tasks: Sequence[Atom]) -> JobReport:
        """Carry out ``tasks``; never raises for a job that fails, reports it."""
        report = JobReport(tuple(tasks))
        wall0 = time.perf_counter()
        sim0 = self.bbl.robot.time_s()
        try:
            await self._run(list(tasks), report, wall0)
            report.ok = True
        except (LplError, TranslationError) as exc:
            report.failure = str(exc)
        finally:
            report.wall_time_s = time.perf_counter() - wall0
            report.sim_time_s = self.bbl.robot.time_s() - sim0
            world = self.lpl.world
            report.final_pose = world.pose
            report.holding = world.holding
            report.cargo = dict(world.cargo)
            outcome = "job done" if report.ok else f"job failed: {report.failure}" if report.failure else "job stopped"
            self._emit("done", outcome, data=report)
        return report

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
            surprise = await self._execute(outcome, report, wall0)
            if surprise is None:
                return
            report.replans += 1
            if report.replans > MAX_REPLANS:
                raise NoPlanError(f"gave up after {MAX_REPLANS} re-plans; last problem: {surprise}")
            reason = surprise
            current_tasks = self._remaining_tasks(tasks)
            self._emit("replan", f"re-planning: {surprise}")

    def _remaining_tasks(self, tasks: list[Atom]) -> list[Atom]:
        """What is left to plan for from the current beliefs.

        The forklift methods start from an empty gripper; a robot already
        holding the task's box needs only to go to the target and put down.
        """
        world = self.lpl.world
        if world.holding == NOTHING:
            return tasks
        out: list[Atom] = []
        for task in tasks:
            if task[0] in ("UNLOAD", "LOAD") and len(task) == 4 and task[2] == world.holding:
                out += [("GOTO", task[1], task[3]), ("!PUTDOWN", task[1], task[2], task[3])]
            else:
                out.append(task)
        return out

    async def _execute(self, outcome: PlanOutcome, report: JobReport, wall0: float) -> str | None:
        """Run a plan; None when it completed, else why a re-plan is needed."""
        steps = outcome.steps
        version = self.world_version
        for index, step in enumerate(steps):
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
        finished = await self._run_queue(names, report, wall0, translated.pobs)
        if finished.ok:
            return None
        assert finished.failure is not None and finished.failed_pob is not None
        failed_index = len(finished.executed)
        order = translated.pobs[failed_index]
        what = f"{order.name} at {order.node} failed: {finished.failure}"
        self._emit("note", what)
        self._believe_progress(translated.pobs[:failed_index])
        await self._recover(order, finished.failure.reason, report, wall0)
        return what

    def _believe_progress(self, done: Sequence[PobOrder]) -> None:
        """Move the pose belief along the POBs that did succeed."""
        if done:
            last = done[-1]
            self.lpl.world.observe_pose(Pose(last.end_node, last.heading))

    async def _recover(self, order: PobOrder, reason: FailureReason, report: JobReport, wall0: float) -> None:
        world = self.lpl.world
        gripper = self.bbl.robot.gripper()
        if order.name == "FOLLOW_LINE":
            # Stuck between two nodes: mark the track, turn round, drive back.
            self.lpl.translator.blocked.add(frozenset((order.node, order.end_node)))
            back = await self._run_queue(["TURN_RIGHT", "TURN_RIGHT", "FOLLOW_LINE"], report, wall0, None)
            if not back.ok:
                raise TranslationError(
                    f"could not get back to {order.node} after {reason.value} on the track to "
                    f"{order.end_node}: {back.failure}"
                )
            world.observe_pose(Pose(order.node, turn_right(turn_right(order.heading))))
        elif order.name == "PICKUP":
            world.observe_pose(Pose(order.node, order.heading))
            if order.block is not None and not gripper.holding:
                world.observe_missing(order.block)
        elif order.name == "PUTDOWN":
            world.observe_pose(Pose(order.node, order.heading))
        else:  # a turn that found no line: the heading is no longer known
            raise TranslationError(f"{order.name} at {order.node} failed ({reason.value}); heading lost")
        world.observe_holding(world.holding if gripper.holding else None)

    async def _run_queue(
        self,
        names: Sequence[str],
        report: JobReport,
        wall0: float,
        orders: Sequence[PobOrder] | None,
    ) -> QueueFinished:
        robot = self.bbl.robot
        self.bbl.submit(names)
        start_sim = robot.time_s()
        start_wall = time.perf_counter()
        finished: QueueFinished | None = None
        ticks = 0
        while self.bbl.busy:
            if robot.time_s() - start_sim > self.max_sim_s_per_step:
                self.bbl.cancel()
            for event in self.bbl.tick():
                finished = self._on_bbl_event(event, report, wall0, orders) or finished
            ticks += 1
            if ticks % TICKS_PER_YIELD == 0:
                await self._yield(robot.time_s() - start_sim, start_wall)
        for event in self.bbl.tick() if finished is None else ():
            finished = self._on_bbl_event(event, report, wall0, orders) or finished
        if finished is None:
            raise TranslationError("expected the BBL to report the end of its queue, found no report")
        return finished

    def _on_bbl_event(
        self, event: BblEvent, report: JobReport, wall0: float, orders: Sequence[PobOrder] | None
    ) -> QueueFinished | None:
        from ..bbl import PobStarted, PobSucceeded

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
