"""The answer to "why is there no plan?": a bounded report for people and programs.

A :class:`Diagnosis` holds the deepest point the search reached (its task
network, the steps taken and the decisions that led there), the task(s) that
could not be reduced there with what every method branch or operator said,
and counts over the whole search: how many dead ends, which tasks failed
most, which were expanded most (what took the time, when a time limit
stopped the search).  Every list is cut to a fixed length and every term to
:data:`~shop.diagnosis.TERM_CHARS` characters, so a diagnosis of a search of
millions of nodes is as small as one of ten.

Three forms: :meth:`Diagnosis.format` (lines for a terminal),
:meth:`Diagnosis.to_json` (data) and :meth:`Diagnosis.short` (one line of at
most a given length, for the workstation's ``INFORM FAILURE``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .diagnosis import TaskFailure, clip

__all__ = ["Diagnosis", "Decision", "SHOWN"]

#: How many tasks, steps, decisions and counted tasks a diagnosis lists.
SHOWN = 8


@dataclass
class Decision:
    """One step on the path to the deepest point: a reduction or an operator applied."""

    task: str
    method: str | None = None
    branch: str | None = None
    step: str | None = None
    untried: list[str] = field(default_factory=list)
    """Later branches of the method, never tried because this one applied."""

    def to_json(self) -> dict[str, Any]:
        return {"task": self.task, "method": self.method, "branch": self.branch, "step": self.step,
                "untried": list(self.untried)}

    def describe(self) -> str:
        if self.step is not None:
            return f"applied {self.step}"
        text = f"reduced {self.task} by {self.method} branch {self.branch}"
        if self.untried:
            text += f" (so {', '.join(self.untried)} never tried)"
        return text


@dataclass
class Diagnosis:
    """Why a search ended without a plan."""

    reason: str
    """``no-plan`` (the search space was exhausted) or ``time-limit``."""
    problem: str
    depth: int = 0
    """Depth of the deepest dead end (of the node the search was at, for a time limit)."""
    network: list[str] = field(default_factory=list)
    network_more: int = 0
    steps: list[str] = field(default_factory=list)
    """The last plan steps taken on the way there."""
    steps_total: int = 0
    path: list[Decision] = field(default_factory=list)
    """The last decisions on the way there."""
    path_total: int = 0
    failures: list[TaskFailure] = field(default_factory=list)
    """The tasks that could not be reduced there (for a time limit: at the deepest dead end so far)."""
    dead_end_depth: int | None = None
    """Depth of the deepest dead end, where ``failures`` were found."""
    dead_ends: int = 0
    failed_most: list[tuple[str, int]] = field(default_factory=list)
    expanded_most: list[tuple[str, int]] = field(default_factory=list)
    expansions: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "reason": self.reason, "problem": self.problem, "depth": self.depth,
            "network": list(self.network), "network_more": self.network_more,
            "steps": list(self.steps), "steps_total": self.steps_total,
            "path": [d.to_json() for d in self.path], "path_total": self.path_total,
            "failures": [f.to_json() for f in self.failures], "dead_end_depth": self.dead_end_depth,
            "dead_ends": self.dead_ends,
            "failed_most": [{"task": t, "count": n} for t, n in self.failed_most],
            "expanded_most": [{"task": t, "count": n} for t, n in self.expanded_most],
            "expansions": self.expansions,
        }

    @property
    def failed_task(self) -> str | None:
        """The task that could not be reduced at the deepest point."""
        return self.failures[0].task if self.failures else None

    def format(self) -> str:
        """The diagnosis as lines for a person at a terminal."""
        lines: list[str] = []
        if self.reason == "time-limit":
            lines.append(f"no plan for {self.problem}: the time limit stopped the search after "
                         f"{self.expansions} expansions, at depth {self.depth}")
            lines.append("where the search was:")
        else:
            lines.append(f"no plan for {self.problem}: the search tried {self.dead_ends} dead end(s) in "
                         f"{self.expansions} expansions; the deepest, at depth {self.depth}:")
        if self.network:
            more = f" ... and {self.network_more} more" if self.network_more else ""
            lines.append(f"  tasks left: {' '.join(self.network)}{more}")
        else:
            lines.append("  tasks left: none")
        if self.steps_total:
            earlier = f"({self.steps_total - len(self.steps)} earlier) " if self.steps_total > len(self.steps) else ""
            lines.append(f"  steps so far: {earlier}{' '.join(self.steps)}")
        if self.path:
            lines.append("  how it got there" + (f" (last {len(self.path)} of {self.path_total})"
                                                 if self.path_total > len(self.path) else "") + ":")
            lines.extend(f"    {d.describe()}" for d in self.path)
        if self.reason == "time-limit" and self.failures:
            lines.append(f"  the deepest dead end so far, at depth {self.dead_end_depth}:")
        for f in self.failures:
            if f.kind == "undefined":
                lines.append(f"  {f.task} has no method or operator")
                continue
            if f.kind == "unexplained":
                lines.append(f"  could not examine {f.task}: {f.note}")
                continue
            lines.append(f"  could not reduce {f.task}:")
            lines.extend(f"    {o.describe()}" for o in f.outcomes)
            if f.more:
                lines.append(f"    ... and {f.more} more")
        if self.reason == "time-limit" and not self.failures:
            lines.append("  no dead end was reached before the time limit")
        if self.failed_most and self.dead_ends > 1:
            lines.append("  tasks that failed most: " + ", ".join(f"{t} x{n}" for t, n in self.failed_most))
        if self.expanded_most:
            lines.append("  tasks expanded most: " + ", ".join(f"{t} x{n}" for t, n in self.expanded_most))
        return "\n".join(lines)

    def short(self, limit: int = 400) -> str:
        """One line of at most LIMIT characters: the failed task, the methods and the unsatisfied
        literals with their bindings (what the workstation sends a robot)."""
        if not self.failures:
            if self.reason == "time-limit":
                top = self.expanded_most[0][0] if self.expanded_most else "?"
                return clip(f"time limit at depth {self.depth}; expanded most: {top}", limit)
            return clip(f"no plan for {self.problem}", limit)
        f = self.failures[0]
        if f.kind in ("undefined", "unexplained"):
            what = "has no method or operator" if f.kind == "undefined" else f"could not be examined: {f.note}"
            return clip(f"{f.task} {what}", limit)
        parts: list[str] = []
        for o in f.outcomes:
            name = o.method if o.branch is None else f"{o.method}/{o.branch}"
            if o.failure is not None:
                bound = " ".join(f"{v}={x}" for v, x in o.failure.bindings.items())
                parts.append(f"{name} needs {o.failure.instance}" + (f" [{bound}]" if bound else ""))
            elif o.outcome != "not-tried":
                parts.append(f"{name}: {o.outcome}")
        prefix = "time limit; " if self.reason == "time-limit" else ""
        return clip(f"{prefix}cannot reduce {f.task}: " + "; ".join(parts), limit)
