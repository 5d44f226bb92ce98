"""One warehouse, several Khepera IIIs: every robot a body in the same pymunk space.

:class:`FleetWorld` is the single-robot :class:`~robot.world.world.World`
with more robots in it.  The first robot is the World's own (so one robot
in a FleetWorld moves exactly as it does in a World); each other robot gets
its own body, gripper and seeded noise.  Robots collide with each other and
with the box another one carries, and their IR and sonar rays see them; a
robot's rays never see its own body or its own load.  Every new contact
between two robots (or a robot and another's load) is counted.

The world also plays the warehouse's people and fixtures:

* the *truck* puts the next box of its manifest on a ramp place once the
  place is empty and no robot is on or near its node;
* the *operator* lifts a robot whose process has gone off the floor and
  hands the box it carried back to the truck, first in the queue of the
  ramp place the box came to;
* the *place sensors* notice every box that comes to rest on a cargo place,
  or leaves one.

What happens is queued in :attr:`FleetWorld.events` for the world server
to publish.  All of it is ground truth: no robot process sees any of it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import pymunk

from robot.errors import FleetError
from robot.world.body import CAT_BOX, CAT_HELD, CAT_OBSTACLE, CAT_ROBOT, SENSED, KheperaBody
from robot.world.cargo import Box
from robot.world.gripper import Gripper
from robot.world.interface import IR_COUNT, US_COUNT
from robot.world.khepera import IR_RANGE_M, US_PERIOD_S, US_RANGE_M
from robot.world.noise import Noise
from robot.world.sensors import ground_readings, range_reading
from robot.world.world import HEADING_ANGLES_RAD, Pose, World, WorldConfig
from warehouse_maps import WarehouseMap

__all__ = ["FleetWorld", "Member", "Contact", "CLEAR_OF_NODE_M"]

#: The truck puts a box down only when no robot's centre is this close to the place's node.
CLEAR_OF_NODE_M = 0.25
#: How close a box's centre must be to a place's box position to count as resting on it.
ON_PLACE_M = 0.02
_CT_ROBOT = 1
_CT_LOAD = 2
#: Each robot's rays see obstacles, floor boxes, other robots and their loads.
_SEES = SENSED | CAT_ROBOT | CAT_HELD
#: What a robot's body bumps into: also the other robots and their loads (a load passes over floor boxes).
_BUMPS = CAT_OBSTACLE | CAT_BOX | CAT_ROBOT | CAT_HELD


@dataclass(frozen=True)
class Contact:
    """Two robots (or a robot and another's load) began to touch."""

    time_s: float
    robots: tuple[str, str]


@dataclass
class Member:
    """One robot of the fleet: its body, gripper and noise, and what the world records of it."""

    id: str
    group: int
    body: KheperaBody
    gripper: Gripper
    noise: Noise
    sees: pymunk.ShapeFilter
    trajectory: list[tuple[float, float, float, float]]
    distance_m: float = 0.0
    lost_at_s: float | None = None
    load: Box | None = None
    ranges: list[float] = field(default_factory=lambda: [IR_RANGE_M] * IR_COUNT + [US_RANGE_M] * US_COUNT)
    sonar_step: list[int] = field(default_factory=lambda: [-(10**9)] * US_COUNT)

    @property
    def pose(self) -> Pose:
        x, y, a = self.body.pose
        return Pose(x, y, a)


class FleetWorld(World):
    """A warehouse floor with several robots, a truck with a manifest, and an operator."""

    def __init__(
        self,
        warehouse_map: WarehouseMap,
        robot_ids: Sequence[str],
        config: WorldConfig | None = None,
        manifest: Sequence[tuple[str, str]] = (),
        starts: Mapping[str, tuple[str, str]] | None = None,
    ) -> None:
        """``robot_ids`` start where the map says (or ``starts[id]``, a (node, heading));
        ``manifest`` is the truck's ``(box, ramp node)`` list."""
        if not robot_ids or len(set(robot_ids)) != len(robot_ids):
            raise FleetError(f"expected one or more distinct robot ids, found {list(robot_ids)}")
        starts = starts or {}
        first = robot_ids[0]
        super().__init__(warehouse_map, robot_id=first, start=starts.get(first), config=config)
        self.members: dict[str, Member] = {}
        self._owner: dict[pymunk.Shape, str] = {}
        self.contacts: list[Contact] = []
        self.events: list[dict[str, Any]] = []
        self._add(robot_ids[0], self.robot, self.gripper, self.noise, self.trajectory)
        for i, robot_id in enumerate(robot_ids[1:], start=1):
            node, heading = self._start(robot_id, starts.get(robot_id))
            x, y = self.plan.node_xy(node)
            noise = Noise(replace(self.config.noise, seed=self.config.noise.seed + 7919 * i))
            body = KheperaBody(self.space, x, y, HEADING_ANGLES_RAD[heading], noise)
            self._add(robot_id, body, Gripper(self.space, body, self.boxes), noise,
                      [(0.0, x, y, HEADING_ANGLES_RAD[heading])])
        self.space.on_collision(_CT_ROBOT, _CT_ROBOT, begin=self._touch)
        self.space.on_collision(_CT_ROBOT, _CT_LOAD, begin=self._touch)
        self.origin: dict[str, str] = {}
        self.truck: dict[str, deque[str]] = {}
        for box_id, node in manifest:
            if node not in self.plan.places:
                raise FleetError(f"truck: expected a ramp place node, found {node!r} for {box_id}")
            self.origin[box_id] = node
            self.truck.setdefault(node, deque()).append(box_id)
        self._place_xy = {node: self.place_box_xy(node) for node in self.plan.places}
        kinds = {o.id: o.kind for o in self.plan.obstacles}
        #: The shelves' cargo places: a box resting on one is delivered.
        self.shelves = [node for node, (obstacle, _side) in self.plan.places.items() if kinds.get(obstacle) == "shelf"]
        self.resting: dict[str, str | None] = {b.id: self._resting_place(b) for b in self.boxes}
        self._unload_truck()

    def _add(self, robot_id: str, body: KheperaBody, gripper: Gripper, noise: Noise,
             trajectory: list[tuple[float, float, float, float]]) -> None:
        group = len(self.members) + 1
        body.shape.filter = pymunk.ShapeFilter(group=group, categories=CAT_ROBOT, mask=_BUMPS)
        body.shape.collision_type = _CT_ROBOT
        self._owner[body.shape] = robot_id
        self.members[robot_id] = Member(robot_id, group, body, gripper, noise,
                                        pymunk.ShapeFilter(group=group, mask=_SEES), trajectory)

    # --- contacts ---------------------------------------------------------------------
    def _touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        a, b = (self._owner.get(s) for s in arbiter.shapes)
        if a is not None and b is not None and a != b:
            contact = Contact(self.time_s, (min(a, b), max(a, b)))
            self.contacts.append(contact)
            self.events.append({"type": "contact", "time_s": round(self.time_s, 3), "robots": list(contact.robots)})

    # --- time -------------------------------------------------------------------------
    def step(self) -> None:
        """Advance every robot and the physics by one fixed step (no real-time pacing here)."""
        dt = self.config.dt_s
        live = [m for m in self.members.values() if m.lost_at_s is None]
        for m in live:
            m.body.before_step(dt)
            m.gripper.update(dt)
            self._mind_load(m)
        self.space.step(dt)
        for m in live:
            m.body.after_step()
        self.steps += 1
        self.time_s = self.steps * dt
        if self.steps % self._traj_every == 0:
            for m in live:
                x, y, a = m.body.pose
                _t, px, py, _a = m.trajectory[-1]
                m.distance_m += math.hypot(x - px, y - py)
                m.trajectory.append((self.time_s, x, y, a))

    def _mind_load(self, m: Member) -> None:
        """Make a box just grasped collide with (and be seen by) the others, and never its own robot."""
        held = m.gripper.held
        if held is m.load:
            return
        if m.load is not None:       # just put down: an ordinary floor box again
            m.load.shape.collision_type = 0
            self._owner.pop(m.load.shape, None)
        if held is not None:
            held.shape.filter = pymunk.ShapeFilter(group=m.group, categories=CAT_HELD, mask=_BUMPS & ~CAT_BOX)
            held.shape.collision_type = _CT_LOAD
            self._owner[held.shape] = m.id
        m.load = held

    # --- sensors of one robot ---------------------------------------------------------
    def ground_of(self, m: Member) -> tuple[float, float]:
        return ground_readings(self.floor, m.noise, *m.body.pose)

    def measure(self, m: Member, mask: int) -> list[float]:
        """Update the range sensors in ``mask`` (bit i: IR i, bit 9 + j: sonar j); return all ranges."""
        pose = m.body.pose
        for i in range(IR_COUNT):
            if mask >> i & 1:
                m.ranges[i] = range_reading(self.space, m.noise, pose, "ir", i, m.sees)
        sonar_steps = max(1, round(US_PERIOD_S / self.config.dt_s))
        for j in range(US_COUNT):
            if mask >> (IR_COUNT + j) & 1 and self.steps - m.sonar_step[j] >= sonar_steps:
                m.ranges[IR_COUNT + j] = range_reading(self.space, m.noise, pose, "us", j, m.sees)
                m.sonar_step[j] = self.steps
        return m.ranges

    # --- the truck, the place sensors and the operator ----------------------------------
    def survey(self) -> None:
        """Let the truck unload, then record every box that came to rest on a place or left one."""
        self._unload_truck()
        for b in self.boxes:
            where = self._resting_place(b)
            if self.resting.get(b.id, "?") != where:
                self.resting[b.id] = where
                self.events.append({"type": "box", "time_s": round(self.time_s, 3), "box": b.id, "place": where})

    def _resting_place(self, box: Box) -> str | None:
        if box.lifted:
            return None
        bx, by = box.position
        for node, (px, py) in self._place_xy.items():
            if abs(px - bx) <= ON_PLACE_M and abs(py - by) <= ON_PLACE_M and math.hypot(px - bx, py - by) <= ON_PLACE_M:
                return node
        return None

    def _unload_truck(self) -> None:
        for node, queue in self.truck.items():
            if not queue or node in self.resting.values() or self._robot_near(node):
                continue
            box_id = queue.popleft()
            x, y = self.place_box_xy(node)
            self.boxes.append(Box(self.space, box_id, x, y))
            self.resting[box_id] = node
            self.events.append({"type": "box", "time_s": round(self.time_s, 3), "box": box_id, "place": node,
                                "arrived": True})

    def _robot_near(self, node: str) -> bool:
        nx, ny = self.plan.node_xy(node)
        return any(math.hypot(m.body.pose[0] - nx, m.body.pose[1] - ny) < CLEAR_OF_NODE_M
                   for m in self.members.values() if m.lost_at_s is None)

    def lift_off(self, robot_id: str) -> None:
        """The operator takes a robot off the floor; the box it carried goes back to the truck."""
        m = self.members[robot_id]
        if m.lost_at_s is not None:
            return
        m.lost_at_s = self.time_s
        returned = None
        held = m.gripper.held
        if held is not None:
            m.gripper.open()              # releases the box where it is ...
            self.remove_box(held.id)      # ... and the operator carries it away
            self.resting.pop(held.id, None)
            origin = self.origin.get(held.id)
            if origin is not None:
                self.truck.setdefault(origin, deque()).appendleft(held.id)
                returned = held.id
        attached = set(self.space.constraints)
        self.space.remove(*(c for c in m.body.body.constraints if c in attached))
        self.space.remove(m.body.body, m.body.shape, m.body.control)
        self.events.append({"type": "robot-lost", "time_s": round(self.time_s, 3), "robot": robot_id,
                            "returned": returned})

    def drain_events(self) -> list[dict[str, Any]]:
        out, self.events = self.events, []
        return out

    # --- ground truth for reports ------------------------------------------------------
    def delivered(self) -> dict[str, str]:
        """Box -> shelf place node, for every box resting on a shelf's place."""
        shelves = set(self.shelves)
        return {box: place for box, place in self.resting.items() if place in shelves}
