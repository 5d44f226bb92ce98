"""The tick link between the world process and a robot process: fixed-size binary frames.

Sensing and actuation cross this link once per control period, so it is
binary and fixed-size rather than CLAMR text: a frame of sensor values down,
a command up (docs/fleet.md, "The tick link").  Both sides import this
module, so the two ends cannot disagree on a byte.

After the handshake (one text line each way) the link carries only
``FRAME`` (world to robot) and ``COMMAND`` (robot to world) records,
little-endian:

* frame: tick, simulated time, ground IR left and right, encoder counts left
  and right, gripper fingers and barrier, the 9 IR ranges, the 5 sonar ranges;
* command: the tick it answers, wheel speeds left and right, a gripper
  action, and the mask of range sensors the robot wants measured.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Final

from robot.errors import WorldLinkError
from robot.world.gripper import GripperReading
from robot.world.interface import IR_COUNT, IR_FRONT, US_COUNT, US_FRONT

__all__ = [
    "PROTOCOL_VERSION",
    "FRAME",
    "COMMAND",
    "FINGERS",
    "GRIP_NONE",
    "GRIP_CLOSE",
    "GRIP_OPEN",
    "ALWAYS_MEASURED",
    "ir_bit",
    "us_bit",
    "Frame",
    "Command",
    "pack_frame",
    "unpack_frame",
    "pack_command",
    "unpack_command",
    "hello_line",
    "read_hello",
    "welcome_line",
    "read_welcome",
    "SUBSCRIBE_LINE",
]

PROTOCOL_VERSION: Final = 1
FRAME: Final = struct.Struct(f"<IdddqqBB{IR_COUNT}d{US_COUNT}d")
COMMAND: Final = struct.Struct("<IddBH")
FINGERS: Final = ("open", "closing", "closed", "opening")
GRIP_NONE, GRIP_CLOSE, GRIP_OPEN = 0, 1, 2
#: The first line a watcher (the runner, a dashboard) sends instead of HELLO.
SUBSCRIBE_LINE: Final = b"SUBSCRIBE\n"
_MAX_ID = 64


def ir_bit(index: int) -> int:
    return 1 << index


def us_bit(index: int) -> int:
    return 1 << (IR_COUNT + index)


#: What every frame measures: what the POBs read every period (reactive stop: front IR and sonar).
ALWAYS_MEASURED: Final = ir_bit(IR_FRONT[0]) | ir_bit(IR_FRONT[1]) | us_bit(US_FRONT)


@dataclass(frozen=True)
class Frame:
    """One period's sensor values for one robot."""

    tick: int
    time_s: float
    ground: tuple[float, float]
    encoders: tuple[int, int]
    gripper: GripperReading
    ir: tuple[float, ...]
    us: tuple[float, ...]


@dataclass(frozen=True)
class Command:
    """One period's actuator commands from one robot."""

    tick: int
    left_mps: float
    right_mps: float
    grip: int
    mask: int


def pack_frame(frame: Frame) -> bytes:
    return FRAME.pack(frame.tick, frame.time_s, frame.ground[0], frame.ground[1], frame.encoders[0],
                      frame.encoders[1], FINGERS.index(frame.gripper.fingers), frame.gripper.object_sensed,
                      *frame.ir, *frame.us)


def unpack_frame(data: bytes | bytearray | memoryview, offset: int = 0) -> Frame:
    v = FRAME.unpack_from(data, offset)
    fingers = v[6]
    if fingers >= len(FINGERS):
        raise WorldLinkError(f"expected a finger state below {len(FINGERS)} in a frame, found {fingers}")
    return Frame(v[0], v[1], (v[2], v[3]), (v[4], v[5]), GripperReading(FINGERS[fingers], bool(v[7])),
                 tuple(v[8 : 8 + IR_COUNT]), tuple(v[8 + IR_COUNT :]))


def pack_command(command: Command) -> bytes:
    return COMMAND.pack(command.tick, command.left_mps, command.right_mps, command.grip, command.mask)


def unpack_command(data: bytes | bytearray | memoryview, offset: int = 0) -> Command:
    tick, left, right, grip, mask = COMMAND.unpack_from(data, offset)
    if grip not in (GRIP_NONE, GRIP_CLOSE, GRIP_OPEN):
        raise WorldLinkError(f"expected a gripper action 0, 1 or 2 in a command, found {grip}")
    if not (abs(left) < 10.0 and abs(right) < 10.0):   # also false for NaN
        raise WorldLinkError(f"expected wheel speeds in m/s, found {left!r} and {right!r}")
    return Command(tick, left, right, grip, mask)


def _check_id(robot_id: str) -> str:
    if not robot_id or len(robot_id) > _MAX_ID or not all(c.isalnum() or c in "-_." for c in robot_id):
        raise WorldLinkError(f"expected a robot id of letters, digits, '-', '_' or '.', found {robot_id[:80]!r}")
    return robot_id


def hello_line(robot_id: str) -> bytes:
    return f"HELLO {_check_id(robot_id)} {PROTOCOL_VERSION}\n".encode("ascii")


def read_hello(line: bytes) -> str:
    """The robot id of a ``HELLO <id> <version>`` line; WorldLinkError otherwise."""
    parts = line.decode("ascii", "replace").split()
    if len(parts) != 3 or parts[0] != "HELLO":
        raise WorldLinkError(f"expected 'HELLO <robot> {PROTOCOL_VERSION}' or 'SUBSCRIBE', found {line[:80]!r}")
    if parts[2] != str(PROTOCOL_VERSION):
        raise WorldLinkError(f"expected protocol version {PROTOCOL_VERSION}, found {parts[2][:20]!r}")
    return _check_id(parts[1])


def welcome_line(robot_id: str, dt_s: float, lag: int) -> bytes:
    return f"WELCOME {robot_id} {dt_s!r} {lag}\n".encode("ascii")


def read_welcome(line: bytes, robot_id: str) -> tuple[float, int]:
    """(control period, lag) from the world's answer; WorldLinkError for a refusal or anything else."""
    text = line.decode("ascii", "replace").strip()
    parts = text.split()
    if parts[:1] == ["REFUSED"]:
        raise WorldLinkError(f"the world refused {robot_id}: {text[len('REFUSED'):].strip()}")
    if len(parts) != 4 or parts[0] != "WELCOME" or parts[1] != robot_id:
        raise WorldLinkError(f"expected 'WELCOME {robot_id} <dt> <lag>', found {text[:80]!r}")
    try:
        return float(parts[2]), int(parts[3])
    except ValueError:
        raise WorldLinkError(f"expected a number for the period and the lag, found {text[:80]!r}") from None
