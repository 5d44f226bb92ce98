"""The world process's server over real loopback sockets: lockstep, frames, watchers, lost robots.

The server runs on an asyncio loop in a thread of the test; each robot is
a :class:`RemoteInterface` driving a real BBL over its own TCP link.
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest

import warehouse_maps as wm
from robot.bbl import BehaviourLayer
from robot.errors import WorldLinkError
from robot.lpl import NodePose, Translator
from robot.world import World, WorldConfig
from robot.world.fleet_world import FleetWorld
from robot.world.gripper import GripperReading
from robot.world.remote import RemoteInterface
from robot.world.server import ServerConfig, WorldServer
from robot.world.wire import Command, Frame, pack_command, pack_frame, unpack_command, unpack_frame

FORKLIFT = wm.load_map("forklift")
WAREHOUSE = wm.load_map("warehouse")
FIG8 = [("!MOVE", "ROBOT1", "NODE1", "NODE6"), ("!PICKUP", "ROBOT1", "BLOCK1"),
        ("!MOVE", "ROBOT1", "NODE6", "NODE11"), ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11")]


@contextmanager
def serving(world: FleetWorld, config: ServerConfig) -> Iterator[WorldServer]:
    loop = asyncio.new_event_loop()
    server = WorldServer(world, config)
    ready = threading.Event()

    def run() -> None:
        asyncio.set_event_loop(loop)
        loop.run_until_complete(server.start())
        ready.set()
        loop.run_until_complete(server.finished.wait())
        loop.run_until_complete(server.close())

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(10)
    try:
        yield server
    finally:
        if not server.finished.is_set():
            asyncio.run_coroutine_threadsafe(server.close(), loop).result(10)
        thread.join(10)
        loop.close()


class Watcher:
    def __init__(self, server: WorldServer) -> None:
        self.sock = socket.create_connection((server.host, server.port), timeout=20)
        self.sock.sendall(b"SUBSCRIBE\n")
        self.file = self.sock.makefile("rb")

    def next(self, kind: str) -> dict[str, Any]:
        while True:
            line = self.file.readline()
            assert line, f"the world closed before a {kind!r} message"
            message = json.loads(line)
            if message["type"] == kind:
                return message  # type: ignore[no-any-return]

    def send(self, request: dict[str, Any]) -> None:
        self.sock.sendall(json.dumps(request).encode() + b"\n")

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def test_frames_and_commands_round_trip() -> None:
    frame = Frame(7, 0.14, (0.9, 0.08), (123, -45), GripperReading("closing", True), tuple(range(9)), (1.0,) * 5)
    assert unpack_frame(pack_frame(frame)) == frame
    command = Command(7, 0.2, -0.1, 1, 0b101)
    assert unpack_command(pack_command(command)) == command
    with pytest.raises(WorldLinkError, match="gripper action 0, 1 or 2"):
        unpack_command(pack_command(Command(1, 0.0, 0.0, 9, 0)))
    with pytest.raises(WorldLinkError, match="wheel speeds in m/s"):
        unpack_command(pack_command(Command(1, float("nan"), 0.0, 0, 0)))


def test_fig9_over_the_tick_link_is_the_same_run_as_in_process() -> None:
    names = [p.name for s in Translator(FORKLIFT, "robot1").translate_plan(FIG8, NodePose("node1", "north"))
             for p in s.pobs]
    local = World(FORKLIFT, "robot1")
    here = BehaviourLayer(local.interface).run(names)
    world = FleetWorld(FORKLIFT, ["robot1"], WorldConfig())
    with serving(world, ServerConfig(period_s=0.01)) as server:
        robot = RemoteInterface("robot1", server.host, server.port)
        robot.connect()
        there = BehaviourLayer(robot).run(names)
        robot.close()
    assert there.ok and there.executed == here.executed and len(there.executed) == 19
    assert world.trajectory == local.trajectory          # lockstep, no lag: the very same physics
    assert world.box_place("block1") == "node11"


def test_lockstep_the_world_waits_for_every_robot() -> None:
    world = FleetWorld(WAREHOUSE, ["robot1", "robot2"], WorldConfig(with_cargo=False))
    with serving(world, ServerConfig(period_s=0.02)) as server:
        one, two = (RemoteInterface(rid, server.host, server.port) for rid in ("robot1", "robot2"))
        starter = threading.Thread(target=one.connect)
        starter.start()
        two.connect()          # the world starts once both have said hello
        starter.join(10)
        assert one.time_s() == two.time_s() == 0.0
        ticked = threading.Event()

        def tick_one() -> None:
            one.wait_tick()
            ticked.set()

        worker = threading.Thread(target=tick_one)
        worker.start()
        assert not ticked.wait(0.5)        # robot2 has not sent its command: no step
        assert world.steps == 0
        two.wait_tick()
        assert ticked.wait(10)
        worker.join(10)
        assert one.time_s() == two.time_s() == pytest.approx(0.02)
        assert world.steps == 2            # a 20 ms period is two 10 ms physics steps
        one.close()
        two.close()


def test_a_lost_robot_is_lifted_off_and_the_others_go_on() -> None:
    world = FleetWorld(WAREHOUSE, ["robot1", "robot2"], WorldConfig(with_cargo=False))
    with serving(world, ServerConfig(snapshot_every_s=0.02, period_s=0.02)) as server:
        watcher = Watcher(server)
        assert watcher.next("hello")["robots"] == ["robot1", "robot2"]
        one, two = (RemoteInterface(rid, server.host, server.port) for rid in ("robot1", "robot2"))
        starter = threading.Thread(target=one.connect)
        starter.start()
        two.connect()
        starter.join(10)
        two.close()                                   # robot2's process is gone
        one.wait_tick()                               # the world finds out when it reads robot2's command
        lost = watcher.next("robot-lost")
        assert lost["robot"] == "robot2"
        for _ in range(9):
            one.wait_tick()                            # robot1 alone keeps the world going
        assert one.time_s() == pytest.approx(0.2)
        snapshot = watcher.next("snapshot")
        assert set(snapshot["robots"]) == {"robot1"}
        watcher.send({"op": "finish"})
        final = watcher.next("final")
        assert final["robots"]["robot2"]["lost_at_s"] == 0.0 and final["contacts"] == []
        one.close()
        watcher.close()
    assert server.finished.is_set()


def test_robots_the_world_does_not_expect_are_refused() -> None:
    world = FleetWorld(WAREHOUSE, ["robot1"], WorldConfig(with_cargo=False))
    with serving(world, ServerConfig()) as server:
        with pytest.raises(WorldLinkError, match="refused robot9: expected one of robot1, found robot9"):
            RemoteInterface("robot9", server.host, server.port).connect()
        raw = socket.create_connection((server.host, server.port), timeout=10)
        raw.sendall(b"GET / HTTP/1.0\n")
        assert raw.makefile("rb").readline().startswith(b"REFUSED expected 'HELLO <robot> 1' or 'SUBSCRIBE'")
        raw.close()
        robot = RemoteInterface("robot1", server.host, server.port)
        robot.connect()
        with pytest.raises(WorldLinkError, match="refused robot1: the world has already started"):
            RemoteInterface("robot1", server.host, server.port).connect()
        # A command for the wrong tick breaks the lockstep: the robot is dropped.
        assert robot._sock is not None
        robot._sock.sendall(pack_command(Command(5, 0.0, 0.0, 0, 0)))
        with pytest.raises(WorldLinkError, match="the world closed the link"):
            robot._receive()
        robot.close()
