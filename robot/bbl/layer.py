"""The Behaviour-Based Layer: runs a queue of POBs and reports what happens as events.

The LPL hands it a list of POB names.  Each control tick the layer ticks the
current POB, then ends the tick on the World Interface (which, in the
simulator, advances the physics one step).  A POB that succeeds is followed
by the next; one that fails ends the queue: the robot stops and the failure
goes up as an event with its reason.  A turn followed at once by another turn
is a pass-through turn (half of a reversal): it need not end on a line.

A caller that wants the robot to stop (a peer's STOP) calls ``request_stop``:
the queue then ends, CANCELLED, when the running POB ends, so the robot
rests on a node, facing a line, with nothing dropped mid-lift; the second
turn of a reversal still runs, so the robot never rests facing no line.

Drive it either step-wise (``submit`` then ``tick`` until ``busy`` is false,
reading the events ``tick`` returns) or in one call (``run``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from robot.bbl.names import TURN_LEFT, TURN_RIGHT
from robot.bbl.pob import Pob
from robot.bbl.registry import POBS, canonical_name
from robot.bbl.status import (
    NO_REASON_GIVEN,
    Event,
    FailureReason,
    PobFailed,
    PobFailure,
    PobStarted,
    PobSucceeded,
    QueueFinished,
    QueueStarted,
    Status,
)
from robot.bbl.turn import Turn
from robot.errors import PobFailedError, QueueBusyError
from robot.world.interface import RobotInterface

__all__ = ["BehaviourLayer", "QueueResult"]

_TURNS = (TURN_LEFT, TURN_RIGHT)


@dataclass(frozen=True)
class QueueResult:
    ok: bool
    executed: tuple[str, ...]
    failure: PobFailure | None
    failed_pob: str | None
    events: tuple[Event, ...]
    duration_s: float            # robot-clock seconds the queue took

    def raise_for_failure(self) -> None:
        if not self.ok:
            assert self.failure is not None
            raise PobFailedError(self.failed_pob or "?", self.failure.reason.name, self.failure.detail)


class BehaviourLayer:
    def __init__(self, robot: RobotInterface, listener: Callable[[Event], None] | None = None) -> None:
        self.robot = robot
        self.listener = listener
        self._queue: deque[str] = deque()
        self._names: tuple[str, ...] = ()
        self._current: Pob | None = None
        self._index = -1
        self._executed: list[str] = []
        self._pending: list[Event] = []
        self._busy = False
        self._started_s = 0.0
        self._stop_detail: str | None = None
        self._mid_reversal = False

    @property
    def busy(self) -> bool:
        return self._busy

    @property
    def current(self) -> str | None:
        return None if self._current is None else self._current.name

    def submit(self, names: Iterable[str]) -> None:
        """Queue POBs by name (validated now: an unknown name raises UnknownPobError)."""
        if self._busy:
            raise QueueBusyError(f"expected an idle BBL, found {self.current} running")
        self._names = tuple(canonical_name(n) for n in names)
        self._queue = deque(self._names)
        self._index = -1
        self._executed = []
        self._stop_detail = None
        self._mid_reversal = False
        self._busy = True
        self._started_s = self.robot.time_s()
        self._emit(QueueStarted(self._started_s, self._names))
        if not self._names:
            self._finish(None, None)

    def cancel(self) -> None:
        if self._current is not None:
            self._current.cancel()
            failure = self._current.failure_info or PobFailure(FailureReason.CANCELLED, "cancelled")
            self._emit(PobFailed(self.robot.time_s(), self._index, self._current.name, failure))
            self._finish(failure, self._current.name)

    def request_stop(self, detail: str) -> None:
        """End the queue, CANCELLED with ``detail``, as soon as the running POB has ended.

        ``QueueFinished`` then has ``failed_pob`` None: no POB failed, the rest
        simply did not start.  Does nothing when the BBL is idle.
        """
        if self._busy and self._stop_detail is None:
            self._stop_detail = detail

    def _emit(self, event: Event) -> None:
        self._pending.append(event)
        if self.listener is not None:
            self.listener(event)

    def _finish(self, failure: PobFailure | None, failed: str | None) -> None:
        self.robot.stop()
        self._current = None
        self._queue.clear()
        self._busy = False
        self._stop_detail = None
        self._emit(QueueFinished(self.robot.time_s(), failure is None, tuple(self._executed), failure, failed))

    def tick(self) -> list[Event]:
        """One control period: tick the current POB, then end the tick on the interface."""
        if self._busy:
            self._tick_pob()
        self.robot.wait_tick()
        out, self._pending = self._pending, []
        return out

    def _tick_pob(self) -> None:
        if self._current is None:
            if self._stop_detail is not None and not self._mid_reversal:
                self._finish(PobFailure(FailureReason.CANCELLED, self._stop_detail), None)
                return
            name = self._queue.popleft()
            self._index += 1
            self._current = self._build(name)
            self._emit(PobStarted(self.robot.time_s(), self._index, name, len(self._names)))
        pob = self._current
        status = pob.tick()
        now = self.robot.time_s()
        if status is Status.SUCCESS:
            self._executed.append(pob.name)
            self._emit(PobSucceeded(now, self._index, pob.name, len(self._names), now - pob.started_s))
            self._current = None
            if not self._queue:
                self._finish(None, None)
        elif status is Status.FAILURE:
            failure = pob.failure_info or NO_REASON_GIVEN
            self._emit(PobFailed(now, self._index, pob.name, failure))
            self._finish(failure, pob.name)

    def _build(self, name: str) -> Pob:
        cls = POBS[name]
        if issubclass(cls, Turn):
            # A turn with another turn next is the first half of a reversal: see robot.bbl.turn.
            reversing = bool(self._queue) and self._queue[0] in _TURNS
            self._mid_reversal = reversing
            return cls(self.robot, self._emit, find_line=not reversing)
        self._mid_reversal = False
        return cls(self.robot, self._emit)

    def run(self, names: Iterable[str], max_time_s: float = 900.0) -> QueueResult:
        """Run a queue to its end (robot clock bounded by ``max_time_s``) and return the outcome."""
        start = self.robot.time_s()
        events: list[Event] = []
        self.submit(names)
        events.extend(self._pending)
        self._pending = []
        while self._busy:
            if self.robot.time_s() - start > max_time_s:
                self.cancel()
                break
            events.extend(self.tick())
        events.extend(self._pending)
        self._pending = []
        final = next(e for e in reversed(events) if isinstance(e, QueueFinished))
        return QueueResult(final.ok, final.executed, final.failure, final.failed_pob, tuple(events),
                           self.robot.time_s() - start)
