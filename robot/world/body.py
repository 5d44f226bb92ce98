"""The Khepera III body and its differential drive in pymunk.

Drive idiom (pymunk's tank example): a kinematic *control body* is joined to
the robot's dynamic body by a pivot joint and a gear joint whose bias is zero
and force is capped.  Each step the control body gets the velocity the two
wheels ask for; the joints drag the robot along with bounded force, so walls
and shelves push back and a blocked robot stalls while its wheels turn.

Wheels: each has a motor controller that ramps its surface speed towards the
commanded speed at ``WHEEL_ACCEL_MPS2`` and clips it to ``TOP_SPEED_MPS``.
Encoders count wheel rotation (not ground travel), so slip shows up as
odometry error, as on the real robot.
"""

from __future__ import annotations

import math

import pymunk

from robot.world.khepera import (
    AXLE_LENGTH_M,
    BODY_MASS_KG,
    BODY_RADIUS_M,
    ENCODER_M_PER_COUNT,
    TOP_SPEED_MPS,
    WHEEL_ACCEL_MPS2,
)
from robot.world.noise import Noise

__all__ = ["KheperaBody", "CAT_ROBOT", "CAT_OBSTACLE", "CAT_BOX", "CAT_HELD", "SENSED"]

CAT_ROBOT = 0b0001
CAT_OBSTACLE = 0b0010
CAT_BOX = 0b0100
CAT_HELD = 0b1000
SENSED = CAT_OBSTACLE | CAT_BOX  # what range sensors can see (not the robot, not a lifted box)

_DRIVE_MAX_FORCE_N = 6.0
_DRIVE_MAX_TORQUE_NM = 0.3


class KheperaBody:
    """The robot's rigid body, wheels and encoders."""

    def __init__(self, space: pymunk.Space, x: float, y: float, angle_rad: float, noise: Noise) -> None:
        self.noise = noise
        moment = pymunk.moment_for_circle(BODY_MASS_KG, 0, BODY_RADIUS_M)
        self.body = pymunk.Body(BODY_MASS_KG, moment)
        self.body.position = (x, y)
        self.body.angle = angle_rad
        self.shape = pymunk.Circle(self.body, BODY_RADIUS_M)
        self.shape.friction = 0.5
        self.shape.filter = pymunk.ShapeFilter(categories=CAT_ROBOT, mask=CAT_OBSTACLE | CAT_BOX)
        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.control.position = (x, y)
        pivot = pymunk.PivotJoint(self.control, self.body, (0, 0), (0, 0))
        pivot.max_bias = 0
        pivot.max_force = _DRIVE_MAX_FORCE_N
        gear = pymunk.GearJoint(self.control, self.body, 0.0, 1.0)
        gear.max_bias = 0
        gear.max_force = _DRIVE_MAX_TORQUE_NM
        space.add(self.body, self.shape, self.control, pivot, gear)
        self.command_mps = [0.0, 0.0]    # left, right, as commanded
        self.wheel_mps = [0.0, 0.0]      # left, right, after the motor ramp
        self._travel_m = [0.0, 0.0]      # wheel surface travel, for the encoders
        self._counts: tuple[int, int] | None = None
        self._pose: tuple[float, float, float] | None = None
        self._moving = False

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        self.command_mps[0] = max(-TOP_SPEED_MPS, min(TOP_SPEED_MPS, float(left_mps)))
        self.command_mps[1] = max(-TOP_SPEED_MPS, min(TOP_SPEED_MPS, float(right_mps)))

    def encoder_counts(self) -> tuple[int, int]:
        if self._counts is None:
            self._counts = (math.floor(self._travel_m[0] / ENCODER_M_PER_COUNT),
                            math.floor(self._travel_m[1] / ENCODER_M_PER_COUNT))
        return self._counts

    def before_step(self, dt: float) -> None:
        """Ramp the wheels, then ask the control body for the motion they produce."""
        wl, wr = self.wheel_mps
        cl, cr = self.command_mps
        if wl == 0.0 and wr == 0.0 and cl == 0.0 and cr == 0.0:
            if self._moving:
                self.control.velocity = (0.0, 0.0)
                self.control.angular_velocity = 0.0
                self._moving = False
            return
        self._moving = True
        # pymunk moves bodies with the velocity of the previous step, so the
        # wheels turn now by what the body travels in this step.
        self._travel_m[0] += wl * dt
        self._travel_m[1] += wr * dt
        self._counts = None
        dv = WHEEL_ACCEL_MPS2 * dt
        wl += dv if cl - wl > dv else (-dv if cl - wl < -dv else cl - wl)
        wr += dv if cr - wr > dv else (-dv if cr - wr < -dv else cr - wr)
        self.wheel_mps = [wl, wr]
        noise = self.noise
        gl = wl * noise.wheel_scale[0] * noise.slip()
        gr = wr * noise.wheel_scale[1] * noise.slip()
        v = (gl + gr) / 2
        a = self.body.angle
        self.control.velocity = (v * math.cos(a), v * math.sin(a))
        self.control.angular_velocity = (gr - gl) / AXLE_LENGTH_M

    def after_step(self) -> None:
        self._pose = None

    @property
    def pose(self) -> tuple[float, float, float]:
        if self._pose is None:
            p = self.body.position
            self._pose = (p.x, p.y, self.body.angle)
        return self._pose
