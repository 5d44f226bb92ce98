"""A workstation's refusal of a request (not a planner's outcome) is shown as a refusal, at once.

A real workstation process whose rate limit refuses every message, and the
real robot command: the job fails with the workstation's words about the
request, naming its id, instead of blaming the problem or the link.
"""

from __future__ import annotations

import subprocess
import sys

from workstation import start_workstation_process


def test_a_rate_limited_request_is_shown_as_refused_with_its_id() -> None:
    with start_workstation_process(["--quiet", "--rate", "0.001", "--burst", "0"]) as ws:
        done = subprocess.run([sys.executable, "-m", "robot", "--workstation", ws.address, "--task",
                               "(unload robot1 block1 node11)", "--view", "quiet", "--reply-timeout", "60"],
                              capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 1, done.stderr[-3000:]
    failure = next(line for line in done.stdout.splitlines() if line.startswith("failure: "))
    assert failure.startswith("failure: the workstation refused request r1-"), failure
    assert ": limit: expected at most 0.001 messages a second (burst 0), found more; slow down" in failure
    wall = next(line for line in done.stdout.splitlines() if line.startswith("time: "))
    assert float(wall.split(", ")[1].split()[0]) < 30.0, wall    # answered, not waited out (--reply-timeout 60)
