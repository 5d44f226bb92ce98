"""Joint planning at the coordinator: one plan for the whole truck, asked of the workstation, split by robot.

The problem and the split are :mod:`robot.fleet.joint`'s; this part asks
for the plan over its own link, hands each robot its tasks one after the
other, and when there is no plan falls back to individual planning (the
contract net takes the boxes on the ramp).
"""

from __future__ import annotations

from collections.abc import Callable

from clamr import request_plan
from clamr.constructors import plan_steps

from ..comms import WorkstationLink
from ..comms.link import LinkConfig
from ..cpl import fleet_speech as speech
from ..errors import CommsError, FleetError
from .dispatch import Task
from .joint import JointTask, joint_problem, split_plan
from .state import FleetState, RobotRecord

__all__ = ["JointPlanning"]


class JointPlanning:
    """The fleet's one plan, and each robot's part of it."""

    def __init__(self, state: FleetState, start: Callable[[RobotRecord, Task, JointTask], None],
                 add_task: Callable[[str, str], Task | None]) -> None:
        self.state = state
        self.start = start
        self.add_task = add_task
        self._parts: dict[str, list[JointTask]] | None = None

    async def prepare(self) -> None:
        """Before the world starts: in joint planning, ask for the fleet's plan now (see Coordinator.prepare)."""
        state = self.state
        if state.config.planning == "joint" and not state.scenario_given and self._parts is None:
            self._parts = await self._joint_parts()

    async def _joint_parts(self) -> dict[str, list[JointTask]] | None:
        """Each robot's part of one plan for the whole truck; None (and individual planning) if there is none."""
        state = self.state
        problem_state, tasks = joint_problem(state.layout, state.manifest)
        link = WorkstationLink(state.config.workstation or "127.0.0.1:1", "coordinator",
                               LinkConfig(give_up_after_s=20), state.log)
        ask = request_plan(domain="fleet", problem="fleet", id=f"co-plan-{state.next_number()}",
                           sender=speech.COORDINATOR, receiver="workstation",
                           state=[tuple(int(p) if p.isdigit() else p.lower() for p in fact) for fact in problem_state],
                           tasks=[tuple(p.lower() for p in t) for t in tasks])
        try:
            reply = await link.request(ask)
            steps = plan_steps(reply) if not reply.is_failure else None
            if not steps:
                raise FleetError(f"the workstation has no joint plan: {reply.param('reason') or 'no plan'}")
            plain = [tuple(str(p).upper() for p in step) for step in steps]
            first_at: dict[str, str] = {}
            for box, node in state.manifest:
                first_at.setdefault(node, box)
            parts = split_plan(plain, state.layout, {box: first_at[node] != box for box, node in state.manifest})
        except (CommsError, FleetError) as exc:
            state.say(f"joint planning failed ({exc}); planning individually instead")
            state.planning_used = "individual"
            return None
        finally:
            await link.close()
        state.say(f"joint plan: {len(plain)} steps, {sum(len(p) for p in parts.values())} tasks for "
                  + ", ".join(f"{r} {len(p)}" for r, p in parts.items()))
        return parts

    async def plan(self) -> None:
        """The world has started: each robot gets its first joint task (or the ramp's boxes go to the net)."""
        state = self.state
        if self._parts is None:
            self._parts = await self._joint_parts()
        if self._parts is None:
            for box, place in state.boxes.items():
                if place in state.layout.ramp:
                    self.add_task(box, place)
            return
        for robot, own in self._parts.items():
            record = state.robots[robot]
            record.joint.extend(own)
            if own:
                self.next(record)

    def next(self, record: RobotRecord) -> None:
        """``record``'s robot's next joint task, sent."""
        state = self.state
        joint = record.joint.popleft()
        task = state.dispatcher.add(joint.box, joint.source, joint.target)
        state.dispatcher.assign(task.id, record.id)
        after = f", once {joint.after}" if joint.after is not None else ""
        state.say(f"{task.id}: {joint.box} from {joint.source} to {joint.target} for {record.id} "
                  f"(joint plan{after})")
        self.start(record, task, joint)

    def release(self, record: RobotRecord) -> None:
        """A robot's joint tasks not yet started go to the contract net."""
        state = self.state
        while record.joint:
            joint = record.joint.popleft()
            task = state.dispatcher.add(joint.box, joint.source, joint.target)
            if state.boxes.get(joint.box) != joint.source:
                state.dispatcher.hold(task.id)
