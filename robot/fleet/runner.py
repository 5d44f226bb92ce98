"""Run a fleet: the world, the workstation and one process per robot, coordinated from here.

The runner starts every process on loopback (the world, the workstation
with the embedded planner, N fleet members, each capped like a KoreBot II),
hosts the coordinator and the hub in its own event loop, watches the
world's stream (it feeds the coordinator's clock and place sensors, the
view, the ``--kill`` schedule and the stall watchdog) and, when every box
is on a shelf, shuts the robots down, asks the world for its final
figures and prints the summary.  Whatever happens (an error, Ctrl-C,
SIGTERM) every child is stopped and reaped before it returns; children
also die with the runner (Linux parent-death signal) and stop on their
own when their link to it closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import resource
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import warehouse_maps as wm
from clamr import request

from ..comms import Peer
from ..cpl import fleet_speech as speech
from ..cpl.fleet_layout import FleetLayout
from ..errors import FleetError
from ..lpl.terms import Atom
from ..stopping import cancel_and_wait
from ..world.server import DEFAULT_PERIOD_S
from ..world.truck import manifest as truck_manifest
from .coordinator import Coordinator, CoordinatorConfig
from .hub import FleetHub
from .view import FleetView, make_fleet_view

__all__ = ["FleetConfig", "FleetResult", "RobotLine", "run_fleet", "Attachment", "STARTUP_TIMEOUT_S"]

STARTUP_TIMEOUT_S = 60.0
_SHUTDOWN_WAIT_S = 15.0

#: What runs beside a fleet once its processes are up (a dashboard, a test playing the operator): it gets
#: the hub (what the fleet looks like) and the coordinator (the way to the robots), and is cancelled at the end.
Attachment = Callable[[FleetHub, Coordinator], Awaitable[None]]


@dataclass(frozen=True)
class FleetConfig:
    """One fleet run.  ``scenario`` gives robots tasks directly instead of boxes (then ``boxes`` is 0)."""

    robots: int = 2
    boxes: int = 4
    map_name: str = "warehouse"
    seed: int = 1
    kills: tuple[tuple[str, float], ...] = ()
    realtime: float | None = None
    render: Path | None = None
    view: str = "auto"
    planning: str = "individual"
    scenario: Mapping[str, Sequence[Atom]] | None = None
    reserve: bool = True
    mem_limit: str = "128M"
    lag: int = 0
    period_s: float = DEFAULT_PERIOD_S
    noise_seed: int | None = None
    stall_s: float = 120.0
    sim_limit_s: float | None = None
    wall_limit_s: float = 1800.0
    keep_logs: Path | None = None
    #: An operator's fleet (``--boxes 0`` with a dashboard): no truck; it does what the operator sends and
    #: runs until it is interrupted.
    operator: bool = False
    #: Where fleet-demo serves the dashboard (HOST:PORT), if it does; the runner only carries it.
    dashboard: str | None = None


@dataclass
class RobotLine:
    """One robot's figures for the summary."""

    tasks_done: int = 0
    distance_m: float = 0.0
    waits: int = 0
    wait_s: float = 0.0
    lost_at_s: float | None = None
    killed_at_s: float | None = None
    exit_status: int | None = None
    stops: int = 0
    peak_rss: str = ""


@dataclass
class FleetResult:
    """What a fleet run did."""

    boxes: int
    delivered: dict[str, str] = field(default_factory=dict)
    contacts: int = 0
    deadlocks: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    planning: str = "individual"
    robots: dict[str, RobotLine] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)
    failure: str | None = None
    scenario_done: bool = False
    #: Wall seconds from the world's start to the last delivery: the simulation itself, without start-up.
    sim_wall_s: float = 0.0
    #: CPU seconds the fleet's processes used (children and the runner itself), start-up included.
    cpu_s: float = 0.0
    #: CPU seconds of every process of the fleet over the simulation itself (Linux; None elsewhere).
    sim_cpu_s: float | None = None

    @property
    def speed(self) -> float:
        """Simulated seconds per wall second while the fleet worked."""
        return self.sim_time_s / self.sim_wall_s if self.sim_wall_s > 0 else 0.0

    @property
    def boxes_per_minute(self) -> float:
        """Boxes delivered per simulated minute."""
        return len(self.delivered) * 60.0 / self.sim_time_s if self.sim_time_s > 0 else 0.0

    @property
    def ok(self) -> bool:
        if self.failure is not None:
            return False
        return self.scenario_done if self.boxes == 0 else len(self.delivered) == self.boxes

    def summary_lines(self) -> list[str]:
        """The summary: the four figures, then one line per robot (tasks done, distance, waits)."""
        lines = [
            f"boxes delivered: {len(self.delivered)}/{self.boxes}",
            f"robot-robot contacts: {self.contacts}",
            f"deadlocks: {self.deadlocks}",
            f"simulated time: {self.sim_time_s:.1f} s",
        ]
        for rid, r in self.robots.items():
            line = (f"{rid}: tasks done {r.tasks_done}, distance {r.distance_m:.1f} m, "
                    f"waits {r.waits} ({r.wait_s:.1f} s)")
            if r.killed_at_s is not None:
                line += f", killed at {r.killed_at_s:.1f} s"
            if r.lost_at_s is not None:
                line += f", lease lapsed at {r.lost_at_s:.1f} s"
            lines.append(line)
        return lines


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to send this child SIGTERM when the runner dies (PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


@dataclass
class _Child:
    name: str
    proc: asyncio.subprocess.Process
    log: Path
    killed_at_s: float | None = None


class _Run:
    """One run's processes, links and bookkeeping."""

    def __init__(self, config: FleetConfig) -> None:
        self.config = config
        self.map = wm.load_map(config.map_name)
        self.layout = FleetLayout.of(self.map, config.robots)
        self.robots = list(self.layout.robots)
        self.manifest = truck_manifest(self.map, config.boxes, config.seed) if config.boxes else ()
        for robot, _t in config.kills:
            if robot not in self.robots:
                raise FleetError(f"--kill: expected one of {', '.join(self.robots)}, found {robot}")
        self.result = FleetResult(config.boxes, planning=config.planning,
                                  robots={rid: RobotLine() for rid in self.robots})
        self.coordinator = Coordinator(self.layout, CoordinatorConfig(planning=config.planning), self.manifest,
                                       config.scenario, self._say)
        self.hub = FleetHub(self.coordinator.snapshot,
                            lambda: [r.text for r in list(self.coordinator.log.records)[-20:]])
        self.coordinator.state.locate = self._node_of
        title = (f"fleet of {config.robots} on {self.map.name}: {config.boxes} boxes, "
                 f"{config.planning} planning")
        self.view: FleetView = make_fleet_view(config.view, self.hub, self.map, self.robots, title)
        self.logs = Path(tempfile.mkdtemp(prefix="fleet-"))
        self.children: dict[str, _Child] = {}
        self.done = asyncio.Event()
        self.final: dict[str, Any] | None = None
        self.final_seen = asyncio.Event()
        self.time_s = 0.0
        self._progress_s = 0.0
        self._last_poses: dict[str, tuple[float, float]] = {}
        self._kills = sorted(config.kills, key=lambda k: k[1])
        self._writer: asyncio.StreamWriter | None = None
        self.started_wall: float | None = None
        self.started_cpu: float | None = None
        self._tasks: list[asyncio.Task[Any]] = []
        limit = config.sim_limit_s
        self.sim_limit_s = limit if limit is not None else 600.0 + 60.0 * max(config.boxes, 1)

    # --- output ----------------------------------------------------------------------
    def _say(self, time_s: float, text: str) -> None:
        line = f"[{time_s:7.2f} s] {text}"
        self.result.events.append(line)
        self.hub.note(time_s, text)
        self.view.line(time_s, text)

    # --- children ---------------------------------------------------------------------
    async def _spawn(self, name: str, args: Sequence[str], stdout_pipe: bool = False) -> _Child:
        log = self.logs / f"{name}.log"
        with log.open("wb") as err:
            proc = await asyncio.create_subprocess_exec(
                sys.executable, *args,
                stdout=asyncio.subprocess.PIPE if stdout_pipe else err, stderr=err,
                stdin=asyncio.subprocess.DEVNULL, start_new_session=True, preexec_fn=_die_with_parent,
                env=dict(os.environ, PYTHONUNBUFFERED="1"),
            )
        child = _Child(name, proc, log)
        self.children[name] = child
        return child

    async def _first_line(self, child: _Child, prefix: str) -> str:
        assert child.proc.stdout is not None
        try:
            line = (await asyncio.wait_for(child.proc.stdout.readline(), STARTUP_TIMEOUT_S)).decode().strip()
        except TimeoutError:
            line = ""
        if not line.startswith(prefix):
            raise FleetError(f"expected the {child.name} to print '{prefix}HOST:PORT', found {line!r}; its log: "
                             f"{child.log.read_text(errors='replace')[-1500:]}")
        self._tasks.append(asyncio.get_running_loop().create_task(self._drain(child)))
        return line[len(prefix):]

    async def _drain(self, child: _Child) -> None:
        assert child.proc.stdout is not None
        with child.log.open("ab") as out:
            while chunk := await child.proc.stdout.read(65536):
                out.write(chunk)

    async def start(self) -> None:
        host, port = await self.coordinator.start("127.0.0.1", 0)
        coordinator = f"{host}:{port}"
        ws = await self._spawn("workstation", ["-m", "workstation", "--host", "127.0.0.1", "--port", "0",
                                               "--planner", "embedded"], stdout_pipe=True)
        world_args = ["-m", "robot.world.server", "--map", self.config.map_name, "--robots", ",".join(self.robots),
                      "--boxes", str(self.config.boxes), "--seed", str(self.config.seed), "--lag",
                      str(self.config.lag), "--period", str(self.config.period_s)]
        if self.config.realtime:
            world_args += ["--realtime", str(self.config.realtime)]
        if self.config.operator:
            world_args.append("--idle-realtime")   # waiting for the operator costs no CPU
        if self.config.render is not None:
            world_args += ["--render", str(self.config.render)]
        if self.config.noise_seed is not None:
            world_args += ["--noise-seed", str(self.config.noise_seed)]
        world = await self._spawn("world", world_args, stdout_pipe=True)
        workstation = await self._first_line(ws, "listening on ")
        self.coordinator.config = CoordinatorConfig(planning=self.config.planning, workstation=workstation)
        await self.coordinator.prepare()       # a joint plan takes no simulated time: made before the world starts
        world_at = await self._first_line(world, "world listening on ")
        reader, self._writer = await asyncio.open_connection(*world_at.rsplit(":", 1))
        self._writer.write(b"SUBSCRIBE\n")
        await self._writer.drain()
        self._tasks.append(asyncio.get_running_loop().create_task(self._watch_world(reader)))
        for rid in self.robots:
            args = ["-m", "robot.fleet.member", "--robot-id", rid, "--fleet", ",".join(self.robots),
                    "--map", self.config.map_name, "--world", world_at, "--coordinator", coordinator,
                    "--workstation", workstation, "--mem-limit", self.config.mem_limit]
            if not self.config.reserve:
                args.append("--no-reserve")
            await self._spawn(rid, args)
        self._say(0.0, f"world {world_at}, workstation {workstation}, coordinator {coordinator}; "
                       f"robots {', '.join(self.robots)} started (logs in {self.logs})")

    def attach(self, attachment: Attachment) -> None:
        """Run ``attachment`` beside the fleet; a failure of it is the run's (said, not raised)."""
        async def guarded() -> None:
            try:
                await attachment(self.hub, self.coordinator)
            except asyncio.CancelledError:
                raise
            except Exception as exc:
                with (self.logs / "runner.log").open("a") as log:
                    traceback.print_exc(file=log)
                self._fail(f"the {getattr(attachment, '__name__', 'attachment')} failed: {exc}")

        self._tasks.append(asyncio.get_running_loop().create_task(guarded()))

    # --- the world's stream ---------------------------------------------------------------
    async def _watch_world(self, reader: asyncio.StreamReader) -> None:
        while line := await reader.readline():
            try:
                message = json.loads(line)
            except ValueError:
                continue
            try:
                await self._on_world(message)
                await asyncio.sleep(0)    # let the robots' messages in between the world's (they may be behind)
            except Exception as exc:  # a bug of ours: end the run and say so, the traceback in the log
                with (self.logs / "runner.log").open("a") as log:
                    traceback.print_exc(file=log)
                self._fail(f"internal error while handling the world's {message.get('type')!r}: {exc!r} "
                           f"(traceback in runner.log)")
                return
        if not self.done.is_set():
            self._fail("the world closed its stream")

    async def _on_world(self, message: dict[str, Any]) -> None:
        kind = message.get("type")
        self.hub.on_world(message)
        if kind == "started":
            self.started_wall = time.perf_counter()
            self.started_cpu = self._fleet_cpu_s()
            self._say(0.0, "the world started: every robot is in")
            await self.coordinator.begin()
        elif kind == "snapshot":
            self.time_s = message["time_s"]
            self._moved(message["robots"])
            await self.coordinator.on_clock(self.time_s)
            await self._kill_due()
            self._check_limits()
            self._check_scenario()
            self.view.refresh()
        elif kind == "box":
            await self._on_box(message)
        elif kind == "contact":
            self.result.contacts += 1
            self._say(message["time_s"], f"contact between {' and '.join(message['robots'])}")
        elif kind == "robot-lost":
            back = f"; {message['returned']} goes back on the truck" if message.get("returned") else ""
            self._say(message["time_s"], f"the world lost {message['robot']}'s link and took it off the floor at "
                                         f"{self._node_of(message['robot']) or 'an unknown node'}{back}")
        elif kind == "final":
            self.final = message
            if message.get("render_error"):
                self._say(self.time_s, message["render_error"])
            self.final_seen.set()

    async def _on_box(self, message: dict[str, Any]) -> None:
        box, place, t = message["box"], message.get("place"), message["time_s"]
        await self.coordinator.on_box(box, place, bool(message.get("arrived")))
        self._progress_s = t
        if message.get("arrived"):
            self._say(t, f"{box} arrived on {place}")
        elif place in self.layout.shelves:
            self.result.delivered[box] = place
            self._say(t, f"{box} delivered on {place} ({len(self.result.delivered)}/{self.config.boxes})")
            if len(self.result.delivered) == self.config.boxes:
                self.result.sim_time_s = t
                self._finished_at()
                self.done.set()
        elif place is None:
            self.result.delivered.pop(box, None)

    def _moved(self, poses: Mapping[str, Mapping[str, float]]) -> None:
        for rid, pose in poses.items():
            here = (pose["x"], pose["y"])
            last = self._last_poses.get(rid)
            if last is None or abs(here[0] - last[0]) + abs(here[1] - last[1]) > 0.01:
                self._last_poses[rid] = here
                self._progress_s = self.time_s

    def _node_of(self, robot: str) -> str | None:
        """The node nearest where the world last saw ``robot`` (the coordinator's ``locate``)."""
        pose = self.hub.last_poses.get(robot) or self.hub.world.get("robots", {}).get(robot)
        if not pose or pose.get("x") is None:
            return None
        x, y = pose["x"], pose["y"]
        return min(self.map.nodes.values(), key=lambda n: (n.x_m - x) ** 2 + (n.y_m - y) ** 2).id

    def _check_scenario(self) -> None:
        if self.config.boxes == 0 and self.config.scenario:
            tasks = self.coordinator.dispatcher.tasks.values()
            queued = any(self.coordinator.scenario.values())
            if tasks and not queued and all(t.state in ("done", "cancelled") for t in tasks):
                self.result.scenario_done = True
                self.result.sim_time_s = self.time_s
                self._finished_at()
                self.done.set()

    def _check_limits(self) -> None:
        if self.done.is_set():
            return
        if self.config.operator:
            if not self._working():
                self._progress_s = self.time_s      # an operator's fleet at rest is not stalled, only idle
        elif self.time_s > self.sim_limit_s:
            self._fail(f"not done after {self.sim_limit_s:.0f} s simulated")
            return
        if self.time_s - self._progress_s > self.config.stall_s:
            self.result.deadlocks += 1
            if self.config.operator:
                self._stall_alert()
            else:
                self._fail(f"stalled: no robot moved and no box came to rest for {self.config.stall_s:.0f} s")
        elif not self.coordinator.live() and self.coordinator.began:
            self._fail("every robot is gone")

    def _stall_alert(self) -> None:
        """An operator's fleet that has stopped is the operator's to mend: alert, and keep running.

        A scenario or a truck run has nobody to move the robot that blocks the others, so there a stall ends
        the run; with an operator the waits are shown (who waits for whom, on which node) and the operator can
        send the holder elsewhere or cancel the waiting task.  One alert per stall: the watch starts again.
        """
        waiting = [r for r in self.coordinator.state.robots.values()
                   if r.waiting_since_s is not None and r.lost_at_s is None]
        who = ", ".join(r.id for r in waiting) or "no robot"
        text = (f"fleet stalled: no robot moved and no box came to rest for {self.config.stall_s:.0f} s "
                f"({who} waiting); move the robot that holds the way, or cancel the waiting task")
        self.coordinator.state.alert("stalled", waiting[0].id if waiting else "fleet", text)
        self._say(self.time_s, text)
        self._progress_s = self.time_s

    def _working(self) -> bool:
        """Whether a task is under way (awarded, announced or waiting for a robot)."""
        return any(t.state in ("pending", "announced", "awarded") for t in self.coordinator.dispatcher.tasks.values())

    def _finished_at(self) -> None:
        if self.started_wall is not None:
            self.result.sim_wall_s = time.perf_counter() - self.started_wall
        now = self._fleet_cpu_s()
        if now is not None and self.started_cpu is not None:
            self.result.sim_cpu_s = now - self.started_cpu

    def _fleet_cpu_s(self) -> float | None:
        """CPU seconds so far of this process and every child still running (from /proc; None without it)."""
        total = time.process_time()
        ticks = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        for child in self.children.values():
            try:
                fields = Path(f"/proc/{child.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                return None
            total += (int(fields[11]) + int(fields[12])) / ticks     # utime and stime
        return total

    def _fail(self, why: str) -> None:
        if self.result.failure is None:
            self.result.failure = why
            self.result.sim_time_s = self.time_s
            self._say(self.time_s, f"giving up: {why}")
        self.done.set()

    async def _kill_due(self) -> None:
        while self._kills and self._kills[0][1] <= self.time_s:
            rid, _t = self._kills.pop(0)
            child = self.children.get(rid)
            if child is not None and child.proc.returncode is None:
                child.proc.kill()
                child.killed_at_s = self.time_s
                self.result.robots[rid].killed_at_s = self.time_s
                self._say(self.time_s, f"{rid} killed (SIGKILL)")

    # --- the end ------------------------------------------------------------------------
    async def wait(self) -> None:
        await self.done.wait()

    async def finish(self) -> None:
        """The robots stop what they do (STOP) and end (SHUTDOWN), then the world gives its final figures and stops.

        SHUTDOWN alone lets a robot finish its current job first: one driving home after the last delivery
        kept the run waiting; STOP ends that job at once, so every member exits promptly and says its
        figures (its peak RSS among them).  ``_SHUTDOWN_WAIT_S`` only bounds a robot that never answers.
        """
        self.coordinator.retire()
        live = self.coordinator.live()
        await asyncio.gather(*(self._stop_member(record.id, record.peer) for record in live if record.peer))
        members = [c for name, c in self.children.items() if name in self.robots]
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(asyncio.gather(*(c.proc.wait() for c in members)), _SHUTDOWN_WAIT_S)
        if self._writer is not None and not self._writer.is_closing():
            finish = {"op": "finish", "time_s": self.result.sim_time_s or self.time_s}  # the picture: the summary's
            self._writer.write(json.dumps(finish).encode("utf-8") + b"\n")
            with contextlib.suppress(Exception):
                await self._writer.drain()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.final_seen.wait(), _SHUTDOWN_WAIT_S)

    async def _stop_member(self, rid: str, peer: Peer) -> None:
        """STOP (answered once the robot stands), then SHUTDOWN; a robot gone meanwhile is no matter."""
        with contextlib.suppress(Exception):
            await peer.request(request("STOP", id=self.coordinator.next_id(), sender=speech.COORDINATOR,
                                       receiver=rid), _SHUTDOWN_WAIT_S)
        with contextlib.suppress(Exception):
            await peer.send(request("SHUTDOWN", id=self.coordinator.next_id(), sender=speech.COORDINATOR,
                                    receiver=rid))

    def collect(self) -> None:
        """Fill the result in from the world's final figures and the coordinator's records."""
        r = self.result
        r.deadlocks += self.coordinator.table.deadlocks
        r.planning = self.coordinator.planning_used
        final = self.final or {}
        for rid, line in r.robots.items():
            record = self.coordinator.robots[rid]
            line.tasks_done, line.waits, line.wait_s = record.tasks_done, record.waits, record.wait_s
            line.lost_at_s = record.lost_at_s
            line.stops = int(record.status.get("stops") or 0)
            line.distance_m = float(final.get("robots", {}).get(rid, {}).get("distance_m", 0.0))
            child = self.children.get(rid)
            if child is not None:
                line.exit_status = child.proc.returncode
                text = child.log.read_text(errors="replace") if child.log.exists() else ""
                for row in text.splitlines():
                    if row.startswith(f"{rid}: peak RSS "):
                        line.peak_rss = row[len(f"{rid}: peak RSS "):]
        if final:
            r.contacts = max(r.contacts, len(final.get("contacts", [])))
            r.delivered = {b: p for b, p in final.get("delivered", {}).items() if b in dict(self.manifest)} \
                if self.manifest else r.delivered

    async def stop_children(self) -> None:
        """Stop and reap every child still running: SIGTERM, then SIGKILL after a grace period."""
        running = [c for c in self.children.values() if c.proc.returncode is None]
        for child in running:
            with contextlib.suppress(ProcessLookupError):
                child.proc.terminate()
        try:
            await asyncio.wait_for(asyncio.gather(*(c.proc.wait() for c in running)), 5.0)
        except TimeoutError:
            for child in running:
                if child.proc.returncode is None:
                    with contextlib.suppress(ProcessLookupError):
                        child.proc.kill()
            await asyncio.gather(*(c.proc.wait() for c in running))

    async def close(self) -> None:
        await cancel_and_wait(self._tasks)
        if self._writer is not None:
            self._writer.close()
        await self.coordinator.close()

    def tails(self) -> str:
        """The end of every child's log, for a run that failed."""
        parts = []
        for child in self.children.values():
            text = child.log.read_text(errors="replace") if child.log.exists() else ""
            parts.append(f"--- {child.name} (exit {child.proc.returncode}) ---\n{text[-1200:]}")
        return "\n".join(parts)


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have been reaped."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


async def run_fleet(config: FleetConfig, attach: Attachment | None = None) -> FleetResult:
    """Run one fleet to its end and return what it did; every child is gone when it returns."""
    if config.boxes == 0 and not config.scenario and not config.operator:
        raise FleetError("expected boxes to deliver or a scenario of tasks, found neither")
    run = _Run(config)
    wall0 = time.perf_counter()
    cpu0 = _cpu_s()
    run.view.start()
    try:
        await run.start()
        if attach is not None:
            run.attach(attach)
        try:
            await asyncio.wait_for(run.wait(), None if config.operator else config.wall_limit_s)
        except TimeoutError:
            run._fail(f"not done after {config.wall_limit_s:.0f} s of wall time")
        await run.finish()
        run.collect()
    finally:
        run.view.stop()
        await run.stop_children()
        await run.close()
        run.result.wall_time_s = time.perf_counter() - wall0
        run.result.cpu_s = _cpu_s() - cpu0
        if not run.result.ok:
            run.result.events.append(run.tails())
        if config.keep_logs is not None:
            shutil.copytree(run.logs, config.keep_logs, dirs_exist_ok=True)
        shutil.rmtree(run.logs, ignore_errors=True)
    return run.result
