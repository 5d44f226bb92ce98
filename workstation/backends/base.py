"""What every planner backend offers the server, and what it gives back.

A backend turns a written problem file into a :class:`PlanOutcome`, or raises
a :class:`~workstation.errors.PlannerError` saying why it could not. It owns
whatever processes it starts and must reap them all in :meth:`Backend.close`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from pathlib import Path

from workstation.errors import PlannerOutputError
from workstation.problem import PlanRequest
from workstation.registry import DomainEntry
from workstation.shop2_output import Plan, ProblemRun, Step

__all__ = ["PlanJob", "PlanOutcome", "Backend", "outcome_from_plans"]


@dataclass(frozen=True)
class PlanJob:
    """One planning request, ready for a backend: files written, limits set."""

    request: PlanRequest
    domain: DomainEntry
    problem_file: Path
    problem_text: str
    timeout_s: float
    label: str


@dataclass(frozen=True)
class PlanOutcome:
    """A backend's answer. ``found`` is False for the planner's "no plan"."""

    found: bool
    steps: tuple[Step, ...] = ()
    cost: float | None = None
    expansions: int | None = None
    inferences: int | None = None
    diagnosis: str | None = None
    """For "no plan": why, in one short line (our planner's diagnosis; other planners give none)."""


def outcome_from_plans(plans: tuple[Plan, ...], cost: float | None, expansions: int | None = None,
                       inferences: int | None = None) -> PlanOutcome:
    """The first plan of ``plans`` as an outcome (SHOP2 runs use ``:which :first``)."""
    if not plans:
        return PlanOutcome(found=False, expansions=expansions, inferences=inferences)
    first = plans[0]
    # Internal (!!) operators are bookkeeping; SHOP2's printout leaves them out, so every backend does.
    steps = tuple(s for s in first.steps if not (isinstance(s[0], str) and s[0].startswith("!!")))
    return PlanOutcome(found=True, steps=steps, cost=cost if cost is not None else first.cost,
                       expansions=expansions, inferences=inferences)


def agreed_outcome(run: ProblemRun, claims_plan: bool, claim: str, expansions: int | None = None,
                   inferences: int | None = None) -> PlanOutcome:
    """``run`` as an outcome, once its plans agree with what the planner claimed (an exit code, a status line).

    A planner that says it found a plan and prints none, or the reverse, is
    not trusted either way: every backend refuses it the same way.
    """
    if claims_plan != run.found:
        raise PlannerOutputError(f"expected the printout to agree with {claim}, found {len(run.plans)} plans")
    return outcome_from_plans(run.plans, run.cost, expansions, inferences)


class Backend(abc.ABC):
    """A planner the server can call concurrently, up to ``concurrency`` at once."""

    #: Name shown in logs, in STATUS and in every INFORM PLAN as ``:backend``.
    name: str = "backend"

    def __init__(self, concurrency: int) -> None:
        self.concurrency = concurrency

    async def start(self) -> None:  # noqa: B027  (a hook: most backends have nothing to prepare)
        """Prepare (build images, start warm processes). Raise SetupError if impossible."""

    @abc.abstractmethod
    async def plan(self, job: PlanJob) -> PlanOutcome:
        """Plan ``job``; raise PlannerError (timeout, crash, bad output) on failure."""

    def status(self) -> dict[str, object]:
        """Backend-specific figures for QUERY STATUS (none by default)."""
        return {}

    async def close(self) -> None:  # noqa: B027  (a hook: a backend without processes has nothing to stop)
        """Stop every process this backend started and wait for it to exit."""
