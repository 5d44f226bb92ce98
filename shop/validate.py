"""Replay a plan against a domain and problem, checking every precondition."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from .errors import PlanningError, PlanValidationError
from .model import Domain, Problem
from .plan import Plan
from .planner import Planner
from .terms import format_term
from .unify import walk

__all__ = ["validate_plan"]


def validate_plan(domain: Domain, problem: Problem, steps: Iterable[tuple[Any, ...]] | Plan) -> None:
    """Raise :class:`PlanValidationError` at the first step that does not apply.

    Every step is applied with its operator: the step must match the operator's
    head, the precondition must hold in the replayed state (SHOP2's first
    satisfier is used, so bindings agree with the planner's), protections must
    hold, and the effects are applied.  Pass a :class:`Plan` or its
    ``full_steps``: internal ``!!`` operators change the state too, so a plan
    printed without them replays only in domains that have none.
    """
    if isinstance(steps, Plan):
        steps = steps.full_steps
    steps = list(steps)
    planner = Planner(domain, problem, record_tree=False)
    prot: tuple[Any, ...] = ()
    for i, step in enumerate(steps):
        if type(step) is not tuple or not step or type(step[0]) is not str:
            raise PlanValidationError("not a step (a list headed by an operator name)", i, step)
        op = domain.operators.get(step[0])
        if op is None:
            raise PlanValidationError(f"no operator named {step[0]} in domain {domain.name}", i, step)
        if len(step) - 1 < op.arity or (len(step) - 1 > op.arity and not op.rest):
            least = "at least " if op.rest else ""
            raise PlanValidationError(f"operator {op.name} takes {least}{op.arity} arguments", i, step)
        try:
            applied = planner.apply_operator(op, step, {}, prot)
        except PlanningError as exc:
            raise PlanValidationError(str(exc), i, step) from exc
        if applied is None:
            pre = walk(op.pre, {})
            raise PlanValidationError(
                f"precondition {format_term(pre)} of {op.name} does not hold (or a protection is violated)",
                i, step)
        done, _tag, prot, _cost, _tenv = applied
        if done != step:
            raise PlanValidationError(f"operator applies as {format_term(done)}", i, step)
