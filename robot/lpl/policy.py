"""The seam between running a job and the planning domain it runs in.

Most of a job is the same in every domain: obtain a plan, translate each
step into POBs, hand them to the BBL, believe the step's effects.  Two
things are not, and a :class:`DomainPolicy` supplies them:

* which tasks are left to plan for when a re-plan starts from where the
  robot now is (a domain's methods may assume a starting state that the
  robot has already left behind);
* how to recover from a POB that failed: what to believe, and what the
  robot must do to stand on a node again, before the re-plan.

The runner chooses the policy by domain name (:mod:`robot.lpl.domains`);
every domain's is :class:`robot.lpl.binding_policy.BindingPolicy`, over its binding file.  A
policy acts on the robot only through :class:`RecoveryActions`, never on the
BBL or the world directly, so a policy read from a file can do the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from ..bbl.status import FailureReason, QueueFinished
from .pobs import PobName, PobOrder
from .terms import Atom
from .world_model import WorldModel

__all__ = ["DomainPolicy", "RecoveryActions"]


class RecoveryActions(Protocol):
    """What the job runner lets a policy do while it recovers from a failed POB."""

    @property
    def world(self) -> WorldModel:
        """The robot's beliefs, to be corrected by what the failure showed."""
        ...

    def gripper_holding(self) -> bool:
        """Whether the gripper really holds something now (its own sensor, not a belief)."""
        ...

    def block_track(self, a: str, b: str) -> None:
        """Keep routes off the track between map nodes ``a`` and ``b`` from now on."""
        ...

    async def run_pobs(self, names: Sequence[PobName]) -> QueueFinished:
        """Run a queue of POBs in the BBL to its end; its events reach the job's report."""
        ...


class DomainPolicy(Protocol):
    """A planning domain's rules for re-planning and recovery."""

    def remaining_tasks(self, tasks: Sequence[Atom], world: WorldModel) -> list[Atom]:
        """The tasks to plan for from ``world`` when a job's ``tasks`` must be re-planned."""
        ...

    async def recover(self, failed: PobOrder, reason: FailureReason, robot: RecoveryActions) -> None:
        """Bring beliefs (and the robot, if need be) back to a node after ``failed`` failed.

        Raises an :class:`~robot.errors.LplError` when no recovery is possible:
        the job then fails with that reason.
        """
        ...
