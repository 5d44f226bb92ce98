"""The re-planning and recovery policy of a domain described by a binding file.

What a failed POB tells the robot is about the POB, not the domain: a
FOLLOW_LINE that could not reach its node found the track blocked (the
robot turns round and drives back to the node it left, and routes avoid the
track from then on); a PICKUP that closed on nothing found the box gone; a
turn that found no line leaves the heading unknown, which no re-plan can
mend.  Which tasks are left to plan for is the domain's, and the binding
file says it with its ``resume`` rules: a task whose box the robot already
holds is replaced by what is left of it (for the forklift's ``unload``: go
to the target, put the box down).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..bbl.status import FailureReason
from ..errors import TranslationError
from .bindings import Bindings
from .heading import turn_right
from .pobs import FOLLOW_LINE, PICKUP, PUTDOWN, TURN_RIGHT, PobOrder
from .policy import RecoveryActions
from .pose import NodePose
from .terms import Atom
from .world_model import NOTHING, WorldModel

__all__ = ["BindingPolicy"]


class BindingPolicy:
    """The :class:`~robot.lpl.policy.DomainPolicy` built from a domain's :class:`Bindings`."""

    def __init__(self, bindings: Bindings) -> None:
        self.bindings = bindings

    def remaining_tasks(self, tasks: Sequence[Atom], world: WorldModel) -> list[Atom]:
        """``tasks`` as they stand now: the resume rules rewrite a task whose box is already held."""
        if world.holding == NOTHING:
            return list(tasks)
        return self.bindings.resume_tasks(tasks, world.robot, world.holding)

    async def recover(self, failed: PobOrder, reason: FailureReason, robot: RecoveryActions) -> None:
        """Correct the beliefs ``failed`` contradicted; drive back to a node when it left one."""
        world = robot.world
        holding = robot.gripper_holding()
        if failed.name == FOLLOW_LINE:
            # Stuck between two nodes: mark the track, turn round, drive back.
            robot.block_track(failed.node, failed.end_node)
            back = await robot.run_pobs([TURN_RIGHT, TURN_RIGHT, FOLLOW_LINE])
            if not back.ok:
                raise TranslationError(
                    f"could not get back to {failed.node} after {reason.value} on the track to "
                    f"{failed.end_node}: {back.failure}"
                )
            world.observe_pose(NodePose(failed.node, turn_right(turn_right(failed.heading))))
        elif failed.name == PICKUP:
            world.observe_pose(NodePose(failed.node, failed.heading))
            if failed.block is not None and not holding:
                world.observe_missing(failed.block)
        elif failed.name == PUTDOWN:
            world.observe_pose(NodePose(failed.node, failed.heading))
        else:  # a turn that found no line: the heading is no longer known
            raise TranslationError(f"{failed.name} at {failed.node} failed ({reason.value}); heading lost")
        world.observe_holding(world.holding if holding else None)
