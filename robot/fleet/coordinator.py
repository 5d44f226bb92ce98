"""The coordinator: the fleet's contract net, reservations and leases, and joint plans, over CLAMR.

Every robot of the fleet keeps one CLAMR connection to the coordinator.
The coordinator listens (:class:`~robot.comms.server.PeerServer`), routes
each robot's message to the part of it whose idea it is, and tells the
parts what the runner tells it.  The parts, one module each, share one
:class:`~robot.fleet.state.FleetState`:

- :mod:`robot.fleet.contract_net`: boxes become tasks, rounds, offers, awards
  (decided by the :class:`~robot.fleet.dispatch.Dispatcher`);
- :mod:`robot.fleet.routes`: route reservations (decided by the
  :class:`~robot.fleet.reservations.ReservationTable`);
- :mod:`robot.fleet.assignments`: tasks sent to robots and their answers;
- :mod:`robot.fleet.joint_planning`: the plan the workstation makes for the
  whole fleet (:mod:`robot.fleet.joint`);
- :mod:`robot.fleet.leases`: who has gone silent.

The speech acts are :mod:`robot.cpl.fleet_speech`'s; docs/fleet.md has the
whole exchange.

The coordinator has no clock of its own: time is simulated time, from the
world's snapshots (:meth:`Coordinator.on_clock`) and the robots' STATUS
messages, so a lease lapses after simulated seconds and a test never
waits on the wall clock.  Where boxes are it learns from the warehouse's
place sensors (:meth:`Coordinator.on_box`), never from a robot's pose.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from clamr import Message, Performative, ProtocolViolation, Symbol, signal

from ..comms import Incoming, MessageLog, PeerServer
from ..cpl import fleet_speech as speech
from ..cpl.fleet_layout import FleetLayout
from ..errors import CommsError, FleetError
from ..lpl.terms import Atom
from ..stopping import cancel_and_wait
from .assignments import Assignments, Dispatched
from .contract_net import ContractNet
from .dispatch import Dispatcher, Task
from .joint import arrival_signal
from .joint_planning import JointPlanning
from .leases import Leases
from .reservations import ReservationTable
from .routes import RouteDesk
from .snapshot import fleet_state_snapshot
from .state import PLANNING_MODES, CoordinatorConfig, FleetState, RobotRecord

__all__ = ["Coordinator", "CoordinatorConfig", "RobotRecord", "PLANNING_MODES"]


class Coordinator:
    """The fleet's coordinator; ``scenario`` gives robots tasks directly (no contract net, no boxes)."""

    def __init__(
        self,
        layout: FleetLayout,
        config: CoordinatorConfig | None = None,
        manifest: Sequence[tuple[str, str]] = (),
        scenario: Mapping[str, Sequence[Atom]] | None = None,
        notify: Callable[[float, str], None] | None = None,
    ) -> None:
        self.state = FleetState(layout, config or CoordinatorConfig(), manifest, scenario, notify)
        self.routes = RouteDesk(self.state)
        self.assignments = Assignments(self.state, self._answered)
        self.contract_net = ContractNet(self.state, self.assignments.start)
        self.joint = JointPlanning(self.state, self.assignments.start, self.contract_net.add_task)
        self.leases = Leases(self.state, self._lapsed)
        self.inbox: asyncio.Queue[Incoming] = asyncio.Queue()
        self.server: PeerServer | None = None
        self._joined = asyncio.Event()
        self._handler: asyncio.Task[None] | None = None
        self._changed = asyncio.Condition()         # notified after each message handled, task answered, lapse

    # --- what others read of it ----------------------------------------------------------
    @property
    def layout(self) -> FleetLayout:
        return self.state.layout

    @property
    def config(self) -> CoordinatorConfig:
        return self.state.config

    @config.setter
    def config(self, config: CoordinatorConfig) -> None:
        """The runner sets the planning mode and the workstation once it has started the workstation."""
        self.state.config = config

    @property
    def robots(self) -> dict[str, RobotRecord]:
        return self.state.robots

    @property
    def dispatcher(self) -> Dispatcher:
        return self.state.dispatcher

    @property
    def table(self) -> ReservationTable:
        return self.state.table

    @property
    def log(self) -> MessageLog:
        return self.state.log

    @property
    def scenario(self) -> dict[str, list[Atom]]:
        return self.state.scenario

    @property
    def began(self) -> bool:
        return self.state.began

    @property
    def planning_used(self) -> str:
        return self.state.planning_used

    @property
    def failures(self) -> deque[dict[str, Any]]:
        return self.state.failures

    @property
    def clock_s(self) -> float:
        return self.state.clock_s

    def next_id(self) -> str:
        return self.state.next_id()

    def live(self) -> list[RobotRecord]:
        return self.state.live()

    def snapshot(self) -> dict[str, Any]:
        """Plain data: tasks, reservations, and each robot's last status and figures."""
        return fleet_state_snapshot(self.state)

    async def until(self, condition: Callable[[], bool]) -> None:
        """Return once ``condition()`` holds, checked after each message handled, task answered and lease lapsed.

        For whoever must see the coordinator's state move (a test, an
        operator's script) without guessing how long that takes.
        """
        async with self._changed:
            await self._changed.wait_for(condition)

    async def _notify(self) -> None:
        async with self._changed:
            self._changed.notify_all()

    # --- life --------------------------------------------------------------------------
    async def start(self, host: str = "127.0.0.1", port: int = 0) -> tuple[str, int]:
        self.server = PeerServer(host, port, self.state.log, self.inbox)
        bound = await self.server.start()
        self._handler = asyncio.get_running_loop().create_task(self._handle_all(), name="coordinator")
        return bound

    async def close(self) -> None:
        await cancel_and_wait([*self.state.tasks, self._handler])
        if self.server is not None:
            await self.server.close()

    # --- what operators ask ------------------------------------------------------------
    async def ask(self, robot: str, message: Message, timeout_s: float = 60.0) -> list[Message]:
        """Send an operator's request to ``robot`` over its connection; every reply, ending with the final one.

        The robots of a fleet listen to no one but their coordinator, so an
        operator's ``QUERY``, ``REQUEST :action CANCEL`` or ``REQUEST TASK``
        goes through here.  Raises :class:`FleetError` for a robot that is
        not (or no longer) connected, :class:`~robot.errors.CommsError` when
        the link fails or no answer comes in time.
        """
        record = self.state.connected(robot)
        assert record.peer is not None
        return await record.peer.exchange(message, timeout_s)

    async def dispatch(self, robot: str, tasks: Sequence[Atom]) -> Dispatched:
        """An operator's tasks for ``robot``, as one job (one plan, one route): the task, sent or queued.

        Refused (:class:`FleetError`) when the robot is not connected.  A
        robot that is busy gets it when it is free: it waits in that robot's
        queue, in the order given (``Dispatched.place``, 1 for the next),
        ahead of anything the contract net could award the robot.  It is
        answered like any other; a failure does not send it to the contract net.
        """
        return self.assignments.dispatch(robot, tasks)

    async def withdraw(self, robot: str, task_id: str) -> Task:
        """Take an operator's job off ``robot``'s queue before it began (FleetError if it is not queued there)."""
        task = self.assignments.withdraw(robot, task_id)
        await self._notify()
        return task

    def queued_for(self, task_id: str) -> str | None:
        """The robot a job is queued for, not yet begun; None when it is not queued."""
        task = self.state.dispatcher.tasks.get(task_id.lower())
        return task.robot if task is not None and task.state == "queued" else None

    # --- what the runner tells it ------------------------------------------------------
    async def prepare(self) -> None:
        """Before the world starts: in joint planning, ask for the fleet's plan now.

        Planning takes no simulated time, and the robots would only stand and
        tick while it is made, so the runner asks before it starts them.
        """
        await self.joint.prepare()

    async def begin(self) -> None:
        """The world has started: plan jointly, or give the scenario's tasks, or let the contract net run."""
        state = self.state
        if state.began:
            return
        state.began = True
        await self._joined.wait()     # each robot spoke before it entered the world: its STATUS is on the way
        if state.scenario:
            for robot in list(state.scenario):
                await self.assignments.next_scenario_task(state.robots[robot])
        elif state.config.planning == "joint":
            await self.joint.plan()
        await self.contract_net.run()

    def retire(self) -> None:
        """The run is over: robots now leave on purpose, so their silence is no lapse."""
        self.state.retiring = True

    async def on_clock(self, time_s: float) -> None:
        """Simulated time has reached ``time_s`` (the world's snapshots): the contract net's deadlines."""
        if time_s <= self.state.clock_s:
            return
        self.state.clock_s = time_s
        self.leases.check()
        await self.contract_net.run()

    async def on_box(self, box: str, place: str | None, arrived: bool = False) -> None:
        """The place sensors: ``box`` came to rest on ``place`` (None: it left its place)."""
        state = self.state
        state.boxes[box] = place
        if place is None:
            return
        for record in state.live():
            await state.send(record, _blockloc(record.id, box, place))
        if not arrived:
            return
        waiting = state.signals.pop(arrival_signal(box), None)
        if waiting is not None:
            await state.send(state.robots[waiting], signal(arrival_signal(box), sender=speech.COORDINATOR,
                                                           receiver=waiting))
        known = [t for t in state.dispatcher.tasks.values() if t.box == box]
        for task in known:
            if task.state == "held" and place == task.source:
                state.dispatcher.ready(task.id)
        if not known and place in state.layout.ramp and not state.scenario_given and self.contract_net.contracting():
            self.contract_net.add_task(box, place)
        await self.contract_net.run()

    # --- what follows from what --------------------------------------------------------
    async def _answered(self, record: RobotRecord) -> None:
        """A robot answered its task: its next one (a scenario's, a joint plan's), and the contract net."""
        if self.state.scenario_given:
            await self.assignments.next_scenario_task(record)
        elif record.joint:
            self.joint.next(record)
        self.assignments.next_queued(record)      # the operator's next job for it, before the contract net's
        await self.contract_net.run()
        await self._notify()

    async def _lapsed(self, record: RobotRecord) -> None:
        """A robot's lease lapsed: its routes are free, its tasks go back, its joint tasks to the net."""
        await self.routes.drop(record)
        for task_id in self.assignments.drop_queue(record):
            self.state.alert("failed", record.id, f"{task_id} (queued for {record.id}) not run: {record.id} is lost",
                             task=task_id, reason=f"{record.id} is lost")
            self.state.say(f"{task_id}, queued for {record.id}, fails with it: it was for {record.id} alone")
        back = self.state.dispatcher.lost(record.id)
        self.joint.release(record)
        self.assignments.forget_signals(record)
        self.assignments.take_back(back)
        await self._notify()

    # --- messages from the robots ------------------------------------------------------
    async def _handle_all(self) -> None:
        while True:
            incoming = await self.inbox.get()
            self.leases.handled(incoming.peer)
            try:
                await self._handle(incoming)
            except FleetError as exc:
                message = incoming.message
                if isinstance(message, Message) and message.id is not None and not message.is_reply:
                    await self.state.refuse(incoming.peer, message, str(exc))
                else:
                    self.state.say(f"ignored a message from {incoming.peer.name}: {exc}")
            except CommsError as exc:     # the robot went while it was being answered: its lease decides
                self.state.say(f"could not answer {incoming.peer.name}: {exc}")
            await self._notify()

    async def _handle(self, incoming: Incoming) -> None:
        state = self.state
        message, peer = incoming.message, incoming.peer
        if isinstance(message, ProtocolViolation) or not isinstance(message, Message):
            state.say(f"{peer.name} sent something the coordinator does not read: {message!r:.100}")
            return
        sender = message.sender.name.lower() if message.sender is not None else ""
        record = state.robots.get(sender)
        if record is None:
            raise FleetError(f"expected a message from a robot of the fleet ({', '.join(state.robots)}), "
                             f"found sender {sender or 'none'}")
        if record.lost_at_s is not None:
            if message.id is not None and not message.is_reply:
                await state.refuse(peer, message, f"{sender}'s lease lapsed at {record.lost_at_s:.1f} s",
                                   "lease-lapsed")
            return
        if record.peer is None:
            await self._joins(record, incoming)
        perf, action = message.performative, message.action_name
        if perf is Performative.INFORM and action == "STATUS":
            fields = speech.read_status(message)
            fields.setdefault("plan", record.status.get("plan"))    # a robot sends its plan only when it changes
            record.status = fields
            self.leases.heard(record, fields["time-s"])
            self.leases.check()
        elif perf is Performative.OFFER and action == "TASK":
            await self.contract_net.offer(record, message)
        elif perf is Performative.REQUEST and action == "RESERVE":
            await self.routes.reserve(record, message)
        elif perf is Performative.INFORM and action == "RELEASE":
            await self.routes.release(record, message)
        elif message.id is not None and perf in (Performative.REQUEST, Performative.QUERY, Performative.OFFER):
            raise FleetError(f"expected OFFER :action TASK, REQUEST :action RESERVE, INFORM STATUS or RELEASE, "
                             f"found {perf.value} :action {action}")

    async def _joins(self, record: RobotRecord, incoming: Incoming) -> None:
        """A robot's first message: its connection is its own from now on, and it hears where the boxes are."""
        state = self.state
        record.peer = incoming.peer
        record.last_seen_s = state.clock_s
        state.say(f"{record.id} joined")
        for box, place in state.boxes.items():     # what the place sensors said before it was here
            if place is not None:
                await state.send(record, _blockloc(record.id, box, place))
        if all(r.peer is not None for r in state.robots.values()):
            self._joined.set()


def _blockloc(robot: str, box: str, place: str) -> Message:
    return Message(Performative.INFORM, action="BLOCKLOC", sender=speech.COORDINATOR, receiver=robot,
                   params={"block": Symbol(box), "node": Symbol(place)})
