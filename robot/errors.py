"""The robot package's exception hierarchy.

Every error raised by ``robot`` code is a :class:`RobotError`, so a caller can
catch the whole package with one clause and still tell faults apart by type.
Messages say what was expected and what was found.  This module holds only
exception classes; other parts of the robot (LPL, comms) add theirs here.
"""

from __future__ import annotations

__all__ = [
    "RobotError",
    "WorldError",
    "MapGeometryError",
    "UnknownNodeError",
    "WorldLinkError",
    "FleetError",
    "RenderError",
    "BehaviourError",
    "UnknownPobError",
    "QueueBusyError",
    "PobFailedError",
]


class RobotError(Exception):
    """Base class of every error raised by the robot package."""


class WorldError(RobotError):
    """The simulated world could not be built or driven as asked."""


class MapGeometryError(WorldError):
    """A warehouse map cannot be turned into a physical floor (bad track, place or obstacle)."""


class RenderError(WorldError):
    """A picture of the run cannot be drawn as asked (an empty canvas, say)."""


class UnknownNodeError(WorldError):
    """A node (or robot or cargo id) named by the caller is not on the map."""


class WorldLinkError(WorldError):
    """The tick link between the world process and a robot broke or carried something malformed."""


class FleetError(RobotError):
    """A fleet (several robots in one world) cannot be set up or run as asked."""


class BehaviourError(RobotError):
    """The behaviour-based layer was misused (not a POB failing: see PobFailedError)."""


class UnknownPobError(BehaviourError):
    """A POB name is not one the BBL knows."""


class QueueBusyError(BehaviourError):
    """A new POB queue was submitted while another is still running."""


class PobFailedError(BehaviourError):
    """A POB ended in failure; raised only when the caller asks for exceptions.

    ``reason`` is the machine-readable failure reason (a ``robot.bbl.FailureReason``
    value name) and ``pob`` the name of the failed POB.
    """

    def __init__(self, pob: str, reason: str, detail: str) -> None:
        super().__init__(f"{pob} failed: {reason}: {detail}")
        self.pob = pob
        self.reason = reason
        self.detail = detail


# --- Local Planning Layer, comms and process errors (appended by the LPL owner) ---


class LplError(RobotError):
    """The Local Planning Layer could not turn a task into POBs."""


class NoRouteError(LplError):
    """No track path joins the two nodes a ``!move`` names."""


class TranslationError(LplError):
    """A plan step cannot be translated into POBs from the robot's current pose."""


class WorldMismatchError(TranslationError):
    """The world differs from what the plan assumed (a box is not where it should be)."""


class BadTaskError(LplError):
    """A task (from the command line or a message) is not a well-formed task atom."""


class JobCancelledError(LplError):
    """A job (or an action) ended early because a peer asked it to stop (STOP or CANCEL)."""


class NoPlanError(LplError):
    """Neither the library, the workstation nor the fallback planner has a plan."""


class PlanLibraryError(LplError):
    """The plan library file could not be read or written, or was built with bad settings."""


class UnknownDomainError(LplError):
    """The robot knows no re-planning and recovery policy for a planning domain."""


class BindingFileError(LplError):
    """A binding file (which operator becomes which POBs) cannot be read; names file, line and column."""


class CommsError(RobotError):
    """The comms module could not talk to its peer."""


class WorkstationUnreachableError(CommsError):
    """Every connection attempt to the workstation failed within the time allowed."""


class ReplyTimeoutError(CommsError):
    """The workstation accepted a request but sent no answer in time."""


class AuthenticationError(CommsError):
    """Our certificate or token was refused, or the peer's certificate is not trusted.

    Never retried: asking again with the same credentials gets the same answer.
    """


class CplError(RobotError):
    """A peer's message asks the Cooperative Planning Layer for something it refuses.

    ``code`` goes into the ``INFORM FAILURE`` answer's ``:code``.
    """

    code = "refused"


class BadActionError(CplError):
    """An action request, a condition or a complex message is not well formed, or names
    things not on the map; refused before anything is acknowledged or moves."""

    code = "bad-request"


class ComplexLimitError(CplError):
    """A complex message is nested deeper or holds more messages than the robot accepts."""

    code = "limit"


class ActionNotPossibleError(CplError):
    """An action cannot start from where the robot believes it is (no track ahead,
    no cargo place here, gripper already full ...); nothing moved."""

    code = "not-possible"


class ResourceCapError(RobotError):
    """A resource cap (address-space limit) could not be parsed or applied."""


class DemoError(RobotError):
    """``forklift-demo`` could not start its workstation."""


__all__ += [
    "LplError",
    "NoRouteError",
    "TranslationError",
    "WorldMismatchError",
    "BadTaskError",
    "JobCancelledError",
    "NoPlanError",
    "PlanLibraryError",
    "UnknownDomainError",
    "BindingFileError",
    "CommsError",
    "WorkstationUnreachableError",
    "ReplyTimeoutError",
    "CplError",
    "BadActionError",
    "ComplexLimitError",
    "ActionNotPossibleError",
    "ResourceCapError",
    "DemoError",
]
