"""What SHOP2 under SBCL printed, as an outcome: shared by the ``sbcl`` and ``sbcl-pool`` backends.

A forked SHOP2 reports through its exit code and stderr, a warm one through
its status line; past that the two print the same thing and are checked the
same way, here.
"""

from __future__ import annotations

from workstation.backends.base import PlanOutcome, agreed_outcome
from workstation.errors import PlannerCrashed
from workstation.shop2_output import parse_shop2_output

__all__ = ["shop2_error", "shop2_outcome"]


def shop2_error(message: str) -> PlannerCrashed:
    """The error for SHOP2 stopping with ``message`` (what it printed after ``SHOP2 ERROR:``)."""
    return PlannerCrashed(f"SHOP2 stopped with an error: {message.strip()[:500] or 'no message'}")


def shop2_outcome(printout: str, problem: str, claims_plan: bool, claim: str) -> PlanOutcome:
    """SHOP2's printout for ``problem`` as an outcome, checked against what the process claimed."""
    run = parse_shop2_output(printout).run_for(problem)
    totals = run.totals
    return agreed_outcome(run, claims_plan, claim, totals.expansions if totals else None,
                          totals.inferences if totals else None)
