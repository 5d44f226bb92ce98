"""The live view and its plain-line fallback show the job as it happens."""

from __future__ import annotations

import asyncio
import io
import re
import socket

from rich.console import Console

import warehouse_maps as wm
from robot.agent import AgentConfig, RobotAgent
from robot.comms import Backoff, LinkConfig
from robot.comms.log import MessageRecord
from robot.lpl.job import JobEvent
from robot.view import LiveView, PlainView, ascii_map, make_view
from robot.world import World

TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")


def run_job_with(view_factory: object) -> RobotAgent:
    """A real job, planned on board (no workstation needed), watched by a view."""
    views: list[object] = []

    async def scenario() -> RobotAgent:
        agent = RobotAgent(AgentConfig(onboard_fallback=True), on_event=lambda e: views[0].on_event(e))  # type: ignore[attr-defined]
        views.append(view_factory(agent))  # type: ignore[operator]
        views[0].start()  # type: ignore[attr-defined]
        await agent.start()
        try:
            assert (await agent.run_job([TASK])).report.ok
        finally:
            views[0].stop()  # type: ignore[attr-defined]
            await agent.close()
        return agent

    return asyncio.run(scenario())


def test_plain_view_prints_one_line_per_step_and_pob() -> None:
    out = io.StringIO()
    run_job_with(lambda agent: PlainView(agent.world, out))
    lines = out.getvalue().splitlines()
    assert any("plan of 4 steps from the onboard planner" in line for line in lines)
    assert sum("] POB " in line for line in lines) == 19
    assert [line.split("] ", 1)[1] for line in lines if "] step " in line] == [
        "step 1/4 (!MOVE ROBOT1 NODE1 NODE6): 7 POBs",
        "step 2/4 (!PICKUP ROBOT1 BLOCK1): 2 POBs",
        "step 3/4 (!MOVE ROBOT1 NODE6 NODE11): 8 POBs",
        "step 4/4 (!PUTDOWN ROBOT1 BLOCK1 NODE11): 2 POBs",
    ]
    assert lines[-1].endswith("job done")


def test_live_view_draws_map_progress_and_messages() -> None:
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=120, record=True)
    holder: list[LiveView] = []

    def factory(agent: RobotAgent) -> LiveView:
        view = LiveView(agent.world, agent.map, "robot1", agent.lpl, console=console)
        holder.append(view)
        return view

    run_job_with(factory)
    view = holder[0]
    view.on_message(MessageRecord("out", "workstation", "(REQUEST :id r1-1 :action PLAN)", "REQUEST", "PLAN", 0.0))
    assert view.pobs_total == 19 and view.pobs_done == 19
    text = console.export_text()
    assert "robot1 on forklift" in text
    assert "4/4 (!PUTDOWN ROBOT1 BLOCK1 NODE11)" in text
    assert "PUTDOWN" in text


def test_make_view_degrades_when_not_a_tty() -> None:
    m = wm.load_map("forklift")
    world = World(m, robot_id="robot1")
    assert isinstance(make_view(world, m, "robot1", "auto"), PlainView)  # pytest captures stderr
    assert isinstance(make_view(world, m, "robot1", "live"), LiveView)


def test_ascii_map_marks_robot_places_and_boxes() -> None:
    m = wm.load_map("forklift")
    rows = ascii_map(m, World(m, robot_id="robot1"))
    text = "\n".join(rows)
    assert text.count("B") == 1 and text.count("^") == 1
    r = next(i for i, row in enumerate(rows) if "^" in row)
    c = rows[r].index("^")
    # node1 (bottom left, facing north): the track up to node2 (a place) above it, the ramp east of it
    assert rows[r - 1][c] == "|" and rows[r - 2][c] == "#"
    assert "▒" in rows[r][c:] and "▒" in rows[-1]
    assert "█" in rows[1]  # shelf1 between node11 and node3


def test_ascii_map_draws_the_robot_where_it_really_is_between_nodes() -> None:
    m = wm.load_map("forklift")
    world = World(m, start=("node1", "north"))
    at_node1 = ascii_map(m, world)
    world.interface.set_wheel_speeds(0.2, 0.2)
    while world.pose().y_m < 0.25:   # half way to node2
        world.step()
    halfway = ascii_map(m, world)
    r1 = next(i for i, row in enumerate(at_node1) if "^" in row)
    r2 = next(i for i, row in enumerate(halfway) if "^" in row)
    assert r2 == r1 - 1 and at_node1[r1 - 1] != halfway[r1 - 1]


def run_job_unreachable(view_factory: object) -> None:
    """A job whose workstation refuses every connection: the link's progress goes to the view."""
    views: list[object] = []

    async def scenario(port: int) -> None:
        patience = LinkConfig(give_up_after_s=0.6, backoff=Backoff(initial_s=0.15, max_s=0.15, jitter=0))
        config = AgentConfig(workstation=f"127.0.0.1:{port}", onboard_fallback=True, link=patience)
        agent = RobotAgent(config, on_event=lambda e: views[0].on_event(e),  # type: ignore[attr-defined]
                           notify=lambda text: views[0].note(text))  # type: ignore[attr-defined]
        views.append(view_factory(agent))  # type: ignore[operator]
        views[0].start()  # type: ignore[attr-defined]
        try:
            assert (await agent.run_job([TASK])).report.ok  # planned on board in the end
        finally:
            views[0].stop()  # type: ignore[attr-defined]
            await agent.close()

    with socket.socket() as held:  # bound, never listening: every connect is refused
        held.bind(("127.0.0.1", 0))
        asyncio.run(scenario(held.getsockname()[1]))


PROGRESS = re.compile(r"workstation 127\.0\.0\.1:\d+ unreachable \(connection refused\); retrying, attempt (\d+), "
                      r"next in 0\.1 s")


def test_both_views_say_the_workstation_is_unreachable_while_the_robot_retries() -> None:
    out = io.StringIO()
    run_job_unreachable(lambda agent: PlainView(agent.world, out))
    attempts = [int(m.group(1)) for m in PROGRESS.finditer(out.getvalue())]
    assert attempts[:2] == [2, 3]
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=160, record=True)
    run_job_unreachable(lambda agent: LiveView(agent.world, agent.map, "robot1", agent.lpl, console=console))
    assert PROGRESS.search(console.export_text())


def test_every_count_on_the_live_view_comes_from_one_record() -> None:
    """After each event of a real job, the screen shows one step count and one POB count, and they agree."""
    snapshots: list[tuple[str, str, str]] = []

    class Watched(LiveView):
        def on_event(self, event: JobEvent) -> None:
            super().on_event(event)
            if event.kind in ("step", "pob-done"):
                shot = Console(file=io.StringIO(), width=120, record=True)
                shot.print(self._render())
                step = f"{event.step_index + 1}/{event.step_total}" if event.kind == "step" else ""
                snapshots.append((shot.export_text(), step, f"{self.pobs_done}/{self.pobs_total}"))

    console = Console(file=io.StringIO(), force_terminal=True, width=120)
    run_job_with(lambda agent: Watched(agent.world, agent.map, "robot1", agent.lpl, console=console))
    assert len(snapshots) == 4 + 19
    current_step = ""
    for text, step, pobs in snapshots:
        current_step = step or current_step
        assert sorted(re.findall(r"\b\d+/\d+\b", text)) == sorted([current_step, pobs]), text
    assert "4 steps from the onboard planner; 19/19 POBs done" in snapshots[-1][0]
