"""Closed-loop steering on the two ground sensors, shared by the POBs that drive.

The error is left blackness minus right blackness: zero when the sensors
straddle the line, positive when the line is to the left.  The sensors sit
60 mm ahead of the axle, so steering the sensor point back onto the line is a
look-ahead controller that the axle follows smoothly.
"""

from __future__ import annotations

from robot.world.interface import RobotInterface
from robot.world.khepera import AXLE_LENGTH_M

__all__ = ["drive", "STEER_GAIN_RAD_S"]

STEER_GAIN_RAD_S = 1.6   # turn rate (rad/s) per unit of blackness difference


def drive(robot: RobotInterface, speed_mps: float, turn_rate_rad_s: float) -> None:
    """Command forward speed and turn rate (counter-clockwise positive) as wheel speeds."""
    half = turn_rate_rad_s * AXLE_LENGTH_M / 2
    robot.set_wheel_speeds(speed_mps - half, speed_mps + half)


def steer(robot: RobotInterface, speed_mps: float, left_black: float, right_black: float) -> None:
    drive(robot, speed_mps, STEER_GAIN_RAD_S * (left_black - right_black))
