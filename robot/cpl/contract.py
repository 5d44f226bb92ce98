"""The robot's side of the contract net, and of the joint plan's ordering constraints.

* ``INFORM :action ANNOUNCE``: a round of tasks.  A robot with nothing to
  do offers on each (``OFFER :action TASK`` with ``:cost``, the metres of
  its route to the box, to the shelf and home, from where it stands); a
  busy robot stays silent.  The coordinator answers each offer: ACK-LEDGE
  for the one that won (its REQUEST TASK follows), INFORM AWARD for the
  others, naming the winner.
* ``REQUEST-QUEST-WHEN :signal S :action TASK``: a task of the joint plan
  that must wait for something another robot's part brings about (a box
  that arrives only once another box was taken).  It is acknowledged and
  kept, in the order received, until ``INFORM :action SIGNAL :params (:name S)``;
  then it is ready to run.  A signal that comes first is remembered.
* ``INFORM :action WAITING``: the coordinator's word on a reservation the
  robot is waiting for (:mod:`robot.cpl.reservations`).

Everything else goes to the single-robot CPL (:mod:`robot.cpl.layer`).
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from clamr import Message, Performative, acknowledge, to_plain

from ..comms.peer import Incoming, Peer
from ..errors import BadTaskError, CommsError, FleetError, LplError
from ..lpl.world_model import WorldModel
from . import fleet_speech as speech
from .fleet_layout import FleetLayout
from .jobs import Job, JobOrigin
from .reservations import RouteReservations
from .tasks import read_tasks

__all__ = ["ContractNet", "Bid"]

#: Longest wait for the coordinator's answer to an offer, in wall seconds.
_ANSWER_TIMEOUT_S = 600.0


@dataclass(frozen=True)
class Bid:
    """An offer made and how it ended."""

    task_id: str
    cost: float
    won: bool


class ContractNet:
    """Bids on announced tasks; holds the joint plan's tasks until their signals."""

    def __init__(
        self,
        robot_id: str,
        layout: FleetLayout,
        world: WorldModel,
        reservations: RouteReservations,
        is_idle: Callable[[], bool],
        next_id: Callable[[], str],
        note: Callable[[str], None],
        task_names: Callable[[], frozenset[str] | None],
        domain: str = "fleet",
    ) -> None:
        self.robot = robot_id.lower()
        self.layout = layout
        self.world = world
        self.reservations = reservations
        self.is_idle = is_idle
        self.next_id = next_id
        self.note = note
        self.task_names = task_names
        self.domain = domain
        self.held: list[tuple[str, Job]] = []
        self.ready: deque[Job] = deque()
        self.fired: set[str] = set()
        self.bids: list[Bid] = []
        self._offers: set[asyncio.Task[None]] = set()

    def takes(self, message: object) -> bool:
        """Whether this module answers ``message`` (else the single-robot CPL does)."""
        if not isinstance(message, Message):
            return False
        perf, action = message.performative, message.action_name
        if perf is Performative.INFORM and action in ("ANNOUNCE", "WAITING"):
            return True
        return perf is Performative.REQUEST_QUEST_WHEN and action == "TASK" and message.param("plan") is not None

    def pending(self) -> bool:
        """Whether a joint task is held or ready (so the robot is not idle)."""
        return bool(self.held or self.ready)

    async def handle(self, incoming: Incoming) -> None:
        message, peer = incoming.message, incoming.peer
        assert isinstance(message, Message)
        action = message.action_name
        try:
            if action == "ANNOUNCE":
                await self._announced(peer, message)
            elif action == "WAITING":
                self.reservations.on_waiting(message)
            else:
                await self._hold(peer, message)
        except (BadTaskError, FleetError, LplError) as exc:
            self.note(f"ignored {message.performative.value} :action {action}: {exc}")

    def signal(self, message: Message) -> None:
        """``INFORM :action SIGNAL``: release the held tasks waiting for it (in order)."""
        name = message.param("name")
        if name is None:
            return
        key = str(to_plain(name)).lower()
        self.fired.add(key)
        still: list[tuple[str, Job]] = []
        for wanted, job in self.held:
            if wanted == key:
                self.note(f"signal {key}: starting {' '.join(job.tasks[0]).lower()}")
                self.ready.append(job)
            else:
                still.append((wanted, job))
        self.held = still

    async def _hold(self, peer: Peer, message: Message) -> None:
        tasks = read_tasks(message, self.domain, self.task_names())
        assert message.signal is not None
        await peer.send(acknowledge(message, id=self.next_id(), sender=self.robot))
        job = Job(tasks, JobOrigin(peer, message, "request-when"))
        key = message.signal.name.lower()
        if key in self.fired:
            self.ready.append(job)
        else:
            self.held.append((key, job))
            self.note(f"task {' '.join(tasks[0]).lower()} waits for signal {key}")

    async def _announced(self, peer: Peer, message: Message) -> None:
        round_number, _deadline, tasks = speech.read_announce(message)
        if not self.is_idle() or self.pending():
            return
        at = self.world.pose.node
        home = self.layout.homes[self.robot]
        for task_id, box, source, target in tasks:
            try:
                cost = self.layout.trip_m(self.robot, at, source, target)
            except FleetError as exc:
                self.note(f"round {round_number}: no offer for {task_id}: {exc}")
                continue
            offer = speech.offer(task_id, ("deliver", self.robot, box, target, home), cost, id=self.next_id(),
                                 sender=self.robot)
            task = asyncio.get_running_loop().create_task(self._offer(peer, offer, task_id, cost))
            self._offers.add(task)
            task.add_done_callback(self._offers.discard)

    async def _offer(self, peer: Peer, offer: Message, task_id: str, cost: float) -> None:
        try:
            answer = await peer.request(offer, _ANSWER_TIMEOUT_S)
        except CommsError as exc:
            self.note(f"offer for {task_id} got no answer: {exc}")
            return
        won = answer.performative is Performative.ACK_LEDGE
        self.bids.append(Bid(task_id, cost, won))
        if won:
            self.note(f"won {task_id} at cost {cost:.1f}")
        else:
            winner = answer.param("winner")
            self.note(f"lost {task_id} to {to_plain(winner) if winner is not None else 'nobody'}")
