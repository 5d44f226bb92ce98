"""Starting one robot's dashboard process, before the robot's memory cap is set (``python -m robot --dashboard``).

The child (:mod:`robot.dashboard.robot`) is started first, so that it is
outside the cap; it prints its page's address, which the robot prints in
turn.  The robot then writes its state down the child's stdin
(:mod:`robot.dashboard.feed`); when the robot ends, however it ends, the
pipe closes and the child ends with it.  A dashboard needs the robot to
listen for CLAMR (the operator's requests): without ``--listen`` the
robot listens on loopback, on a free port.  The child is given the paths
of the robot's security files, never their contents (a command line is
public): with ``--token-file`` it authenticates to the robot as the robot
itself and asks the operator for a token, with TLS it reaches the robot
over TLS (docs/security.md, "The operator's dashboard").
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys

from ..errors import DashboardError
from .web import parse_dashboard_address

__all__ = ["start_dashboard", "keep_serving"]

#: Exit statuses of a robot stopped by a signal (Ctrl-C, SIGTERM): its dashboard ends with it.
_INTERRUPTED = (130, 143)


def start_dashboard(args: argparse.Namespace) -> subprocess.Popen[bytes]:
    """Start the dashboard for the robot ``args`` describe; raises :class:`DashboardError` if it cannot listen."""
    parse_dashboard_address(args.dashboard)          # refused here, in one line, before any process starts
    if not args.listen:
        args.listen = "127.0.0.1:0"
    command = [sys.executable, "-m", "robot.dashboard.robot", "--address", args.dashboard, "--map", args.map,
               "--robot-id", args.robot_id, "--keep-serving"]
    for option in ("token_file", "dashboard_token_file", "tls_ca", "tls_cert", "tls_key"):
        if getattr(args, option, None) is not None:
            command += [f"--{option.replace('_', '-')}", str(getattr(args, option))]
    for name in getattr(args, "dashboard_allow_host", None) or []:
        command += ["--allow-host", name]
    proc = subprocess.Popen(
        command,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    line = proc.stdout.readline().decode("utf-8", "replace").strip()   # its own word that it listens
    if not line.startswith("dashboard on "):
        proc.kill()
        err = proc.stderr.read().decode("utf-8", "replace").strip().splitlines()
        raise DashboardError(err[-1] if err else f"expected the dashboard to start, found {line!r}")
    print(line, flush=True)
    args.dashboard_url = line.split()[-1]
    return proc


def keep_serving(proc: subprocess.Popen[bytes] | None, code: int, url: str | None = None) -> int:
    """After the robot's run: its page shows the result and stays up until Ctrl-C (or SIGTERM); ``code`` then.

    The robot has closed the pipe, which tells the dashboard the run is over.  A robot interrupted
    (``code`` 130 or 143) stops its dashboard at once instead.
    """
    if proc is None:
        return code
    if code in _INTERRUPTED:
        _stop(proc)
        return code
    print(f"robot: the run is over; the console stays on {url or 'its address'} until Ctrl-C",
          file=sys.stderr, flush=True)
    try:
        proc.wait()
    except KeyboardInterrupt:
        _stop(proc)
    return code


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """Ask the dashboard to stop (SIGINT), and wait for it; a dashboard that does not stop is killed."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
