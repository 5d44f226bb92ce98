"""Cargo boxes: dynamic bodies that rest on the floor with friction.

pymunk is a 2-D top-down world with no floor, so floor friction is a pivot
and a gear joint to a static body with zero bias and a force cap of mu*m*g:
a box pushed harder than that slides, and stops when no longer pushed.
"""

from __future__ import annotations

import pymunk

from robot.world.body import CAT_BOX
from robot.world.khepera import BOX_FLOOR_FRICTION, BOX_MASS_KG, BOX_SIDE_M, GRAVITY_MPS2

__all__ = ["Box"]


class Box:
    def __init__(self, space: pymunk.Space, box_id: str, x: float, y: float) -> None:
        self.id = box_id
        self._space = space
        half = BOX_SIDE_M / 2
        verts = [(-half, -half), (half, -half), (half, half), (-half, half)]
        self.body = pymunk.Body(BOX_MASS_KG, pymunk.moment_for_poly(BOX_MASS_KG, verts))
        self.body.position = (x, y)
        self.shape = pymunk.Poly(self.body, verts)
        self.shape.friction = 0.6
        self.shape.filter = pymunk.ShapeFilter(categories=CAT_BOX)
        friction_n = BOX_FLOOR_FRICTION * BOX_MASS_KG * GRAVITY_MPS2
        pivot = pymunk.PivotJoint(space.static_body, self.body, (0, 0), (0, 0))
        pivot.max_bias = 0
        pivot.max_force = friction_n
        gear = pymunk.GearJoint(space.static_body, self.body, 0.0, 1.0)
        gear.max_bias = 0
        gear.max_force = friction_n * half
        self._floor_joints = (pivot, gear)
        self.lifted = False
        space.add(self.body, self.shape, *self._floor_joints)

    def lift(self) -> None:
        if not self.lifted:
            self._space.remove(*self._floor_joints)
            self.lifted = True

    def set_down(self) -> None:
        if self.lifted:
            self._space.add(*self._floor_joints)
            self.lifted = False

    @property
    def position(self) -> tuple[float, float]:
        p = self.body.position
        return p.x, p.y
