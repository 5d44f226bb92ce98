"""``python -m robot``: run the robot process.

    python -m robot --map forklift --workstation 127.0.0.1:7777 \\
        --task "(unload robot1 block1 node11)" [--mem-limit 64M]

Each ``--task`` is a job; each job ends with a summary on stdout listing the
plan steps and the POBs executed, one per line, in order.  Progress goes to
stderr (a live view on a terminal, plain lines otherwise).  Exit status: 0
when every job is done, 1 when one failed, 2 for bad input, 3 when the
memory cap is too small for the job (one line says about how much it needs),
141 when stdout's reader went away (``| head``), 130 after Ctrl-C and 143 after
SIGTERM (one line, ``robot: interrupted``, once every job is stopped).

The memory cap bounds the whole robot program's address space, as the
KoreBot II's 128 MB does: the code is loaded first (it counts against the
cap all the same), so that a cap too small for it is refused in one line.
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from clamr.closed_stdout import quiet_on_closed_stdout
from clamr.interrupted import quiet_on_interrupt

from .caps import (
    DEFAULT_MEM_LIMIT_BYTES,
    EXIT_OUT_OF_MEMORY,
    CapTooSmallError,
    apply_memory_cap,
    cap_refused_message,
    lift_memory_cap,
    out_of_address_space,
    parse_size,
    ran_out_message,
)
from .comms.security import add_security_options
from .errors import ResourceCapError, RobotError

__all__ = ["main", "build_parser"]

#: Thread stacks are address space too; the default 8 MiB each would eat a
#: tight cap (asyncio resolves host names in worker threads).
THREAD_STACK_BYTES = 512 * 1024


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="robot",
        description="A Khepera III forklift robot (INTERRAP) that asks a workstation's SHOP2 planner for plans.",
    )
    p.add_argument("--map", default="forklift", help="bundled map name or a map .json file (default: forklift)")
    p.add_argument("--workstation", metavar="HOST:PORT[,HOST:PORT...]",
                   help="the planning workstation to ask for plans; several, comma-separated, are tried in "
                        "turn (failover), starting with the one that answered last")
    p.add_argument("--task", action="append", default=[], metavar='"(unload robot1 block1 node11)"',
                   help="a task to carry out; repeat for several jobs")
    p.add_argument("--robot-id", default="robot1", help="which robot of the map this process is (default: robot1)")
    p.add_argument("--domain", default="forklift",
                   help="the planning domain the workstation plans in (default: forklift)")
    p.add_argument("--bindings", type=Path, metavar="FILE",
                   help="the domain's binding file: which operator is a route, a pickup, a putdown or a no-op "
                        "(default: the one shipped for --domain)")
    p.add_argument("--mem-limit", default=None, metavar="SIZE",
                   help="address-space cap, e.g. 64M (default 128M like a KoreBot II; 'none' to disable)")
    p.add_argument("--library", type=Path, metavar="FILE", help="plan library file (kept across runs)")
    p.add_argument("--library-size", type=int, default=32, help="most plans the library keeps (default: 32)")
    p.add_argument("--no-validate", action="store_true", help="reuse library plans without re-checking them")
    p.add_argument("--onboard-fallback", action="store_true",
                   help="plan on board when the workstation cannot be reached")
    p.add_argument("--listen", metavar="HOST:PORT",
                   help="accept CLAMR messages from peers (tasks, actions, SEQUENCE/CONDITIONAL, STOP, signals); "
                        "port 0 picks one")
    p.add_argument("--serve", action="store_true", help="after the --task jobs, keep doing jobs peers send")
    p.add_argument("--idle-exit", type=float, default=None, metavar="S",
                   help="with --serve: stop after S seconds with nothing to do or wait for")
    p.add_argument("--view", choices=("auto", "live", "plain", "quiet"), default="auto",
                   help="progress on stderr: live view on a terminal, plain lines otherwise (default: auto)")
    p.add_argument("--realtime", type=float, nargs="?", const=1.0, default=None, metavar="FACTOR",
                   help="pace the simulation at FACTOR x real time (default: as fast as possible)")
    p.add_argument("--noise-seed", type=int, default=None, help="turn on seeded sensor noise and wheel slip")
    p.add_argument("--remove-box", action="append", default=[], metavar="BOX",
                   help="take BOX out of the simulated world while the robot still believes the map "
                        "(a box that is not where the robot thinks it is)")
    p.add_argument("--render", type=Path, metavar="FILE.png", help="draw the map and the driven trajectory")
    p.add_argument("--give-up-after", type=float, default=20.0, metavar="S",
                   help="keep retrying the workstation for S seconds (default: 20)")
    p.add_argument("--reply-timeout", type=float, default=30.0, metavar="S",
                   help="longest wait for a plan (default: 30)")
    add_security_options(p)
    p.add_argument("--dashboard", nargs="?", const="127.0.0.1:0", default=None, metavar="HOST:PORT",
                   help="serve the operator's web console from a process beside the robot (port 0: a free one; "
                        "alone: loopback); the robot then listens for CLAMR (--listen, default 127.0.0.1:0)")
    p.add_argument("--dashboard-token-file", type=Path, default=None, metavar="FILE",
                   help="tokens file ('NAME TOKEN' lines) of the operators whose actions the dashboard accepts "
                        "(default with --token-file: the robot's own token; without either: actions are open)")
    p.add_argument("--dashboard-allow-host", action="append", default=[], metavar="NAME",
                   help="a name the dashboard answers to besides its address and localhost, such as a proxy's "
                        "(the Host header; repeatable)")
    return p


def _mem_limit(text: str | None) -> int | None:
    if text is None:
        return DEFAULT_MEM_LIMIT_BYTES
    if text.strip().lower() in ("none", "off", "0"):
        return None
    return parse_size(text)


def _number_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with a number option, or None: a pace or a wait above 0, a patience of 0 or more."""
    for option, value in (("--realtime", args.realtime), ("--reply-timeout", args.reply_timeout)):
        if value is not None and not value > 0:
            what = "factor" if option == "--realtime" else "number of seconds"
            return f"{option}: expected a positive {what}, found {value:g}"
    for option, value in (("--give-up-after", args.give_up_after), ("--idle-exit", args.idle_exit)):
        if value is not None and not value >= 0:
            return f"{option}: expected a number of seconds, 0 or more, found {value:g}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the robot; the exit status is documented at the top of this module."""
    return quiet_on_interrupt("robot", lambda: quiet_on_closed_stdout(lambda: _main(argv)))


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if not args.task and not args.serve:
        print("robot: error: expected at least one --task (or --serve), found none", file=sys.stderr)
        return 2
    problem = _number_problem(args)
    if problem is not None:
        print(f"robot: error: {problem}", file=sys.stderr)
        return 2
    try:
        limit = _mem_limit(args.mem_limit)
        threading.stack_size(THREAD_STACK_BYTES)
    except ResourceCapError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    # The code is loaded before the cap is set: RLIMIT_AS counts it all the
    # same, and a cap that the code alone fills is refused here in one line
    # instead of failing half-way through an import.
    from .process import preload, run_process

    if args.dashboard is not None:   # started before the cap, so that its web server is outside it
        from .dashboard.child import start_dashboard

        try:
            args.dashboard_child = start_dashboard(args)
            args.dashboard_pipe = args.dashboard_child.stdin
        except RobotError as exc:
            print(f"robot: error: {exc}", file=sys.stderr)
            return 2
    preload(args)
    picture = _picture_bytes(args.map) if args.render else 0
    try:
        cap = apply_memory_cap(limit, certain_bytes=picture)
    except CapTooSmallError as exc:
        print(f"robot: error: {cap_refused_message(exc, picture)}", file=sys.stderr)
        return EXIT_OUT_OF_MEMORY
    except ResourceCapError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2
    try:
        return _after_run(args, run_process(args, cap))
    except (MemoryError, ImportError) as exc:
        if isinstance(exc, ImportError) and not out_of_address_space(exc):
            print(f"robot: error: cannot load {exc.name or 'a module'}: {exc} (reinstall: pip install -e .)",
                  file=sys.stderr)
            return 2
        lift_memory_cap()  # room to word the message and to exit cleanly
        print(f"robot: error: {ran_out_message(cap, 'while running', picture)}", file=sys.stderr, flush=True)
        return EXIT_OUT_OF_MEMORY
    except RobotError as exc:
        print(f"robot: error: {exc}", file=sys.stderr)
        return 2


def _after_run(args: argparse.Namespace, code: int) -> int:
    """With --dashboard, its page stays up after the run until Ctrl-C (robot.dashboard.child.keep_serving)."""
    child = getattr(args, "dashboard_child", None)
    if child is None:
        return code
    from .dashboard.child import keep_serving

    return keep_serving(child, code, getattr(args, "dashboard_url", None))


def _picture_bytes(map_name: str) -> int:
    """What the --render picture of the map will take (0 for a map that will not load: that is reported later)."""
    import warehouse_maps as wm

    from .world.drawing import picture_bytes

    try:
        return picture_bytes(wm.load_map(map_name))
    except wm.MapError:
        return 0
