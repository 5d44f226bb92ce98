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
import os
import signal
import socket
import sys
from collections.abc import Callable, Sequence
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import warehouse_maps as wm
from robot.errors import RenderError, RobotError, WorldLinkError
from robot.world.fleet_world import FleetWorld
from robot.world.lockstep import Lockstep
from robot.world.noise import NoiseConfig
from robot.world.truck import manifest
from robot.world.wire import (
    SUBSCRIBE_LINE,
    read_hello,
    welcome_line,
)
from robot.world.world import WorldConfig

__all__ = ["WorldServer", "ServerConfig", "main", "build_world"]

_MAX_LINE = 512
#: A watcher whose unsent output exceeds this is skipped until it catches up.
_WATCHER_BACKLOG_BYTES = 1 << 20


#: The robots' control period in the fleet: 25 Hz, four physics steps of 10 ms each (docs/fleet.md).
DEFAULT_PERIOD_S = 0.04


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
    idle_realtime: bool = False
    """While every wheel is stopped, run the clock no faster than the wall clock (an operator's idle fleet)."""


class _Link(asyncio.Protocol):
    """One connection's first line: a robot's ``HELLO`` (its socket then goes to the physics loop) or a
    watcher's ``SUBSCRIBE`` (it stays here and gets JSON lines)."""

    def __init__(self, server: WorldServer) -> None:
        self.server = server
        self.buffer = bytearray()
        self.role: str | None = None
        self.robot_id: str | None = None
        self.transport: asyncio.Transport | None = None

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

    def take_socket(self) -> socket.socket:
        """Hand the connection over to the physics loop: a blocking socket of its own, this transport gone."""
        assert self.transport is not None
        fd = self.transport.get_extra_info("socket").fileno()
        raw = socket.socket(fileno=os.dup(fd))
        self.role = "handed-over"
        self.transport.abort()
        return raw

    def data_received(self, data: bytes) -> None:
        self.buffer += data
        if self.role is None:
            self._handshake()
        elif self.role == "watcher":
            self._watcher_lines()

    def _handshake(self) -> None:
        end = self.buffer.find(b"\n")
        if end < 0:
            if len(self.buffer) > _MAX_LINE:
                self.refuse(f"expected a HELLO or SUBSCRIBE line of at most {_MAX_LINE} bytes")
            return
        line = bytes(self.buffer[: end + 1])
        del self.buffer[: end + 1]
        if line.rstrip(b"\r\n") == SUBSCRIBE_LINE.rstrip(b"\n"):
            self.role = "watcher"
            self.server.add_watcher(self)
            self._watcher_lines()
            return
        try:
            self.robot_id = read_hello(line)
        except WorldLinkError as exc:
            self.refuse(str(exc))
            return
        self.role = "robot"
        self.server.hello(self)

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
    """Serves one :class:`FleetWorld`: its robots in lockstep (a thread), its watchers JSON lines."""

    def __init__(
        self,
        world: FleetWorld,
        config: ServerConfig | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.world = world
        self.config = config or ServerConfig()
        self.notify = notify or (lambda text: None)
        self.expected = list(world.members)
        self.robots: dict[str, socket.socket] = {}
        self.watchers: list[_Link] = []
        self.started = False
        self.finished = asyncio.Event()
        self.host = ""
        self.port = 0
        self.substeps = max(1, round(self.config.period_s / world.config.dt_s))
        self.period_s = self.substeps * world.config.dt_s
        self.lockstep: Lockstep | None = None
        self.latest: dict[str, Any] | None = None
        self._server: asyncio.Server | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._had_watcher = False
        self._finishing = False
        #: The run's simulated time as its runner counts it (given with "finish"): the picture's title says it.
        self._run_time_s: float | None = None

    def note(self, text: str) -> None:
        self.notify(text)

    @property
    def periods(self) -> int:
        return self.lockstep.periods if self.lockstep is not None else 0

    async def start(self, host: str = "127.0.0.1", port: int = 0) -> tuple[str, int]:
        self._loop = asyncio.get_running_loop()
        self._server = await self._loop.create_server(lambda: _Link(self), host, port)
        self.host, self.port = self._server.sockets[0].getsockname()[:2]
        return self.host, self.port

    async def close(self) -> None:
        if self.lockstep is not None:
            self.lockstep.stop_now()
            await asyncio.get_running_loop().run_in_executor(None, self.lockstep.join, 10.0)
        for sock in self.robots.values():
            sock.close()
        for link in list(self.watchers):
            link.close()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
            self._server = None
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
            sock = link.take_socket()
            try:
                sock.sendall(welcome_line(rid, self.period_s, self.config.lag))
            except OSError as exc:
                self.note(f"{rid} left during its hello: {exc}")
                sock.close()
                return
            self.robots[rid] = sock
            self.note(f"{rid} connected")
            if len(self.robots) == len(self.expected):
                self._begin()

    def _begin(self) -> None:
        self.started = True
        robots, self.robots = self.robots, {}
        self.lockstep = Lockstep(
            self.world, robots, self._from_loop, self.note, self.substeps, self.config.lag,
            self.config.realtime_factor, max(1, round(self.config.snapshot_every_s / self.period_s)),
            self.config.stall_timeout_s, self.final, idle_realtime=self.config.idle_realtime,
        )
        self.lockstep.start()

    def _from_loop(self, messages: list[dict[str, Any]]) -> None:
        """Called by the physics thread: publish in the server's own thread."""
        if self._loop is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._publish_all, messages)

    def _publish_all(self, messages: list[dict[str, Any]]) -> None:
        for message in messages:
            kind = message.get("type")
            if kind == "snapshot":
                self.latest = message
            if kind == "stopped":
                if self._finishing and not self.finished.is_set():
                    asyncio.get_running_loop().create_task(self.close())
                continue
            self._publish(message)

    def lost(self, link: _Link) -> None:
        if link.role != "watcher":
            return      # a robot's socket went to the physics loop, which watches it from then on
        if link in self.watchers:
            self.watchers.remove(link)
        if self._had_watcher and not self.watchers and not self.finished.is_set():
            self.note("the last watcher left: stopping")
            asyncio.get_running_loop().create_task(self.close())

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
        if self.latest is not None:
            self.send(link, self.latest)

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

    def final(self) -> dict[str, Any]:
        """The run's figures (called by the physics thread once it has stopped, or here if it never ran)."""
        w = self.world
        w.survey()
        events = w.drain_events()
        summary: dict[str, Any] = {
            "type": "final",
            "time_s": round(w.time_s, 3),
            "steps": w.steps,
            "contacts": [{"time_s": round(c.time_s, 3), "robots": list(c.robots)} for c in w.contacts],
            "boxes": dict(w.resting),
            "delivered": w.delivered(),
            "robots": {rid: {"distance_m": round(m.distance_m, 3), "lost_at_s": m.lost_at_s}
                       for rid, m in w.members.items()},
            "events": events,
        }
        if self.config.render is not None:
            from robot.world.fleet_render import render_fleet_png

            try:
                summary["rendered"] = str(render_fleet_png(self.world, self.config.render, time_s=self._run_time_s))
                summary["rendered_time_s"] = round(self._run_time_s if self._run_time_s is not None
                                                   else self.world.time_s, 3)
            except RenderError as exc:
                summary["render_error"] = f"could not render {self.config.render}: {exc}"
            except MemoryError:
                summary["render_error"] = f"could not render {self.config.render}: out of memory for its canvas"
            except OSError as exc:
                summary["render_error"] = f"could not write {self.config.render}: {exc}"
        return summary

    def watcher_request(self, link: _Link, request: Any) -> None:
        op = request.get("op") if isinstance(request, dict) else None
        if op == "finish":
            self._finishing = True
            given = request.get("time_s")
            if isinstance(given, (int, float)) and not isinstance(given, bool) and given > 0:
                self._run_time_s = float(given)
            if self.lockstep is not None:
                self.lockstep.finish()
            else:
                self._publish(self.final())
                asyncio.get_running_loop().create_task(self.close())
        elif op == "snapshot":
            if self.latest is not None:
                self.send(link, self.latest)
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
    p.add_argument("--idle-realtime", action="store_true",
                   help="while every robot's wheels are stopped, run no faster than the wall clock, so an idle "
                        "world uses next to no CPU (an operator's fleet waiting for work)")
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
    config = ServerConfig(args.lag, args.realtime, args.snapshot_every, args.stall_timeout, args.render, args.period,
                          idle_realtime=args.idle_realtime)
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
