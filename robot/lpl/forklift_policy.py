"""The forklift domain's rules for re-planning and recovering from a failed POB.

The forklift methods (``unload``, ``load``) start from an empty gripper, so
a robot that re-plans while holding the task's box asks instead for the
part that is left: go to the target, put the box down.  A failed POB tells
the robot something about the warehouse: a FOLLOW_LINE that could not reach
its node found the track blocked (the robot turns round and drives back to
the node it left, and routes avoid the track from then on); a PICKUP that
closed on nothing found the box gone; a turn that found no line leaves the
heading unknown, which no re-plan can mend.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..bbl.status import FailureReason
from ..errors import TranslationError
from .heading import turn_right
from .pobs import FOLLOW_LINE, PICKUP, PUTDOWN, TURN_RIGHT, PobOrder
from .policy import RecoveryActions
from .pose import NodePose
from .terms import Atom
from .world_model import NOTHING, WorldModel

__all__ = ["ForkliftPolicy"]

#: Tasks whose methods begin by picking the box up: (task robot box target).
_CARRYING_TASKS = ("UNLOAD", "LOAD")


class ForkliftPolicy:
    """The :class:`~robot.lpl.policy.DomainPolicy` of the forklift domain (and its warehouse maps)."""

    def remaining_tasks(self, tasks: Sequence[Atom], world: WorldModel) -> list[Atom]:
        """``tasks`` as they stand now: a task whose box is already held becomes goto + putdown."""
        if world.holding == NOTHING:
            return list(tasks)
        out: list[Atom] = []
        for task in tasks:
            if task[0] in _CARRYING_TASKS and len(task) == 4 and task[2] == world.holding:
                out += [("GOTO", task[1], task[3]), ("!PUTDOWN", task[1], task[2], task[3])]
            else:
                out.append(task)
        return out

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
