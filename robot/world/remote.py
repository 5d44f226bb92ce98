"""The World Interface of a robot process whose body lives in the world process.

:class:`RemoteInterface` is a :class:`~robot.world.interface.RobotInterface`
(the BBL takes one and cannot tell the difference) whose sensor values come
from the frame the world sent for this control period, and whose actuator
commands go back with the end of the period.  ``wait_tick`` is where the
period ends: send the command, block until the next frame.  Blocking is
right here: the world cannot step without this robot's command, and
nothing else of this robot may run in the middle of a control period.

A range sensor that the frame does not measure yet is asked for with the
next command (its mask) and measured from then on; until then it reads
its last value.  The sensors the POBs read every period are always
measured (:data:`~robot.world.wire.ALWAYS_MEASURED`).
"""

from __future__ import annotations

import socket
from collections.abc import Callable

from robot.errors import WorldLinkError
from robot.world.gripper import GripperReading
from robot.world.interface import IR_COUNT, US_COUNT, RobotInterface
from robot.world.wire import (
    FRAME,
    GRIP_CLOSE,
    GRIP_NONE,
    GRIP_OPEN,
    Command,
    Frame,
    hello_line,
    ir_bit,
    pack_command,
    read_welcome,
    unpack_frame,
    us_bit,
)

__all__ = ["RemoteInterface"]

_MAX_LINE = 512


class RemoteInterface(RobotInterface):
    """Sensors and actuators of one robot, over its tick link to the world process.

    It does not call ``RobotInterface.__init__``: there is no local world;
    every public method of the base class is overridden here.
    """

    def __init__(self, robot_id: str, host: str, port: int, timeout_s: float = 300.0) -> None:
        self.robot_id = robot_id
        self.host, self.port = host, port
        self.timeout_s = timeout_s
        self._sock: socket.socket | None = None
        self._buffer = bytearray(FRAME.size)
        self._view = memoryview(self._buffer)
        self._frame: Frame | None = None
        self._dt_s = 0.01
        self.lag = 0
        self._wheels = (0.0, 0.0)
        self._grip = GRIP_NONE
        self._fingers: str | None = None   # what a gripper command this period changed, until the next frame
        self._wanted = 0
        self.ticks = 0
        #: Called after every new frame (the robot's clock moved on): heartbeats, views.
        self.on_tick: Callable[[int], None] | None = None

    # --- the link ----------------------------------------------------------------------
    def connect(self) -> None:
        """Say hello and wait for frame 0 (the world starts once every robot has said hello)."""
        try:
            sock = socket.create_connection((self.host, self.port), timeout=10.0)
        except OSError as exc:
            raise WorldLinkError(f"expected the world at {self.host}:{self.port}, found none ({exc})") from exc
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(self.timeout_s)
        self._sock = sock
        try:
            sock.sendall(hello_line(self.robot_id))
            self._dt_s, self.lag = read_welcome(self._read_line(), self.robot_id)
        except OSError as exc:
            self.close()
            raise WorldLinkError(f"the world at {self.host}:{self.port} broke the handshake: {exc}") from exc
        self._receive()

    def _read_line(self) -> bytes:
        assert self._sock is not None
        line = bytearray()
        while not line.endswith(b"\n"):
            chunk = self._sock.recv(1)
            if not chunk:
                raise WorldLinkError(f"the world closed the link before answering {self.robot_id}'s hello")
            line += chunk
            if len(line) > _MAX_LINE:
                raise WorldLinkError(f"expected a WELCOME line, found {bytes(line[:80])!r}...")
        return bytes(line)

    def _receive(self) -> None:
        sock = self._sock
        if sock is None:
            raise WorldLinkError(f"{self.robot_id}: expected an open link to the world, found it closed")
        got = 0
        try:
            while got < FRAME.size:
                n = sock.recv_into(self._view[got:])
                if n == 0:
                    raise WorldLinkError(f"{self.robot_id}: the world closed the link")
                got += n
        except TimeoutError:
            raise WorldLinkError(f"{self.robot_id}: expected a frame within {self.timeout_s:g} s, found none") from None
        except OSError as exc:
            raise WorldLinkError(f"{self.robot_id}: the link to the world broke: {exc}") from exc
        self._frame = unpack_frame(self._buffer)
        self._fingers = None
        self.ticks += 1
        if self.on_tick is not None:
            self.on_tick(self._frame.tick)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    @property
    def frame(self) -> Frame:
        if self._frame is None:
            raise WorldLinkError(f"{self.robot_id}: expected a frame from the world, found none yet (not connected)")
        return self._frame

    # --- RobotInterface ------------------------------------------------------------------
    @property
    def dt_s(self) -> float:
        return self._dt_s

    def time_s(self) -> float:
        return self.frame.time_s

    def wait_tick(self) -> None:
        """End this control period: send the command, wait for the world's next frame."""
        frame = self.frame
        command = Command(frame.tick, self._wheels[0], self._wheels[1], self._grip, self._wanted)
        self._grip = GRIP_NONE
        if self._sock is None:
            raise WorldLinkError(f"{self.robot_id}: expected an open link to the world, found it closed")
        try:
            self._sock.sendall(pack_command(command))
        except OSError as exc:
            raise WorldLinkError(f"{self.robot_id}: the link to the world broke: {exc}") from exc
        self._receive()

    def ground(self) -> tuple[float, float]:
        return self.frame.ground

    def ir(self, index: int) -> float:
        self._wanted |= ir_bit(index)
        return self.frame.ir[index]

    def ir_all(self) -> tuple[float, ...]:
        return tuple(self.ir(i) for i in range(IR_COUNT))

    def ultrasonic(self, index: int) -> float:
        self._wanted |= us_bit(index)
        return self.frame.us[index]

    def ultrasonic_all(self) -> tuple[float, ...]:
        return tuple(self.ultrasonic(i) for i in range(US_COUNT))

    def encoders(self) -> tuple[int, int]:
        return self.frame.encoders

    def gripper(self) -> GripperReading:
        reading = self.frame.gripper
        if self._fingers is not None:
            return GripperReading(self._fingers, reading.object_sensed)
        return reading

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        self._wheels = (float(left_mps), float(right_mps))

    def stop(self) -> None:
        self._wheels = (0.0, 0.0)

    def gripper_close(self) -> None:
        # As on the robot itself: the fingers start closing at once (robot.world.gripper.Gripper.close).
        if self.gripper().fingers in ("open", "opening"):
            self._grip, self._fingers = GRIP_CLOSE, "closing"

    def gripper_open(self) -> None:
        if self.gripper().fingers in ("closed", "closing"):
            self._grip, self._fingers = GRIP_OPEN, "opening"
