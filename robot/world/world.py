"""The simulated warehouse: a pymunk space built from a ``warehouse_maps`` map.

``World`` owns the physics and the ground truth.  The robot's software gets
only ``world.interface`` (a :class:`~robot.world.interface.RobotInterface`):
sensor readings in, wheel speeds and gripper commands out.  The ground-truth
accessors here (``pose``, ``box_positions``, ``trajectory`` ...) are for
reporting, rendering and tests, never for POBs.

Time is a fixed step (``WorldConfig.dt_s``).  Headless, ``step`` runs as fast
as the machine allows; with ``realtime_factor`` set, it sleeps so simulated
time advances at that multiple of wall time (demos only).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import pymunk

from robot.errors import MapGeometryError, UnknownNodeError
from robot.world.body import CAT_OBSTACLE, KheperaBody
from robot.world.cargo import Box
from robot.world.floor import Floor
from robot.world.gripper import Gripper
from robot.world.interface import RobotInterface
from robot.world.khepera import BOX_SIDE_M, PLACE_BOX_OFFSET_M
from robot.world.mapview import HEADING_VECTORS, FloorPlan, Rect, floor_plan_of
from robot.world.noise import Noise, NoiseConfig
from warehouse_maps import WarehouseMap

__all__ = ["World", "WorldConfig", "Pose", "HEADING_ANGLES_RAD", "heading_name"]

HEADING_ANGLES_RAD = {"east": 0.0, "north": math.pi / 2, "west": math.pi, "south": -math.pi / 2}


def heading_name(angle_rad: float) -> str:
    """The compass heading nearest to ``angle_rad``."""
    return min(HEADING_ANGLES_RAD, key=lambda h: abs(_wrap(angle_rad - HEADING_ANGLES_RAD[h])))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose:
    """Ground-truth pose: position in metres, heading in radians (0 = east, CCW)."""

    x_m: float
    y_m: float
    heading_rad: float

    @property
    def heading_deg(self) -> float:
        return math.degrees(_wrap(self.heading_rad))

    @property
    def compass(self) -> str:
        return heading_name(self.heading_rad)

    def heading_error_rad(self, heading: str) -> float:
        return _wrap(self.heading_rad - HEADING_ANGLES_RAD[heading])


@dataclass(frozen=True)
class WorldConfig:
    dt_s: float = 0.01                        # physics step and control period
    noise: NoiseConfig = field(default_factory=NoiseConfig.off)
    realtime_factor: float | None = None      # None: headless, as fast as possible
    trajectory_every_s: float = 0.05          # sampling period of ``World.trajectory``
    with_cargo: bool = True                   # place the map's cargo boxes


class World:
    """A warehouse floor, its shelves and boxes, and one Khepera III."""

    def __init__(
        self,
        warehouse_map: WarehouseMap,
        robot_id: str | None = None,
        start: tuple[str, str] | None = None,
        config: WorldConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        """``clock`` and ``sleep`` are used only for real-time pacing (``realtime_factor``)."""
        self.config = config or WorldConfig()
        self._clock = clock
        self._sleep = sleep
        self.plan: FloorPlan = floor_plan_of(warehouse_map)
        self.floor = Floor.from_plan(self.plan)
        self.space = pymunk.Space()
        self.space.iterations = 15
        self.noise = Noise(self.config.noise)
        self._obstacles: dict[str, list[pymunk.Shape]] = {}
        for ob in self.plan.obstacles:
            self.add_obstacle(ob.id, ob.rect)
        self.boxes: list[Box] = []
        if self.config.with_cargo:
            for box_id, place in self.plan.cargo:
                x, y = self.place_box_xy(place)
                self.boxes.append(Box(self.space, box_id, x, y))
        node, heading = self._start(robot_id, start)
        nx, ny = self.plan.node_xy(node)
        self.robot = KheperaBody(self.space, nx, ny, HEADING_ANGLES_RAD[heading], self.noise)
        self.gripper = Gripper(self.space, self.robot, self.boxes)
        self.time_s = 0.0
        self.steps = 0
        self._traj_every = max(1, round(self.config.trajectory_every_s / self.config.dt_s))
        self.trajectory: list[tuple[float, float, float, float]] = [(0.0, nx, ny, HEADING_ANGLES_RAD[heading])]
        self._wall_start: float | None = None
        self.interface = RobotInterface(self)

    def _start(self, robot_id: str | None, start: tuple[str, str] | None) -> tuple[str, str]:
        if start is not None:
            node, heading = start
        elif robot_id is not None:
            if robot_id not in self.plan.robots:
                raise UnknownNodeError(f"expected a robot id among {sorted(self.plan.robots)}, found {robot_id!r}")
            node, heading = self.plan.robots[robot_id]
        elif self.plan.robots:
            node, heading = next(iter(self.plan.robots.values()))
        else:
            raise MapGeometryError(
                f"map {self.plan.name!r}: expected a robot start or start=(node, heading), found neither"
            )
        if heading not in HEADING_ANGLES_RAD:
            raise MapGeometryError(f"expected a heading among {sorted(HEADING_ANGLES_RAD)}, found {heading!r}")
        self.plan.node_xy(node)
        return node, heading

    # --- building and changing the world (tests, scenarios) -----------------------
    def place_box_xy(self, node: str) -> tuple[float, float]:
        """Where a box on ``node``'s cargo place sits: towards the place side, short of the obstacle."""
        if node not in self.plan.places:
            raise UnknownNodeError(
                f"expected a node with a cargo place among {sorted(self.plan.places)}, found {node!r}"
            )
        obstacle_id, side = self.plan.places[node]
        x, y = self.plan.node_xy(node)
        ux, uy = HEADING_VECTORS[side]
        offset = PLACE_BOX_OFFSET_M
        for ob in self.plan.obstacles:
            if ob.id == obstacle_id:
                r = ob.rect
                face = {"north": r.min_y - y, "south": y - r.max_y, "east": r.min_x - x, "west": x - r.max_x}[side]
                offset = min(offset, face - BOX_SIDE_M / 2 - 0.002)
        return x + ux * offset, y + uy * offset

    def add_obstacle(self, obstacle_id: str, rect: Rect) -> None:
        verts = [(rect.min_x, rect.min_y), (rect.max_x, rect.min_y), (rect.max_x, rect.max_y), (rect.min_x, rect.max_y)]
        shape = pymunk.Poly(self.space.static_body, verts)
        shape.friction = 0.5
        shape.filter = pymunk.ShapeFilter(categories=CAT_OBSTACLE)
        self.space.add(shape)
        self._obstacles.setdefault(obstacle_id, []).append(shape)

    def remove_obstacle(self, obstacle_id: str) -> None:
        for shape in self._obstacles.pop(obstacle_id, []):
            self.space.remove(shape)

    def box(self, box_id: str) -> Box:
        for b in self.boxes:
            if b.id == box_id:
                return b
        raise UnknownNodeError(f"expected a box id among {[b.id for b in self.boxes]}, found {box_id!r}")

    def remove_box(self, box_id: str) -> None:
        b = self.box(box_id)
        b.lift()
        self.space.remove(b.body, b.shape)
        self.boxes.remove(b)

    # --- time ---------------------------------------------------------------------
    def step(self) -> None:
        """Advance the simulation by one fixed step."""
        dt = self.config.dt_s
        self.robot.before_step(dt)
        self.gripper.update(dt)
        self.space.step(dt)
        self.robot.after_step()
        self.steps += 1
        self.time_s = self.steps * dt
        if self.steps % self._traj_every == 0:
            x, y, a = self.robot.pose
            self.trajectory.append((self.time_s, x, y, a))
        factor = self.config.realtime_factor
        if factor:
            now = self._clock()
            if self._wall_start is None:
                self._wall_start = now - self.time_s / factor
            ahead = self._wall_start + self.time_s / factor - now
            if ahead > 0:
                self._sleep(ahead)

    # --- ground truth, for reporting only ------------------------------------------
    def pose(self) -> Pose:
        x, y, a = self.robot.pose
        return Pose(x, y, a)

    def nearest_node(self) -> tuple[str, float]:
        """The node nearest the robot's axle centre and the distance to it in metres."""
        x, y, _ = self.robot.pose
        best = min(self.plan.nodes.items(), key=lambda kv: math.hypot(kv[1][0] - x, kv[1][1] - y))
        return best[0], math.hypot(best[1][0] - x, best[1][1] - y)

    def box_positions(self) -> dict[str, tuple[float, float]]:
        return {b.id: b.position for b in self.boxes}

    def held_box(self) -> str | None:
        return None if self.gripper.held is None else self.gripper.held.id

    def box_place(self, box_id: str, tolerance_m: float = 0.02) -> str | None:
        """The cargo place ``box_id`` rests on (within ``tolerance_m``), or None."""
        b = self.box(box_id)
        if b.lifted:
            return None
        bx, by = b.position
        for node in self.plan.places:
            px, py = self.place_box_xy(node)
            if math.hypot(px - bx, py - by) <= tolerance_m:
                return node
        return None
