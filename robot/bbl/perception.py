"""Turning raw sensor values into what POBs reason about.

Only sensor readings come in here.  Ground reflectance becomes *blackness*
(0 white floor .. 1 black tape) with the robot's calibration values; encoder
counts become travelled distance and heading change (odometry) with the
robot's own wheel figures.
"""

from __future__ import annotations

from robot.world.interface import IR_FRONT, US_FRONT, RobotInterface
from robot.world.khepera import (
    AXLE_LENGTH_M,
    ENCODER_M_PER_COUNT,
    FLOOR_REFLECTANCE,
    NODE_MARKER_HALF_M,
    TAPE_REFLECTANCE,
)

__all__ = ["blackness", "Odometry", "front_range_m", "MARKER_THRESHOLD", "MARKER_HALF_M"]

# Calibration a robot gets by reading its floor once (white sheet, black tape).
_WHITE = FLOOR_REFLECTANCE
_BLACK = TAPE_REFLECTANCE
MARKER_THRESHOLD = 0.75   # both sensors this black: on a node marker (a line alone gives ~0.5 each)
MARKER_HALF_M = NODE_MARKER_HALF_M  # the robot knows its floor's marking convention


def blackness(robot: RobotInterface) -> tuple[float, float]:
    left, right = robot.ground()
    span = _WHITE - _BLACK
    return (min(1.0, max(0.0, (_WHITE - left) / span)), min(1.0, max(0.0, (_WHITE - right) / span)))


def front_range_m(robot: RobotInterface) -> float:
    """Nearest thing straight ahead from the two front IR sensors and the front sonar."""
    return min(robot.ir(IR_FRONT[0]), robot.ir(IR_FRONT[1]), robot.ultrasonic(US_FRONT))


class Odometry:
    """Distance and rotation since ``reset``, from the wheel encoders only."""

    def __init__(self, robot: RobotInterface) -> None:
        self._robot = robot
        self.reset()

    def reset(self) -> None:
        self._l0, self._r0 = self._robot.encoders()
        self._last = (self._l0, self._r0)
        self._still_ticks = 0

    def _delta(self) -> tuple[float, float]:
        left, right = self._robot.encoders()
        return (left - self._l0) * ENCODER_M_PER_COUNT, (right - self._r0) * ENCODER_M_PER_COUNT

    def distance_m(self) -> float:
        dl, dr = self._delta()
        return (dl + dr) / 2

    def rotation_rad(self) -> float:
        """Counter-clockwise rotation since reset."""
        dl, dr = self._delta()
        return (dr - dl) / AXLE_LENGTH_M

    def stopped(self, ticks: int = 3) -> bool:
        """True once the encoders have not moved for ``ticks`` consecutive calls."""
        now = self._robot.encoders()
        self._still_ticks = self._still_ticks + 1 if now == self._last else 0
        self._last = now
        return self._still_ticks >= ticks
