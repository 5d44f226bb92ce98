"""The robot process behind the CLI: build the agent, run the jobs, print summaries."""

from __future__ import annotations

import argparse
import asyncio
import sys

import warehouse_maps as wm

from .agent import AgentConfig, JobOutcome, RobotAgent
from .caps import CapReport, format_mib, peak_rss_bytes
from .comms import LinkConfig
from .errors import BadTaskError, CommsError
from .lpl.terms import Atom, parse_atom
from .summary import format_summary
from .view import make_view

__all__ = ["run_process"]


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
    return asyncio.run(_run(args, cap, warehouse, tasks))


async def _run(args: argparse.Namespace, cap: CapReport, warehouse: wm.WarehouseMap, tasks: list[Atom]) -> int:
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
        link=LinkConfig(give_up_after_s=args.give_up_after, reply_timeout_s=args.reply_timeout),
    )
    views: list[object] = []

    def on_event(event: object) -> None:
        for v in views:
            v.on_event(event)  # type: ignore[attr-defined]

    def notify(text: str) -> None:
        for v in views:
            v.note(text)  # type: ignore[attr-defined]
        if not views:
            print(f"robot: {text}", file=sys.stderr)

    try:
        agent = RobotAgent(config, on_event=on_event, notify=notify)
    except CommsError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    view = make_view(agent.world, agent.map, args.robot_id, args.view, agent.lpl)
    views.append(view)
    agent.log.listeners.append(view.on_message)
    for report in agent.lpl.library.reports:
        view.note(report.message)
    failures = 0

    def print_summary(outcome: JobOutcome) -> None:
        nonlocal failures
        view.stop()
        if not outcome.report.ok:
            failures += 1
        extra = [
            f"messages so far: {agent.log.sent} sent, {agent.log.received} received, "
            f"plan requests sent: {agent.log.plan_requests_sent}",
            f"plan library: {len(agent.lpl.library)} plans"
            + (f" in {args.library}" if args.library else " (in memory)"),
            f"peak RSS: {format_mib(peak_rss_bytes())} (address-space cap {format_mib(cap.soft_bytes)})",
        ]
        print(format_summary(outcome.report, agent.world, agent.map, outcome.number, extra), flush=True)

    try:
        bound = await agent.start()
        if bound is not None:
            print(f"robot listening on {bound[0]}:{bound[1]}", flush=True)
        view.start()
        for task in tasks:
            print_summary(await agent.run_job([task]))
        if args.serve:
            await agent.serve(print_summary, args.idle_exit)
    finally:
        view.stop()
        await agent.close()
        if args.render:
            from .world.render import render_png

            jobs = len(agent.outcomes)
            render_png(agent.world, args.render, title=f"{agent.map.name}: {jobs} job{'s' * (jobs != 1)}, "
                       f"{agent.world.time_s:.1f} s simulated; the path driven in green")
            print(f"rendered {args.render}", file=sys.stderr)
    print(f"robot: {len(agent.outcomes)} jobs, {failures} failed; peak RSS {format_mib(peak_rss_bytes())}", flush=True)
    return 1 if failures else 0
