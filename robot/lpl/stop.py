"""A cooperative request to stop a piece of work, checked by the code that runs it.

A peer's ``STOP`` or ``CANCEL`` arrives on the CPL's dispatcher while the job
runner drives the BBL on the same event loop.  Nothing is interrupted from
outside: the CPL only marks the job's :class:`StopRequest`, and the runner,
which looks at it on every control tick and between plan steps, asks the BBL
to end its queue when the running POB ends (see
:meth:`robot.bbl.BehaviourLayer.request_stop`).  So the robot always comes to
rest on a node, facing a line, with nothing dropped mid-lift.
"""

from __future__ import annotations

__all__ = ["StopRequest"]


class StopRequest:
    """Set once, with the reason a person will read; never cleared."""

    __slots__ = ("reason",)

    def __init__(self) -> None:
        self.reason: str | None = None

    @property
    def requested(self) -> bool:
        return self.reason is not None

    def request(self, reason: str) -> None:
        """Ask the work to stop; the first reason given is the one reported."""
        if self.reason is None:
            self.reason = reason
