"""Building the REQUEST PLAN message from what the robot knows (paper, Fig. 4).

"The LPL builds a REQUEST PLAN message from what the BBL knows": the domain,
a problem name, the facts relevant to the task and the task itself.  The
message is the CLAMR contract of docs/design.md, spelled in lower case the way
the paper's Fig. 7 problem is written.

The workstation has a ``PlanRequest`` too (``workstation/problem.py``), and
the two are kept apart on purpose: the robot and the workstation share only
the CLAMR wire format, never code (neither package may import the other).
This one is what the robot *believes*: upper-case atoms of plain symbols,
taken from its world model, which it trusts.  The workstation's is what it
*accepted*: terms read off the network and checked symbol by symbol before
any of them may be printed into a Lisp problem file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from clamr import constructors
from clamr.model import Message

from .terms import Atom
from .world_model import WorldModel

__all__ = ["PlanRequest", "build_request"]


@dataclass(frozen=True)
class PlanRequest:
    """The content of one REQUEST PLAN: what to plan, from which state."""

    domain: str
    problem: str
    state: tuple[Atom, ...]
    tasks: tuple[Atom, ...]

    def to_message(self, *, id: str, sender: str, receiver: str) -> Message:
        """The CLAMR REQUEST :action PLAN for this request."""
        return constructors.request_plan(
            domain=self.domain.lower(),
            problem=self.problem.lower(),
            state=[tuple(part.lower() for part in fact) for fact in self.state],
            tasks=[tuple(part.lower() for part in task) for task in self.tasks],
            id=id,
            sender=sender.lower(),
            receiver=receiver.lower(),
        )


def build_request(
    world: WorldModel, tasks: Sequence[Atom], domain: str = "forklift", problem: str = "example"
) -> PlanRequest:
    """A request holding only the facts relevant to ``tasks``."""
    return PlanRequest(
        domain=domain.upper(),
        problem=problem.upper(),
        state=tuple(world.relevant_facts(tasks)),
        tasks=tuple(tasks),
    )
