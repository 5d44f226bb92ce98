"""When a POB fails or the world differs from the plan, the LPL re-plans (physics + real workstation)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pymunk

import warehouse_maps as wm
from clamr import Message, Performative, encode
from robot.agent import AgentConfig, RobotAgent
from robot.lpl.job import JobEvent, JobReport
from robot.world import Rect
from workstation import WorkstationConfig, running_workstation

TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")


def run_job(prepare: Callable[[RobotAgent], None] = lambda _agent: None,
            task: tuple[str, ...] = TASK, **config: Any) -> tuple[RobotAgent, JobReport]:
    """One job against a real workstation (embedded planner) on a free loopback port.

    ``prepare`` changes the robot's world before the job starts (a crate on
    a track, a box taken away); the agent is returned closed, its world as
    the job left it.
    """
    async def scenario() -> tuple[RobotAgent, JobReport]:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            agent = RobotAgent(AgentConfig(workstation=ws.address, **config))
            prepare(agent)
            await agent.start()
            try:
                return agent, (await agent.run_job([task])).report
            finally:
                await agent.close()

    return asyncio.run(asyncio.wait_for(scenario(), 180))


def test_blocked_track_is_avoided_after_a_failed_follow_line() -> None:
    # A crate on the track between node4 and node5 (the plan's route).
    agent, report = run_job(lambda agent: agent.world.add_obstacle("crate", Rect(0.72, 0.96, 0.80, 1.04)))
    assert report.ok, report.failure
    assert report.replans == 1
    assert "FOLLOW_LINE at node4 failed: blocked" in report.plans[1].reason
    # The second plan starts from node4, where the robot backed off to.
    assert report.plans[1].steps[0] == ("!MOVE", "ROBOT1", "NODE4", "NODE6")
    assert frozenset(("node4", "node5")) in agent.lpl.translator.blocked
    assert agent.world.box_place("block1") == "node11"
    assert agent.world.nearest_node()[0] == "node11"


def test_box_moved_mid_job_triggers_a_new_plan_from_the_new_state() -> None:
    async def scenario() -> None:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            events: list[JobEvent] = []
            moved = asyncio.Event()

            def on_event(event: JobEvent) -> None:
                events.append(event)
                if event.kind == "step" and event.step_index == 0 and not moved.is_set():
                    moved.set()

            agent = RobotAgent(
                AgentConfig(workstation=ws.address, listen="127.0.0.1:0"), on_event=on_event
            )
            bound = await agent.start()
            assert bound is not None
            reader, writer = await asyncio.open_connection(*bound)

            async def ramp_sensor() -> None:
                # While the robot drives to node6, someone moves block1 to node7
                # and the ramp's sensor tells the robot.
                await moved.wait()
                box = agent.world.box("block1")
                box.body.position = pymunk.Vec2d(*agent.world.place_box_xy("node7"))
                box.body.velocity = (0, 0)
                agent.world.space.reindex_shapes_for_body(box.body)
                writer.write(encode(Message(Performative.INFORM, action="BLOCKLOC", sender="ramp1",
                                            params={"block": _sym("block1"), "node": _sym("node7")})))
                await writer.drain()

            sensor = asyncio.ensure_future(ramp_sensor())
            try:
                report = (await agent.run_job([TASK])).report
            finally:
                await sensor
                writer.close()
                await agent.close()
            assert report.ok, report.failure
            assert report.replans == 1
            assert "the world changed" in report.plans[1].reason
            assert report.plans[1].steps[0] == ("!MOVE", "ROBOT1", "NODE6", "NODE7")
            assert agent.world.box_place("block1") == "node11"
            assert agent.log.plan_requests_sent == 2

    asyncio.run(asyncio.wait_for(scenario(), 180))


def test_missing_box_fails_the_job_with_a_reason_instead_of_crashing() -> None:
    agent, report = run_job(lambda agent: agent.world.remove_box("block1"))
    assert not report.ok
    assert report.replans == 1
    failure = report.failure or ""
    assert failure.startswith("re-planning after PICKUP at node6 failed: no box in reach")
    assert "no plan" in failure
    assert "BLOCK1" not in agent.lpl.world.cargo  # the belief was corrected
    assert report.pobs[:8] == ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
                               "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "TURN_RIGHT"]


def _sym(text: str) -> object:
    from clamr import Symbol

    return Symbol(text)


def test_blocked_while_carrying_the_box_replans_the_rest_of_the_delivery() -> None:
    # A crate on node4-node10: only the loaded leg (step 3) uses that track.
    agent, report = run_job(lambda agent: agent.world.add_obstacle("crate", Rect(0.46, 1.22, 0.54, 1.30)))
    assert report.ok, report.failure
    assert report.replans == 1
    assert "FOLLOW_LINE at node4 failed: blocked" in report.plans[1].reason
    # Holding block1, the rest is: go to node11, put it down.
    assert report.plans[1].steps == (
        ("!MOVE", "ROBOT1", "NODE4", "NODE11"),
        ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
    )
    assert agent.world.box_place("block1") == "node11"
    assert agent.world.nearest_node()[0] == "node11"


def test_carrying_through_a_node_whose_place_ahead_is_occupied_needs_no_replan(tmp_path: Path) -> None:
    """block2 sits on node5's place (north); delivering block1 to node12 drives node6 -> node5
    heading north with block1 in the gripper.  The robot stops on node5 short of block2, so the
    first plan runs through: no reactive stop, no re-plan."""
    data = json.loads(wm.map_path("forklift").read_text())
    data["cargo"].append({"id": "block2", "place": "node5"})
    path = tmp_path / "two-boxes.json"
    path.write_text(json.dumps(data))

    agent, report = run_job(task=("UNLOAD", "ROBOT1", "BLOCK1", "NODE12"), map_name=str(path))
    assert report.ok, report.failure
    assert report.replans == 0 and len(report.plans) == 1
    assert ("!MOVE", "ROBOT1", "NODE6", "NODE12") in report.plans[0].steps
    assert agent.world.box_place("block1") == "node12"
    assert agent.world.box_place("block2") == "node5"
