"""The world's physics loop: one thread, one blocking socket per robot, one step per period.

Lockstep needs every robot's command before each step, so the loop simply
reads them, in a fixed order, with blocking reads; then it applies them,
steps the physics (``substeps`` times the physics step), and writes each
robot its next frame.  No event loop stands between a robot's command and
the step: at thousands of periods a second, that overhead is most of what a
step costs besides the kernel's own work of waking the robots.

The loop owns the world while it runs.  Everything a watcher should hear
(snapshots, events, the final figures) it hands to ``publish``, which must
be safe to call from this thread (the server passes its event loop's
``call_soon_threadsafe``).  With ``lag`` > 0 each robot starts with that
many idle commands queued, so the world steps while the robots compute and
a command acts ``lag`` periods later: a fixed delay, still deterministic.
"""

from __future__ import annotations

import math
import socket
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from typing import Any

from robot.errors import WorldLinkError
from robot.world.fleet_world import FleetWorld, Member
from robot.world.wire import (
    ALWAYS_MEASURED,
    COMMAND,
    FINGERS,
    FRAME,
    GRIP_CLOSE,
    GRIP_NONE,
    GRIP_OPEN,
    Command,
    unpack_command,
)

__all__ = ["Lockstep"]

_FINGER_CODES = {name: i for i, name in enumerate(FINGERS)}


#: Periods in a row with every robot's wheels stopped and its gripper still before an idle world is paced.
IDLE_AFTER_PERIODS = 20


def _at_rest(command: Command) -> bool:
    """A command that turns no wheel and moves no finger."""
    return command.left_mps == 0.0 and command.right_mps == 0.0 and command.grip == GRIP_NONE


class Lockstep:
    """Runs a :class:`FleetWorld` in lockstep with its robots' sockets, in a thread of its own."""

    def __init__(
        self,
        world: FleetWorld,
        robots: dict[str, socket.socket],
        publish: Callable[[list[dict[str, Any]]], None],
        note: Callable[[str], None],
        substeps: int,
        lag: int = 0,
        realtime_factor: float | None = None,
        snapshot_periods: int = 5,
        stall_timeout_s: float = 60.0,
        final: Callable[[], dict[str, Any]] | None = None,
        idle_realtime: bool = False,
    ) -> None:
        self.world = world
        #: An operator's fleet waits for work with every wheel stopped: with this set, the clock then
        #: runs no faster than the wall clock (``IDLE_AFTER_PERIODS`` resting periods in a row), so an
        #: idle world costs next to no CPU; the first wheel that turns puts it back to full speed.
        self.idle_realtime = idle_realtime
        self.resting_periods = 0
        self.socks = dict(robots)
        self.publish = publish
        self.note = note
        self.substeps = substeps
        self.realtime_factor = realtime_factor
        self.snapshot_periods = snapshot_periods
        self.final = final
        self.periods = 0
        self.pending: dict[str, deque[Command]] = {
            rid: deque([Command(0, 0.0, 0.0, GRIP_NONE, 0)] * lag) for rid in robots
        }
        self.next_tick = dict.fromkeys(robots, 0)
        self.masks = dict.fromkeys(robots, ALWAYS_MEASURED)
        self._buffer = bytearray(COMMAND.size)
        self._view = memoryview(self._buffer)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="world-lockstep", daemon=True)
        for sock in self.socks.values():
            sock.setblocking(True)
            sock.settimeout(stall_timeout_s)
        self.stall_timeout_s = stall_timeout_s

    # --- control from the server's thread ------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def finish(self) -> None:
        """Stop now (a read waiting on a robot is cut short), publish the final figures, close every link."""
        self._stop.set()
        for sock in list(self.socks.values()):
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    stop_now = finish

    def join(self, timeout_s: float) -> None:
        self._thread.join(timeout_s)

    # --- the loop --------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._loop()
            if self.final is not None:
                self.publish([self.final()])
        except Exception as exc:  # a bug: say so where the watchers see it, with the traceback in the log
            self.note(f"the physics loop stopped: {exc!r}\n{traceback.format_exc()}")
            self.publish([{"type": "error", "reason": f"the physics loop stopped: {exc!r}"}])
        finally:
            for sock in self.socks.values():
                sock.close()
            self.socks.clear()
            self.publish([{"type": "stopped"}])

    def _loop(self) -> None:
        w = self.world
        wall0 = time.perf_counter()
        idle_wall0 = idle_sim0 = 0.0
        for rid in list(self.socks):
            self._send(rid)
        self.publish([{"type": "started", "time_s": 0.0, "robots": list(self.socks)}, *w.drain_events(),
                      self.snapshot()])
        while not self._stop.is_set():
            for rid in list(self.socks):
                if not self.pending[rid]:
                    self._receive(rid)
            if self._stop.is_set():
                break
            if not self.socks:
                self._stop.wait()
                break
            factor = self.realtime_factor
            commands = {rid: self.pending[rid].popleft() for rid in self.socks}
            if self.idle_realtime:
                if all(_at_rest(c) for c in commands.values()):
                    self.resting_periods += 1
                else:
                    if self.resting_periods >= IDLE_AFTER_PERIODS and factor:
                        wall0 = time.perf_counter() - w.time_s / factor   # no rush to make up the idle time
                    self.resting_periods = 0
                if self.resting_periods >= IDLE_AFTER_PERIODS and (not factor or factor > 1.0):
                    if self.resting_periods == IDLE_AFTER_PERIODS:
                        idle_wall0, idle_sim0 = time.perf_counter(), w.time_s
                    ahead = idle_wall0 + (w.time_s - idle_sim0) - time.perf_counter()
                    if ahead > 0:
                        self._stop.wait(ahead)
                    factor = None   # paced above at the wall clock's rate
            if factor:
                ahead = wall0 + w.time_s / factor - time.perf_counter()
                if ahead > 0:
                    time.sleep(ahead)
            members = w.members
            for rid, command in commands.items():
                self._apply(members[rid], command)
            for _ in range(self.substeps):
                w.step()
            self.periods += 1
            for rid in list(self.socks):
                self._send(rid)
            if self.periods % self.snapshot_periods == 0:
                w.survey()
                self.publish([*w.drain_events(), self.snapshot()])

    def _receive(self, rid: str) -> None:
        sock = self.socks[rid]
        view = self._view
        got = 0
        try:
            while got < COMMAND.size:
                n = sock.recv_into(view[got:])
                if n == 0:
                    raise WorldLinkError(f"{rid} disconnected")
                got += n
            command = unpack_command(self._buffer)
            if command.tick != self.next_tick[rid]:
                raise WorldLinkError(f"expected {rid}'s command for tick {self.next_tick[rid]}, "
                                     f"found tick {command.tick}")
        except TimeoutError:
            self._drop(rid, f"no command from {rid} for {self.stall_timeout_s:g} s")
            return
        except (WorldLinkError, OSError) as exc:
            self._drop(rid, str(exc))
            return
        self.next_tick[rid] += 1
        self.pending[rid].append(command)

    def _apply(self, member: Member, command: Command) -> None:
        member.body.set_wheel_speeds(command.left_mps, command.right_mps)
        if command.grip == GRIP_CLOSE:
            member.gripper.close()
        elif command.grip == GRIP_OPEN:
            member.gripper.open()
        self.masks[member.id] = ALWAYS_MEASURED | command.mask

    def _send(self, rid: str) -> None:
        w = self.world
        m = w.members[rid]
        ranges = w.measure(m, self.masks[rid])
        left, right = w.ground_of(m)
        counts = m.body.encoder_counts()
        grip = m.gripper.reading()
        frame = FRAME.pack(self.periods, w.time_s, left, right, counts[0], counts[1], _FINGER_CODES[grip.fingers],
                           grip.object_sensed, *ranges)
        try:
            self.socks[rid].sendall(frame)
        except OSError as exc:
            self._drop(rid, f"{rid}'s link broke: {exc}")

    def _drop(self, rid: str, why: str) -> None:
        sock = self.socks.pop(rid, None)
        if sock is None:
            return
        sock.close()
        if self._stop.is_set():
            return      # the run is over: the robot is not lost, its link is just closing
        self.note(f"{why} at {self.world.time_s:.2f} s: lifting it off the floor")
        self.world.lift_off(rid)
        self.publish(self.world.drain_events())

    def snapshot(self) -> dict[str, Any]:
        w = self.world
        robots = {}
        for rid, m in w.members.items():
            if m.lost_at_s is not None:
                continue
            x, y, a = m.body.pose
            robots[rid] = {"x": round(x, 4), "y": round(y, 4), "heading_deg": round(math.degrees(a) % 360.0, 1),
                           "load": None if m.gripper.held is None else m.gripper.held.id}
        return {"type": "snapshot", "time_s": round(w.time_s, 3), "robots": robots, "contacts": len(w.contacts)}
