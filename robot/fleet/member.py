"""A fleet member: one robot process, memory-capped, whose body is in the world process.

``python -m robot.fleet.member --robot-id robot2 --fleet robot1,robot2 --world H:P --coordinator H:P --workstation H:P``

The robot is the single-robot agent's INTERRAP layers (BBL, LPL, CPL) with
a World Interface that is a link to the world (:mod:`robot.world.remote`)
and a Cooperative Planning Layer that works with the fleet's coordinator:
it bids on announced tasks (:mod:`robot.cpl.contract`), reserves its
routes (:mod:`robot.cpl.reservations`), reports its STATUS (its lease) and
carries out the tasks it is given, planning them with the workstation or
with the steps of the joint plan they came with.  Between jobs it keeps
ticking, standing still, so that the world's time goes on for the others.

Exit status: 0 after the coordinator's SHUTDOWN, 1 when a link is lost,
2 for bad input, 3 out of memory under the cap.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..caps import DEFAULT_MEM_LIMIT_BYTES, apply_memory_cap, format_mib, parse_size, peak_rss_bytes
from ..errors import ResourceCapError, RobotError

__all__ = ["MemberConfig", "main", "build_parser"]

THREAD_STACK_BYTES = 512 * 1024


@dataclass(frozen=True)
class MemberConfig:
    robot_id: str
    fleet: tuple[str, ...]
    world: str
    coordinator: str
    workstation: str | None = None
    map_name: str = "warehouse"
    domain: str = "fleet"
    bindings_path: Path | None = None
    reserve: bool = True
    status_every_s: float = 0.5
    view: str = "plain"
    give_up_after_s: float = 20.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m robot.fleet.member",
                                description="One robot of a fleet: its body in the world process, its mind here.")
    p.add_argument("--robot-id", required=True)
    p.add_argument("--fleet", required=True, help="comma-separated ids of every robot in the fleet (their homes)")
    p.add_argument("--world", required=True, metavar="HOST:PORT", help="the world process")
    p.add_argument("--coordinator", required=True, metavar="HOST:PORT", help="the fleet's coordinator")
    p.add_argument("--workstation", metavar="HOST:PORT", help="the planning workstation")
    p.add_argument("--map", default="warehouse")
    p.add_argument("--domain", default="fleet")
    p.add_argument("--bindings", type=Path, metavar="FILE", help="the domain's binding file (default: shipped one)")
    p.add_argument("--mem-limit", default=None, metavar="SIZE", help="address-space cap (default 128M; 'none')")
    p.add_argument("--no-reserve", action="store_true",
                   help="drive without reserving routes (for experiments: robots then meet head-on)")
    p.add_argument("--view", choices=("plain", "quiet"), default="plain", help="progress lines on stderr")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        limit = None if (args.mem_limit or "").lower() in ("none", "off") else (
            parse_size(args.mem_limit) if args.mem_limit else DEFAULT_MEM_LIMIT_BYTES)
        threading.stack_size(THREAD_STACK_BYTES)
        cap = apply_memory_cap(limit)
    except ResourceCapError as exc:
        print(f"{args.robot_id}: error: {exc}", file=sys.stderr)
        return 2
    config = MemberConfig(args.robot_id, tuple(r for r in args.fleet.split(",") if r), args.world, args.coordinator,
                          args.workstation, args.map, args.domain, args.bindings, not args.no_reserve,
                          view=args.view)
    try:
        status = asyncio.run(_run(config))
    except MemoryError:
        print(f"{config.robot_id}: error: out of memory under the {format_mib(cap.soft_bytes)} cap", file=sys.stderr)
        return 3
    except RobotError as exc:
        print(f"{config.robot_id}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print(f"{config.robot_id}: peak RSS {format_mib(peak_rss_bytes())} (address-space cap "
          f"{format_mib(cap.soft_bytes)})", flush=True)
    return status


async def _run(config: MemberConfig) -> int:
    member = FleetMember(config)
    try:
        return await member.run()
    finally:
        await member.close()


class FleetMember:
    """The robot of one fleet-member process (built under the memory cap: imports happen here)."""

    def __init__(self, config: MemberConfig) -> None:
        import warehouse_maps as wm

        from ..bbl import BehaviourLayer
        from ..comms import LinkConfig, MessageLog, WorkstationLink
        from ..cpl import CooperativePlanningLayer
        from ..cpl.contract import ContractNet
        from ..cpl.reservations import RouteReservations
        from ..lpl.bindings import load_bindings
        from ..lpl.job_runner import JobRunner
        from ..lpl.layer import LocalPlanningLayer
        from ..lpl.library import PlanLibrary
        from ..lpl.onboard import domain_task_names
        from ..lpl.provider import WorkstationPlanner
        from ..world.remote import RemoteInterface
        from .layout import FleetLayout

        self.config = config
        self.robot = config.robot_id.lower()
        self.map = wm.load_map(config.map_name)
        self.layout = FleetLayout(self.map, config.fleet)
        host, _, port = config.world.rpartition(":")
        self.remote = RemoteInterface(self.robot, host, int(port))
        self.bbl = BehaviourLayer(self.remote)
        self.log = MessageLog(keep=50)
        self.inbox: asyncio.Queue[Any] = asyncio.Queue()
        self.ws = (WorkstationLink(config.workstation, self.robot, LinkConfig(give_up_after_s=config.give_up_after_s),
                                   self.log, self.inbox) if config.workstation else None)
        self.given = GivenPlans(WorkstationPlanner(self.ws) if self.ws else None)
        bindings = load_bindings(config.bindings_path, config.domain) if config.bindings_path else None
        self.lpl = LocalPlanningLayer(self.map, self.robot, PlanLibrary(None, 8, None), self.given, None,
                                      config.domain, self.note, bindings=bindings)
        self.lpl.world.cargo.clear()      # the fleet's boxes come off the truck, not the map
        self.lpl.translator.blocked |= set(self.layout.avoid(self.robot))   # never through another's home
        self.runner = JobRunner(self.lpl, self.bbl, self._on_event)
        self.runner.ticks_per_yield = 5
        self.cpl = CooperativePlanningLayer(self.robot, self.lpl.world, self._world_changed, self.note, config.domain)
        self.peer: Any = None
        self._ids = itertools.count(1)
        self.reservations = RouteReservations(self.robot, self.lpl, self.bbl, lambda: self.peer, self.next_id,
                                              self.note)
        if config.reserve:
            self.runner.before_plan = self.reservations.secure
        self.contract = ContractNet(self.robot, self.layout, self.lpl.world, self.reservations,
                                    self._idle, self.next_id, self.note, lambda: domain_task_names(config.domain),
                                    config.domain)
        self.busy = False
        self.jobs_done = 0
        self.jobs_failed = 0
        self.stops = 0
        self.task_id: str | None = None
        self._step: Any = None
        self._step_text = ""
        self._step_index = 0
        self._step_total = 0
        self._pob: str | None = None
        self._status_every = 1
        self._tasks: set[asyncio.Task[Any]] = set()
        self._dispatcher: asyncio.Task[None] | None = None

    # --- small things -------------------------------------------------------------------
    def next_id(self) -> str:
        digits = "".join(ch for ch in self.robot if ch.isdigit()) or "0"
        return f"m{digits}-{next(self._ids)}"

    def note(self, text: str) -> None:
        if self.config.view != "quiet":
            now = self.remote.time_s() if self.remote.ticks else 0.0
            print(f"[{now:7.2f} s] {self.robot}: {text}", file=sys.stderr, flush=True)

    def _idle(self) -> bool:
        return not self.busy and self.cpl.jobs.empty()

    def _world_changed(self) -> None:
        self.runner.world_version += 1

    def _spawn(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    # --- events from the job runner -------------------------------------------------------
    def _on_event(self, event: Any) -> None:
        from ..bbl.status import ReactiveStop
        from ..lpl.translate import StepPobs

        if event.kind == "step" and isinstance(event.data, StepPobs):
            self._step = event.data
            self._step_text, self._step_index, self._step_total = event.text, event.step_index, event.step_total
        elif event.kind == "pob":
            self._pob = event.text
        elif event.kind == "pob-done":
            step = self._step
            index = getattr(event.data, "index", -1)
            if step is not None and 0 <= index < len(step.pobs):
                self.reservations.passed(step.pobs[index])
        elif event.kind == "note":
            self._step = None      # a POB failed: what runs next is a recovery, outside the plan's route
            self.note(event.text)
        elif event.kind == "bbl" and isinstance(event.data, ReactiveStop):
            self.stops += 1
            self.note(f"reactive stop: something {event.data.range_m:.3f} m ahead")
        elif event.kind in ("plan", "replan"):
            self.note(event.text)

    def _on_tick(self, tick: int) -> None:
        if tick % self._status_every == 0:
            self._spawn(self.send_status())

    def status(self) -> dict[str, object]:
        world = self.lpl.world
        return {
            "time-s": round(self.remote.time_s(), 3) if self.remote.ticks else 0.0,
            "at": world.pose.node,
            "heading": world.pose.heading,
            "holding": world.holding.lower(),
            "task": self.task_id,
            "step": self._step_index + 1 if self.busy else 0,
            "steps": self._step_total if self.busy else 0,
            "doing": [part.lower() for part in self._step.step] if self.busy and self._step is not None else None,
            "pob": self.bbl.current or (self._pob if self.busy else None),
            "waiting": list(self.reservations.waits.blocked_by) if self.reservations.waiting else None,
            "stops": self.stops,
            "done": self.jobs_done,
            "failed": self.jobs_failed,
            "held": [r for r in self.reservations.reserved() if "~" not in r],   # its nodes (tracks join them)
        }

    async def send_status(self) -> None:
        from ..fleet import speech

        if self.peer is None or self.peer.closed:
            return
        try:
            await self.peer.send(speech.status(self.status(), sender=self.robot))
        except RobotError as exc:
            self.note(f"could not send STATUS: {exc}")

    # --- the run ----------------------------------------------------------------------------
    async def run(self) -> int:
        from ..comms import Peer, parse_address
        from ..errors import CommsError

        host, port = parse_address(self.config.coordinator)
        try:
            reader, writer = await asyncio.open_connection(host, port)
        except OSError as exc:
            raise CommsError(f"expected the coordinator at {self.config.coordinator}, found none ({exc})") from exc
        self.peer = Peer.over(reader, writer, "coordinator", self.log, self.inbox)
        self._dispatcher = asyncio.get_running_loop().create_task(self._dispatch(), name="member-inbox")
        await self.send_status()                  # this is how the coordinator learns the robot is here
        if self.ws is not None:
            self._spawn(self._connect_workstation())
        self.remote.connect()                     # blocks until every robot has said hello to the world
        self._status_every = max(1, round(self.config.status_every_s / self.remote.dt_s))
        self.remote.on_tick = self._on_tick
        self.note(f"in the world at {self.lpl.world.pose.node}, facing {self.lpl.world.pose.heading}")
        await self.send_status()
        while not self.cpl.shutdown_requested.is_set():
            if self.peer.closed:
                self.note("the coordinator has gone")
                return 1
            job = self._next_job()
            if job is not None:
                await self._run_job(job)
                continue
            self.bbl.tick()                       # stand still; time goes on for the others
            await asyncio.sleep(0)
        self.note(f"shutting down: {self.jobs_done} tasks done, {self.jobs_failed} failed")
        await self.send_status()
        print(f"{self.robot}: tasks done {self.jobs_done}, failed {self.jobs_failed}, waits "
              f"{self.reservations.waits.count} ({self.reservations.waits.total_s:.1f} s), offers "
              f"{len(self.contract.bids)} ({sum(b.won for b in self.contract.bids)} won), reactive stops {self.stops}",
              flush=True)
        return 0

    async def _connect_workstation(self) -> None:
        from ..errors import CommsError

        assert self.ws is not None
        try:
            await self.ws.connect()
        except CommsError as exc:
            self.note(f"workstation not reachable yet: {exc}")

    def _next_job(self) -> Any:
        if self.contract.ready:
            return self.contract.ready.popleft()
        try:
            return self.cpl.jobs.get_nowait()
        except asyncio.QueueEmpty:
            return None

    async def _run_job(self, job: Any) -> None:
        from clamr import to_plain

        origin = job.origin
        message = origin.message if origin is not None else None
        task_id = message.param("task-id") if message is not None else None
        self.task_id = str(to_plain(task_id)).lower() if task_id is not None else None
        self.reservations.task_id = self.task_id or ""
        plan = message.param("plan") if message is not None else None
        if isinstance(plan, tuple):
            steps = [to_plain(step) for step in plan]
            self.given.put(job.tasks, [tuple(str(p).upper() for p in s) for s in steps if isinstance(s, tuple)])
        self.busy = True
        try:
            report = await self.runner.run(list(job.tasks))
        finally:
            self.busy = False
            self._step, self._pob = None, None
        if self.config.reserve:
            await self.reservations.release_all()
        if report.ok:
            self.jobs_done += 1
        else:
            self.jobs_failed += 1
        await self.cpl.report_done(job, report)
        self.task_id = None
        await self.send_status()

    async def _dispatch(self) -> None:
        from clamr import Message, Performative

        while True:
            incoming = await self.inbox.get()
            message = incoming.message
            if self.contract.takes(message):
                await self.contract.handle(incoming)
                continue
            if isinstance(message, Message) and message.performative is Performative.INFORM \
                    and message.action_name == "SIGNAL":
                self.contract.signal(message)
            await self.cpl.handle(incoming)

    async def close(self) -> None:
        import contextlib

        for task in [*self._tasks, *([self._dispatcher] if self._dispatcher else [])]:
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
        self.remote.close()
        if self.peer is not None:
            await self.peer.close()
        if self.ws is not None:
            await self.ws.close()


@dataclass
class GivenPlans:
    """The LPL's plan provider in a fleet: the joint plan's steps for a task, else the workstation."""

    workstation: Any
    plans: dict[tuple[tuple[str, ...], ...], tuple[tuple[str, ...], ...]] = field(default_factory=dict)
    on_plan: Callable[[str], None] | None = None

    def put(self, tasks: Sequence[tuple[str, ...]], steps: Sequence[tuple[str, ...]]) -> None:
        self.plans[tuple(tuple(t) for t in tasks)] = tuple(tuple(s) for s in steps)

    async def plan(self, request: Any) -> tuple[tuple[str, ...], ...]:
        given = self.plans.pop(tuple(tuple(t) for t in request.tasks), None)
        if given is not None:
            return given
        if self.workstation is None:
            from ..errors import CommsError

            raise CommsError("no workstation configured")
        steps: tuple[tuple[str, ...], ...] = await self.workstation.plan(request)
        return steps


if __name__ == "__main__":
    raise SystemExit(main())
