"""The robot of a fleet-member process: INTERRAP's layers over a link to the world, in a fleet.

Built by :mod:`robot.fleet.member` once the memory cap is in force (this
module is what pulls in the robot's layers).  Its World Interface is a
:class:`~robot.world.remote.RemoteInterface`; its CPL is the single robot's
for REQUEST TASK, BLOCKLOC, SIGNAL and SHUTDOWN, with the fleet's bidder
(:mod:`robot.cpl.contract`) and route reservations
(:mod:`robot.cpl.reservations`) beside it.  Between jobs it keeps ticking,
standing still, so that the world's time goes on for the other robots.
"""

from __future__ import annotations

import asyncio
import itertools
import sys
from collections.abc import Coroutine, Sequence
from dataclasses import dataclass, field

import warehouse_maps as wm
from clamr import Message, Performative, to_plain

from ..bbl.status import ReactiveStop
from ..comms import Incoming, LinkConfig, MessageLog, Peer, WorkstationLink, parse_address
from ..cpl import Job
from ..cpl import fleet_speech as speech
from ..cpl.complex import kind_of
from ..cpl.contract import ContractNet
from ..cpl.fleet_layout import FleetLayout
from ..cpl.outcome import Outcome, answer_for
from ..cpl.reservations import RouteReservations
from ..errors import CommsError, RobotError
from ..layers import LayerOptions, build_layers
from ..lpl.job import JobEvent, JobReport
from ..lpl.layer import PlanOutcome
from ..lpl.library import PlanLibrary
from ..lpl.onboard import domain_task_names
from ..lpl.provider import WorkstationPlanner
from ..lpl.request import PlanRequest
from ..lpl.terms import Atom, Step, format_atom
from ..lpl.translate import StepPobs
from ..stopping import cancel_and_wait
from ..world.remote import RemoteInterface
from .member import MemberConfig

__all__ = ["FleetMember", "GivenPlans"]


class FleetMember:
    """One robot of the fleet: build it, ``await run()``, ``await close()``."""

    def __init__(self, config: MemberConfig) -> None:
        self.config = config
        self.robot = config.robot_id.lower()
        self.map = wm.load_map(config.map_name)
        self.layout = FleetLayout(self.map, config.fleet)
        host, _, port = config.world.rpartition(":")
        self.remote = RemoteInterface(self.robot, host, int(port))
        self.log = MessageLog(keep=50)
        self.inbox: asyncio.Queue[Incoming] = asyncio.Queue()
        self.ws = (WorkstationLink(config.workstation, self.robot, LinkConfig(give_up_after_s=config.give_up_after_s),
                                   self.log, self.inbox, self.note) if config.workstation else None)
        self.given = GivenPlans(WorkstationPlanner(self.ws) if self.ws else None)
        options = LayerOptions(
            self.robot, config.domain, config.bindings_path, self.note, self._on_event,
            ticks_per_yield=5,
            cargo_from_map=False,                       # the fleet's boxes come off the truck, not the map
            avoid=self.layout.avoid(self.robot),        # never through another's home
            before_plan=self._secure_route if config.reserve else None,
        )
        layers = build_layers(self.map, self.remote, PlanLibrary(None, 8, None), self.given, None, options)
        self.bbl, self.lpl, self.runner, self.cpl = layers.bbl, layers.lpl, layers.runner, layers.cpl
        self.peer: Peer | None = None
        self._ids = itertools.count(1)
        self.reservations = RouteReservations(self.robot, self.lpl, self.bbl, lambda: self.peer, self.next_id,
                                              self.note, self.runner.check_stop)
        self.contract = ContractNet(self.robot, self.layout, self.lpl.world, self.reservations,
                                    self._idle, self.next_id, self.note, lambda: domain_task_names(config.domain),
                                    config.domain)
        self.busy = False
        self.jobs_done = 0
        self.jobs_failed = 0
        self.jobs_cancelled = 0
        self.stops = 0
        self.task_id: str | None = None
        self._step: StepPobs | None = None
        self._step_text = ""
        self._step_index = 0
        self._step_total = 0
        self._pob: str | None = None
        self._plan: list[tuple[str, ...]] = []
        self._plan_told = True
        self._status_every = 1
        self._tasks: set[asyncio.Task[None]] = set()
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

    async def _secure_route(self, plan: PlanOutcome) -> None:
        """Before a plan runs: its whole route reserved at the coordinator (``--reserve``)."""
        await self.reservations.secure(plan)

    def _spawn(self, coro: Coroutine[object, object, None]) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._ended)

    def _ended(self, task: asyncio.Task[None]) -> None:
        """A background task (a STATUS, the workstation's connection) ended: say so if it failed, never silently."""
        self._tasks.discard(task)
        if not task.cancelled() and task.exception() is not None:
            self.note(f"internal error in a background task: {task.exception()!r}")

    # --- events from the job runner -------------------------------------------------------
    def _on_event(self, event: JobEvent) -> None:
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
            if event.kind == "plan" and isinstance(event.data, PlanOutcome):
                self._plan, self._plan_told = [tuple(p.lower() for p in step) for step in event.data.steps], False
            self.note(event.text)

    def _on_tick(self, tick: int) -> None:
        if tick % self._status_every == 0:
            self._spawn(self.send_status())

    def status(self) -> dict[str, object]:
        world = self.lpl.world
        out: dict[str, object] = {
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
            "cancelled": self.jobs_cancelled,
            "held": [r for r in self.reservations.reserved() if "~" not in r],   # its nodes (tracks join them)
            "queue": self._queue(),
        }
        if not self._plan_told:       # the plan goes once, with the STATUS after it changed (the coordinator keeps it)
            out["plan"], self._plan_told = list(self._plan), True
        return out

    def _queue(self) -> list[str]:
        """The jobs waiting behind the running one: their task ids (or tasks)."""
        jobs = [*self.cpl.control.queued(), *self.contract.ready, *(job for _signal, job in self.contract.held)]
        names = []
        for job in jobs:
            message = job.origin.message if job.origin is not None else None
            ident = message.param("task-id") if isinstance(message, Message) else None
            names.append(str(to_plain(ident)).lower() if ident is not None
                         else " ".join(format_atom(t).lower() for t in job.tasks))
        return names

    async def send_status(self) -> None:
        if self.peer is None or self.peer.closed:
            return
        try:
            await self.peer.send(speech.status(self.status(), sender=self.robot))
        except RobotError as exc:
            self.note(f"could not send STATUS: {exc}")

    # --- the run ----------------------------------------------------------------------------
    async def run(self) -> int:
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
        cancelled = f", cancelled {self.jobs_cancelled}" if self.jobs_cancelled else ""
        print(f"{self.robot}: tasks done {self.jobs_done}, failed {self.jobs_failed}{cancelled}, waits "
              f"{self.reservations.waits.count} ({self.reservations.waits.total_s:.1f} s), offers "
              f"{len(self.contract.bids)} ({sum(b.won for b in self.contract.bids)} won), reactive stops {self.stops}",
              flush=True)
        return 0

    async def _connect_workstation(self) -> None:
        assert self.ws is not None
        try:
            await self.ws.connect()
        except CommsError as exc:
            self.note(f"workstation not reachable yet: {exc}")

    def _next_job(self) -> Job | None:
        if self.contract.ready:
            return self.contract.ready.popleft()
        try:
            return self.cpl.jobs.get_nowait()
        except asyncio.QueueEmpty:
            return None

    async def _run_job(self, job: Job) -> None:
        origin = job.origin
        message = origin.message if origin is not None and isinstance(origin.message, Message) else None
        task_id = message.param("task-id") if message is not None else None
        self.task_id = str(to_plain(task_id)).lower() if task_id is not None else None
        self.reservations.task_id = self.task_id or ""
        plan = message.param("plan") if message is not None else None
        if isinstance(plan, tuple):
            steps = [to_plain(step) for step in plan]
            self.given.put(job.tasks, [tuple(str(p).upper() for p in s) for s in steps if isinstance(s, tuple)])
        self.busy = self.cpl.status.busy = True
        try:
            # While it runs, a peer's STOP or CANCEL reaches the job through job.stop (robot.cpl.control).
            async with self.cpl.control.running(job):
                if job.work is not None:
                    report = await self._refuse_work(job)
                else:
                    report = await self.runner.run(list(job.tasks), job.stop)
                self._step, self._pob = None, None
                if self.config.reserve:
                    await self.reservations.release_all()   # a cancelled job gives its route back too
                self._count(report)
                await self.cpl.report_done(job, report)
        finally:
            self.busy = self.cpl.status.busy = False
            self._step, self._pob = None, None
            self._plan, self._plan_told = [], False
        self.task_id = None
        await self.send_status()

    def _count(self, report: JobReport) -> None:
        if report.ok:
            self.jobs_done += 1
            self.cpl.status.jobs_done += 1
        elif report.cancelled:
            self.jobs_cancelled += 1
            self.cpl.status.jobs_cancelled += 1
        else:
            self.jobs_failed += 1
            self.cpl.status.jobs_failed += 1

    async def _refuse_work(self, job: Job) -> JobReport:
        """A peer's action request, sequence or conditional: refused, since it would drive an unreserved route."""
        assert job.work is not None
        report = JobReport(job.tasks)
        report.failure = ("a fleet member drives only tasks, whose routes it reserves first; action requests, "
                          "SEQUENCE and CONDITIONAL are for a robot on its own")
        if job.origin is not None:
            outcome = Outcome(kind_of(job.work), job.work.message.id).fail(report.failure, "not-in-a-fleet")
            try:
                await job.origin.peer.send(answer_for(job.origin.message, outcome, id=self.cpl.next_id(),
                                                      sender=self.robot))
            except CommsError as exc:
                self.note(f"could not answer {job.origin.peer.name}: {exc}")
        return report

    async def _dispatch(self) -> None:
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
        await cancel_and_wait([*self._tasks, self._dispatcher])
        self.remote.close()
        if self.peer is not None:
            await self.peer.close()
        if self.ws is not None:
            await self.ws.close()


@dataclass
class GivenPlans:
    """The LPL's plan provider in a fleet: the joint plan's steps for a task, else the workstation."""

    workstation: WorkstationPlanner | None
    plans: dict[tuple[Atom, ...], tuple[Step, ...]] = field(default_factory=dict)

    def put(self, tasks: Sequence[Atom], steps: Sequence[Step]) -> None:
        self.plans[tuple(tasks)] = tuple(steps)

    async def plan(self, request: PlanRequest) -> tuple[Step, ...]:
        given = self.plans.pop(tuple(request.tasks), None)
        if given is not None:
            return given
        if self.workstation is None:
            raise CommsError("no workstation configured")
        return await self.workstation.plan(request)
