"""Tasks given to robots: REQUEST TASK sent, its answer counted, and what a lost robot leaves behind.

A task comes from the contract net's award, a joint plan's part, a
scenario or an operator; each goes to its robot as one ``REQUEST :action
TASK`` (``REQUEST-WHEN`` for a joint task whose box is not yet where the
plan has it) and is answered once, done, failed or cancelled.  What the
robot does next is the coordinator's to say (``on_answered``).

An operator's job for a robot that is busy is queued for it here, in the
order given (``queued for robot2, place 2``: one job is ahead of it), and
sent when the robot is free (:meth:`Assignments.next_queued`), before the
contract net may award that robot anything; withdrawn before it began, it
is taken off the queue and never reaches the robot.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

from clamr import Message, request, request_when, to_plain

from ..cpl import fleet_speech as speech
from ..errors import CommsError, FleetError
from ..lpl.terms import Atom, format_atom
from .dispatch import Task
from .joint import JointTask, arrival_signal
from .state import FleetState, RobotRecord

__all__ = ["Assignments", "Dispatched", "TASK_TIMEOUT_S"]

#: Longest a task may take, in wall seconds, before the coordinator stops waiting for its answer.
TASK_TIMEOUT_S = 3600.0


@dataclass(frozen=True)
class Dispatched:
    """An operator's job as accepted: ``place`` 0 when it was sent at once, else its place in its robot's queue."""

    task: Task
    place: int


class Assignments:
    """Sends tasks and takes their answers."""

    def __init__(self, state: FleetState, on_answered: Callable[[RobotRecord], Awaitable[None]]) -> None:
        self.state = state
        self.on_answered = on_answered

    def start(self, record: RobotRecord, task: Task, joint: JointTask | None = None) -> None:
        """Send ``task`` (a delivery, or a joint plan's part) to ``record``'s robot, in the background."""
        record.current = task.id
        self.state.spawn(self._run_task(record, task, joint))

    def _deliver(self, task: Task, robot: str) -> Atom:
        return ("DELIVER", robot.upper(), task.box.upper(), task.target.upper(),
                self.state.layout.homes[robot].upper())

    async def _run_task(self, record: RobotRecord, task: Task, joint: JointTask | None) -> None:
        state = self.state
        atom = joint.task if joint is not None else self._deliver(task, record.id)
        params: dict[str, object] = {"task": tuple(p.lower() for p in atom), "task-id": task.id}
        if joint is not None:
            params["plan"] = [tuple(p.lower() for p in step) for step in joint.steps]
        ask: Message
        if joint is not None and state.boxes.get(task.box) != task.source:
            # Its box is not (yet) where the plan has it: the task waits for the place sensors to see it there.
            state.signals[arrival_signal(task.box)] = record.id
            ask = request_when(arrival_signal(task.box), "TASK", params, id=state.next_id(),
                               sender=speech.COORDINATOR, receiver=record.id)
        else:
            ask = request("TASK", params, id=state.next_id(), sender=speech.COORDINATOR, receiver=record.id)
        if record.peer is None:
            return
        try:
            answer = await record.peer.request(ask, TASK_TIMEOUT_S)
        except CommsError as exc:
            state.say(f"{task.id}: no answer from {record.id} ({exc}); its lease decides")
            return
        await self._answered(record, task, answer)

    async def _answered(self, record: RobotRecord, task: Task, answer: Message) -> None:
        state = self.state
        if record.lost_at_s is not None:
            return
        record.current = None
        if answer.is_failure:
            reason = str(to_plain(answer.param("reason") or "no reason given"))
            state.alert("failed", record.id, f"{task.id} failed at {record.id}: {reason}", task=task.id,
                        reason=reason, diagnosis=_diagnosis(answer))
            state.say(f"{task.id} failed at {record.id}: {reason}")
            state.dispatcher.failed(task.id)     # back to the contract net
        elif (str(to_plain(answer.param("status") or "done")).lower() == "cancelled" and state.retiring
              and not task.given and state.boxes.get(task.box) == task.target):
            record.tasks_done += 1               # stopped at the run's end, its box already on its shelf
            state.dispatcher.done(task.id)
            state.say(f"{task.id} done by {record.id} ({task.box} on {task.target}; stopped as the run ended)")
        elif str(to_plain(answer.param("status") or "done")).lower() == "cancelled":
            state.say(f"{task.id} cancelled at {record.id}: "
                      f"{to_plain(answer.param('reason') or 'no reason given')}")
            state.dispatcher.cancelled(task.id)
        else:
            record.tasks_done += 1
            state.dispatcher.done(task.id)
            state.say(f"{task.id} done by {record.id}")
        await self.on_answered(record)

    # --- jobs given whole: a scenario's, an operator's -------------------------------------
    async def next_scenario_task(self, record: RobotRecord) -> None:
        """A scenario gives each robot one job: its tasks, planned and reserved as one route."""
        state = self.state
        tasks = state.scenario.pop(record.id, [])
        if not tasks:
            return
        task = state.dispatcher.add("-", "-", "-", state.clock_s, given=tasks)
        state.dispatcher.assign(task.id, record.id)
        state.say(f"{task.id}: {' '.join(format_atom(t).lower() for t in tasks)} for {record.id}")
        record.current = task.id
        state.spawn(self._run_job(record, task, tasks))

    def dispatch(self, robot: str, tasks: Sequence[Atom]) -> Dispatched:
        """An operator's tasks for ``robot`` as one job, sent now or queued behind what the robot does.

        See :meth:`robot.fleet.coordinator.Coordinator.dispatch`.
        """
        state = self.state
        record = state.connected(robot, open_link=False)
        if not tasks:
            raise FleetError("expected at least one task, found none")
        task = state.dispatcher.add("-", "-", "-", state.clock_s, given=tasks)
        what = " ".join(format_atom(t).lower() for t in tasks)
        if record.current is not None or record.id not in state.dispatcher.idle or record.queued:
            state.dispatcher.queue(task.id, record.id)
            record.queued.append(task.id)
            place = len(record.queued)
            state.say(f"{task.id}: {what} queued for {record.id} (operator), place {place}: "
                      f"it is busy with {record.current or 'a task'}")
            return Dispatched(task, place)
        state.say(f"{task.id}: {what} for {record.id} (operator)")
        self._send_job(record, task)
        return Dispatched(task, 0)

    def _send_job(self, record: RobotRecord, task: Task) -> None:
        self.state.dispatcher.assign(task.id, record.id)
        record.current = task.id
        self.state.spawn(self._run_job(record, task, task.given))

    def next_queued(self, record: RobotRecord) -> bool:
        """``record``'s robot is free: send it the first job queued for it; whether there was one."""
        if record.current is not None or not record.queued or record.lost_at_s is not None or self.state.retiring:
            return False                         # (at the run's end, robots are stopped, not given more)
        task = self.state.dispatcher.tasks[record.queued.popleft()]
        self.state.say(f"{task.id} sent to {record.id}, its turn come (queued by the operator)")
        self._send_job(record, task)
        return True

    def withdraw(self, robot: str, task_id: str) -> Task:
        """Take a job queued for ``robot`` off its queue before it began: cancelled, never sent."""
        state = self.state
        record = state.connected(robot, open_link=False)
        task = state.dispatcher.tasks.get(task_id.lower())
        if task is None or task.state != "queued":
            found = f"it {task.state}" if task is not None else "no such task"
            raise FleetError(f"expected a task queued for {record.id}, found {found} ({task_id})")
        if task.id not in record.queued:
            raise FleetError(f"expected a task queued for {record.id}, found {task.id} queued for {task.robot}")
        record.queued.remove(task.id)
        state.dispatcher.withdraw(task.id)
        state.say(f"{task.id} taken off {record.id}'s queue by the operator, before it began")
        return task

    def drop_queue(self, record: RobotRecord) -> list[str]:
        """A lost robot's queued jobs: they were for it alone, so they fail with it (the dispatcher says so)."""
        dropped = list(record.queued)
        record.queued.clear()
        return dropped

    async def _run_job(self, record: RobotRecord, task: Task, tasks: Sequence[Atom]) -> None:
        state = self.state
        ask = request("TASK", {"tasks": [tuple(p.lower() for p in t) for t in tasks], "task-id": task.id},
                      id=state.next_id(), sender=speech.COORDINATOR, receiver=record.id)
        if record.peer is None:
            return
        try:
            answer = await record.peer.request(ask, TASK_TIMEOUT_S)
        except CommsError:
            return
        await self._answered(record, task, answer)

    # --- a robot lost ------------------------------------------------------------------------
    def forget_signals(self, record: RobotRecord) -> None:
        """The arrivals ``record``'s robot waited for concern nobody now."""
        for name, robot in list(self.state.signals.items()):
            if robot == record.id:
                del self.state.signals[name]

    def take_back(self, back: Sequence[Task]) -> None:
        """A lost robot's tasks: done if the box got there, else to the contract net (once the box is back)."""
        state = self.state
        for task in back:
            where = state.boxes.get(task.box)
            if where == task.target:
                state.dispatcher.done(task.id)       # it got there before the robot could say so
            elif where != task.source:
                state.dispatcher.hold(task.id)
                state.say(f"{task.id} goes back to the contract net once {task.box} is on {task.source} again")
            else:
                state.say(f"{task.id} goes back to the contract net")


def _diagnosis(answer: Message) -> str | None:
    """The robot's diagnosis of a failure, when its answer carries one (``:diagnosis``), else None."""
    value = answer.param("diagnosis")
    return None if value is None else str(to_plain(value))
