"""Results of planning: plans, their trees and search statistics, and how the
planner's records of a search path become them.

The planner records a search path as two linked lists, newest first, shared
between sibling search nodes: the plan steps with their costs, as cells
``(step, cost, rest)`` (one tuple per step: every cell a search keeps alive is
one more object for the cyclic collector to walk), and (for the plan tree) the
:class:`StepApplied` and :class:`TaskReduced` events, as cons cells
``(item, rest)``.  :func:`build_plan` and :func:`build_tree` read a
path back when a plan is found.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, TypeAlias

from .model import INOP
from .tasknet import Net, all_tasks, task_body
from .terms import Atom, Term, format_term
from .unify import Env, walk

__all__ = ["Plan", "PlanResult", "PlanStats", "TreeNode", "is_internal", "StepApplied", "TaskReduced",
           "Event", "Link", "StepLink", "build_plan", "build_tree"]

Step = tuple[Any, ...]
"""A plan step (an :data:`~shop.terms.Atom`).  Typed loosely in the results,
because their users narrow steps to their own S-expression types."""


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
    diagnosis: Any = None
    """Why there is no plan (a :class:`~shop.explain.Diagnosis`), when one was asked for."""

    @property
    def plan(self) -> Plan | None:
        return self.plans[0] if self.plans else None

    def __bool__(self) -> bool:
        return bool(self.plans)


class StepApplied(NamedTuple):
    """An operator applied: TASK became plan STEP."""

    task: Atom
    step: Step


class TaskReduced(NamedTuple):
    """A method's BRANCH reduced TASK to the network REDUCTION."""

    task: Atom
    method: str
    branch: str
    reduction: Net


Event: TypeAlias = StepApplied | TaskReduced
# Not written as recursive aliases ("tuple[Any, Link] | None"): mypyc, which compiles the
# planner (see shop/native.py), does not terminate on them.
Link: TypeAlias = "tuple[Any, Any] | None"
"""A cons cell ``(item, rest)`` of a linked list, newest item first (REST is a Link); None is the empty list."""
StepLink: TypeAlias = "tuple[Any, Any, Any] | None"
"""A plan's cell ``(step, cost, rest)``, newest step first (REST is a StepLink); None is the empty plan."""


def _items(link: Link) -> list[Any]:
    """The items of a linked list, oldest first."""
    out: list[Any] = []
    while link is not None:
        item, link = link
        out.append(item)
    out.reverse()
    return out


def build_plan(steps: StepLink, cost: Term, depth: int, tree: list[TreeNode]) -> Plan:
    """The plan whose ``(step, cost, rest)`` cells STEPS holds; ``!!INOP`` steps are left out, as SHOP2 does."""
    kept: list[tuple[Any, Any]] = []
    while steps is not None:
        step, c, steps = steps
        if step[0] != INOP:
            kept.append((step, c))
    kept.reverse()
    return Plan(tuple(s for s, _ in kept), tuple(c for _, c in kept), float(cost), tree, depth)  # type: ignore[arg-type]


def build_tree(tasks: Net, events: Link, bindings: Env) -> list[TreeNode]:
    """The plan tree of the problem's TASKS after the EVENTS of one search path.

    SHOP2 substitutes the final BINDINGS into the whole tree, steps included
    (a plan's steps keep the values they had when applied).  An event's task
    is found among the open tasks as SHOP2 finds it, by equality.
    """
    roots = [TreeNode(walk(task_body(t), bindings)) for t in all_tasks(tasks)]
    open_nodes: list[tuple[Atom, TreeNode]] = list(zip(all_tasks(tasks), roots))
    index = 0
    for ev in _items(events):
        task = ev.task
        found = None
        for k, (t, _tn) in enumerate(open_nodes):
            if t == task or task_body(t) == task_body(task):
                found = k
                break
        if found is None:
            continue
        _t, tn = open_nodes.pop(found)
        if type(ev) is StepApplied:
            tn.step = walk(ev.step, bindings) if bindings else ev.step
            if ev.step[0] != INOP:
                tn.step_index = index
                index += 1
        else:
            assert type(ev) is TaskReduced
            tn.method = ev.method
            tn.branch = ev.branch
            subs = all_tasks(ev.reduction)
            children = [TreeNode(walk(task_body(s), bindings)) for s in subs]
            tn.children = children
            open_nodes = list(zip(subs, children)) + open_nodes
    return roots
