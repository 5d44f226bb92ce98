"""The operator at the robot learns why the workstation has no plan: block 1 is not where the
robot believed it was (real workstation, real sockets; real processes for the CLI)."""

from __future__ import annotations

import asyncio
import io
import subprocess
import sys

from rich.console import Console

from robot.agent import AgentConfig, RobotAgent
from robot.view import LiveView, PlainView
from workstation import WorkstationConfig, running_workstation, start_workstation_process

TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")
WHY = "cannot reduce (UNLOAD ROBOT1 BLOCK1 NODE11): UNLOAD/ALREADY-THERE needs (BLOCKLOC BLOCK1 ?N) [?BLOCK=BLOCK1]"


def test_the_robot_process_logs_why_there_is_no_plan() -> None:
    # The box is taken out of the world, not out of the robot's beliefs: the robot drives to
    # node6, finds nothing to pick up, forgets where block1 was and asks again.
    with start_workstation_process(["--planner", "embedded", "--concurrency", "1"]) as ws:
        done = subprocess.run(
            [sys.executable, "-m", "robot", "--view", "plain", "--workstation", ws.address,
             "--task", "(unload robot1 block1 node11)", "--remove-box", "block1"],
            capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 1, done.stderr
    lines = [line.split("] ", 1)[1] for line in done.stderr.splitlines() if "] " in line]
    assert f"why no plan: {WHY}" in [line[:len("why no plan: ") + len(WHY)] for line in lines]
    assert "Traceback" not in done.stderr
    assert "(BLOCKLOC BLOCK1 ?N)" in done.stdout  # the job's failure in the summary says it too


def test_plain_and_live_views_show_the_diagnosis() -> None:
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=200, record=True)
    plain_out = io.StringIO()
    holder: list[LiveView | PlainView] = []

    async def scenario() -> None:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            agent = RobotAgent(AgentConfig(workstation=ws.address),
                               on_event=lambda e: [v.on_event(e) for v in holder])
            live = LiveView(agent.world, agent.map, "robot1", agent.lpl, console=console)
            plain = PlainView(agent.world, plain_out)
            holder.extend([live, plain])
            agent.log.listeners.extend([live.on_message, plain.on_message])
            agent.world.remove_box("block1")
            live.start()
            await agent.start()
            try:
                assert not (await agent.run_job([TASK])).report.ok
            finally:
                live.stop()
                await agent.close()

    asyncio.run(asyncio.wait_for(scenario(), 180))
    lines = [line.split("] ", 1)[1] for line in plain_out.getvalue().splitlines() if "] " in line]
    assert any(line.startswith(f"why no plan: {WHY}") for line in lines)
    live = holder[0]
    assert isinstance(live, LiveView) and live.why.startswith(WHY)
    screen = console.export_text()
    assert "why no plan" in screen and "(BLOCKLOC BLOCK1 ?N)" in screen
