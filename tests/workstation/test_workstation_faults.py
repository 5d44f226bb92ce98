"""Planners that exit non-zero, print garbage, never end, flood, or die by a signal.

Each runs as a real child process behind the ``fork`` backend; the robot
always gets an INFORM FAILURE naming the fault, the connection stays up, and
no process is left behind.
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import psutil
import pytest
from ws_testkit import DATA, FORKLIFT_PLAN, Robot, failure_code, make_registry, steps_of

from workstation import WorkstationConfig, running_workstation

PLANNER = DATA / "planners" / "misbehaving_planner.py"


@pytest.mark.parametrize(
    ("mode", "code", "words"),
    [
        ("exit3", "planner-crashed", "exit 3"),
        ("segfault", "planner-crashed", "exit -11"),
        ("garbage", "planner-output", "expected"),
        ("wrong-exit", "planner-output", "agree with exit 0, found 0 plans"),
        ("hang", "timeout", "within 1 s"),
        ("hang-with-child", "timeout", "killed"),
        ("flood", "planner-output", "floods"),
    ],
)
def test_fork_planner_faults_are_reported_and_reaped(tmp_path: Path, mode: str, code: str, words: str) -> None:
    domains = make_registry(tmp_path / "domains")
    # Hangs are cut at 1 s; the others get time to show their fault even on a busy machine.
    timeout_s = 1.0 if mode.startswith("hang") else 20.0
    cfg = WorkstationConfig(domains_dir=domains, planner="fork", timeout_s=timeout_s, concurrency=1,
                            fork_command=(sys.executable, str(PLANNER), mode),
                            max_planner_output_bytes=1024 * 1024)

    async def body() -> None:
        async with running_workstation(cfg) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(timeout_s=30)
            assert failure_code(answer) == code
            assert words in str(answer.param("reason"))
            # The connection is still usable.
            _, again = await robot.ask_plan(timeout_s=30)
            assert failure_code(again) == code
            await robot.close()
            assert psutil.Process().children(recursive=True) == []

    asyncio.run(asyncio.wait_for(body(), 60))


def test_the_fork_backend_with_our_shop_cli(tmp_path: Path) -> None:
    cfg = WorkstationConfig(domains_dir=make_registry(tmp_path / "d"), planner="fork")

    async def body() -> None:
        async with running_workstation(cfg) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(timeout_s=60)
            assert steps_of(answer) == FORKLIFT_PLAN
            _, none = await robot.ask_plan(timeout_s=60, state=[("at", "robot1", "node1")])
            assert failure_code(none) == "no-plan"
            await robot.close()

    asyncio.run(asyncio.wait_for(body(), 120))
