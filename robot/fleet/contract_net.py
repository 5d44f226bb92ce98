"""The contract net at the coordinator: tasks from the ramp, rounds announced, offers taken, awards told.

Who wins is the :class:`~robot.fleet.dispatch.Dispatcher`'s decision; this
desk says it in speech acts (ANNOUNCE, the ACK-LEDGE of a winning OFFER,
INFORM AWARD to the others) and hands each award to ``start`` (the
assignments, which send the task).
"""

from __future__ import annotations

from collections.abc import Callable

from clamr import Message

from ..cpl import fleet_speech as speech
from .dispatch import Award, Task
from .state import FleetState, RobotRecord

__all__ = ["ContractNet"]


class ContractNet:
    """Boxes become tasks, tasks go to the cheapest offer."""

    def __init__(self, state: FleetState, start: Callable[[RobotRecord, Task], None]) -> None:
        self.state = state
        self.start = start
        self._offers: dict[str, Message] = {}       # "task-id/robot" -> the OFFER, until answered

    def contracting(self) -> bool:
        """Whether new boxes go to the contract net (always, unless a joint plan has them all)."""
        return self.state.planning_used == "individual"

    def add_task(self, box: str, place: str) -> Task | None:
        """``box`` on ramp place ``place`` becomes a task to the nearest free shelf place (None: no place free)."""
        state = self.state
        taken = {t.target for t in state.dispatcher.tasks.values()} | {p for p in state.boxes.values() if p}
        target = state.layout.nearest_shelf(place, [s for s in state.layout.shelves if s not in taken])
        if target is None:
            state.say(f"no free shelf place for {box}")
            return None
        task = state.dispatcher.add(box, place, target, state.clock_s)
        state.say(f"{task.id}: {box} from {place} to {target}")
        return task

    async def run(self) -> None:
        """Close a round whose time is up (or that every robot answered), open the next if tasks wait."""
        state = self.state
        if not state.began or state.scenario_given:
            return
        awards = state.dispatcher.close_round(state.clock_s)
        if awards is not None:
            await self._award(awards)
        current = state.dispatcher.open_round(state.clock_s)
        if current is None:
            return
        invited = sorted(r for r in current.invited if state.robots[r].peer is not None)
        tasks = [(t, state.dispatcher.tasks[t]) for t in current.tasks]
        listed = [(tid, t.box, t.source, t.target) for tid, t in tasks]
        again = [tid for tid, t in tasks if t.taken_back]
        state.say(f"round {current.number}: {', '.join(tid for tid, _t in tasks)} announced to {', '.join(invited)}"
                  + (f" ({', '.join(again)} re-announced)" if again else ""))
        for robot in invited:
            await state.send(state.robots[robot], speech.announce(current.number, current.deadline_s, listed,
                                                                  id=state.next_id(), receiver=robot))

    async def offer(self, record: RobotRecord, message: Message) -> None:
        """An OFFER on an announced task: kept until the round closes (refused at once if not invited)."""
        state = self.state
        task_id, cost = speech.read_offer(message)
        current = state.dispatcher.round
        if current is None or task_id not in current.tasks or record.id not in current.invited:
            await state.send(record, speech.award_notice(message, task_id, "none", 0.0))
            return
        self._offers[f"{task_id}/{record.id}"] = message
        state.dispatcher.offer(record.id, task_id, cost)
        if all(record.id in current.offers.get(t, {}) for t in current.tasks):
            state.dispatcher.answered(record.id)
        await self.run()

    async def _award(self, awards: list[Award]) -> None:
        state = self.state
        won = {(a.task.id, a.winner): a for a in awards}
        for key in sorted(self._offers):
            task_id, robot = key.split("/")
            offer = self._offers.pop(key)
            award = won.get((task_id, robot))
            if award is not None:
                await state.send(state.robots[robot], speech.accept(offer, state.next_id()))
            else:
                task = state.dispatcher.tasks.get(task_id)
                winner = task.robot if task is not None and task.robot else "none"
                cost = next((a.cost for a in awards if a.task.id == task_id), 0.0)
                await state.send(state.robots[robot], speech.award_notice(offer, task_id, winner, cost))
        for award in awards:
            offers = ", ".join(f"{r} {c:.1f}" for r, c in sorted(award.offers.items()))
            state.say(f"{award.task.id} awarded to {award.winner} (offers: {offers})")
            self.start(state.robots[award.winner], award.task)
