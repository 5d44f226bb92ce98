"""The coordinator: the fleet's contract net, reservations and leases, and joint plans, over CLAMR.

Every robot of the fleet keeps one CLAMR connection to the coordinator.
The coordinator listens (:class:`~robot.comms.server.PeerServer`), and what
it decides it takes from three pure objects: the
:class:`~robot.fleet.dispatch.Dispatcher` (who does which box), the
:class:`~robot.fleet.reservations.ReservationTable` (who may drive where)
and, when planning jointly, the plan the workstation makes for the whole
fleet (:mod:`robot.fleet.joint`).  The speech acts are
:mod:`robot.cpl.fleet_speech`'s; docs/fleet.md has the whole exchange.

The coordinator has no clock of its own: time is simulated time, from the
world's snapshots (:meth:`Coordinator.on_clock`) and the robots' STATUS
messages, so a lease lapses after simulated seconds and a test never
waits on the wall clock.  Where boxes are it learns from the warehouse's
place sensors (:meth:`Coordinator.on_box`), never from a robot's pose.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from clamr import (
    Message,
    Performative,
    ProtocolViolation,
    Symbol,
    inform_failure,
    request,
    request_plan,
    request_when,
    signal,
    to_plain,
)
from clamr.constructors import plan_steps

from ..comms import Incoming, MessageLog, Peer, PeerServer, WorkstationLink
from ..comms.link import LinkConfig
from ..cpl import fleet_speech as speech
from ..cpl.fleet_layout import FleetLayout
from ..cpl.fleet_speech import track_key
from ..errors import CommsError, FleetError
from ..lpl.terms import Atom, format_atom
from ..stopping import cancel_and_wait
from .dispatch import Award, Dispatcher, Task
from .joint import JointTask, arrival_signal, joint_problem, split_plan
from .reservations import Granted, ReservationError, ReservationTable, Waiting

__all__ = ["Coordinator", "CoordinatorConfig", "RobotRecord", "PLANNING_MODES"]

PLANNING_MODES = ("individual", "joint")
#: Longest a task may take, in wall seconds, before the coordinator stops waiting for its answer.
_TASK_TIMEOUT_S = 3600.0
#: Turns of the event loop a suspected robot's reader gets to read what is waiting before its silence counts.
_SETTLE_TURNS = 4


@dataclass(frozen=True)
class CoordinatorConfig:
    """``planning``: individual (contract net, each robot plans its own task) or joint (one plan for all)."""

    planning: str = "individual"
    lease_s: float = 5.0
    bid_window_s: float = 2.0
    workstation: str | None = None


@dataclass
class RobotRecord:
    """What the coordinator knows of one robot."""

    id: str
    peer: Peer | None = None
    last_seen_s: float = 0.0
    status: dict[str, Any] = field(default_factory=dict)
    lost_at_s: float | None = None
    tasks_done: int = 0
    waits: int = 0
    wait_s: float = 0.0
    waiting_since_s: float | None = None
    reserving: Message | None = None           # its RESERVE request, until granted
    reserving_task: str = ""
    joint: deque[JointTask] = field(default_factory=deque)
    current: str | None = None                 # the task id it is doing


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
        self.layout = layout
        self.config = config or CoordinatorConfig()
        if self.config.planning not in PLANNING_MODES:
            raise FleetError(f"expected planning {' or '.join(PLANNING_MODES)}, found {self.config.planning!r}")
        self.manifest = tuple(manifest)
        self.scenario = {robot: list(tasks) for robot, tasks in (scenario or {}).items()}
        self.scenario_given = bool(self.scenario)
        self.notify = notify or (lambda t, text: None)
        self.robots = {robot: RobotRecord(robot) for robot in layout.robots}
        self.table = ReservationTable(layout.homes)
        self.dispatcher = Dispatcher(layout.robots, self.config.bid_window_s)
        self.log = MessageLog(keep=200)
        self.inbox: asyncio.Queue[Incoming] = asyncio.Queue()
        self.server: PeerServer | None = None
        self.clock_s = 0.0
        self.heard_s = 0.0          # the latest time any robot has reported (the leases' clock)
        self.boxes: dict[str, str | None] = {}
        self.began = False
        self.retiring = False
        self._joined = asyncio.Event()
        self._parts: dict[str, list[JointTask]] | None = None
        self.planning_used = self.config.planning
        self._ids = itertools.count(1)
        self._offers: dict[str, Message] = {}       # "task-id/robot" -> the OFFER, until answered
        self._signals: dict[str, str] = {}          # signal name -> robot waiting for it
        self._priorities = itertools.count(10_000)  # for requests of tasks the dispatcher does not know
        self._tasks: set[asyncio.Task[None]] = set()
        self._handler: asyncio.Task[None] | None = None
        self._handled: dict[Peer, int] = {}         # messages taken from the inbox, per connection (the leases)
        self._suspects: set[str] = set()            # robots whose silence is being confirmed
        self._changed = asyncio.Condition()         # notified after each message handled, task answered, lapse
        #: The tasks robots failed, with their reasons (and a diagnosis, where the robot sent one).
        self.failures: deque[dict[str, Any]] = deque(maxlen=50)

    # --- life --------------------------------------------------------------------------
    async def start(self, host: str = "127.0.0.1", port: int = 0) -> tuple[str, int]:
        self.server = PeerServer(host, port, self.log, self.inbox)
        bound = await self.server.start()
        self._handler = asyncio.get_running_loop().create_task(self._handle_all(), name="coordinator")
        return bound

    async def close(self) -> None:
        await cancel_and_wait([*self._tasks, self._handler])
        if self.server is not None:
            await self.server.close()

    def _spawn(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def next_id(self) -> str:
        return f"co-{next(self._ids)}"

    def say(self, text: str) -> None:
        self.notify(self.clock_s, text)

    def live(self) -> list[RobotRecord]:
        return [r for r in self.robots.values() if r.lost_at_s is None and r.peer is not None]

    async def _send(self, record: RobotRecord, message: Message) -> None:
        if record.peer is None or record.lost_at_s is not None:
            return
        try:
            await record.peer.send(message)
        except CommsError as exc:
            self.say(f"could not reach {record.id}: {exc}")

    async def ask(self, robot: str, message: Message, timeout_s: float = 60.0) -> list[Message]:
        """Send an operator's request to ``robot`` over its connection; every reply, ending with the final one.

        The robots of a fleet listen to no one but their coordinator, so an
        operator's ``QUERY``, ``REQUEST :action CANCEL`` or ``REQUEST TASK``
        goes through here.  Raises :class:`FleetError` for a robot that is
        not (or no longer) connected, :class:`~robot.errors.CommsError` when
        the link fails or no answer comes in time.
        """
        record = self.robots.get(robot.lower())
        if record is None:
            raise FleetError(f"expected a robot of the fleet ({', '.join(self.robots)}), found {robot}")
        if record.peer is None or record.lost_at_s is not None or record.peer.closed:
            raise FleetError(f"expected {record.id} to be connected, found it "
                             f"{'gone' if record.lost_at_s is not None else 'not connected'}")
        return await record.peer.exchange(message, timeout_s)

    # --- what the runner tells it ------------------------------------------------------
    async def begin(self) -> None:
        """The world has started: plan jointly, or give the scenario's tasks, or let the contract net run."""
        if self.began:
            return
        self.began = True
        await self._joined.wait()     # each robot spoke before it entered the world: its STATUS is on the way
        if self.scenario:
            for robot in list(self.scenario):
                await self._next_scenario_task(self.robots[robot])
        elif self.config.planning == "joint":
            await self._plan_jointly()
        await self._contract_net()

    def retire(self) -> None:
        """The run is over: robots now leave on purpose, so their silence is no lapse."""
        self.retiring = True

    async def on_clock(self, time_s: float) -> None:
        """Simulated time has reached ``time_s`` (the world's snapshots): the contract net's deadlines."""
        if time_s <= self.clock_s:
            return
        self.clock_s = time_s
        await self._check_leases()
        await self._contract_net()

    async def _check_leases(self) -> None:
        """Lapse the lease of every robot silent for ``lease_s`` while the others spoke.

        The measure is the latest time any robot has reported, not the
        world's clock: the world's stream and the robots' messages reach the
        coordinator by different connections, and under load the one may
        run seconds ahead of the other.  In lockstep a live robot's clock
        keeps up with the others', but the robots' connections are separate
        too: a starved coordinator reads one robot's whole backlog, and
        handles it, before the next robot's turn comes, so a robot that
        spoke as early as the others can look seconds behind them.  Silence
        is therefore judged only on what has been read: a robot that looks
        silent is suspected, the event loop is let turn so that every
        connection's reader reads what is waiting for it, and the robot
        lapses only if its reader read nothing in between and nothing of it
        is left in the inbox.
        """
        if self.retiring:
            return
        for record in list(self.live()):
            if record.id not in self._suspects and self._overdue(record) and not self._unhandled(record):
                assert record.peer is not None
                self._suspects.add(record.id)
                self._spawn(self._confirm_silence(record, record.peer.record.reads))

    def _overdue(self, record: RobotRecord) -> bool:
        return self.heard_s - record.last_seen_s > self.config.lease_s

    def _unhandled(self, record: RobotRecord) -> bool:
        """Whether ``record``'s robot has messages in the inbox the coordinator has not handled yet."""
        peer = record.peer
        return peer is not None and peer.messages_queued > self._handled.get(peer, 0)

    async def _confirm_silence(self, record: RobotRecord, reads: int) -> None:
        """Lapse a suspected robot once every reader has had its turn, unless its own reader read since."""
        try:
            # A turn of the loop polls every socket; the next runs the readers woken by it; one more for margin.
            for _ in range(_SETTLE_TURNS):
                await asyncio.sleep(0)
            peer = record.peer
            if (peer is None or record.lost_at_s is not None or self.retiring or peer.record.reads != reads
                    or self._unhandled(record) or not self._overdue(record)):
                return
            await self._lose(record)
        finally:
            self._suspects.discard(record.id)

    async def on_box(self, box: str, place: str | None, arrived: bool = False) -> None:
        """The place sensors: ``box`` came to rest on ``place`` (None: it left its place)."""
        self.boxes[box] = place
        if place is None:
            return
        for record in self.live():
            await self._send(record, self._blockloc(record.id, box, place))
        if not arrived:
            return
        waiting = self._signals.pop(arrival_signal(box), None)
        if waiting is not None:
            await self._send(self.robots[waiting], signal(arrival_signal(box), sender=speech.COORDINATOR,
                                                          receiver=waiting))
        known = [t for t in self.dispatcher.tasks.values() if t.box == box]
        for task in known:
            if task.state == "held" and place == task.source:
                self.dispatcher.ready(task.id)
        if not known and place in self.layout.ramp and not self.scenario_given and self._contracting():
            self._add_task(box, place)
        await self._contract_net()

    @staticmethod
    def _blockloc(robot: str, box: str, place: str) -> Message:
        return Message(Performative.INFORM, action="BLOCKLOC", sender=speech.COORDINATOR, receiver=robot,
                       params={"block": Symbol(box), "node": Symbol(place)})

    def _contracting(self) -> bool:
        """Whether new boxes go to the contract net (always, unless a joint plan has them all)."""
        return self.planning_used == "individual"

    def _add_task(self, box: str, place: str) -> Task | None:
        taken = {t.target for t in self.dispatcher.tasks.values()} | {p for p in self.boxes.values() if p}
        target = self.layout.nearest_shelf(place, [s for s in self.layout.shelves if s not in taken])
        if target is None:
            self.say(f"no free shelf place for {box}")
            return None
        task = self.dispatcher.add(box, place, target, self.clock_s)
        self.say(f"{task.id}: {box} from {place} to {target}")
        return task

    # --- messages from the robots ------------------------------------------------------
    async def _handle_all(self) -> None:
        while True:
            incoming = await self.inbox.get()
            self._handled[incoming.peer] = self._handled.get(incoming.peer, 0) + 1
            try:
                await self._handle(incoming)
            except FleetError as exc:
                message = incoming.message
                if isinstance(message, Message) and message.id is not None and not message.is_reply:
                    await self._refuse(incoming.peer, message, str(exc))
                else:
                    self.say(f"ignored a message from {incoming.peer.name}: {exc}")
            except CommsError as exc:     # the robot went while it was being answered: its lease decides
                self.say(f"could not answer {incoming.peer.name}: {exc}")
            await self._notify()

    async def _notify(self) -> None:
        async with self._changed:
            self._changed.notify_all()

    async def until(self, condition: Callable[[], bool]) -> None:
        """Return once ``condition()`` holds, checked after each message handled, task answered and lease lapsed.

        For whoever must see the coordinator's state move (a test, an
        operator's script) without guessing how long that takes.
        """
        async with self._changed:
            await self._changed.wait_for(condition)

    async def _refuse(self, peer: Peer, message: Message, reason: str, code: str = "bad-request") -> None:
        try:
            await peer.send(inform_failure(message, reason=reason, id=self.next_id(), sender=speech.COORDINATOR,
                                           code=code))
        except CommsError:
            pass

    async def _handle(self, incoming: Incoming) -> None:
        message, peer = incoming.message, incoming.peer
        if isinstance(message, ProtocolViolation) or not isinstance(message, Message):
            self.say(f"{peer.name} sent something the coordinator does not read: {message!r:.100}")
            return
        sender = message.sender.name.lower() if message.sender is not None else ""
        record = self.robots.get(sender)
        if record is None:
            raise FleetError(f"expected a message from a robot of the fleet ({', '.join(self.robots)}), "
                             f"found sender {sender or 'none'}")
        if record.lost_at_s is not None:
            if message.id is not None and not message.is_reply:
                await self._refuse(peer, message, f"{sender}'s lease lapsed at {record.lost_at_s:.1f} s",
                                   "lease-lapsed")
            return
        if record.peer is None:
            record.peer = peer
            record.last_seen_s = self.clock_s
            self.say(f"{sender} joined")
            for box, place in self.boxes.items():     # what the place sensors said before it was here
                if place is not None:
                    await self._send(record, self._blockloc(record.id, box, place))
            if all(r.peer is not None for r in self.robots.values()):
                self._joined.set()
        perf, action = message.performative, message.action_name
        if perf is Performative.INFORM and action == "STATUS":
            fields = speech.read_status(message)
            fields.setdefault("plan", record.status.get("plan"))    # a robot sends its plan only when it changes
            record.status = fields
            record.last_seen_s = max(record.last_seen_s, fields["time-s"])
            self.heard_s = max(self.heard_s, record.last_seen_s)
            await self._check_leases()
        elif perf is Performative.OFFER and action == "TASK":
            await self._offer(record, message)
        elif perf is Performative.REQUEST and action == "RESERVE":
            await self._reserve(record, message)
        elif perf is Performative.INFORM and action == "RELEASE":
            nodes, tracks, at, everything = speech.read_release(message)
            if everything:
                await self._withdraw(record)
                grants = self.table.release_all(record.id, at)
            else:
                grants = self.table.release(record.id, [*nodes, *(track_key(a, b) for a, b in tracks)], at)
            await self._grant(grants)
        elif message.id is not None and perf in (Performative.REQUEST, Performative.QUERY, Performative.OFFER):
            raise FleetError(f"expected OFFER :action TASK, REQUEST :action RESERVE, INFORM STATUS or RELEASE, "
                             f"found {perf.value} :action {action}")

    # --- the contract net --------------------------------------------------------------
    async def _contract_net(self) -> None:
        if not self.began or self.scenario_given:
            return
        awards = self.dispatcher.close_round(self.clock_s)
        if awards is not None:
            await self._award(awards)
        current = self.dispatcher.open_round(self.clock_s)
        if current is None:
            return
        invited = sorted(r for r in current.invited if self.robots[r].peer is not None)
        tasks = [(t, self.dispatcher.tasks[t]) for t in current.tasks]
        listed = [(tid, t.box, t.source, t.target) for tid, t in tasks]
        again = [tid for tid, t in tasks if t.taken_back]
        self.say(f"round {current.number}: {', '.join(tid for tid, _t in tasks)} announced to {', '.join(invited)}"
                 + (f" ({', '.join(again)} re-announced)" if again else ""))
        for robot in invited:
            await self._send(self.robots[robot], speech.announce(current.number, current.deadline_s, listed,
                                                                 id=self.next_id(), receiver=robot))

    async def _offer(self, record: RobotRecord, message: Message) -> None:
        task_id, cost = speech.read_offer(message)
        current = self.dispatcher.round
        if current is None or task_id not in current.tasks or record.id not in current.invited:
            await self._send(record, speech.award_notice(message, task_id, "none", 0.0))
            return
        self._offers[f"{task_id}/{record.id}"] = message
        self.dispatcher.offer(record.id, task_id, cost)
        if all(record.id in current.offers.get(t, {}) for t in current.tasks):
            self.dispatcher.answered(record.id)
        await self._contract_net()

    async def _award(self, awards: list[Award]) -> None:
        won = {(a.task.id, a.winner): a for a in awards}
        for key in sorted(self._offers):
            task_id, robot = key.split("/")
            offer = self._offers.pop(key)
            award = won.get((task_id, robot))
            if award is not None:
                await self._send(self.robots[robot], speech.accept(offer, self.next_id()))
            else:
                task = self.dispatcher.tasks.get(task_id)
                winner = task.robot if task is not None and task.robot else "none"
                cost = next((a.cost for a in awards if a.task.id == task_id), 0.0)
                await self._send(self.robots[robot], speech.award_notice(offer, task_id, winner, cost))
        for award in awards:
            offers = ", ".join(f"{r} {c:.1f}" for r, c in sorted(award.offers.items()))
            self.say(f"{award.task.id} awarded to {award.winner} (offers: {offers})")
            self._start_task(self.robots[award.winner], award.task)

    def _deliver(self, task: Task, robot: str) -> Atom:
        return ("DELIVER", robot.upper(), task.box.upper(), task.target.upper(), self.layout.homes[robot].upper())

    def _start_task(self, record: RobotRecord, task: Task, joint: JointTask | None = None) -> None:
        record.current = task.id
        self._spawn(self._run_task(record, task, joint))

    async def _run_task(self, record: RobotRecord, task: Task, joint: JointTask | None) -> None:
        atom = joint.task if joint is not None else self._deliver(task, record.id)
        params: dict[str, object] = {"task": tuple(p.lower() for p in atom), "task-id": task.id}
        if joint is not None:
            params["plan"] = [tuple(p.lower() for p in step) for step in joint.steps]
        ask: Message
        if joint is not None and self.boxes.get(task.box) != task.source:
            # Its box is not (yet) where the plan has it: the task waits for the place sensors to see it there.
            self._signals[arrival_signal(task.box)] = record.id
            ask = request_when(arrival_signal(task.box), "TASK", params, id=self.next_id(),
                               sender=speech.COORDINATOR, receiver=record.id)
        else:
            ask = request("TASK", params, id=self.next_id(), sender=speech.COORDINATOR, receiver=record.id)
        if record.peer is None:
            return
        try:
            answer = await record.peer.request(ask, _TASK_TIMEOUT_S)
        except CommsError as exc:
            self.say(f"{task.id}: no answer from {record.id} ({exc}); its lease decides")
            return
        await self._task_answered(record, task, answer)

    async def _task_answered(self, record: RobotRecord, task: Task, answer: Message) -> None:
        if record.lost_at_s is not None:
            return
        record.current = None
        if answer.is_failure:
            reason = str(to_plain(answer.param("reason") or "no reason given"))
            self.failures.append({"time_s": round(self.clock_s, 2), "robot": record.id, "task": task.id,
                                  "reason": reason, "diagnosis": _diagnosis(answer)})
            self.say(f"{task.id} failed at {record.id}: {reason}")
            self.dispatcher.failed(task.id)     # back to the contract net
        elif str(to_plain(answer.param("status") or "done")).lower() == "cancelled":
            self.say(f"{task.id} cancelled at {record.id}: {to_plain(answer.param('reason') or 'no reason given')}")
            self.dispatcher.cancelled(task.id)
        else:
            record.tasks_done += 1
            self.dispatcher.done(task.id)
            self.say(f"{task.id} done by {record.id}")
        if self.scenario_given:
            await self._next_scenario_task(record)
        elif record.joint:
            self._next_joint(record)
        await self._contract_net()
        await self._notify()

    # --- scenario and joint planning ---------------------------------------------------
    async def _next_scenario_task(self, record: RobotRecord) -> None:
        """A scenario gives each robot one job: its tasks, planned and reserved as one route."""
        tasks = self.scenario.pop(record.id, [])
        if not tasks:
            return
        task = self.dispatcher.add("-", "-", "-", self.clock_s, given=tasks)
        self.dispatcher.assign(task.id, record.id)
        self.say(f"{task.id}: {' '.join(format_atom(t).lower() for t in tasks)} for {record.id}")
        record.current = task.id
        self._spawn(self._run_scenario(record, task, tasks))

    async def dispatch(self, robot: str, tasks: Sequence[Atom]) -> Task:
        """An operator's tasks for ``robot``, as one job (one plan, one route): the task, once sent.

        Refused (:class:`FleetError`) when the robot is not connected or is
        busy: an operator's task waits for nobody.  It is answered like any
        other; a failure does not send it to the contract net.
        """
        record = self.robots.get(robot.lower())
        if record is None:
            raise FleetError(f"expected a robot of the fleet ({', '.join(self.robots)}), found {robot}")
        if record.peer is None or record.lost_at_s is not None:
            raise FleetError(f"expected {record.id} to be connected, found it "
                             f"{'gone' if record.lost_at_s is not None else 'not connected'}")
        if not tasks:
            raise FleetError("expected at least one task, found none")
        if record.current is not None or record.id not in self.dispatcher.idle:
            raise FleetError(f"expected {record.id} idle, found it busy with {record.current or 'a task'}")
        task = self.dispatcher.add("-", "-", "-", self.clock_s, given=tasks)
        self.dispatcher.assign(task.id, record.id)
        self.say(f"{task.id}: {' '.join(format_atom(t).lower() for t in tasks)} for {record.id} (operator)")
        record.current = task.id
        self._spawn(self._run_scenario(record, task, tasks))
        return task

    async def _run_scenario(self, record: RobotRecord, task: Task, tasks: Sequence[Atom]) -> None:
        ask = request("TASK", {"tasks": [tuple(p.lower() for p in t) for t in tasks], "task-id": task.id},
                      id=self.next_id(), sender=speech.COORDINATOR, receiver=record.id)
        if record.peer is None:
            return
        try:
            answer = await record.peer.request(ask, _TASK_TIMEOUT_S)
        except CommsError:
            return
        await self._task_answered(record, task, answer)

    async def prepare(self) -> None:
        """Before the world starts: in joint planning, ask for the fleet's plan now.

        Planning takes no simulated time, and the robots would only stand and
        tick while it is made, so the runner asks before it starts them.
        """
        if self.config.planning == "joint" and not self.scenario_given and self._parts is None:
            self._parts = await self._joint_parts()

    async def _joint_parts(self) -> dict[str, list[JointTask]] | None:
        """Each robot's part of one plan for the whole truck; None (and individual planning) if there is none."""
        state, tasks = joint_problem(self.layout, self.manifest)
        link = WorkstationLink(self.config.workstation or "127.0.0.1:1", "coordinator", LinkConfig(give_up_after_s=20),
                               self.log)
        ask = request_plan(domain="fleet", problem="fleet", id=f"co-plan-{next(self._ids)}",
                           sender=speech.COORDINATOR, receiver="workstation",
                           state=[tuple(int(p) if p.isdigit() else p.lower() for p in fact) for fact in state],
                           tasks=[tuple(p.lower() for p in t) for t in tasks])
        try:
            reply = await link.request(ask)
            steps = plan_steps(reply) if not reply.is_failure else None
            if not steps:
                raise FleetError(f"the workstation has no joint plan: {reply.param('reason') or 'no plan'}")
            plain = [tuple(str(p).upper() for p in step) for step in steps]
            first_at: dict[str, str] = {}
            for box, node in self.manifest:
                first_at.setdefault(node, box)
            parts = split_plan(plain, self.layout, {box: first_at[node] != box for box, node in self.manifest})
        except (CommsError, FleetError) as exc:
            self.say(f"joint planning failed ({exc}); planning individually instead")
            self.planning_used = "individual"
            return None
        finally:
            await link.close()
        self.say(f"joint plan: {len(plain)} steps, {sum(len(p) for p in parts.values())} tasks for "
                 + ", ".join(f"{r} {len(p)}" for r, p in parts.items()))
        return parts

    async def _plan_jointly(self) -> None:
        if self._parts is None:
            self._parts = await self._joint_parts()
        if self._parts is None:
            for box, place in self.boxes.items():
                if place in self.layout.ramp:
                    self._add_task(box, place)
            return
        for robot, own in self._parts.items():
            record = self.robots[robot]
            record.joint.extend(own)
            if own:
                self._next_joint(record)

    def _next_joint(self, record: RobotRecord) -> None:
        joint = record.joint.popleft()
        task = self.dispatcher.add(joint.box, joint.source, joint.target)
        self.dispatcher.assign(task.id, record.id)
        after = f", once {joint.after}" if joint.after is not None else ""
        self.say(f"{task.id}: {joint.box} from {joint.source} to {joint.target} for {record.id} (joint plan{after})")
        self._start_task(record, task, joint)

    def _release_joint_tasks(self, record: RobotRecord) -> None:
        """A robot's joint tasks not yet started go to the contract net."""
        while record.joint:
            joint = record.joint.popleft()
            task = self.dispatcher.add(joint.box, joint.source, joint.target)
            if self.boxes.get(joint.box) != joint.source:
                self.dispatcher.hold(task.id)

    # --- reservations ------------------------------------------------------------------
    def _priority(self, task_id: str) -> int:
        task = self.dispatcher.tasks.get(task_id)
        return task.number if task is not None else next(self._priorities)

    async def _reserve(self, record: RobotRecord, message: Message) -> None:
        task_id, nodes, tracks = speech.read_reserve(message)
        resources = [*nodes, *(track_key(a, b) for a, b in tracks)]
        try:
            decision = self.table.request(record.id, resources, self._priority(task_id), task_id)
        except ReservationError as exc:
            raise FleetError(str(exc)) from exc
        assert record.peer is not None
        await record.peer.send(speech.accept(message, self.next_id()))
        record.reserving, record.reserving_task = message, task_id
        if isinstance(decision, Granted):
            await self._grant([decision])
        else:
            await self._wait(record, decision)

    async def _withdraw(self, record: RobotRecord) -> None:
        """A robot gave everything back while its route was still waiting (its job was stopped): close the request."""
        ask, record.reserving = record.reserving, None
        if ask is None:
            return
        if record.waiting_since_s is not None:
            record.wait_s += self.clock_s - record.waiting_since_s
            record.waiting_since_s = None
        self.say(f"{record.id} withdrew its reservation ({record.reserving_task})")
        if record.peer is not None:
            await self._refuse(record.peer, ask, "withdrawn: the robot released everything before its route was "
                               "granted", "withdrawn")

    async def _wait(self, record: RobotRecord, decision: Waiting) -> None:
        record.waits += 1
        record.waiting_since_s = self.clock_s
        on = " ".join(decision.on)
        self.say(f"{record.id} waits for {', '.join(decision.blocked_by)} ({on})")
        await self._send(record, speech.waiting(decision.task, decision.blocked_by, decision.on, receiver=record.id))

    async def _grant(self, grants: list[Granted]) -> None:
        for grant in grants:
            record = self.robots[grant.robot]
            ask = record.reserving
            record.reserving = None
            if record.waiting_since_s is not None:
                record.wait_s += self.clock_s - record.waiting_since_s
                record.waiting_since_s = None
                self.say(f"{record.id} may go ({grant.task})")
            if ask is not None:
                await self._send(record, speech.granted(ask, self.next_id()))

    # --- leases ------------------------------------------------------------------------
    async def _lose(self, record: RobotRecord) -> None:
        record.lost_at_s = self.heard_s
        held = sorted(self.table.holds(record.id))
        self.say(f"{record.id}'s lease lapsed at {self.heard_s:.1f} s (last heard at {record.last_seen_s:.1f} s): "
                 f"released {' '.join(held) or 'nothing'}")
        if record.waiting_since_s is not None:
            record.wait_s += self.clock_s - record.waiting_since_s
            record.waiting_since_s = None
        await self._grant(self.table.drop(record.id))
        back = self.dispatcher.lost(record.id)
        self._release_joint_tasks(record)
        for name, robot in list(self._signals.items()):
            if robot == record.id:
                del self._signals[name]
        for task in back:
            where = self.boxes.get(task.box)
            if where == task.target:
                self.dispatcher.done(task.id)       # it got there before the robot could say so
            elif where != task.source:
                self.dispatcher.hold(task.id)
                self.say(f"{task.id} goes back to the contract net once {task.box} is on {task.source} again")
            else:
                self.say(f"{task.id} goes back to the contract net")
        await self._notify()

    # --- for views ---------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """Plain data: tasks, reservations, and each robot's last status and figures."""
        return {
            "time_s": self.clock_s,
            "tasks": {t.id: {"box": t.box, "from": t.source, "to": t.target, "state": t.state, "robot": t.robot,
                             "given": [format_atom(a).lower() for a in t.given]}
                      for t in self.dispatcher.tasks.values()},
            "failures": list(self.failures),
            "reservations": self.table.snapshot(),
            "robots": {r.id: {"status": dict(r.status), "lost_at_s": r.lost_at_s, "tasks_done": r.tasks_done,
                              "waits": r.waits, "wait_s": round(r.wait_s, 2), "task": r.current}
                       for r in self.robots.values()},
        }


def _diagnosis(answer: Message) -> str | None:
    """The robot's diagnosis of a failure, when its answer carries one (``:diagnosis``), else None."""
    value = answer.param("diagnosis")
    return None if value is None else str(to_plain(value))
