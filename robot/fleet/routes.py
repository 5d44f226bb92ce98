"""Route reservations at the coordinator: RESERVE, WAITING, the grant, RELEASE and withdrawal.

The decisions are the :class:`~robot.fleet.reservations.ReservationTable`'s;
this desk turns the robots' speech acts into its requests and its grants
and waits back into speech acts, and counts each robot's waits.
"""

from __future__ import annotations

import itertools

from clamr import Message

from ..cpl import fleet_speech as speech
from ..cpl.fleet_speech import track_key
from ..errors import FleetError
from .reservations import Granted, ReservationError, Waiting
from .state import FleetState, RobotRecord

__all__ = ["RouteDesk"]


class RouteDesk:
    """Who may drive where, in the robots' words."""

    def __init__(self, state: FleetState) -> None:
        self.state = state
        self._priorities = itertools.count(10_000)  # for requests of tasks the dispatcher does not know

    def _priority(self, task_id: str) -> int:
        task = self.state.dispatcher.tasks.get(task_id)
        return task.number if task is not None else next(self._priorities)

    async def reserve(self, record: RobotRecord, message: Message) -> None:
        """A RESERVE: accepted at once, then granted now or after a WAITING."""
        state = self.state
        task_id, nodes, tracks = speech.read_reserve(message)
        resources = [*nodes, *(track_key(a, b) for a, b in tracks)]
        try:
            decision = state.table.request(record.id, resources, self._priority(task_id), task_id)
        except ReservationError as exc:
            raise FleetError(str(exc)) from exc
        assert record.peer is not None
        await record.peer.send(speech.accept(message, state.next_id()))
        record.reserving, record.reserving_task = message, task_id
        if isinstance(decision, Granted):
            await self.grant([decision])
        else:
            await self._wait(record, decision)

    async def release(self, record: RobotRecord, message: Message) -> None:
        """A RELEASE: what the robot drove past (or everything, which also ends a request still waiting)."""
        nodes, tracks, at, everything = speech.read_release(message)
        if everything:
            await self._withdraw(record)
            grants = self.state.table.release_all(record.id, at)
        else:
            grants = self.state.table.release(record.id, [*nodes, *(track_key(a, b) for a, b in tracks)], at)
        await self.grant(grants)

    async def drop(self, record: RobotRecord) -> None:
        """A robot has gone: what it held is free, and whoever waited for it may go."""
        await self.grant(self.state.table.drop(record.id))

    async def _withdraw(self, record: RobotRecord) -> None:
        """A robot gave everything back while its route was still waiting (its job was stopped): close the request."""
        ask, record.reserving = record.reserving, None
        if ask is None:
            return
        record.stop_waiting(self.state.clock_s)
        self.state.say(f"{record.id} withdrew its reservation ({record.reserving_task})")
        if record.peer is not None:
            await self.state.refuse(record.peer, ask, "withdrawn: the robot released everything before its route "
                                    "was granted", "withdrawn")

    async def _wait(self, record: RobotRecord, decision: Waiting) -> None:
        record.waits += 1
        record.waiting_since_s = self.state.clock_s
        on = " ".join(decision.on)
        self.state.say(f"{record.id} waits for {', '.join(decision.blocked_by)} ({on})")
        await self.state.send(record, speech.waiting(decision.task, decision.blocked_by, decision.on,
                                                     receiver=record.id))

    async def grant(self, grants: list[Granted]) -> None:
        for grant in grants:
            record = self.state.robots[grant.robot]
            ask = record.reserving
            record.reserving = None
            if record.stop_waiting(self.state.clock_s):
                self.state.say(f"{record.id} may go ({grant.task})")
            if ask is not None:
                await self.state.send(record, speech.granted(ask, self.state.next_id()))
