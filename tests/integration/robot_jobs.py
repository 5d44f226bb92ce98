"""The robot command's one job (the forklift task) against a real workstation process, and its report's lines.

Tests of how the robot shows a workstation's refusal start the workstation
with the option that makes it refuse, run ``python -m robot`` against it
and read the ``failure:`` and ``time:`` lines of what it printed.
"""

from __future__ import annotations

import subprocess
import sys

from workstation import start_workstation_process

__all__ = ["TASK", "report_line", "robot_job", "wall_seconds"]

TASK = "(unload robot1 block1 node11)"


def robot_job(*workstation_args: str) -> subprocess.CompletedProcess[str]:
    """``python -m robot --task TASK`` (``--reply-timeout 60``) against a workstation started with WORKSTATION_ARGS."""
    with start_workstation_process(list(workstation_args)) as ws:
        return subprocess.run([sys.executable, "-m", "robot", "--workstation", ws.address, "--task", TASK,
                               "--view", "quiet", "--reply-timeout", "60"],
                              capture_output=True, text=True, timeout=120, check=False)


def report_line(done: subprocess.CompletedProcess[str], prefix: str) -> str:
    """The first line of the robot's report that starts with PREFIX (``failure: ``, ``time: ``)."""
    return next(line for line in done.stdout.splitlines() if line.startswith(prefix))


def wall_seconds(time_line: str) -> float:
    """The wall-clock seconds of a ``time: S s simulated, W s wall`` report line."""
    return float(time_line.split(", ")[1].split()[0])
