"""Running a peer's action requests, sequences and conditionals on the robot.

A queued :class:`~robot.cpl.jobs.Job` whose ``work`` is a node of
:mod:`robot.cpl.complex` runs here, through the same job runner as a plan:
an action's POBs go to the BBL as one plan step's would
(:meth:`~robot.lpl.job_runner.JobRunner.run_pobs`), a ``TASK`` member is a
whole job (:meth:`~robot.lpl.job_runner.JobRunner.run`, planner and all).

* A sequence runs its members in order and stops at the first that does not
  end ``done``; the members after it are ``skipped``.  Between members it
  yields to the event loop, so the CPL keeps answering (STATUS, STOP,
  CANCEL) however long the sequence is.
* A conditional tests its ``:if`` against the beliefs when its turn comes
  (earlier members may have changed them) and runs ``:then``, ``:else``, or
  nothing (``:branch none``).
* The job's :class:`~robot.lpl.stop.StopRequest` is looked at before every
  action and on every control tick; a stopped node ends ``cancelled``.

The peer that asked gets one answer, when the whole work has ended
(:func:`robot.cpl.outcome.answer_for`).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import ActionNotPossibleError, CommsError, JobCancelledError, LplError
from ..lpl.job import JobReport
from ..lpl.job_runner import JobRunner
from ..lpl.pose import NodePose
from ..lpl.stop import StopRequest
from ..lpl.terms import Atom, Step, format_atom
from .actions import prepare
from .beliefs import Beliefs
from .complex import ActionNode, ConditionalNode, Node, SequenceNode, TaskNode, kind_of
from .jobs import Job
from .outcome import CANCELLED, DONE, FAILED, SKIPPED, Outcome, answer_for

__all__ = ["WorkExecutor", "work_label"]


def work_label(node: Node) -> Atom:
    """How a job of work is named in the robot's summary: ``(SEQUENCE S1)``, ``(TURN A1)``."""
    ident = node.message.id
    return (kind_of(node),) if ident is None else (kind_of(node), str(ident).upper())


@dataclass
class _Run:
    """One job of work while it runs: the report its POBs and plans go into, and its stop request."""

    report: JobReport
    wall0: float
    stop: StopRequest


class WorkExecutor:
    """Runs jobs of work through the job runner and answers the peers that asked for them."""

    def __init__(self, runner: JobRunner, sender: str, next_id: Callable[[], str],
                 notify: Callable[[str], None] | None = None) -> None:
        self.runner = runner
        self.sender = sender.lower()
        self.next_id = next_id
        self.notify = notify or (lambda text: None)
        self.beliefs = Beliefs(runner.lpl.world)

    async def run(self, job: Job) -> JobReport:
        """Run ``job.work`` to its end, answer the peer, and report the job like any other."""
        assert job.work is not None
        report = JobReport(job.tasks)
        run = _Run(report, time.perf_counter(), job.stop)
        sim0 = self.runner.bbl.robot.time_s()
        outcome = await self._node(job.work, run)
        report.ok = outcome.status == DONE
        report.cancelled = outcome.status == CANCELLED
        report.failure = None if report.ok else outcome.reason
        self.runner.close_report(report, run.wall0, sim0)
        if job.origin is not None:
            try:
                await job.origin.peer.send(answer_for(job.origin.message, outcome, id=self.next_id(),
                                                      sender=self.sender))
            except CommsError as exc:
                what = " ".join(format_atom(t) for t in job.tasks)
                self.notify(f"could not tell {job.origin.peer.name} how {what} ended: {exc}")
        return report

    async def _node(self, node: Node, run: _Run) -> Outcome:
        if isinstance(node, ActionNode):
            return await self._action(node, run)
        if isinstance(node, TaskNode):
            return await self._task(node, run)
        if isinstance(node, SequenceNode):
            return await self._sequence(node, run)
        return await self._conditional(node, run)

    async def _action(self, node: ActionNode, run: _Run) -> Outcome:
        out = Outcome(node.action.name, node.message.id)
        world = self.runner.lpl.world
        if run.stop.reason is not None:
            return out.cancel(run.stop.reason)
        try:
            prepared = prepare(node.action, world, self.runner.lpl.translator,
                               self.runner.bbl.robot.gripper().holding)
        except ActionNotPossibleError as exc:
            out.pose = world.pose
            return out.fail(str(exc), exc.code)
        before = len(run.report.pobs)
        try:
            surprise = await self.runner.run_pobs(prepared.pobs, run.report, run.wall0, run.stop)
        except JobCancelledError as exc:
            out.cancel(str(exc))
        except LplError as exc:  # the domain's recovery after a failed POB could not bring the robot back
            out.fail(str(exc), "pob-failed")
        else:
            if surprise is not None:
                out.fail(surprise, "pob-failed")
            else:
                self._believe(prepared.step, prepared.pobs.pose_after)
        out.pobs = run.report.pobs[before:]
        out.pose = world.pose
        return out

    def _believe(self, step: Step | None, pose_after: NodePose) -> None:
        world = self.runner.lpl.world
        if step is None:
            world.observe_pose(pose_after)
            return
        if step[0] == "!MOVE":  # a track the robot just drove along is not blocked
            self.runner.lpl.translator.blocked.discard(frozenset((world.pose.node, pose_after.node)))
        world.apply_step(step, pose_after)

    async def _task(self, node: TaskNode, run: _Run) -> Outcome:
        out = Outcome("TASK", node.message.id)
        if run.stop.reason is not None:
            return out.cancel(run.stop.reason)
        sub = await self.runner.run(node.tasks, run.stop)
        report = run.report
        report.plans += sub.plans
        report.steps_done += sub.steps_done
        report.pobs += sub.pobs
        report.replans += sub.replans
        if report.first_pob_wall_s is None and sub.first_pob_wall_s is not None:
            started = time.perf_counter() - sub.wall_time_s  # when the task began, on the same clock as wall0
            report.first_pob_wall_s = started - run.wall0 + sub.first_pob_wall_s
        out.pobs, out.steps, out.pose = list(sub.pobs), len(sub.steps_done), sub.final_pose
        if sub.cancelled:
            return out.cancel(sub.failure or CANCELLED)
        if not sub.ok:
            return out.fail(sub.failure or FAILED, "task-failed")
        return out

    async def _sequence(self, node: SequenceNode, run: _Run) -> Outcome:
        out = Outcome("SEQUENCE", node.message.id)
        for number, member in enumerate(node.members, 1):
            if out.status != DONE:
                out.members.append(Outcome(kind_of(member), member.message.id, SKIPPED))
                continue
            await asyncio.sleep(0)  # let the CPL answer peers between members
            result = await self._node(member, run)
            out.members.append(result)
            out.pobs += result.pobs
            if result.status != DONE:
                out.status, out.code = result.status, result.code
                out.reason = f"member {number} ({kind_of(member).lower()}) {result.status}: {result.reason}"
        out.pose = self.runner.lpl.world.pose
        return out

    async def _conditional(self, node: ConditionalNode, run: _Run) -> Outcome:
        out = Outcome("CONDITIONAL", node.message.id)
        holds = self.beliefs.holds(node.condition)
        branch = node.then if holds else node.otherwise
        out.branch = "then" if holds else ("else" if branch is not None else "none")
        if branch is not None:
            await asyncio.sleep(0)
            result = await self._node(branch, run)
            out.members.append(result)
            out.pobs = list(result.pobs)
            if result.status != DONE:
                out.status, out.code = result.status, result.code
                out.reason = f":{out.branch} ({kind_of(branch).lower()}) {result.status}: {result.reason}"
        out.pose = self.runner.lpl.world.pose
        return out

