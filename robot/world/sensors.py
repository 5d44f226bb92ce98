"""Sensor models: ground IR reflectance, IR proximity and ultrasonic ranges.

Each function takes the robot's true pose (only the simulator knows it) and
returns what the physical sensor would report.  Range sensors are ray queries
against pymunk shapes the sensor can see (obstacles and boxes on the floor; not
the robot itself nor a box lifted in the gripper).  Ranges are measured from
the body surface, capped at the sensor's maximum range.
"""

from __future__ import annotations

import math

import pymunk

from robot.world.body import SENSED
from robot.world.floor import Floor
from robot.world.khepera import (
    BODY_RADIUS_M,
    GROUND_SENSOR_AHEAD_M,
    GROUND_SENSOR_SIDE_M,
    IR_ANGLES_RAD,
    IR_RANGE_M,
    US_ANGLES_RAD,
    US_MIN_RANGE_M,
    US_RANGE_M,
)
from robot.world.noise import Noise

__all__ = ["ground_positions", "ground_readings", "range_reading"]

_SENSED_FILTER = pymunk.ShapeFilter(mask=SENSED)


def ground_positions(x: float, y: float, a: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """World positions of the left and right ground sensors."""
    c, s = math.cos(a), math.sin(a)
    fx, fy = x + GROUND_SENSOR_AHEAD_M * c, y + GROUND_SENSOR_AHEAD_M * s
    ox, oy = -GROUND_SENSOR_SIDE_M * s, GROUND_SENSOR_SIDE_M * c
    return (fx + ox, fy + oy), (fx - ox, fy - oy)


def ground_readings(floor: Floor, noise: Noise, x: float, y: float, a: float) -> tuple[float, float]:
    (lx, ly), (rx, ry) = ground_positions(x, y, a)
    return noise.ground(floor.reflectance(lx, ly)), noise.ground(floor.reflectance(rx, ry))


def _ray(
    space: pymunk.Space, x: float, y: float, a: float, angle: float, max_m: float, seen: pymunk.ShapeFilter
) -> float:
    d = a + angle
    c, s = math.cos(d), math.sin(d)
    ox, oy = x + BODY_RADIUS_M * c, y + BODY_RADIUS_M * s
    hit = space.segment_query_first((ox, oy), (ox + max_m * c, oy + max_m * s), 0.0, seen)
    return max_m if hit is None else hit.alpha * max_m


def range_reading(
    space: pymunk.Space,
    noise: Noise,
    pose: tuple[float, float, float],
    kind: str,
    index: int,
    seen: pymunk.ShapeFilter = _SENSED_FILTER,
) -> float:
    """Range in metres from sensor ``index`` of ``kind`` ("ir" or "us").

    ``seen`` is what the ray may hit: by default obstacles and floor boxes;
    in a world of several robots, the other robots too (robot.world.fleet_world).
    """
    x, y, a = pose
    if kind == "ir":
        return noise.range(_ray(space, x, y, a, IR_ANGLES_RAD[index], IR_RANGE_M, seen), 0.0, IR_RANGE_M)
    return noise.range(_ray(space, x, y, a, US_ANGLES_RAD[index], US_RANGE_M, seen), US_MIN_RANGE_M, US_RANGE_M)
