"""The robot's side of reservations: ask for the whole route, wait for it, give back what is behind.

Before a plan is carried out, the job runner calls :meth:`RouteReservations.secure`
(its ``before_plan`` hook): the plan is translated from where the robot
stands, every node it will stand on and every track it will drive is asked
for in one ``REQUEST :action RESERVE``, and the robot does not move until
the coordinator grants it.  The coordinator decides at once; if it says
``WAITING``, the robot keeps ticking (time goes on for the others), shows
the wait in its view and its status, and starts when the grant comes.

As each FOLLOW_LINE ends, the nodes and tracks the rest of the route will
not use again are released (``INFORM :action RELEASE``); when the job ends
the robot keeps only the node it stands on.  Waiting is measured in
simulated seconds, from the robot's own clock.  A job stopped while it
waits (a peer's STOP or CANCEL) stops waiting at once; the coordinator
withdraws the request when the robot gives everything back.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from clamr import Message

from ..bbl import BehaviourLayer
from ..comms.peer import Peer
from ..errors import CommsError, JobCancelledError, LplError
from ..lpl.layer import LocalPlanningLayer, PlanOutcome
from ..lpl.pobs import FOLLOW_LINE, PobOrder
from . import fleet_speech as speech
from .fleet_speech import track_key

__all__ = ["RouteReservations", "WaitRecord"]

#: Longest wait for the coordinator's answer to a reservation, in wall seconds.
_ANSWER_TIMEOUT_S = 3600.0


@dataclass
class WaitRecord:
    """The robot's waits, for its status and summary."""

    count: int = 0
    total_s: float = 0.0
    blocked_by: list[str] = field(default_factory=list)
    on: list[str] = field(default_factory=list)


class RouteReservations:
    """Whole-route reservations of one robot, through its coordinator connection."""

    def __init__(
        self,
        robot_id: str,
        lpl: LocalPlanningLayer,
        bbl: BehaviourLayer,
        peer: Callable[[], Peer | None],
        next_id: Callable[[], str],
        note: Callable[[str], None],
        check_stop: Callable[[], None] | None = None,
    ) -> None:
        self.robot = robot_id.lower()
        self.lpl = lpl
        self.bbl = bbl
        self._peer = peer
        self._next_id = next_id
        self._note = note
        #: Raises JobCancelledError once the job has been asked to stop (the job runner's check_stop).
        self._check_stop = check_stop or (lambda: None)
        self.task_id = ""
        self.waits = WaitRecord()
        self.waiting = False
        self._uses: Counter[str] = Counter()
        self._notice = asyncio.Event()
        self._sending: set[asyncio.Task[None]] = set()

    def peer(self) -> Peer:
        peer = self._peer()
        if peer is None or peer.closed:
            raise LplError(f"{self.robot}: expected a connection to the coordinator to reserve a route, found none")
        return peer

    # --- before a plan: the whole route ------------------------------------------------
    async def secure(self, outcome: PlanOutcome) -> None:
        """Reserve every node and track of ``outcome``'s plan from where the robot stands; wait for the grant."""
        pose = self.lpl.world.pose
        nodes = [pose.node]
        tracks: list[tuple[str, str]] = []
        for step in self.lpl.translate(outcome.steps):
            for order in step.pobs:
                if order.name == FOLLOW_LINE:
                    nodes.append(order.end_node)
                    tracks.append((order.node, order.end_node))
        self._uses = Counter(nodes) + Counter(track_key(a, b) for a, b in tracks)
        pairs = list(dict.fromkeys((min(a, b), max(a, b)) for a, b in tracks))
        ask = speech.reserve(self.task_id or "none", list(dict.fromkeys(nodes)), pairs, id=self._next_id(),
                             sender=self.robot)
        answer = asyncio.ensure_future(self.peer().request(ask, _ANSWER_TIMEOUT_S))
        self._notice.clear()
        notice = asyncio.ensure_future(self._notice.wait())
        # The coordinator decides at once: until it has, the world waits for this robot.
        await asyncio.wait({answer, notice}, return_when=asyncio.FIRST_COMPLETED)
        notice.cancel()
        if not answer.done():
            await self._wait_for(answer)
        try:
            reply = answer.result()
        except CommsError as exc:
            raise LplError(f"{self.robot}: no reservation for its route: {exc}") from exc
        if reply.is_failure:
            raise LplError(f"{self.robot}: the coordinator refused its route: {reply.param('reason')}")

    async def _wait_for(self, answer: asyncio.Future[Message]) -> None:
        robot = self.bbl.robot
        started = robot.time_s()
        self.waiting = True
        self.waits.count += 1
        self._note(f"waiting for {', '.join(self.waits.blocked_by) or 'the coordinator'}"
                   f" ({' '.join(self.waits.on)})")
        try:
            while not answer.done():
                self._check_stop()            # a STOP or CANCEL ends the wait; the job gives its route back
                self.bbl.tick()               # stand still, and let time go on for the others
                await asyncio.sleep(0)
        except JobCancelledError:
            answer.cancel()
            raise
        finally:
            self.waiting = False
            self.waits.total_s += robot.time_s() - started
            self.waits.blocked_by, self.waits.on = [], []
        self._note(f"route granted after {robot.time_s() - started:.1f} s")

    def on_waiting(self, message: Message) -> None:
        """The coordinator's WAITING notice: who holds what this robot needs."""
        self.waits.blocked_by, self.waits.on = speech.read_waiting(message)
        self._notice.set()

    # --- while driving: give back what is behind ---------------------------------------
    def passed(self, order: PobOrder) -> None:
        """A POB of the plan succeeded; after a FOLLOW_LINE, release what the route will not use again."""
        if order.name != FOLLOW_LINE or not self._uses:
            return
        behind = [order.node, track_key(order.node, order.end_node)]
        done: list[str] = []
        for resource in behind:
            self._uses[resource] -= 1
            if self._uses[resource] <= 0:
                del self._uses[resource]
                done.append(resource)
        if done:
            nodes = [r for r in done if "~" not in r]
            tracks = [(a, b) for a, b in (r.split("~") for r in done if "~" in r)]
            self._send(speech.release(nodes, tracks, order.end_node, sender=self.robot))

    async def release_all(self) -> None:
        """The job is over: keep only the node the robot stands on."""
        self._uses.clear()
        self._send(speech.release([], [], self.lpl.world.pose.node, sender=self.robot, everything=True))
        if self._sending:
            await asyncio.gather(*self._sending, return_exceptions=True)

    def _send(self, message: Message) -> None:
        peer = self._peer()
        if peer is None or peer.closed:
            return

        async def send() -> None:
            try:
                await peer.send(message)
            except CommsError as exc:
                self._note(f"could not tell the coordinator: {exc}")

        task = asyncio.get_running_loop().create_task(send())
        self._sending.add(task)
        task.add_done_callback(self._sending.discard)

    def reserved(self) -> Sequence[str]:
        """What the route still needs, for views."""
        return sorted(self._uses)
