"""The workstation's exception hierarchy.

Errors are split by whose fault they are, because each kind gets a different
answer: a robot's bad request is its own fault and is reported back as an
``INFORM FAILURE`` it can act on; a planner that crashes, hangs or prints
nonsense is the workstation's fault and is reported as such; a bad setup
(no SBCL, no SHOP2 sources) stops the server before it listens.
"""

from __future__ import annotations

__all__ = [
    "WorkstationError",
    "RequestError",
    "PlanRejected",
    "UnknownDomainError",
    "LimitError",
    "BusyError",
    "PlannerError",
    "PlannerCrashed",
    "PlannerTimeout",
    "PlannerOutputError",
    "SetupError",
    "WorkdirError",
    "ShuttingDown",
]


class WorkstationError(Exception):
    """Root of every error the workstation raises on purpose."""

    #: Short machine-readable reason sent as ``:reason`` in INFORM FAILURE.
    reason: str = "error"


class RequestError(WorkstationError):
    """The robot's request is malformed: wrong shape, bad symbol, too big."""

    reason = "bad-request"


class PlanRejected(RequestError):
    """The planner refused the problem itself: a task the domain does not
    define, or one called with the wrong number of arguments. The robot's
    request was well formed but asks for something the domain cannot mean,
    so it is answered as a bad request, not counted as a planner crash."""

    reason = "bad-request"


class UnknownDomainError(RequestError):
    """The robot named a domain the registry does not hold."""

    reason = "unknown-domain"


class LimitError(RequestError):
    """The robot exceeded a per-connection cap (size or message rate)."""

    reason = "limit"


class BusyError(WorkstationError):
    """Every planner slot and queue place is taken; try again later."""

    reason = "busy"


class PlannerError(WorkstationError):
    """The planner failed to give an answer we can trust."""

    reason = "planner-error"


class PlannerCrashed(PlannerError):
    """The planner process exited abnormally or reported an internal error."""

    reason = "planner-crashed"


class PlannerTimeout(PlannerError):
    """The planner did not finish within the per-request time limit."""

    reason = "timeout"


class PlannerOutputError(PlannerError):
    """The planner's standard output is not what SHOP2 prints, or too large."""

    reason = "planner-output"


class ShuttingDown(WorkstationError):
    """The workstation is closing and takes no new plan requests; the robot may ask another, or later."""

    reason = "shutting-down"


class SetupError(WorkstationError):
    """The workstation cannot start: a missing program, folder or file."""

    reason = "setup"


class WorkdirError(WorkstationError):
    """The problem file could not be written: the work directory is gone, read-only or full.

    Neither the robot's fault nor the planner's: the operator must fix the
    directory, and the robot may ask again later.
    """

    def __init__(self, message: str, full: bool) -> None:
        super().__init__(message)
        self.reason = "workdir-full" if full else "workdir-unwritable"
