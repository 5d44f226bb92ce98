"""Statuses, failure reasons and events of the behaviour-based layer."""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = [
    "Status",
    "FailureReason",
    "PobFailure",
    "NO_REASON_GIVEN",
    "Event",
    "QueueStarted",
    "PobStarted",
    "PobSucceeded",
    "PobFailed",
    "ReactiveStop",
    "ReactiveResume",
    "QueueFinished",
]


class Status(enum.Enum):
    """A POB's state, as py_trees names a behaviour's."""

    INVALID = "INVALID"      # not started yet
    RUNNING = "RUNNING"
    SUCCESS = "SUCCESS"
    FAILURE = "FAILURE"


class FailureReason(enum.Enum):
    """Why a POB failed; the value is what reports print."""

    LINE_LOST = "line lost"
    NO_LINE_FOUND = "turn found no line"
    NO_BOX_IN_REACH = "no box in reach"
    PLACE_NOT_FOUND = "place not found"
    BLOCKED = "blocked"
    NOT_APPLICABLE = "activation condition false"
    TIMEOUT = "timeout"
    CANCELLED = "cancelled"
    UNSPECIFIED = "failed without a reason"


@dataclass(frozen=True)
class PobFailure:
    reason: FailureReason
    detail: str

    def __str__(self) -> str:
        return f"{self.reason.value}: {self.detail}"


#: What a POB that returned FAILURE without calling ``fail()`` is reported as.
NO_REASON_GIVEN = PobFailure(FailureReason.UNSPECIFIED, "the POB returned FAILURE without calling fail()")


@dataclass(frozen=True)
class Event:
    """Base of everything the BBL reports upward; ``time_s`` is the robot's clock."""

    time_s: float


@dataclass(frozen=True)
class QueueStarted(Event):
    names: tuple[str, ...]


@dataclass(frozen=True)
class PobStarted(Event):
    index: int
    name: str
    total: int


@dataclass(frozen=True)
class PobSucceeded(Event):
    index: int
    name: str
    total: int
    duration_s: float


@dataclass(frozen=True)
class PobFailed(Event):
    index: int
    name: str
    failure: PobFailure


@dataclass(frozen=True)
class ReactiveStop(Event):
    """Something is too close ahead: the robot halted inside a POB."""

    name: str
    range_m: float


@dataclass(frozen=True)
class ReactiveResume(Event):
    name: str


@dataclass(frozen=True)
class QueueFinished(Event):
    ok: bool
    executed: tuple[str, ...]          # POBs that succeeded, in order
    failure: PobFailure | None
    failed_pob: str | None
