"""``forklift-demo``: the paper's whole example in one command.

Starts a workstation (embedded planner, no Lisp needed) as a real child
process on a free loopback port, then runs the robot (a second child
process, capped like a KoreBot II) on the paper's task ``(unload robot1 block1 node11)``:
REQUEST PLAN out, INFORM PLAN back, 4 plan steps translated into Fig. 9's
19 POBs, executed in the pymunk physics.  Ends with the robot's summary and
exit status 0 when the job is done.

Both children run in sessions of their own, so that a terminal's Ctrl-C
reaches only the demo, which then stops them in turn (the robot says
``robot: interrupted``, the one line of an interrupted run); they also die
with the demo (Linux parent-death signal) if it is killed outright.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from clamr.closed_stdout import EXIT_CLOSED_STDOUT, quiet_on_closed_stdout
from clamr.interrupted import EXIT_SIGINT, EXIT_SIGTERM, first_signal, quiet_on_interrupt

from .errors import DemoError

__all__ = ["main", "start_workstation", "PAPER_TASK"]

PAPER_TASK = "(unload robot1 block1 node11)"
STARTUP_TIMEOUT_S = 60.0


def start_workstation(planner: str, extra: Sequence[str] = ()) -> tuple[subprocess.Popen[str], str, Path]:
    """Start ``python -m workstation`` on 127.0.0.1:0; returns (process, "host:port", stderr log)."""
    log = Path(tempfile.mkstemp(prefix="forklift-demo-ws-", suffix=".log")[1])
    stderr = log.open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "workstation", "--host", "127.0.0.1", "--port", "0", "--planner", planner, *extra],
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        start_new_session=True,
        preexec_fn=_die_with_parent,
    )
    stderr.close()
    first: list[str] = []

    def read_first_line() -> None:
        assert proc.stdout is not None
        first.append(proc.stdout.readline())

    reader = threading.Thread(target=read_first_line, daemon=True)
    reader.start()
    try:
        reader.join(STARTUP_TIMEOUT_S)
    except BaseException:   # Ctrl-C while it starts: it must not outlive us
        stop_workstation(proc)
        raise
    line = first[0].strip() if first else ""
    if not line.startswith("listening on "):
        stop_workstation(proc)
        raise DemoError(
            f"expected the workstation to print 'listening on HOST:PORT', found {line!r}; "
            f"its log: {log.read_text()[-2000:]}"
        )
    # Keep draining stdout so the child never blocks on a full pipe.
    threading.Thread(target=lambda: proc.stdout.read() if proc.stdout else None, daemon=True).start()
    return proc, line[len("listening on "):], log


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to send this child SIGTERM when the demo dies (PR_SET_PDEATHSIG), even by SIGKILL."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def stop_workstation(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="forklift-demo",
        description="Run the paper's forklift example end to end: a workstation and a robot over CLAMR.",
    )
    p.add_argument("--planner", default="embedded", choices=("embedded", "fork", "sbcl", "sbcl-pool"),
                   help="workstation planner backend (default: embedded, needs no Lisp)")
    p.add_argument("--task", default=PAPER_TASK, help=f"the task (default: {PAPER_TASK})")
    p.add_argument("--map", default="forklift", help="bundled map name or a map .json file (default: forklift)")
    p.add_argument("--mem-limit", default="128M", help="the robot's address-space cap (default: 128M)")
    p.add_argument("--view", choices=("auto", "live", "plain", "quiet"), default="auto",
                   help="the robot's progress: live view on a terminal, plain lines otherwise (default: auto)")
    p.add_argument("--realtime", type=float, nargs="?", const=1.0, default=None, metavar="FACTOR",
                   help="pace the simulation (e.g. 1 for real time, 4 for four times faster)")
    p.add_argument("--render", type=Path, metavar="FILE.png", help="draw the map and the driven trajectory")
    p.add_argument("--library", type=Path, metavar="FILE", help="plan library file (a second run reuses it)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo; the robot's exit status (141 when stdout's reader went away, ``| head``; 130/143 interrupted)."""
    return quiet_on_interrupt("forklift-demo", lambda: quiet_on_closed_stdout(lambda: _main(argv)))


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    t0 = time.perf_counter()
    try:
        proc, address, log = start_workstation(args.planner)
    except DemoError as exc:
        print(f"forklift-demo: error: {exc}", file=sys.stderr)
        return 2
    try:
        print(f"workstation ({args.planner} planner) listening on {address}, pid {proc.pid}", flush=True)
        robot_args = ["--map", args.map, "--workstation", address, "--task", args.task,
                      "--mem-limit", args.mem_limit, "--view", args.view]
        if args.realtime:
            robot_args += ["--realtime", str(args.realtime)]
        if args.render:
            robot_args += ["--render", str(args.render)]
        if args.library:
            robot_args += ["--library", str(args.library)]
        # The robot is its own process, capped like a KoreBot II; its
        # progress (stderr) and summary (stdout) pass straight through.
        status = _run_robot(robot_args)
        if status in (EXIT_SIGINT, EXIT_SIGTERM):
            return status   # the robot said 'robot: interrupted': the one line of an interrupted run
    finally:
        stop_workstation(proc)
        with_log = log.read_text() if log.exists() else ""
        log.unlink(missing_ok=True)
    if status == EXIT_CLOSED_STDOUT:
        return status  # our reader left (| head); the robot stopped quietly, and so do we
    if status == 1 and with_log:  # a job failed: the workstation's side may say why (bad input or a cap would not)
        print(f"forklift-demo: workstation log:\n{with_log[-2000:]}", file=sys.stderr)
    print(f"forklift-demo: {'done' if status == 0 else 'FAILED'} in {time.perf_counter() - t0:.2f} s", flush=True)
    return status


def _run_robot(robot_args: list[str]) -> int:
    """Run the robot to its end; on Ctrl-C or SIGTERM pass the signal on and wait until it has stopped."""
    robot = subprocess.Popen([sys.executable, "-m", "robot", *robot_args],
                             start_new_session=True, preexec_fn=_die_with_parent)
    try:
        return robot.wait()
    except KeyboardInterrupt:
        robot.send_signal(first_signal() or signal.SIGINT)
        try:
            return robot.wait(30)
        except subprocess.TimeoutExpired:
            robot.kill()
            robot.wait()
            raise KeyboardInterrupt from None


if __name__ == "__main__":
    raise SystemExit(main())
