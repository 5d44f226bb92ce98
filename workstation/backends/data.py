"""What every backend does for a request that holds lists its domain declared as data.

The registry writes such a list ``(quote LIST)`` (:meth:`workstation.registry.DomainEntry.admit`),
so SHOP2 holds it as a constant. Two things follow for the answer, the same
from every backend: a planner error names the facts and tasks the lists came
from (SHOP2's message names only the value), and a plan step that carries
one gives it back as the robot sent it, without the quote.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import replace

from workstation.backends.base import PlanJob, PlanOutcome
from workstation.errors import PlannerCrashed, PlanRejected
from workstation.problem import with_data_note
from workstation.shop2_output import SExpr, Step

__all__ = ["keeping_data", "unquoted_steps"]


def _unquote(term: SExpr) -> SExpr:
    if isinstance(term, tuple):
        if len(term) == 2 and isinstance(term[0], str) and term[0].lower() == "quote" and isinstance(term[1], tuple):
            return term[1]
        return tuple(_unquote(t) for t in term)
    return term


def unquoted_steps(steps: tuple[Step, ...]) -> tuple[Step, ...]:
    """``steps`` with every ``(quote LIST)`` argument given back as ``LIST``."""
    return tuple((step[0],) + tuple(_unquote(a) for a in step[1:]) for step in steps)


async def keeping_data(job: PlanJob, plan: Callable[[], Awaitable[PlanOutcome]]) -> PlanOutcome:
    """Run ``plan`` for ``job``; for a request with declared lists, name them in errors and unquote the plan."""
    if not job.request.structured:
        return await plan()  # the usual request: nothing to add, nothing to undo
    try:
        outcome = await plan()
    except (PlannerCrashed, PlanRejected) as exc:
        raise with_data_note(exc, job.request) from None
    return replace(outcome, steps=unquoted_steps(outcome.steps))
