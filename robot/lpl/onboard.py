"""The robot's own use of ``shop``: the plan validator and the fallback planner.

The paper's robot cannot run SHOP2; ours carries our Python planner anyway,
inside its memory cap, for two jobs: checking that a library plan still
applies to the current state before it is reused (``validate_plan``), and,
when enabled, planning on board while the workstation is unreachable.  The
``shop`` package is imported lazily so a robot that never needs it never
pays for it.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from ..errors import NoPlanError
from .terms import Atom, Step, format_atom

__all__ = ["ShopValidator", "OnboardPlanner", "problem_text", "domain_task_names", "preload"]


def preload() -> None:
    """Import the planner now, before the robot caps its memory, so no import runs under the cap."""
    import shop  # noqa: F401


def problem_text(domain: str, name: str, state: Sequence[Atom], tasks: Sequence[Atom]) -> str:
    """A SHOP2 ``defproblem`` for ``state`` and ``tasks`` (symbols already checked)."""
    facts = " ".join(format_atom(f) for f in state)
    goal = " ".join(format_atom(t) for t in tasks)
    return f"(defproblem {name} {domain} ({facts}) ({goal}))"


@lru_cache(maxsize=8)
def _domain(name: str) -> Any:
    import shop

    return shop.read_domain(shop.domain_path(name.lower()))


@lru_cache(maxsize=8)
def domain_task_names(name: str) -> frozenset[str] | None:
    """The upper-case names a task of domain ``name`` may start with, or None.

    A task names one of the domain's methods (a compound task such as
    ``UNLOAD``) or operators (a primitive task such as ``!MOVE``); SHOP2's
    internal ``!!INOP`` is not something a peer may ask for.  None when
    ``shop`` ships no such domain: the robot then cannot tell, and leaves the
    judgement to the planner.
    """
    import shop

    try:
        domain = _domain(name)
    except shop.ShopError:
        return None
    names = {str(n).upper() for n in (*domain.methods, *domain.operators)}
    return frozenset(names - {"!!INOP"})


def _problem(domain: str, state: Sequence[Atom], tasks: Sequence[Atom]) -> Any:
    import shop

    problems = shop.read_problems(problem_text(domain, "ONBOARD", state, tasks))
    return next(iter(problems.values()))


class ShopValidator:
    """Library validator: the plan must replay from the current state (shop.validate_plan).

    A plan of a domain ``shop`` does not ship (a user's own, known to the
    workstation only) cannot be checked on board, so it is not reused: the
    robot asks again.
    """

    def __call__(self, domain: str, state: Sequence[Atom], tasks: Sequence[Atom], steps: Sequence[Step]) -> bool:
        import shop

        if domain_task_names(domain) is None:
            return False
        try:
            shop.validate_plan(_domain(domain), _problem(domain, state, tasks), list(steps))
        except shop.PlanValidationError:
            return False
        return True


class OnboardPlanner:
    """Plan on the robot with ``shop.find_plans`` (the fallback when offline)."""

    def __init__(self, time_limit_s: float = 5.0) -> None:
        self.time_limit_s = time_limit_s

    def plan(self, domain: str, state: Sequence[Atom], tasks: Sequence[Atom]) -> tuple[Step, ...]:
        import shop

        result = shop.find_plans(
            _domain(domain), _problem(domain, state, tasks), which="first", time_limit_s=self.time_limit_s
        )
        if not result.plans:
            reason = "timed out" if result.timed_out else "no plan"
            raise NoPlanError(
                f"onboard planner: {reason} for {' '.join(format_atom(t) for t in tasks)} in domain {domain}"
            )
        return tuple(tuple(str(p).upper() for p in step) for step in result.plans[0].steps)
