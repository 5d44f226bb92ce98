"""``forklift-demo``: the README's main job, on a machine without Lisp."""

from __future__ import annotations

import os
import subprocess
import sys

FIG9 = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]


def test_demo_runs_the_paper_example_end_to_end() -> None:
    # No PATH: no sbcl can be found, so nothing here may need Lisp.
    env = {k: v for k, v in os.environ.items() if k != "SHOP2_HOME"}
    env["PATH"] = ""
    done = subprocess.run(
        [sys.executable, "-m", "robot.demo", "--view", "plain"],
        capture_output=True, text=True, timeout=180, env=env, check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("workstation (embedded planner) listening on 127.0.0.1:")
    plan = lines.index("plan: 4 steps from the workstation")
    assert lines[plan + 1 : plan + 5] == [
        "(!MOVE ROBOT1 NODE1 NODE6)",
        "(!PICKUP ROBOT1 BLOCK1)",
        "(!MOVE ROBOT1 NODE6 NODE11)",
        "(!PUTDOWN ROBOT1 BLOCK1 NODE11)",
    ]
    head = lines.index("POBs executed: 19")
    assert lines[head + 1 : head + 20] == FIG9
    assert lines[head + 20].startswith("final pose: node11 facing south")
    assert lines[head + 21].startswith("block1: on the place at node11 (shelf1)")
    assert lines[-1].startswith("forklift-demo: done in ")
    # The robot really talked to the workstation child over loopback.
    assert "-> workstation 127.0.0.1:" in done.stderr and "<- workstation 127.0.0.1:" in done.stderr


def test_a_demo_whose_robot_cap_is_too_small_says_so_in_one_line() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "robot.demo", "--view", "quiet", "--mem-limit", "20M"],
        capture_output=True, text=True, timeout=180, check=False,
    )
    assert done.returncode == 3
    (line,) = done.stderr.splitlines()  # the robot's line, and no workstation log after it
    assert line.startswith("robot: error: the memory cap of 20.0 MiB is too small for this job")
    assert done.stdout.splitlines()[-1].startswith("forklift-demo: FAILED in ")
