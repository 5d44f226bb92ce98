"""The CPL's answers to the speech acts that drive the robot by hand.

The Cooperative Planning Layer (:mod:`robot.cpl.layer`) hands each message
from a peer here first; this module takes the ones it knows and says so:

* work, queued like a task and answered when it ends
  (:mod:`robot.cpl.execute`): an action request (:mod:`robot.cpl.actions`),
  a ``SEQUENCE`` or a ``CONDITIONAL`` (:mod:`robot.cpl.complex`), each read
  and checked through before it is acknowledged;
* commands, answered at once even while work runs
  (:mod:`robot.cpl.control`): ``REQUEST :action STOP`` and
  ``REQUEST :action CANCEL [:params (:id X)]``;
* questions about the beliefs (:mod:`robot.cpl.beliefs`):
  ``QUERY :action HOLDS :params (:literal (...))`` answered ``:holds t`` or
  ``:holds nil``, and ``QUERY :action BELIEFS`` answered with the facts the
  robot would put in a ``REQUEST PLAN``.

Refusals are raised as :class:`~robot.errors.CplError` and answered by the
layer with ``INFORM FAILURE`` and the error's code.
"""

from __future__ import annotations

from collections.abc import Callable

from clamr import AnyMessage, Conditional, Message, Performative, Sequence, Symbol, Value, inform_failure
from clamr import acknowledge as ack

from ..comms.peer import Peer
from ..errors import BadActionError, CommsError, CplError
from ..lpl.world_model import WorldModel
from .actions import check_params, is_action, read_action
from .beliefs import Beliefs, facts_value
from .complex import ActionNode, ComplexLimits, Node, TaskReader, read_work
from .control import WorkControl
from .execute import work_label
from .jobs import Job, JobOrigin
from .outcome import inform_reply

__all__ = ["Commands", "HANDLED"]

#: What :meth:`Commands.handle` knows, for the CPL's "expected ..." refusal.
HANDLED = ("REQUEST :action FOLLOW-LINE/TURN/PICKUP/PUTDOWN/GOTO/STOP/CANCEL, QUERY :action HOLDS/BELIEFS, "
           "SEQUENCE, CONDITIONAL")


class Commands:
    """Reads, queues and answers action requests, complex messages, STOP, CANCEL and belief queries."""

    def __init__(
        self,
        robot: str,
        world: WorldModel,
        control: WorkControl,
        read_tasks: TaskReader,
        next_id: Callable[[], str],
        max_queued: int,
        limits: ComplexLimits | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.sender = robot.lower()
        self.world = world
        self.beliefs = Beliefs(world)
        self.control = control
        self.read_tasks = read_tasks
        self.next_id = next_id
        self.max_queued = max_queued
        self.limits = limits or ComplexLimits()
        self.notify = notify or (lambda text: None)

    async def handle(self, peer: Peer, message: AnyMessage) -> bool:
        """Act on ``message`` if it is one of ours; False leaves it to the layer."""
        if isinstance(message, (Sequence, Conditional)):
            await self._complex(peer, message)
            return True
        perf, action = message.performative, message.action_name
        if perf is Performative.REQUEST and is_action(action):
            await self._queue(peer, message, ActionNode(message, read_action(message, self.world)))
        elif perf is Performative.REQUEST and action == "STOP":
            await self._stop(peer, message)
        elif perf is Performative.REQUEST and action == "CANCEL":
            await self._cancel(peer, message)
        elif perf is Performative.QUERY and action == "HOLDS":
            await self._holds(peer, message)
        elif perf is Performative.QUERY and action == "BELIEFS":
            facts = facts_value(self.beliefs.facts())
            await peer.send(self._inform(message, "BELIEFS", {"robot": Symbol(self.sender), "facts": facts}))
        else:
            return False
        return True

    def _inform(self, to: AnyMessage, action: str, params: dict[str, Value]) -> Message:
        return inform_reply(to, action, params, id=self.next_id(), sender=self.sender)

    # -- work ---------------------------------------------------------------

    async def _complex(self, peer: Peer, message: Sequence | Conditional) -> None:
        what = "SEQUENCE" if isinstance(message, Sequence) else "CONDITIONAL"
        if message.id is None:
            # Without an id nothing can answer it; say so, unsolicited, rather than run it unseen.
            reason = (f"bad-request: expected :id on a {what} so its outcome can be reported, found none; "
                      "nothing was run")
            try:
                await peer.send(inform_failure(None, reason=reason, id=self.next_id(), sender=self.sender,
                                               code="bad-request"))
            except CommsError as exc:
                self.notify(f"could not answer {peer.name}: {exc}")
            return
        await self._queue(peer, message, read_work(message, self.world, self.read_tasks, self.limits))

    async def _queue(self, peer: Peer, message: AnyMessage, node: Node) -> None:
        if self.control.jobs.qsize() >= self.max_queued:
            raise CplError(f"expected room in the job queue, found {self.max_queued} jobs waiting")
        await peer.send(ack(message, id=self.next_id(), sender=self.sender))
        self.control.enqueue(Job((work_label(node),), JobOrigin(peer, message, "request"), work=node))

    # -- commands -----------------------------------------------------------

    def _who(self, peer: Peer, message: Message) -> str:
        return f"{message.performative.value} :action {message.action_name} from {message.sender or peer.name}" + (
            f" ({message.id})" if message.id is not None else "")

    async def _stop(self, peer: Peer, message: Message) -> None:
        check_params(message, "STOP", ())
        await peer.send(ack(message, id=self.next_id(), sender=self.sender))
        stopped = self.control.stop_all(f"stopped by {self._who(peer, message)}")
        self.notify(f"STOP from {message.sender or peer.name}: {stopped} job{'s' * (stopped != 1)} stopped")

        async def answer() -> None:
            pose = self.world.pose
            await self._send(peer, self._inform(message, "STOP", {
                "status": Symbol("done"), "stopped": stopped, "at": Symbol(pose.node),
                "heading": Symbol(pose.heading)}))

        if not self.control.after_current(answer):
            await answer()

    async def _cancel(self, peer: Peer, message: Message) -> None:
        check_params(message, "CANCEL", ("id",))
        ident = message.param("id")
        if ident is None:
            if self.control.current is None:
                raise CplError(f"expected a running job to cancel, found the robot idle ({self.control.describe()})")
            jobs = [self.control.current]
        else:
            if not isinstance(ident, (Symbol, int)):
                raise BadActionError(f"CANCEL :id: expected the id of a request, found {ident!r:.60}")
            jobs = self.control.find(ident, message.sender)
            if not jobs:
                raise CplError(f"expected :id naming a running or queued job, found {ident} "
                               f"({self.control.describe()})")
            if len(jobs) > 1:
                raise CplError(f"expected :id naming one job, found {len(jobs)} jobs with id {ident} "
                               "from other senders; send CANCEL from the peer that asked")
        job = jobs[0]
        await peer.send(ack(message, id=self.next_id(), sender=self.sender))
        job.stop.request(f"cancelled by {self._who(peer, message)}")
        ident_of = job.origin.message.id if job.origin is not None else None
        label: Value = ident_of if ident_of is not None else job.number

        async def answer() -> None:
            await self._send(peer, self._inform(message, "CANCEL", {"status": Symbol("done"), "cancelled": label}))

        if job is not self.control.current or not self.control.after_current(answer):
            await answer()

    async def _send(self, peer: Peer, message: Message) -> None:
        try:
            await peer.send(message)
        except CommsError as exc:
            self.notify(f"could not answer {peer.name}: {exc}")

    # -- beliefs ------------------------------------------------------------

    async def _holds(self, peer: Peer, message: Message) -> None:
        check_params(message, "HOLDS", ("literal",))
        literal = message.param("literal")
        if literal is None:
            raise BadActionError("HOLDS: expected :literal (holding robot1 block1) or a condition, found none")
        holds = self.beliefs.holds(self.beliefs.read(literal))
        await peer.send(self._inform(message, "HOLDS", {"literal": literal, "holds": Symbol("t" if holds else "nil")}))

