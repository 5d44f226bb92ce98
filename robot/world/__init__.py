"""The INTERRAP World Interface over a pymunk simulation of a Khepera III.

Build a :class:`World` from a ``warehouse_maps`` map; give the robot's software
``world.interface`` only (sensors and actuators).  The rest of ``World`` is
ground truth for reports, renderings and tests.
"""

from robot.world.gripper import GripperReading
from robot.world.interface import IR_COUNT, IR_FRONT, US_COUNT, US_FRONT, RobotInterface
from robot.world.mapview import Rect
from robot.world.noise import NoiseConfig
from robot.world.world import HEADING_ANGLES_RAD, Pose, World, WorldConfig, heading_name

__all__ = [
    "World",
    "WorldConfig",
    "NoiseConfig",
    "Pose",
    "Rect",
    "RobotInterface",
    "GripperReading",
    "HEADING_ANGLES_RAD",
    "heading_name",
    "IR_COUNT",
    "IR_FRONT",
    "US_COUNT",
    "US_FRONT",
]
