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
import subprocess
import sys

from ..errors import DashboardError
from .web import parse_dashboard_address

__all__ = ["start_dashboard"]


def start_dashboard(args: argparse.Namespace) -> subprocess.Popen[bytes]:
    """Start the dashboard for the robot ``args`` describe; raises :class:`DashboardError` if it cannot listen."""
    parse_dashboard_address(args.dashboard)          # refused here, in one line, before any process starts
    if not args.listen:
        args.listen = "127.0.0.1:0"
    command = [sys.executable, "-m", "robot.dashboard.robot", "--address", args.dashboard, "--map", args.map,
               "--robot-id", args.robot_id]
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
    return proc
