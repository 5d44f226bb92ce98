"""The gripper: two fingers in front of the body with an optical barrier.

Closing takes ``GRIPPER_ACTION_S``.  When the fingers finish closing, a box
whose centre lies in the jaw zone is grasped: it is lifted (it stops touching
the floor and other boxes' sensors cannot see it) and joined to the robot.
Opening releases it onto the floor where it is.  The robot learns what
happened only from the finger position and the barrier, as on the real one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import pymunk

from robot.world.body import CAT_BOX, CAT_HELD, CAT_OBSTACLE, KheperaBody
from robot.world.khepera import (
    GRIPPER_ACTION_S,
    GRIPPER_BEAM_AHEAD_M,
    GRIPPER_HOLD_AHEAD_M,
    GRIPPER_JAW_FAR_M,
    GRIPPER_JAW_HALF_WIDTH_M,
    GRIPPER_JAW_NEAR_M,
)

if TYPE_CHECKING:
    from robot.world.cargo import Box

__all__ = ["Gripper", "GripperReading"]

_BOX_FILTER = pymunk.ShapeFilter(mask=CAT_BOX)


@dataclass(frozen=True)
class GripperReading:
    """What the gripper reports: finger state and the optical barrier."""

    fingers: str          # "open", "closing", "closed", "opening"
    object_sensed: bool   # something interrupts the barrier between the finger tips

    @property
    def holding(self) -> bool:
        return self.fingers == "closed" and self.object_sensed


class Gripper:
    def __init__(self, space: pymunk.Space, robot: KheperaBody, boxes: list[Box]) -> None:
        self._space = space
        self._robot = robot
        self._boxes = boxes
        self.fingers = "open"
        self._timer_s = 0.0
        self.held: Box | None = None
        self._joints: list[pymunk.Constraint] = []

    def close(self) -> None:
        if self.fingers in ("open", "opening"):
            self.fingers, self._timer_s = "closing", GRIPPER_ACTION_S

    def open(self) -> None:
        if self.fingers in ("closed", "closing"):
            self.fingers, self._timer_s = "opening", GRIPPER_ACTION_S
            self._release()

    def update(self, dt: float) -> None:
        if self.fingers not in ("closing", "opening"):
            return
        self._timer_s -= dt
        if self._timer_s > 1e-9:
            return
        if self.fingers == "closing":
            self.fingers = "closed"
            self._grasp()
        else:
            self.fingers = "open"

    def reading(self) -> GripperReading:
        return GripperReading(self.fingers, self.held is not None or self._beam_blocked())

    def _beam_blocked(self) -> bool:
        x, y, a = self._robot.pose
        c, s = math.cos(a), math.sin(a)
        bx, by = x + GRIPPER_BEAM_AHEAD_M * c, y + GRIPPER_BEAM_AHEAD_M * s
        ox, oy = -GRIPPER_JAW_HALF_WIDTH_M * s, GRIPPER_JAW_HALF_WIDTH_M * c
        hit = self._space.segment_query_first((bx - ox, by - oy), (bx + ox, by + oy), 0.0, _BOX_FILTER)
        return hit is not None

    def _jaw_coords(self, px: float, py: float) -> tuple[float, float]:
        x, y, a = self._robot.pose
        c, s = math.cos(a), math.sin(a)
        dx, dy = px - x, py - y
        return dx * c + dy * s, -dx * s + dy * c

    def _grasp(self) -> None:
        for box in self._boxes:
            ahead, side = self._jaw_coords(*box.body.position)
            if GRIPPER_JAW_NEAR_M <= ahead <= GRIPPER_JAW_FAR_M and abs(side) <= GRIPPER_JAW_HALF_WIDTH_M:
                self._attach(box)
                return

    def _attach(self, box: Box) -> None:
        rb = self._robot.body
        box.lift()
        box.shape.filter = pymunk.ShapeFilter(categories=CAT_HELD, mask=CAT_OBSTACLE)
        pivot = pymunk.PivotJoint(rb, box.body, (GRIPPER_HOLD_AHEAD_M, 0.0), (0.0, 0.0))
        pivot.max_force = 20.0
        gear = pymunk.GearJoint(rb, box.body, box.body.angle - rb.angle, 1.0)
        gear.max_force = 2.0
        self._joints = [pivot, gear]
        self._space.add(*self._joints)
        self.held = box

    def _release(self) -> None:
        if self.held is None:
            return
        self._space.remove(*self._joints)
        self._joints = []
        box = self.held
        self.held = None
        box.body.velocity = (0.0, 0.0)
        box.body.angular_velocity = 0.0
        box.shape.filter = pymunk.ShapeFilter(categories=CAT_BOX)
        box.set_down()
