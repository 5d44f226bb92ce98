"""What the coordinator knows of the fleet, shared by its parts: the robots, the tasks, the table, the boxes.

The coordinator's ideas (contract net, leases, route reservations, task
assignments, joint planning) each live in a module of their own and work
on this one :class:`FleetState`; :mod:`robot.fleet.coordinator` puts them
together and routes the robots' messages to them.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import deque
from collections.abc import Callable, Coroutine, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from clamr import Message, inform_failure

from ..comms import MessageLog, Peer
from ..cpl import fleet_speech as speech
from ..cpl.fleet_layout import FleetLayout
from ..errors import CommsError, FleetError
from ..lpl.terms import Atom
from .dispatch import Dispatcher
from .joint import JointTask
from .reservations import ReservationTable

__all__ = ["CoordinatorConfig", "RobotRecord", "FleetState", "PLANNING_MODES"]

PLANNING_MODES = ("individual", "joint")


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
    queued: deque[str] = field(default_factory=deque)   # the operator's jobs waiting for it, in order
    lost_note: str | None = None               # why it counts as lost: "robot2 lost at n63 (no report for 5.0 s)"

    def stop_waiting(self, clock_s: float) -> bool:
        """Count the wait that ends now, if it was waiting; whether it was."""
        if self.waiting_since_s is None:
            return False
        self.wait_s += clock_s - self.waiting_since_s
        self.waiting_since_s = None
        return True


class FleetState:
    """The coordinator's knowledge and the few acts every part of it needs (say, send, refuse, spawn)."""

    def __init__(
        self,
        layout: FleetLayout,
        config: CoordinatorConfig,
        manifest: Sequence[tuple[str, str]],
        scenario: Mapping[str, Sequence[Atom]] | None,
        notify: Callable[[float, str], None] | None,
    ) -> None:
        if config.planning not in PLANNING_MODES:
            raise FleetError(f"expected planning {' or '.join(PLANNING_MODES)}, found {config.planning!r}")
        self.layout = layout
        self.config = config
        self.manifest = tuple(manifest)
        self.scenario = {robot: list(tasks) for robot, tasks in (scenario or {}).items()}
        self.scenario_given = bool(self.scenario)
        self.notify = notify or (lambda t, text: None)
        self.robots = {robot: RobotRecord(robot) for robot in layout.robots}
        self.table = ReservationTable(layout.homes)
        self.dispatcher = Dispatcher(layout.robots, config.bid_window_s)
        self.log = MessageLog(keep=200)
        self.clock_s = 0.0
        self.heard_s = 0.0          # the latest time any robot has reported (the leases' clock)
        self.boxes: dict[str, str | None] = {}
        self.began = False
        self.retiring = False
        self.planning_used = config.planning
        self.signals: dict[str, str] = {}          # signal name -> robot waiting for it
        #: The tasks robots failed, with their reasons (and a diagnosis, where the robot sent one).
        self.failures: deque[dict[str, Any]] = deque(maxlen=50)
        #: Where a robot is on the map, by the world's poses (the runner's); None: unknown, its STATUS decides.
        self.locate: Callable[[str], str | None] = lambda robot: None
        self._alert_ids = itertools.count(1)
        self._ids = itertools.count(1)
        self._tasks: set[asyncio.Task[None]] = set()

    @property
    def tasks(self) -> set[asyncio.Task[None]]:
        """The background tasks spawned so far and not yet ended (closing cancels them)."""
        return self._tasks

    def next_number(self) -> int:
        """The next number of the coordinator's one count of the ids it gives its messages."""
        return next(self._ids)

    def next_id(self) -> str:
        return f"co-{self.next_number()}"

    def alert(self, kind: str, robot: str, text: str, **more: Any) -> dict[str, Any]:
        """Keep an alert for the operator (``kind``: lost, failed, refused): one sentence, its time and an id."""
        record = {"id": next(self._alert_ids), "kind": kind, "time_s": round(self.clock_s, 2), "robot": robot,
                  "text": text, **more}
        self.failures.append(record)
        return record

    def say(self, text: str) -> None:
        self.notify(self.clock_s, text)

    def live(self) -> list[RobotRecord]:
        return [r for r in self.robots.values() if r.lost_at_s is None and r.peer is not None]

    def connected(self, robot: str, *, open_link: bool = True) -> RobotRecord:
        """The robot's record, for an operator's request: FleetError unless it is of the fleet and connected.

        ``open_link=False`` takes a connection found closed but not yet lapsed as connected still.
        """
        record = self.robots.get(robot.lower())
        if record is None:
            raise FleetError(f"expected a robot of the fleet ({', '.join(self.robots)}), found {robot}")
        if record.peer is None or record.lost_at_s is not None or (open_link and record.peer.closed):
            raise FleetError(f"expected {record.id} to be connected, found it "
                             f"{'gone' if record.lost_at_s is not None else 'not connected'}")
        return record

    def spawn(self, coro: Coroutine[Any, Any, None]) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def send(self, record: RobotRecord, message: Message) -> None:
        """Send to a live robot; a robot gone or unreachable is said, not raised (its lease decides)."""
        if record.peer is None or record.lost_at_s is not None:
            return
        try:
            await record.peer.send(message)
        except CommsError as exc:
            self.say(f"could not reach {record.id}: {exc}")

    async def refuse(self, peer: Peer, message: Message, reason: str, code: str = "bad-request") -> None:
        try:
            await peer.send(inform_failure(message, reason=reason, id=self.next_id(), sender=speech.COORDINATOR,
                                           code=code))
        except CommsError:
            pass
