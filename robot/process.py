"""The robot process behind the CLI: build the agent, run the jobs, print summaries."""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
from collections.abc import Coroutine
from pathlib import Path
from typing import TYPE_CHECKING, Any

import warehouse_maps as wm

from .agent import AgentConfig, JobOutcome, RobotAgent
from .caps import CapReport, format_mib, peak_address_space_bytes, peak_rss_bytes
from .comms import LinkConfig
from .comms.security import robot_security
from .errors import AuthenticationError, BadTaskError, CommsError, UnknownNodeError
from .lpl.job import JobEvent
from .lpl.terms import Atom, parse_atom
from .summary import format_summary
from .view import make_view

if TYPE_CHECKING:
    from .dashboard.feed import StateFeed

__all__ = ["run_process", "preload"]


def preload(args: argparse.Namespace) -> None:
    """Import now what this run would import on first use, so that no import runs under the memory cap.

    An import that runs out of memory half-way leaves the interpreter printing
    errors of its own; the CLI calls this before it sets the cap, which counts
    what is loaded all the same.
    """
    if args.render:
        import robot.world.render  # noqa: F401
    if getattr(args, "dashboard_pipe", None) is not None:
        import robot.dashboard.feed  # noqa: F401
    if args.view == "live" or (args.view == "auto" and sys.stderr.isatty()):
        import rich.live  # noqa: F401
        import rich.panel  # noqa: F401
        import rich.progress_bar  # noqa: F401
        import rich.table  # noqa: F401
    # The onboard planner, and the validator of plans taken from the library (a later job may hit it).
    if args.onboard_fallback or (not args.no_validate and (args.library or args.serve or len(args.task) > 1)):
        from .lpl import onboard

        onboard.preload()


def run_process(args: argparse.Namespace, cap: CapReport) -> int:
    """Run every job of ``args``; return the exit status."""
    try:
        tasks = [parse_atom(text) for text in args.task]
    except BadTaskError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    try:
        warehouse = wm.load_map(args.map)
    except wm.MapError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    problem = _unwritable(args.render) if args.render else None
    if problem:
        print(f"robot: error: cannot write the picture --render {args.render}: {problem}", file=sys.stderr)
        return 2
    memory = _MemoryWatch()
    previous_hook = sys.unraisablehook
    sys.unraisablehook = memory.unraisable
    try:
        status = asyncio.run(memory.guard(_run(args, cap, warehouse, tasks)))
    except asyncio.CancelledError:
        if memory.failure is None:
            raise
        status = 0
    finally:
        sys.unraisablehook = previous_hook
    if memory.failure is not None:
        raise memory.failure  # the CLI words it: the cap is too small for this job
    return status


def _cannot_listen(listen: str, exc: OSError | OverflowError) -> str:
    """One line for a --listen address the operating system refused."""
    from clamr.cannot_listen import cannot_listen

    host, _, port = listen.rpartition(":")
    why = cannot_listen(host, int(port), exc, host_option="--listen", port_option="--listen port",
                        free=f"--listen {host}:0")
    return why or f"cannot listen on {listen} (--listen): {getattr(exc, 'strerror', None) or exc}"


def _unwritable(path: Path) -> str | None:
    """Why a picture could not be written at ``path`` -- checked before the job, not after it."""
    if path.is_dir():
        return "that is a folder; name a file such as run.png"
    folder = path.parent
    if not folder.is_dir():   # a typo in the folder would otherwise make a tree of folders nobody asked for
        return f"there is no folder {folder}; make it first, or name a file in a folder that exists"
    if not os.access(folder, os.W_OK):
        return f"the folder {folder} is not writable"
    return None


def _render(agent: RobotAgent, path: Path) -> bool:
    from .world.render import render_png

    jobs = len(agent.outcomes)
    title = (f"{agent.map.name}: {jobs} job{'s' * (jobs != 1)}, {agent.world.time_s:.1f} s simulated; "
             f"the path driven in green")
    try:
        render_png(agent.world, path, title=title)
    except OSError as exc:
        print(f"robot: error: cannot write the picture {path}: {exc.strerror or exc}", file=sys.stderr)
        return False
    print(f"rendered {path}", file=sys.stderr)
    return True


class _MemoryWatch:
    """Out of memory anywhere -- a socket callback, a destructor -- ends the run as a MemoryError.

    asyncio only logs what its callbacks raise (a read that cannot allocate its
    buffer, say), and a MemoryError in ``__del__`` is printed and dropped; the
    job would then fail for a reason that names neither memory nor the cap.
    """

    def __init__(self) -> None:
        self.failure: MemoryError | None = None
        self._main: asyncio.Task[Any] | None = None

    async def guard(self, job: Coroutine[Any, Any, int]) -> int:
        loop = asyncio.get_running_loop()
        loop.set_exception_handler(self._loop_exception)
        self._main = asyncio.current_task()
        return await job

    def _loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        exc = context.get("exception")
        if not isinstance(exc, MemoryError):
            loop.default_exception_handler(context)
            return
        self._fail(exc)

    def unraisable(self, info: Any) -> None:
        if isinstance(info.exc_value, MemoryError):
            self._fail(info.exc_value)
        else:
            sys.__unraisablehook__(info)

    def _fail(self, exc: MemoryError) -> None:
        if self.failure is None:
            self.failure = exc
            if self._main is not None:
                self._main.cancel()


async def _run(args: argparse.Namespace, cap: CapReport, warehouse: wm.WarehouseMap, tasks: list[Atom]) -> int:
    try:
        security = robot_security(args, args.robot_id)
    except AuthenticationError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    for warning in security.warnings:
        print(f"robot: warning: {warning}", file=sys.stderr)
    config = AgentConfig(
        map_name=args.map,
        robot_id=args.robot_id,
        workstation=args.workstation,
        library_path=args.library,
        library_capacity=args.library_size,
        validate_library=not args.no_validate,
        onboard_fallback=args.onboard_fallback,
        listen=args.listen,
        realtime_factor=args.realtime,
        noise_seed=args.noise_seed,
        domain=args.domain,
        bindings_path=args.bindings,
        link=LinkConfig(give_up_after_s=args.give_up_after, reply_timeout_s=args.reply_timeout,
                        ssl=security.client_tls, token=security.token),
        listen_tls=security.listen_tls,
        listen_tokens=security.listen_tokens,
    )
    views: list[object] = []

    feed: StateFeed | None = None

    def on_event(event: object) -> None:
        for v in views:
            v.on_event(event)  # type: ignore[attr-defined]
        if feed is not None and isinstance(event, JobEvent):
            feed.on_event(event)

    def notify(text: str) -> None:
        for v in views:
            v.note(text)  # type: ignore[attr-defined]
        if not views:
            print(f"robot: {text}", file=sys.stderr)

    try:
        agent = RobotAgent(config, on_event=on_event, notify=notify)
        for box in args.remove_box:
            agent.world.remove_box(box)
    except (CommsError, UnknownNodeError) as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    view = make_view(agent.world, agent.map, args.robot_id, args.view, agent.lpl)
    views.append(view)
    agent.log.listeners.append(view.on_message)
    for report in agent.lpl.library.reports:
        view.note(report.message)
    failures = cancelled = 0

    def print_summary(outcome: JobOutcome) -> None:
        nonlocal failures, cancelled
        view.stop()
        if outcome.report.cancelled:
            cancelled += 1  # a peer's STOP or CANCEL: not a failure of the robot's
        elif not outcome.report.ok:
            failures += 1
        extra = [
            f"messages so far: {agent.log.sent} sent, {agent.log.received} received, "
            f"plan requests sent: {agent.log.plan_requests_sent}",
            f"plan library: {len(agent.lpl.library)} plans"
            + (f" in {args.library}" if args.library else " (in memory)"),
            f"peak RSS: {format_mib(peak_rss_bytes())}, peak address space "
            f"{format_mib(peak_address_space_bytes())} (address-space cap {format_mib(cap.soft_bytes)})",
        ]
        print(format_summary(outcome.report, agent.world, agent.map, outcome.number, extra), flush=True)

    pipe = getattr(args, "dashboard_pipe", None)
    try:
        try:
            bound = await agent.start()
        except (OSError, OverflowError) as exc:   # only the --listen socket binds at start
            print(f"robot: error: {_cannot_listen(args.listen, exc)}", file=sys.stderr)
            return 2
        if bound is not None:
            print(f"robot listening on {bound[0]}:{bound[1]}", flush=True)
        if agent.link is not None and (security.client_tls is not None or security.token is not None):
            # Credentials are checked before the first job: a refusal ends the run in one line, not in retries.
            try:
                await agent.link.connect()
            except AuthenticationError as exc:
                print(f"robot: error: {exc}", file=sys.stderr)
                return 2
            except CommsError:
                pass  # unreachable for now: the jobs retry, or plan on board, as without security
        if pipe is not None and bound is not None:
            from .dashboard.feed import StateFeed

            feed = StateFeed(agent, pipe)
            feed.hello(f"{bound[0]}:{bound[1]}")
            feed.start()
        view.start()
        for task in tasks:
            print_summary(await agent.run_job([task]))
        if args.serve:
            await agent.serve(print_summary, args.idle_exit)
    finally:
        view.stop()
        if feed is not None:
            await feed.close()
        await agent.close()
        drawn = _render(agent, args.render) if args.render else True
    jobs = len(agent.outcomes)
    stopped = f", {cancelled} cancelled" if cancelled else ""
    print(f"robot: {jobs} job{'s' * (jobs != 1)}, {failures} failed{stopped}; peak RSS {format_mib(peak_rss_bytes())}",
          flush=True)
    return 1 if failures else 0 if drawn else 2
