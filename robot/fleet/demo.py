"""``fleet-demo``: a fleet of forklifts shares one warehouse (docs/fleet.md).

    fleet-demo --robots N --boxes M [--map warehouse] [--seed S] [--kill ROBOT@SIM_SECONDS]
               [--realtime [F]] [--render PNG] [--view auto|live|plain|quiet] [--dashboard [HOST:PORT]]

starts the world, the workstation and N robot processes on loopback,
delivers M boxes from the ramp to the shelves and ends with the summary
(``boxes delivered: D/M``, ``robot-robot contacts: C``, ``deadlocks: K``,
``simulated time: S s``, then a line per robot).  Exit status 0 only when
every box was delivered; 1 when not; 2 for bad input; 130 after Ctrl-C, 143
after SIGTERM.
``--dashboard`` serves the operator's web console from this process
(beside the capped robots); with ``--boxes 0`` the fleet waits for the
operator's tasks and runs until it is interrupted.
``python -m robot.fleet`` is the same runner with every option
(``--planning joint|individual``, ``--lag``, ``--period`` ...).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import sys
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from clamr.interrupted import interrupted_status, note_signal, quiet_on_interrupt

from ..dashboard.web import DEFAULT_ADDRESS, parse_dashboard_address
from ..errors import RobotError
from ..world.server import DEFAULT_PERIOD_S
from .coordinator import PLANNING_MODES
from .runner import FleetConfig, FleetResult, run_fleet

if TYPE_CHECKING:
    from .dashboard import FleetConsole

__all__ = ["main", "main_full", "build_parser", "parse_kill", "DEFAULT_PLANNING"]

#: How fleet-demo plans (its options are the issue's, exactly); python -m robot.fleet chooses.
DEFAULT_PLANNING = "individual"


def parse_kill(text: str) -> tuple[str, float]:
    """``robot2@40`` -> ``("robot2", 40.0)``."""
    robot, sep, when = text.partition("@")
    try:
        seconds = float(when)
    except ValueError:
        seconds = -1.0
    if not sep or not robot or not seconds >= 0:
        raise argparse.ArgumentTypeError(f"expected ROBOT@SIM_SECONDS such as robot2@40, found {text!r}")
    return robot, seconds


def _positive(text: str) -> int:
    return _whole(text, 1)


def _count(text: str) -> int:
    return _whole(text, 0)


def _whole(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = least - 1
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least {least}, found {text!r}")
    return value


def build_parser(full: bool = False) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m robot.fleet" if full else "fleet-demo",
        description="A fleet of Khepera III forklifts delivers boxes from the ramp to the shelves of one warehouse.",
    )
    p.add_argument("--robots", type=_positive, required=True, metavar="N", help="robots in the fleet")
    p.add_argument("--boxes", type=_count, required=True, metavar="M",
                   help="boxes the truck brings (0 with --dashboard: the fleet does what the operator sends)")
    p.add_argument("--map", default="warehouse", help="the warehouse (default: warehouse)")
    p.add_argument("--seed", type=int, default=1, help="orders the truck's boxes over the ramp places (default: 1)")
    p.add_argument("--kill", type=parse_kill, action="append", default=[], metavar="ROBOT@SIM_SECONDS",
                   help="SIGKILL that robot's process at that simulated time")
    p.add_argument("--realtime", type=float, nargs="?", const=1.0, default=None, metavar="F",
                   help="pace the world at F x real time (default: as fast as it goes)")
    p.add_argument("--render", type=Path, metavar="PNG", help="draw every robot's path, each in its own colour")
    p.add_argument("--view", choices=("auto", "live", "plain", "quiet"), default="auto",
                   help="progress on stderr: live on a terminal, plain lines otherwise (default: auto)")
    p.add_argument("--dashboard", nargs="?", const=DEFAULT_ADDRESS, default=None, metavar="HOST:PORT",
                   help=f"serve the operator's web console there (port 0: a free one; alone: {DEFAULT_ADDRESS})")
    p.add_argument("--dashboard-allow-host", action="append", default=[], metavar="NAME",
                   help="a name the dashboard answers to besides its address and localhost, such as a proxy's "
                        "(the Host header; repeatable)")
    if full:
        p.add_argument("--planning", choices=PLANNING_MODES, default=DEFAULT_PLANNING,
                       help=f"individual: contract net, each robot plans its task; joint: one plan for the fleet "
                            f"(default: {DEFAULT_PLANNING})")
        p.add_argument("--lag", type=int, choices=(0, 1), default=0, help="world commands act this many periods late")
        p.add_argument("--period", type=float, default=DEFAULT_PERIOD_S, metavar="S", help="the robots' control period")
        p.add_argument("--mem-limit", default="128M", help="each robot's address-space cap (default: 128M)")
        p.add_argument("--noise-seed", type=int, default=None, help="seeded sensor noise and wheel slip")
        p.add_argument("--no-reserve", action="store_true", help="robots drive without reservations (experiments)")
        p.add_argument("--wall-limit", type=float, default=1800.0, metavar="S", help="give up after S wall seconds")
        p.add_argument("--keep-logs", type=Path, metavar="DIR", help="copy every process's log here")
    return p


def _config(args: argparse.Namespace, full: bool) -> FleetConfig:
    extra = {}
    if full:
        extra = {"planning": args.planning, "lag": args.lag, "period_s": args.period, "mem_limit": args.mem_limit,
                 "noise_seed": args.noise_seed, "reserve": not args.no_reserve, "wall_limit_s": args.wall_limit,
                 "keep_logs": args.keep_logs}
    if args.realtime is not None and args.realtime <= 0:
        raise RobotError(f"expected a positive --realtime factor, found {args.realtime}")
    if args.boxes == 0 and args.dashboard is None:
        raise RobotError("expected --boxes of at least 1 (0 only with --dashboard, for an operator's fleet)")
    if args.dashboard is not None:
        parse_dashboard_address(args.dashboard)     # a bad address is refused before anything starts
    if args.render is not None and not args.render.parent.is_dir():   # refused now, not after the run
        raise RobotError(f"cannot write the picture --render {args.render}: there is no folder "
                         f"{args.render.parent}; make it first, or name a file in a folder that exists")
    return FleetConfig(robots=args.robots, boxes=args.boxes, map_name=args.map, seed=args.seed,
                       kills=tuple(args.kill), realtime=args.realtime, render=args.render, view=args.view,
                       dashboard=args.dashboard, operator=args.boxes == 0, **extra)


async def _run(config: FleetConfig, allow_hosts: Sequence[str], report: Callable[[FleetResult], None],
               name: str = "fleet-demo") -> FleetResult:
    """Run the fleet, report its result, then (with a console) keep serving the page until Ctrl-C."""
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()
    assert task is not None

    def on_signal(signum: int) -> None:
        note_signal(signum)   # the exit status says which: 130 for SIGINT, 143 for SIGTERM
        task.cancel()

    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, on_signal, sig)
    console = _console(config, allow_hosts)
    try:
        result = await run_fleet(config, console.attach if console is not None else None)
        report(result)
        if console is not None and console.url is not None:
            await serve_after_run(console, name, config, result)
    finally:
        if console is not None:
            await console.close()
    return result


def _console(config: FleetConfig, allow_hosts: Sequence[str]) -> FleetConsole | None:
    if config.dashboard is None:
        return None
    import warehouse_maps as wm

    from .dashboard import FleetConsole

    return FleetConsole(config.dashboard, wm.load_map(config.map_name),
                        lambda url: print(f"dashboard on {url}", flush=True), allow_hosts)


def run_ended(config: FleetConfig, result: FleetResult) -> str:
    """``run ended: 6/6 boxes delivered in 231.7 s simulated`` (and why, when it gave up)."""
    if config.boxes:
        done = f"{len(result.delivered)}/{config.boxes} boxes delivered"
    else:
        done = "the scenario's tasks are done" if result.scenario_done else "the scenario's tasks are not all done"
    why = f"; {result.failure}" if result.failure else ""
    return f"run ended: {done} in {result.sim_time_s:.1f} s simulated{why}"


async def serve_after_run(console: FleetConsole, name: str, config: FleetConfig, result: FleetResult) -> None:
    """The run is over: the page shows its result and stays up until Ctrl-C or SIGTERM (said on stderr)."""
    console.end(run_ended(config, result), summary_lines(name, config, result))
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    print(f"{name}: the run is over; the console stays on {console.url} until Ctrl-C", file=sys.stderr, flush=True)
    try:
        await stop.wait()
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)


def _main(argv: Sequence[str] | None, full: bool) -> int:
    name = "python -m robot.fleet" if full else "fleet-demo"
    args = build_parser(full).parse_args(argv)
    try:
        config = _config(args, full)
        result = asyncio.run(_run(config, args.dashboard_allow_host, partial(_report, name, config), name))
    except asyncio.CancelledError:
        print(f"{name}: interrupted; every process of the fleet stopped", file=sys.stderr, flush=True)
        return interrupted_status()
    except (RobotError, OSError) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug of ours: one line for the user, every child already stopped
        print(f"{name}: internal error: {exc!r}; every process of the fleet stopped", file=sys.stderr)
        return 2
    return 0 if result.ok else 1


def summary_lines(name: str, config: FleetConfig, result: FleetResult) -> list[str]:
    """What fleet-demo prints on stdout at the end (and its console shows): the run, memory, the figures."""
    robots = f"{config.robots} robot{'s' * (config.robots != 1)}"
    boxes = f"{config.boxes} box{'es' * (config.boxes != 1)}"
    lines = [f"fleet: {robots}, {boxes} on {config.map_name}, {result.planning} planning, "
             f"seed {config.seed}; {result.wall_time_s:.1f} s wall in all, {result.speed:.0f}x real time "
             f"while the fleet worked"]
    memory = memory_line(result)
    if memory:
        lines.append(memory)
    lines += result.summary_lines()
    if config.render is not None and config.render.exists():
        lines.append(f"rendered {config.render}")
    return lines


def _report(name: str, config: FleetConfig, result: FleetResult) -> None:
    """The summary on stdout, as soon as the run is over (before a console keeps serving)."""
    try:
        _print_summary(name, config, result)
    except BrokenPipeError:   # stdout closed early (`| head`): the run is over anyway, say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _print_summary(name: str, config: FleetConfig, result: FleetResult) -> None:
    for line in summary_lines(name, config, result):
        print(line, flush=True)
    if not result.ok:
        print(f"{name}: FAILED: {result.failure or 'not every box was delivered'}", file=sys.stderr, flush=True)
        for line in result.events[-30:]:
            print(line, file=sys.stderr)


def memory_line(result: FleetResult) -> str | None:
    """``robots' peak RSS: robot1 41.0 MiB, robot2 none (killed), ...``: every robot, one that never said why."""
    if not any(line.peak_rss for line in result.robots.values()):
        return None
    parts = []
    for rid, line in result.robots.items():
        if line.peak_rss:
            parts.append(f"{rid} {line.peak_rss.split(' (')[0]}")
        else:
            why = ("killed" if line.killed_at_s is not None else "lost" if line.lost_at_s is not None
                   else f"exit {line.exit_status}" if line.exit_status is not None else "still running")
            parts.append(f"{rid} not reported ({why})")
    cap = next(line.peak_rss for line in result.robots.values() if line.peak_rss).partition("(")[2].rstrip(")")
    return f"robots' peak RSS: {', '.join(parts)} ({cap} each)"


def main(argv: Sequence[str] | None = None) -> int:
    """``fleet-demo``: exactly the issue's options; individual planning (contract net)."""
    return quiet_on_interrupt("fleet-demo", lambda: _main(argv, full=False))


def main_full(argv: Sequence[str] | None = None) -> int:
    """``python -m robot.fleet``: every option of the runner."""
    return quiet_on_interrupt("python -m robot.fleet", lambda: _main(argv, full=True))


if __name__ == "__main__":
    raise SystemExit(main())
