"""The workstation as the LPL's plan provider (paper, Fig. 4).

Builds the REQUEST PLAN message, sends it through the comms module and
reads the INFORM PLAN that answers it.  A FAILURE or an empty plan is a
NoPlanError with the workstation's reason; transport trouble stays a
CommsError so the LPL can fall back.
"""

from __future__ import annotations

from clamr import Message, plan_steps

from ..comms.link import WorkstationLink
from ..errors import NoPlanError
from .request import PlanRequest
from .terms import Step, format_atom

__all__ = ["WorkstationPlanner", "steps_of_reply", "REFUSAL_CODES"]

#: Failure codes by which the workstation refuses a request without planning it (the request, not the
#: problem, is at fault: too long, too fast, too many, not ours to send); the rest say the planner's outcome.
REFUSAL_CODES = frozenset({"limit", "busy", "unauthorized", "bad-request", "unsupported", "shutting-down"})


def steps_of_reply(reply: Message, request: PlanRequest) -> tuple[Step, ...]:
    """The plan steps of an INFORM PLAN, upper case; NoPlanError for a refusal."""
    what = " ".join(format_atom(t) for t in request.tasks)
    if reply.is_failure:
        reason = reply.param("reason")
        detail = reply.param("detail")
        text = " ".join(str(x) for x in (reason, detail) if x is not None)
        if str(reply.param("code") or "").lower() in REFUSAL_CODES:
            raise NoPlanError(f"the workstation refused request {reply.in_reply_to}: {text or 'no reason given'}")
        raise NoPlanError(f"the workstation has no plan for {what}: {text or 'no reason given'}")
    steps = plan_steps(reply)
    if steps is None:
        raise NoPlanError(f"the workstation has no plan for {what}: {reply.param('reason') or 'no plan'}")
    return tuple(tuple(str(part).upper() for part in step) for step in steps)


class WorkstationPlanner:
    """PlanProvider over a WorkstationLink."""

    def __init__(self, link: WorkstationLink, receiver: str = "workstation") -> None:
        self.link = link
        self.receiver = receiver
        self.last_reply: Message | None = None

    async def plan(self, request: PlanRequest) -> tuple[Step, ...]:
        message = request.to_message(id=self.link.next_id(), sender=self.link.robot_id, receiver=self.receiver)
        reply = await self.link.request(message)
        self.last_reply = reply
        return steps_of_reply(reply, request)
