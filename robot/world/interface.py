"""The World Interface: exactly what a Khepera III's software can reach.

Sensors in (ground IR reflectance, IR proximity ranges, ultrasonic ranges,
wheel encoders, gripper state), actuators out (wheel speeds, gripper), and the
robot's own clock.  There is no pose, no map and no box position here: the
behaviour-based layer is given this object and nothing else, so a POB can only
succeed because the sensors and wheels made it succeed.

``wait_tick`` ends the current control period: in the simulator it advances
the physics by one step (paced in real time if the world is configured so).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from robot.world.gripper import GripperReading
from robot.world.khepera import IR_ANGLES_RAD, US_ANGLES_RAD, US_PERIOD_S
from robot.world.sensors import ground_readings, range_reading

if TYPE_CHECKING:
    from robot.world.world import World

__all__ = ["RobotInterface", "IR_COUNT", "US_COUNT", "IR_FRONT", "US_FRONT"]

IR_COUNT = len(IR_ANGLES_RAD)
US_COUNT = len(US_ANGLES_RAD)
IR_FRONT = (3, 4)   # the two IR sensors at +-10 degrees
US_FRONT = 2        # the ultrasonic sensor looking straight ahead


class RobotInterface:
    """Sensor reads and actuator commands of one simulated robot."""

    def __init__(self, world: World) -> None:
        self._world = world
        self._ground_tick = -1
        self._ground: tuple[float, float] = (0.0, 0.0)
        self._us: dict[int, tuple[int, float]] = {}
        self._us_steps = max(1, round(US_PERIOD_S / world.config.dt_s))

    @property
    def dt_s(self) -> float:
        """Length of one control period in seconds."""
        return self._world.config.dt_s

    def time_s(self) -> float:
        """The robot's own clock (seconds since start; simulated time)."""
        return self._world.time_s

    def wait_tick(self) -> None:
        """End this control period; sensors read afterwards see the new state."""
        self._world.step()

    # --- sensors -------------------------------------------------------------------
    def ground(self) -> tuple[float, float]:
        """Left and right ground IR reflectance, 0 (black) .. 1 (white); sampled once per tick."""
        w = self._world
        if self._ground_tick != w.steps:
            self._ground = ground_readings(w.floor, w.noise, *w.robot.pose)
            self._ground_tick = w.steps
        return self._ground

    def ir(self, index: int) -> float:
        """Range in metres seen by IR proximity sensor ``index`` (0..8), capped at its range."""
        w = self._world
        return range_reading(w.space, w.noise, w.robot.pose, "ir", index)

    def ir_all(self) -> tuple[float, ...]:
        return tuple(self.ir(i) for i in range(IR_COUNT))

    def ultrasonic(self, index: int) -> float:
        """Range in metres seen by ultrasonic sensor ``index`` (0..4); refreshed every ``US_PERIOD_S``."""
        w = self._world
        cached = self._us.get(index)
        if cached is not None and w.steps - cached[0] < self._us_steps:
            return cached[1]
        value = range_reading(w.space, w.noise, w.robot.pose, "us", index)
        self._us[index] = (w.steps, value)
        return value

    def ultrasonic_all(self) -> tuple[float, ...]:
        return tuple(self.ultrasonic(i) for i in range(US_COUNT))

    def encoders(self) -> tuple[int, int]:
        """Left and right wheel encoder counts (2764 per wheel turn)."""
        return self._world.robot.encoder_counts()

    def gripper(self) -> GripperReading:
        return self._world.gripper.reading()

    # --- actuators -----------------------------------------------------------------
    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        """Command wheel surface speeds (m/s); the motor controllers ramp and clip them."""
        self._world.robot.set_wheel_speeds(left_mps, right_mps)

    def stop(self) -> None:
        self._world.robot.set_wheel_speeds(0.0, 0.0)

    def gripper_close(self) -> None:
        self._world.gripper.close()

    def gripper_open(self) -> None:
        self._world.gripper.open()
