"""The world process: one pymunk warehouse that every robot process senses and drives over TCP.

``python -m robot.world.server --map warehouse --robots robot1,robot2 --boxes 4 --port 0``
prints ``world listening on HOST:PORT``, waits until every robot named has
said hello, and then runs the physics in lockstep with them: it steps once
it holds a command from every robot still connected, and answers each
with its next frame of sensor values (:mod:`robot.world.wire`).  A robot
whose link closes is lifted off the floor; one that sends nothing for
``--stall-timeout`` seconds of wall time is dropped as hung.

Watchers (the fleet runner, later a dashboard) connect to the same port
and send ``SUBSCRIBE``: they get JSON lines, a ``hello``, a ``snapshot``
every ``--snapshot-every`` simulated seconds (every robot's pose and load),
the world's events (boxes arriving and coming to rest, contacts between
robots, robots lifted off) and, when a watcher sends ``{"op": "finish"}``,
a ``final`` summary, after which the world stops.  A watcher that reads
slowly is skipped, never waited for.  The world also stops when its last
watcher leaves, so it never outlives the run that started it.

Nothing here reads the wall clock to move the physics: ``--realtime F``
only holds steps back so that simulated time runs at F times wall time.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import signal
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import warehouse_maps as wm
from robot.errors import RobotError, WorldLinkError
from robot.world.fleet_world import FleetWorld, Member
from robot.world.interface import IR_COUNT
from robot.world.noise import NoiseConfig
from robot.world.truck import manifest
from robot.world.wire import (
    ALWAYS_MEASURED,
    COMMAND,
    GRIP_CLOSE,
    GRIP_NONE,
    GRIP_OPEN,
    SUBSCRIBE_LINE,
    Command,
    Frame,
    pack_frame,
    read_hello,
    unpack_command,
    welcome_line,
)
from robot.world.world import WorldConfig

__all__ = ["WorldServer", "ServerConfig", "main", "build_world"]

_MAX_LINE = 512
#: A watcher whose unsent output exceeds this is skipped until it catches up.
_WATCHER_BACKLOG_BYTES = 1 << 20


#: The robots' control period in the fleet: 50 Hz, two physics steps of 10 ms each (docs/fleet.md).
DEFAULT_PERIOD_S = 0.02


@dataclass(frozen=True)
class ServerConfig:
    """How the world runs: control period, lockstep lag, pacing, how often watchers hear from it.

    ``period_s`` is a whole number of physics steps (``WorldConfig.dt_s``);
    each robot sends one command and gets one frame per period.
    """

    lag: int = 0
    realtime_factor: float | None = None
    snapshot_every_s: float = 0.1
    stall_timeout_s: float = 60.0
    render: Path | None = None
    period_s: float = DEFAULT_PERIOD_S


class _Link(asyncio.Protocol):
    """One connection: a robot after ``HELLO``, a watcher after ``SUBSCRIBE``."""

    def __init__(self, server: WorldServer) -> None:
        self.server = server
        self.buffer = bytearray()
        self.role: str | None = None
        self.robot_id: str | None = None
        self.commands: deque[Command] = deque()
        self.transport: asyncio.Transport | None = None
        self.next_tick = 0

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def write(self, data: bytes) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.write(data)

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()

    def refuse(self, reason: str) -> None:
        self.write(f"REFUSED {reason}\n".encode("ascii", "replace"))
        self.close()

    def data_received(self, data: bytes) -> None:
        self.buffer += data
        if self.role is None and not self._handshake():
            return
        if self.role == "robot":
            self._commands()
        elif self.role == "watcher":
            self._watcher_lines()

    def _handshake(self) -> bool:
        end = self.buffer.find(b"\n")
        if end < 0:
            if len(self.buffer) > _MAX_LINE:
                self.refuse(f"expected a HELLO or SUBSCRIBE line of at most {_MAX_LINE} bytes")
            return False
        line = bytes(self.buffer[: end + 1])
        del self.buffer[: end + 1]
        if line.rstrip(b"\r\n") == SUBSCRIBE_LINE.rstrip(b"\n"):
            self.role = "watcher"
            self.server.add_watcher(self)
            return True
        try:
            robot_id = read_hello(line)
        except WorldLinkError as exc:
            self.refuse(str(exc))
            return False
        self.role, self.robot_id = "robot", robot_id
        self.server.hello(self)
        return True

    def _commands(self) -> None:
        size = COMMAND.size
        got = False
        while len(self.buffer) >= size:
            try:
                command = unpack_command(self.buffer)
                if command.tick != self.next_tick:
                    raise WorldLinkError(f"expected a command for tick {self.next_tick}, found tick {command.tick}")
            except WorldLinkError as exc:
                self.server.note(f"dropping {self.robot_id}: {exc}")
                self.close()
                return
            del self.buffer[:size]
            self.next_tick += 1
            self.commands.append(command)
            got = True
        if got:
            self.server.advance()

    def _watcher_lines(self) -> None:
        while (end := self.buffer.find(b"\n")) >= 0:
            line = bytes(self.buffer[:end])
            del self.buffer[: end + 1]
            try:
                request = json.loads(line)
            except ValueError:
                self.server.send(self, {"type": "error", "reason": f"expected a JSON object, found {line[:80]!r}"})
                continue
            self.server.watcher_request(self, request)
        if len(self.buffer) > _MAX_LINE * 8:
            self.buffer.clear()

    def connection_lost(self, exc: Exception | None) -> None:
        self.server.lost(self)


class WorldServer:
    """Serves one :class:`FleetWorld` to its robots (lockstep) and its watchers (JSON lines)."""

    def __init__(
        self,
        world: FleetWorld,
        config: ServerConfig | None = None,
        notify: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.world = world
        self.config = config or ServerConfig()
        self.notify = notify or (lambda text: None)
        self.clock = clock
        self.expected = list(world.members)
        self.robots: dict[str, _Link] = {}
        self.watchers: list[_Link] = []
        self.started = False
        self.finished = asyncio.Event()
        self.host = ""
        self.port = 0
        self._server: asyncio.Server | None = None
        self._had_watcher = False
        self.substeps = max(1, round(self.config.period_s / world.config.dt_s))
        self.period_s = self.substeps * world.config.dt_s
        self._snapshot_periods = max(1, round(self.config.snapshot_every_s / self.period_s))
        self.periods = 0
        self._wall_start = 0.0
        self._last_step_wall = 0.0
        self._pacing: asyncio.TimerHandle | None = None
        self._masks: dict[str, int] = {rid: ALWAYS_MEASURED for rid in self.expected}
        self._watchdog: asyncio.Task[None] | None = None

    def note(self, text: str) -> None:
        self.notify(text)

    async def start(self, host: str = "127.0.0.1", port: int = 0) -> tuple[str, int]:
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(lambda: _Link(self), host, port)
        self.host, self.port = self._server.sockets[0].getsockname()[:2]
        self._watchdog = loop.create_task(self._watch_for_stalls(), name="world-stall-watchdog")
        return self.host, self.port

    async def close(self) -> None:
        if self._watchdog is not None:
            self._watchdog.cancel()
            with suppress(asyncio.CancelledError):
                await self._watchdog
        if self._pacing is not None:
            self._pacing.cancel()
        for link in [*self.robots.values(), *self.watchers]:
            link.close()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
        self.finished.set()

    # --- robots --------------------------------------------------------------------
    def hello(self, link: _Link) -> None:
        rid = link.robot_id
        assert rid is not None
        if self.started or self.finished.is_set():
            link.refuse("the world has already started")
        elif rid not in self.expected:
            link.refuse(f"expected one of {', '.join(self.expected)}, found {rid}")
        elif rid in self.robots:
            link.refuse(f"{rid} is already connected")
        else:
            self.robots[rid] = link
            link.write(welcome_line(rid, self.period_s, self.config.lag))
            idle = Command(0, 0.0, 0.0, GRIP_NONE, 0)
            link.commands.extend([idle] * self.config.lag)
            self.note(f"{rid} connected")
            if len(self.robots) == len(self.expected):
                self._begin()

    def _begin(self) -> None:
        self.started = True
        self._wall_start = self._last_step_wall = self.clock()
        for rid, link in self.robots.items():
            link.write(self._frame(rid))
        self._publish({"type": "started", "time_s": 0.0, "robots": list(self.robots)})
        self._publish_events()
        self._publish(self._snapshot())

    def _apply(self, member: Member, command: Command) -> None:
        member.body.set_wheel_speeds(command.left_mps, command.right_mps)
        if command.grip == GRIP_CLOSE:
            member.gripper.close()
        elif command.grip == GRIP_OPEN:
            member.gripper.open()
        self._masks[member.id] = ALWAYS_MEASURED | command.mask

    def _frame(self, rid: str) -> bytes:
        w = self.world
        m = w.members[rid]
        ranges = w.measure(m, self._masks[rid])
        return pack_frame(Frame(self.periods, w.time_s, w.ground_of(m), m.body.encoder_counts(), w.gripper_of(m),
                                tuple(ranges[:IR_COUNT]), tuple(ranges[IR_COUNT:])))

    def advance(self) -> None:
        """Step while every connected robot's next command is in (or pace it for ``--realtime``)."""
        if not self.started or self.finished.is_set() or self._pacing is not None:
            return
        w = self.world
        factor = self.config.realtime_factor
        while self.robots and all(link.commands for link in self.robots.values()):
            now = self.clock()
            if factor:
                ahead = self._wall_start + w.time_s / factor - now
                if ahead > 0:
                    self._pacing = asyncio.get_running_loop().call_later(ahead, self._paced)
                    return
            for rid, link in self.robots.items():
                self._apply(w.members[rid], link.commands.popleft())
            for _ in range(self.substeps):
                w.step()
            self.periods += 1
            self._last_step_wall = now
            for rid, link in self.robots.items():
                link.write(self._frame(rid))
            if self.periods % self._snapshot_periods == 0:
                w.survey()
                self._publish_events()
                self._publish(self._snapshot())

    def _paced(self) -> None:
        self._pacing = None
        self.advance()

    def lost(self, link: _Link) -> None:
        if link.role == "watcher":
            if link in self.watchers:
                self.watchers.remove(link)
            if self._had_watcher and not self.watchers and not self.finished.is_set():
                self.note("the last watcher left: stopping")
                asyncio.get_running_loop().create_task(self.close())
            return
        rid = link.robot_id
        if rid is None or self.robots.get(rid) is not link:
            return
        del self.robots[rid]
        self.note(f"{rid} disconnected at {self.world.time_s:.2f} s")
        if self.started:
            self.world.lift_off(rid)
            self._publish_events()
        else:
            self.expected.remove(rid)  # never started: the run goes on without it
        self.advance()

    async def _watch_for_stalls(self) -> None:
        """Drop robots that stop sending commands for longer than the stall timeout (wall time)."""
        limit = self.config.stall_timeout_s
        while True:
            await asyncio.sleep(min(1.0, limit / 4))
            if not self.started or self._pacing is not None:
                continue
            if self.robots and self.clock() - self._last_step_wall > limit:
                for rid, link in list(self.robots.items()):
                    if not link.commands:
                        self.note(f"dropping {rid}: no command for {limit:g} s")
                        link.close()

    # --- watchers ------------------------------------------------------------------
    def add_watcher(self, link: _Link) -> None:
        self.watchers.append(link)
        self._had_watcher = True
        w = self.world
        self.send(link, {
            "type": "hello", "map": w.plan.name, "period_s": self.period_s, "robots": self.expected,
            "manifest": [[box, node] for box, node in w.origin.items()], "started": self.started,
            "lag": self.config.lag,
        })
        if self.started:
            self.send(link, self._snapshot())

    def send(self, link: _Link, message: dict[str, Any]) -> None:
        transport = link.transport
        if transport is None or transport.is_closing():
            return
        if transport.get_write_buffer_size() > _WATCHER_BACKLOG_BYTES and message.get("type") == "snapshot":
            return  # a slow watcher misses snapshots, never events
        transport.write(json.dumps(message, separators=(",", ":")).encode("utf-8") + b"\n")

    def _publish(self, message: dict[str, Any]) -> None:
        for link in self.watchers:
            self.send(link, message)

    def _publish_events(self) -> None:
        for event in self.world.drain_events():
            self._publish(event)

    def _snapshot(self) -> dict[str, Any]:
        w = self.world
        robots = {}
        for rid, m in w.members.items():
            if m.lost_at_s is not None:
                continue
            x, y, a = m.body.pose
            robots[rid] = {"x": round(x, 4), "y": round(y, 4), "heading_deg": round(math.degrees(a) % 360.0, 1),
                           "load": None if m.gripper.held is None else m.gripper.held.id}
        return {"type": "snapshot", "time_s": round(w.time_s, 3), "robots": robots, "contacts": len(w.contacts)}

    def final(self) -> dict[str, Any]:
        w = self.world
        w.survey()
        self._publish_events()
        return {
            "type": "final",
            "time_s": round(w.time_s, 3),
            "steps": w.steps,
            "contacts": [{"time_s": round(c.time_s, 3), "robots": list(c.robots)} for c in w.contacts],
            "boxes": dict(w.resting),
            "delivered": w.delivered(),
            "robots": {rid: {"distance_m": round(m.distance_m, 3), "lost_at_s": m.lost_at_s}
                       for rid, m in w.members.items()},
        }

    def watcher_request(self, link: _Link, request: Any) -> None:
        op = request.get("op") if isinstance(request, dict) else None
        if op == "finish":
            summary = self.final()
            if self.config.render is not None:
                from robot.world.fleet_render import render_fleet_png

                summary["rendered"] = str(render_fleet_png(self.world, self.config.render))
            self._publish(summary)
            asyncio.get_running_loop().create_task(self.close())
        elif op == "snapshot":
            self.send(link, self._snapshot())
        else:
            self.send(link, {"type": "error", "reason": f"expected op finish or snapshot, found {op!r}"})


def build_world(
    map_name: str, robots: Sequence[str], boxes: int, seed: int, noise_seed: int | None = None
) -> FleetWorld:
    """The fleet world of a run: the map's geometry (none of its cargo), its robots, the truck's manifest."""
    warehouse = wm.load_map(map_name)
    noise = NoiseConfig.typical(seed=noise_seed) if noise_seed is not None else NoiseConfig.off()
    return FleetWorld(warehouse, list(robots), WorldConfig(noise=noise, with_cargo=False),
                      manifest(warehouse, boxes, seed) if boxes else ())


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m robot.world.server",
                                description="The fleet's world: one pymunk warehouse, served to robot processes.")
    p.add_argument("--map", default="warehouse", help="bundled map name or a map .json file (default: warehouse)")
    p.add_argument("--robots", required=True, help="comma-separated robot ids of the map, e.g. robot1,robot2")
    p.add_argument("--boxes", type=int, default=0, help="boxes the truck brings to the ramp (default: none)")
    p.add_argument("--seed", type=int, default=1, help="orders the truck's boxes over the ramp places (default: 1)")
    p.add_argument("--noise-seed", type=int, default=None, help="turn on seeded sensor noise and wheel slip")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=0, help="0 picks a free port (default)")
    p.add_argument("--period", type=float, default=DEFAULT_PERIOD_S, metavar="S",
                   help=f"the robots' control period, whole 10 ms physics steps (default: {DEFAULT_PERIOD_S})")
    p.add_argument("--lag", type=int, default=0, choices=(0, 1), help="commands act this many periods later")
    p.add_argument("--realtime", type=float, nargs="?", const=1.0, default=None, metavar="FACTOR",
                   help="pace the simulation at FACTOR x real time (for people; default: as fast as it goes)")
    p.add_argument("--snapshot-every", type=float, default=0.1, metavar="S", help="simulated seconds between snapshots")
    p.add_argument("--stall-timeout", type=float, default=60.0, metavar="S",
                   help="drop a robot that sends no command for S wall seconds (default: 60)")
    p.add_argument("--render", type=Path, metavar="FILE.png", help="draw every robot's path when the run finishes")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        world = build_world(args.map, [r for r in args.robots.split(",") if r], args.boxes, args.seed,
                            args.noise_seed)
    except (RobotError, wm.MapError) as exc:
        print(f"world: error: {exc}", file=sys.stderr)
        return 2
    if args.realtime is not None and args.realtime <= 0:
        print(f"world: error: expected a positive --realtime factor, found {args.realtime}", file=sys.stderr)
        return 2
    config = ServerConfig(args.lag, args.realtime, args.snapshot_every, args.stall_timeout, args.render, args.period)
    try:
        asyncio.run(_serve(world, config, args.host, args.port))
    except KeyboardInterrupt:
        return 130
    except OSError as exc:
        print(f"world: error: {exc}", file=sys.stderr)
        return 2
    return 0


async def _serve(world: FleetWorld, config: ServerConfig, host: str, port: int) -> None:
    server = WorldServer(world, config, notify=lambda text: print(f"world: {text}", file=sys.stderr, flush=True))
    bound = await server.start(host, port)
    print(f"world listening on {bound[0]}:{bound[1]}", flush=True)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, lambda: loop.create_task(server.close()))
    await server.finished.wait()
    await server.close()


if __name__ == "__main__":
    raise SystemExit(main())
