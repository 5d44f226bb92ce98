"""The robot process: INTERRAP's layers put together and run as one agent.

World Interface (pymunk world + comms), BBL, LPL and CPL share one asyncio
loop.  Jobs come from the command line and from peers (through the CPL);
each job ends with the same summary.  Messages keep flowing while POBs run
because the job runner yields to the loop every few control periods.
"""

from __future__ import annotations

import asyncio
import ssl
from collections.abc import Callable, Sequence
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

import warehouse_maps as wm
from clamr.auth import TokenTable

from .comms import Incoming, LinkConfig, MessageLog, PeerServer, WorkstationLink
from .cpl import Job, WorkExecutor
from .errors import CommsError
from .layers import LayerOptions, build_layers
from .lpl.job import JobEvent, JobReport
from .lpl.library import PlanLibrary
from .lpl.onboard import OnboardPlanner, ShopValidator
from .lpl.provider import WorkstationPlanner
from .lpl.terms import Atom
from .stopping import cancel_and_wait
from .world import NoiseConfig, World, WorldConfig

__all__ = ["AgentConfig", "RobotAgent", "JobOutcome"]


@dataclass(frozen=True)
class AgentConfig:
    """Everything the robot process needs to know at start-up."""

    map_name: str = "forklift"
    robot_id: str = "robot1"
    workstation: str | None = None
    library_path: Path | None = None
    library_capacity: int = 32
    validate_library: bool = True
    onboard_fallback: bool = False
    listen: str | None = None
    realtime_factor: float | None = None
    noise_seed: int | None = None
    domain: str = "forklift"
    #: The domain's binding file (which operator becomes which POBs); None: the one shipped for ``domain``.
    bindings_path: Path | None = None
    link: LinkConfig = field(default_factory=LinkConfig)
    #: TLS and tokens on the --listen port (None: plain and open, as in the paper).
    listen_tls: ssl.SSLContext | None = None
    listen_tokens: TokenTable | None = None


@dataclass(frozen=True)
class JobOutcome:
    number: int
    job: Job
    report: JobReport


class RobotAgent:
    """One robot: build it, ``start()``, ``run_job()`` or ``serve()``, ``close()``."""

    def __init__(
        self,
        config: AgentConfig,
        on_event: Callable[[JobEvent], None] | None = None,
        notify: Callable[[str], None] | None = None,
    ) -> None:
        self.config = config
        self.notify = notify or (lambda text: None)
        self.map = wm.load_map(config.map_name)
        noise = NoiseConfig.typical(seed=config.noise_seed) if config.noise_seed is not None else NoiseConfig.off()
        self.world = World(self.map, robot_id=config.robot_id, config=WorldConfig(noise=noise))
        self.log = MessageLog()
        self.inbox: asyncio.Queue[Incoming] = asyncio.Queue()
        self.link = (
            WorkstationLink(config.workstation, config.robot_id, config.link, self.log, self.inbox, self.notify)
            if config.workstation
            else None
        )
        library = PlanLibrary(
            config.library_path,
            config.library_capacity,
            ShopValidator() if config.validate_library else None,
        )
        options = LayerOptions(config.robot_id, config.domain, config.bindings_path, self.notify, on_event,
                               config.realtime_factor)
        layers = build_layers(self.map, self.world.interface, library,
                              WorkstationPlanner(self.link) if self.link else None,
                              OnboardPlanner() if config.onboard_fallback else None, options)
        self.bbl, self.lpl, self.runner, self.cpl = layers.bbl, layers.lpl, layers.runner, layers.cpl
        # A peer's action requests, sequences and conditionals run through the same job runner.
        self.executor = WorkExecutor(self.runner, config.robot_id, self.cpl.next_id, self.notify)
        self.server: PeerServer | None = None
        self.outcomes: list[JobOutcome] = []
        self._dispatcher: asyncio.Task[None] | None = None
        self._connector: asyncio.Task[None] | None = None

    async def start(self) -> tuple[str, int] | None:
        """Start the inbox dispatcher, the peer listener and the first connection attempt."""
        self._dispatcher = asyncio.get_running_loop().create_task(self._dispatch(), name="robot-inbox")
        if self.link is not None:
            # "Both ... try to establish a connection to one another" at start-up;
            # a failure here is not fatal: requests retry with backoff.
            self._connector = asyncio.get_running_loop().create_task(self._connect_early(), name="robot-connect")
        if self.config.listen:
            from .comms import parse_address

            host, port = parse_address(self.config.listen)
            self.server = PeerServer(host, port, self.log, self.inbox, tls=self.config.listen_tls,
                                     tokens=self.config.listen_tokens, name=self.config.robot_id)
            return await self.server.start()
        return None

    async def _connect_early(self) -> None:
        assert self.link is not None
        with suppress(CommsError):
            await self.link.connect()

    async def _dispatch(self) -> None:
        while True:
            incoming = await self.inbox.get()
            await self.cpl.handle(incoming)

    async def run_job(self, tasks: Sequence[Atom], job: Job | None = None) -> JobOutcome:
        """Run one job to its end and remember its report."""
        job = job or Job(tuple(tasks))
        self.cpl.status.busy = True
        try:
            # While it runs, a peer's STOP or CANCEL reaches the job through job.stop.
            async with self.cpl.control.running(job):
                if job.work is not None:
                    report = await self.executor.run(job)
                else:
                    report = await self.runner.run(list(job.tasks), job.stop)
                self._count(report)
                await self.cpl.report_done(job, report)
        finally:
            self.cpl.status.busy = False
        outcome = JobOutcome(len(self.outcomes) + 1, job, report)
        self.outcomes.append(outcome)
        return outcome

    def _count(self, report: JobReport) -> None:
        status = self.cpl.status
        status.library_size = len(self.lpl.library)
        if report.ok:
            status.jobs_done += 1
        elif report.cancelled:
            status.jobs_cancelled += 1
        else:
            status.jobs_failed += 1

    async def serve(
        self,
        on_outcome: Callable[[JobOutcome], None],
        idle_exit_s: float | None = None,
    ) -> None:
        """Run jobs from peers until SHUTDOWN (or ``idle_exit_s`` with nothing to do)."""
        while not self.cpl.shutdown_requested.is_set():
            getter = asyncio.ensure_future(self.cpl.jobs.get())
            stopper = asyncio.ensure_future(self.cpl.shutdown_requested.wait())
            done, _ = await asyncio.wait(
                {getter, stopper}, timeout=idle_exit_s, return_when=asyncio.FIRST_COMPLETED
            )
            stopper.cancel()
            if getter not in done:
                await cancel_and_wait([getter])
                if not done and not self.cpl.waiting:
                    return  # idle for idle_exit_s with nothing pending
                continue
            job = getter.result()
            on_outcome(await self.run_job(job.tasks, job))

    async def close(self) -> None:
        await cancel_and_wait([self._dispatcher, self._connector])
        if self.server is not None:
            await self.server.close()
        if self.link is not None:
            await self.link.close()
