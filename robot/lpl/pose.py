"""Where the LPL believes the robot is: a map node and a compass heading.

This is the plan's view of the robot, not the simulator's: the physics has
its own ground-truth pose in metres and radians (``robot.world.Pose``), which
the robot's software never sees.  A ``NodePose`` changes only when a POB ends
on a node, so it is all the translator and the world model need.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["NodePose"]


@dataclass(frozen=True)
class NodePose:
    """The map node the robot stands on (map spelling) and the heading it faces."""

    node: str
    heading: str
