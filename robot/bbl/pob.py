"""The Pattern of Behaviour (POB): a behaviour with a py_trees-style lifecycle.

The base class owns ``tick``; a POB fills in the hooks:

* ``setup()``        once, before the first tick ever (resources, calibration);
* ``activation()``   the activation condition, checked before ``initialise``:
                     ``None`` if the POB may start, else a failure;
* ``initialise()``   when the POB starts;
* ``failure()``      failure conditions, checked on every tick before ``update``;
* ``update()``       the procedure, once per tick: RUNNING, SUCCESS or FAILURE
                     (a POB that fails calls ``self.fail(reason, detail)``);
* ``terminate(s)``   with the final status (also when cancelled).

A POB sees only the :class:`~robot.world.interface.RobotInterface` and an
event sink for reactive stops; never the simulator.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar

from robot.bbl.status import NO_REASON_GIVEN, Event, FailureReason, PobFailure, Status
from robot.world.interface import RobotInterface

__all__ = ["Pob", "EventSink"]

EventSink = Callable[[Event], None]


class Pob(ABC):
    name: ClassVar[str] = "POB"
    timeout_s: ClassVar[float] = 60.0   # robot-clock limit; a POB running longer fails TIMEOUT

    def __init__(self, robot: RobotInterface, emit: EventSink | None = None) -> None:
        self.robot = robot
        self.emit: EventSink = emit or (lambda _event: None)
        self.status = Status.INVALID
        self.failure_info: PobFailure | None = None
        self.started_s = 0.0
        self._set_up = False

    # --- hooks ---------------------------------------------------------------------
    def setup(self) -> None:  # noqa: B027 - an optional hook: most POBs need no set-up
        """One-time preparation."""

    def activation(self) -> PobFailure | None:
        """The activation condition: None when the POB may start."""
        return None

    def initialise(self) -> None:  # noqa: B027 - an optional hook, as setup
        """Called when the POB starts."""

    def failure(self) -> PobFailure | None:
        """Failure conditions checked on every tick."""
        return None

    @abstractmethod
    def update(self) -> Status:
        """The procedure: one tick of work, returning RUNNING, SUCCESS or FAILURE."""

    def terminate(self, status: Status) -> None:
        """Called once with the final status; the default stops the wheels."""
        self.robot.stop()

    # --- owned by the base class ----------------------------------------------------
    def fail(self, reason: FailureReason, detail: str) -> Status:
        self.failure_info = PobFailure(reason, detail)
        return Status.FAILURE

    def tick(self) -> Status:
        """One control period of this POB."""
        if self.status in (Status.SUCCESS, Status.FAILURE):
            return self.status
        if self.status is Status.INVALID:
            if not self._set_up:
                self.setup()
                self._set_up = True
            self.started_s = self.robot.time_s()
            blocked = self.activation()
            if blocked is not None:
                return self._finish(Status.FAILURE, blocked)
            self.initialise()
            self.status = Status.RUNNING
        problem = self.failure()
        if problem is None and self.robot.time_s() - self.started_s > self.timeout_s:
            problem = PobFailure(FailureReason.TIMEOUT, f"expected to finish within {self.timeout_s} s")
        if problem is not None:
            return self._finish(Status.FAILURE, problem)
        status = self.update()
        if status is Status.FAILURE:
            return self._finish(status, self.failure_info or NO_REASON_GIVEN)
        if status is Status.SUCCESS:
            return self._finish(status, None)
        return status

    def cancel(self) -> None:
        if self.status is Status.RUNNING:
            self._finish(Status.FAILURE, PobFailure(FailureReason.CANCELLED, "cancelled by the caller"))

    def _finish(self, status: Status, failure: PobFailure | None) -> Status:
        self.failure_info = failure
        self.status = status
        self.terminate(status)
        return status
