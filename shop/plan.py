"""Results of planning: plans, their trees and search statistics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .terms import format_term

__all__ = ["Plan", "PlanResult", "PlanStats", "TreeNode", "is_internal"]

Step = tuple[Any, ...]


def is_internal(step: Step) -> bool:
    """Internal operators (``!!name``) are hidden from SHOP2's short printout."""
    head = step[0]
    return type(head) is str and head.startswith("!!")


@dataclass
class TreeNode:
    """One task of the plan tree: a compound task with the method and branch
    that reduced it, or a primitive task with the plan step it became."""

    task: Step
    method: str | None = None
    branch: str | None = None
    children: list[TreeNode] = field(default_factory=list)
    step: Step | None = None
    step_index: int | None = None

    def to_sexpr(self) -> str:
        if self.step is not None:
            return format_term(self.step)
        inner = " ".join(c.to_sexpr() for c in self.children)
        label = self.branch or ""
        return f"({format_term(self.task)} {label} {inner})".replace("  ", " ")

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"task": format_term(self.task)}
        if self.step is not None:
            d["step"] = format_term(self.step)
            d["index"] = self.step_index
        else:
            d["method"] = self.method
            d["branch"] = self.branch
            d["children"] = [c.to_json() for c in self.children]
        return d


@dataclass
class Plan:
    """A plan as SHOP2 returns it: steps with their costs (``!!INOP`` removed)."""

    full_steps: tuple[Step, ...]
    costs: tuple[Any, ...]
    cost: float
    tree: list[TreeNode] = field(default_factory=list)
    depth: int = 0

    @property
    def steps(self) -> tuple[Step, ...]:
        """The steps without internal ``!!`` operators (SHOP2's short form)."""
        return tuple(s for s in self.full_steps if not is_internal(s))


@dataclass
class PlanStats:
    expansions: int = 0
    inferences: int = 0
    seconds: float = 0.0


@dataclass
class PlanResult:
    plans: list[Plan]
    stats: PlanStats
    timed_out: bool = False
    which: str = "first"

    @property
    def plan(self) -> Plan | None:
        return self.plans[0] if self.plans else None

    def __bool__(self) -> bool:
        return bool(self.plans)
