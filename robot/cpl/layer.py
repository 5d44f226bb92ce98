"""The Cooperative Planning Layer: what other agents may ask of this robot.

INTERRAP's top layer plans with other agents.  Ours is modest but real: it
answers the speech acts a peer can send over CLAMR.

- ``REQUEST :action TASK :params (:task (...))``: acknowledged, queued as a
  job, answered with ``INFORM :action TASK`` (or FAILURE) when done.
- ``OFFER :action TASK``: accepted (ACK-LEDGE, then done like a request)
  when the task is for this robot, names things on its map and the queue
  has room; otherwise declined with ``INFORM FAILURE`` and the reason.
- ``REQUEST-QUEST-WHEN :signal S :action TASK``: acknowledged, kept until
  ``INFORM :action SIGNAL :params (:name S)`` arrives, then queued.
- ``QUERY :action STATUS``: where the robot is, what it holds, how busy.
- ``INFORM :action BLOCKLOC :params (:block B :node N)``: a peer saw a box;
  the world model changes and a running plan is re-checked.
- ``REQUEST :action SHUTDOWN``: finish the current job, then stop.
- Action requests (``FOLLOW-LINE``, ``TURN``, ``PICKUP``, ``PUTDOWN``,
  ``GOTO``), ``SEQUENCE`` and ``CONDITIONAL``, ``STOP``, ``CANCEL`` and the
  belief queries ``QUERY :action HOLDS`` / ``BELIEFS``: :mod:`robot.cpl.commands`.

A peer that authenticated on the robot's ``--listen`` port (a token, or a
client certificate) speaks for that robot only: a message claiming another
``:sender``, or none, is answered ``INFORM FAILURE :code unauthorized``
before anything of it is read further (:func:`clamr.identity.sender_refusal`).
Anything else that expects an answer gets ``INFORM FAILURE`` saying what is
supported.  Nothing received is evaluated: a task must be a list whose head
is a symbol naming a task of the domain and whose arguments are symbols
(:mod:`robot.cpl.tasks`; a string, ``nil`` or ``t`` as the head is refused,
and so is a message with both ``:task`` and ``:tasks``, with code
``bad-request``), and its symbols are checked against the map, all before
it is acknowledged or queued.
"""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import Callable
from dataclasses import dataclass

from clamr import (
    AnyMessage,
    Message,
    Performative,
    ProtocolViolation,
    acknowledge,
    inform_failure,
    inform_status,
    to_plain,
)
from clamr.auth import UNAUTHORIZED
from clamr.identity import sender_refusal
from clamr.model import Message as _Message

from ..comms.peer import Incoming, Peer
from ..errors import BadTaskError, CommsError, CplError, LplError
from ..lpl.job import JobReport
from ..lpl.onboard import domain_task_names
from ..lpl.terms import Atom, format_atom
from ..lpl.world_model import WorldModel
from ..world.interface import RobotInterface
from .commands import HANDLED, Commands
from .complex import ComplexLimits
from .control import WorkControl
from .jobs import Job, JobOrigin
from .tasks import read_tasks

__all__ = ["CooperativePlanningLayer", "CplStatus"]

MAX_QUEUED_JOBS = 8


@dataclass
class CplStatus:
    """Live figures the STATUS answer reports."""

    busy: bool = False
    jobs_done: int = 0
    jobs_failed: int = 0
    jobs_cancelled: int = 0
    library_size: int = 0


@dataclass
class _Waiting:
    origin: JobOrigin
    tasks: tuple[Atom, ...]


class CooperativePlanningLayer:
    """Dispatches peers' messages; owns the job queue the agent drains."""

    def __init__(
        self,
        robot_id: str,
        world: WorldModel,
        on_world_change: Callable[[], None] | None = None,
        notify: Callable[[str], None] | None = None,
        domain: str = "forklift",
        limits: ComplexLimits | None = None,
        sensors: RobotInterface | None = None,
    ) -> None:
        self.robot = robot_id.upper()
        self.domain = domain
        self._task_names: frozenset[str] | None = None
        self._task_names_read = False
        self.world = world
        self.on_world_change = on_world_change or (lambda: None)
        self.notify = notify or (lambda text: None)
        self.jobs: asyncio.Queue[Job] = asyncio.Queue()
        self.waiting: dict[str, list[_Waiting]] = {}
        self.status = CplStatus()
        self.shutdown_requested = asyncio.Event()
        self._ids = itertools.count(1)
        self.control = WorkControl(self.jobs)
        self.commands = Commands(self.robot, world, self.control, self._tasks_of, self.next_id, MAX_QUEUED_JOBS,
                                 limits, self.notify)
        #: The robot's own sensors, when the agent gives them: STATUS then reports its clock and encoders.
        self.sensors = sensors

    def next_id(self) -> str:
        digits = "".join(ch for ch in self.robot if ch.isdigit()) or "0"
        return f"c{digits}-{next(self._ids)}"

    # -- inbound ------------------------------------------------------------

    async def handle(self, incoming: Incoming) -> None:
        """React to one message from a peer."""
        message, peer = incoming.message, incoming.peer
        if isinstance(message, ProtocolViolation):
            await self._refuse_line(peer, message)
            return
        if (wrong_sender := sender_refusal(peer.identity, message, outcome="nothing was done")) is not None:
            await self._refuse_sender(peer, message, wrong_sender)
            return
        try:
            if await self.commands.handle(peer, message):
                return
            assert isinstance(message, _Message)  # the complex forms are the commands'
            perf, action = message.performative, message.action_name
            if perf is Performative.REQUEST and action == "TASK":
                await self._accept(peer, message, "request")
            elif perf is Performative.OFFER and action == "TASK":
                await self._offer(peer, message)
            elif perf is Performative.REQUEST_QUEST_WHEN and action == "TASK":
                await self._when(peer, message)
            elif perf is Performative.INFORM and action == "SIGNAL":
                self._signal(message)
            elif perf is Performative.INFORM and action == "BLOCKLOC":
                self._blockloc(message)
            elif perf is Performative.QUERY and action == "STATUS":
                await peer.send(inform_status(message, self._status(), id=self.next_id(), sender=self.robot.lower()))
            elif perf is Performative.REQUEST and action == "SHUTDOWN":
                await peer.send(acknowledge(message, id=self.next_id(), sender=self.robot.lower()))
                self.shutdown_requested.set()
            elif message.id is not None and perf in (
                Performative.REQUEST, Performative.QUERY, Performative.OFFER, Performative.REQUEST_QUEST_WHEN
            ):
                await self._refuse(
                    peer, message,
                    f"expected REQUEST/OFFER/REQUEST-QUEST-WHEN :action TASK, QUERY :action STATUS, "
                    f"REQUEST :action SHUTDOWN, {HANDLED}; found {perf.value} :action {action}",
                )
            # Other INFORMs without a request behind them are news we do not use.
        except BadTaskError as exc:
            await self._refuse(peer, message, f"bad-request: {exc}", code="bad-request")
        except CplError as exc:
            await self._refuse(peer, message, f"{exc.code}: {exc}", code=exc.code)
        except LplError as exc:
            await self._refuse(peer, message, str(exc))
        except CommsError as exc:
            self.notify(f"could not answer {peer.name}: {exc}")

    async def _refuse(self, peer: Peer, message: AnyMessage, reason: str, code: str | None = None) -> None:
        if getattr(message, "id", None) is None:
            self.notify(f"ignored a message from {peer.name}: {reason}")
            return
        extra = {"code": code} if code is not None else {}
        try:
            await peer.send(inform_failure(message, reason=reason, id=self.next_id(), sender=self.robot.lower(),
                                           **extra))
        except CommsError as exc:
            self.notify(f"could not answer {peer.name}: {exc}")

    async def _refuse_sender(self, peer: Peer, message: AnyMessage, reason: str) -> None:
        """Answer a message that claims a robot its connection did not authenticate as; act on none of it.

        Every kind is checked, INFORMs too (a SIGNAL starts waiting work, a
        BLOCKLOC changes the beliefs).  The failure replies to the message
        when it is owed an answer, and is unsolicited otherwise, as for a
        bad line, so that it never breaks a conversation rule itself.
        """
        owed = peer.client.connection.owed
        to = message if message.id is not None and message.id in owed else None
        self.notify(f"refused a message from {peer.name}: {reason}")
        try:
            await peer.send(inform_failure(to, reason=f"{UNAUTHORIZED}: {reason}", id=self.next_id(),
                                           sender=self.robot.lower(), code=UNAUTHORIZED))
        except CommsError as exc:
            self.notify(f"could not answer {peer.name}: {exc}")

    async def _refuse_line(self, peer: Peer, violation: ProtocolViolation) -> None:
        """Answer a line the peer got wrong with an error, as the workstation does.

        The failure replies to the request only when that request is still
        owed an answer; otherwise it is unsolicited, so it can never itself
        break a conversation rule and start an exchange of errors.
        """
        bad = violation.message
        owed = peer.client.connection.owed
        to = bad if isinstance(bad, _Message) and bad.id is not None and bad.id in owed else None
        reason = f"bad-request: line {violation.line_number}: {violation.reason}"
        try:
            await peer.send(inform_failure(to, reason=reason, id=self.next_id(), sender=self.robot.lower(),
                                           code="bad-request"))
        except CommsError as exc:
            self.notify(f"could not answer {peer.name}: {exc}")

    def _tasks_of(self, message: Message, check: bool = True) -> tuple[Atom, ...]:
        """The message's tasks, their shape and heads checked (tasks.read_tasks), then the map."""
        if not self._task_names_read:
            # Read once, on the first task a peer sends: a robot nobody talks to never imports shop.
            self._task_names, self._task_names_read = domain_task_names(self.domain), True
        tasks = read_tasks(message, self.domain, self._task_names)
        if check:
            for task in tasks:
                self.world.check_task(task)
        return tasks

    async def _accept(self, peer: Peer, message: Message, how: str) -> None:
        tasks = self._tasks_of(message)
        if self.jobs.qsize() >= MAX_QUEUED_JOBS:
            raise LplError(f"expected room in the job queue, found {MAX_QUEUED_JOBS} jobs waiting")
        await peer.send(acknowledge(message, id=self.next_id(), sender=self.robot.lower()))
        self.control.enqueue(Job(tasks, JobOrigin(peer, message, how)))

    async def _offer(self, peer: Peer, message: Message) -> None:
        tasks = self._tasks_of(message, check=False)
        for task in tasks:
            if len(task) < 2 or task[1] != self.robot:
                raise LplError(f"declined: task {format_atom(task)} is not for {self.robot.lower()}")
        await self._accept(peer, message, "offer")

    async def _when(self, peer: Peer, message: Message) -> None:
        tasks = self._tasks_of(message)
        assert message.signal is not None
        await peer.send(acknowledge(message, id=self.next_id(), sender=self.robot.lower()))
        name = message.signal.upper
        self.waiting.setdefault(name, []).append(_Waiting(JobOrigin(peer, message, "request-when"), tasks))
        self.notify(f"waiting for signal {name.lower()} to start {' '.join(format_atom(t) for t in tasks)}")

    def _signal(self, message: Message) -> None:
        name = message.param("name")
        if name is None:
            return
        key = str(to_plain(name)).upper()
        for waiting in self.waiting.pop(key, []):
            self.notify(f"signal {key.lower()} arrived")
            self.control.enqueue(Job(waiting.tasks, waiting.origin))

    def _blockloc(self, message: Message) -> None:
        block, node = message.param("block"), message.param("node")
        if block is None or node is None:
            return
        block_s, node_s = str(to_plain(block)), str(to_plain(node))
        from ..lpl.routing import MapIndex

        index = MapIndex(self.world.map)
        if not index.has_node(node_s):
            self.notify(f"ignored BLOCKLOC for unknown node {node_s}")
            return
        self.world.observe_box(block_s, index.node_id(node_s))
        self.notify(f"{block_s.lower()} is at {node_s.lower()} (told by {message.sender})")
        self.on_world_change()

    def _status(self) -> dict[str, object]:
        w = self.world
        return {
            "robot": self.robot.lower(),
            "at": w.pose.node,
            "heading": w.pose.heading,
            "holding": w.holding.lower(),
            "busy": "t" if self.status.busy else "nil",
            "queued": len(self.control.queued()),
            "waiting": sum(len(v) for v in self.waiting.values()),
            "jobs-done": self.status.jobs_done,
            "jobs-failed": self.status.jobs_failed,
            "jobs-cancelled": self.status.jobs_cancelled,
            "library": self.status.library_size,
            **self._running_status(),
        }

    def _running_status(self) -> dict[str, object]:
        current = self.control.current
        ident = current.origin.message.id if current is not None and current.origin is not None else None
        out: dict[str, object] = {"running": ident if ident is not None else ("t" if current else "nil")}
        if self.sensors is not None:  # the robot's own clock and wheel encoders: they move only if it does
            out["clock"] = round(self.sensors.time_s(), 3)
            out["encoders"] = self.sensors.encoders()
        return out

    # -- outbound -----------------------------------------------------------

    async def report_done(self, job: Job, report: JobReport) -> None:
        """Answer the peer that asked for ``job``."""
        if job.origin is None or job.work is not None:  # work answers for itself (robot.cpl.execute)
            return
        peer, message = job.origin.peer, job.origin.message
        # An accepted OFFER is closed by its ACK-LEDGE; the result is news in
        # the same conversation.  A REQUEST is closed by this INFORM.
        answered = job.origin.how == "offer"
        envelope: dict[str, object] = {
            "id": self.next_id(),
            "sender": self.robot.lower(),
            "receiver": message.sender,
            "in_reply_to": None if answered else message.id,
            "conversation_id": message.id if answered else message.conversation_id,
        }
        try:
            if report.ok or report.cancelled:
                params: dict[str, object] = {
                    "status": _sym("done" if report.ok else "cancelled"),
                    "steps": len(report.steps_done),
                    "pobs": len(report.pobs),
                    "at": _sym(report.final_pose.node if report.final_pose else "unknown"),
                }
                if report.cancelled:
                    params["reason"] = (report.failure or "cancelled").replace("\n", " ")
                await peer.send(_Message(Performative.INFORM, action="TASK", params=params, **envelope))  # type: ignore[arg-type]
            else:
                reason = (report.failure or "failed").replace("\n", " ")
                await peer.send(_Message(Performative.INFORM, action="FAILURE", params={"reason": reason}, **envelope))  # type: ignore[arg-type]
        except CommsError as exc:
            self.notify(f"could not tell {peer.name} the job ended: {exc}")

    async def offer(self, peer: Peer, task: Atom, timeout_s: float = 10.0) -> bool:
        """Offer a task to another robot; True when it accepts (ACK-LEDGE)."""
        from clamr import offer_task

        message = offer_task(tuple(p.lower() for p in task), id=self.next_id(), sender=self.robot.lower())
        try:
            answer = await peer.request(message, timeout_s)  # an ACK-LEDGE closes an OFFER
        except CommsError as exc:
            self.notify(f"offer of {format_atom(task)} to {peer.name} got no answer: {exc}")
            return False
        return answer.performative is Performative.ACK_LEDGE


def _sym(text: str) -> object:
    from clamr import Symbol

    return Symbol(text)
