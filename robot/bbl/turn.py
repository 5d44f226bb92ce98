"""TURN_LEFT / TURN_RIGHT: rotate 90 degrees in place and end aligned with the line there.

The encoders give the rotation so far; after ``SEARCH_FROM_RAD`` the ground
sensors look for the line that leaves the node in the new direction: the
sensor on the turning side meets it first, and the turn stops when the other
sensor reads at least as black (the pair straddles the line).  No line by
``GIVE_UP_RAD`` means there is none there: the POB fails.

A *pass-through* turn (built with ``find_line=False``) is the first half of a
reversal (the BBL builds it so when another turn follows at once): the heading
it ends on need not have a line, so it aligns with one if it meets it, and
otherwise stops at 90 degrees by the encoders; the next turn then finds the line.
"""

from __future__ import annotations

import math
from typing import ClassVar

from robot.bbl.names import TURN_LEFT, TURN_RIGHT
from robot.bbl.perception import Odometry, blackness
from robot.bbl.pob import EventSink, Pob
from robot.bbl.status import FailureReason, Status
from robot.bbl.steering import drive
from robot.world.interface import RobotInterface
from robot.world.khepera import AXLE_LENGTH_M

__all__ = ["Turn", "TurnLeft", "TurnRight"]


class Turn(Pob):
    direction: ClassVar[int] = 1    # +1 counter-clockwise (left), -1 clockwise (right)
    timeout_s = 15.0
    FAST_WHEEL_MPS = 0.08
    SLOW_WHEEL_MPS = 0.025
    SLOW_FROM_RAD = math.radians(55)
    SEARCH_FROM_RAD = math.radians(62)
    GIVE_UP_RAD = math.radians(125)
    SEEN_LEVEL = 0.3
    QUARTER_RAD = math.pi / 2
    DEAD_RECKON_LEAD_RAD = math.radians(0.3)   # the wheels' stopping rotation at the slow speed

    def __init__(self, robot: RobotInterface, emit: EventSink | None = None, *, find_line: bool = True) -> None:
        super().__init__(robot, emit)
        #: False for a pass-through turn: stop at 90 degrees if no line is met.
        self.find_line = find_line

    def initialise(self) -> None:
        self.odo = Odometry(self.robot)
        self.seen = False
        self.stopping = False

    def update(self) -> Status:
        if self.stopping:
            self.robot.stop()
            return Status.SUCCESS if self.odo.stopped() else Status.RUNNING
        turned = self.odo.rotation_rad() * self.direction
        if turned > self.GIVE_UP_RAD:
            return self.fail(FailureReason.NO_LINE_FOUND,
                             f"expected a line within {math.degrees(self.GIVE_UP_RAD):.0f} degrees of turning, "
                             f"found none after {math.degrees(turned):.0f}")
        if not self.find_line and not self.seen and turned >= self.QUARTER_RAD - self.DEAD_RECKON_LEAD_RAD:
            self.stopping = True
            self.robot.stop()
            return Status.RUNNING
        if turned > self.SEARCH_FROM_RAD:
            bl, br = blackness(self.robot)
            leading, trailing = (bl, br) if self.direction > 0 else (br, bl)
            if leading > self.SEEN_LEVEL:
                self.seen = True
            if self.seen and trailing >= leading and trailing > self.SEEN_LEVEL:
                self.stopping = True
                self.robot.stop()
                return Status.RUNNING
        wheel = self.FAST_WHEEL_MPS if turned < self.SLOW_FROM_RAD else self.SLOW_WHEEL_MPS
        drive(self.robot, 0.0, self.direction * 2 * wheel / AXLE_LENGTH_M)
        return Status.RUNNING


class TurnLeft(Turn):
    name = TURN_LEFT
    direction = 1


class TurnRight(Turn):
    name = TURN_RIGHT
    direction = -1
