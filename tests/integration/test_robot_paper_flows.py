"""The paper's two flows over loopback with a real workstation (Figs. 3 and 4).

Fig. 4: the library is empty, so REQUEST PLAN goes out, INFORM PLAN comes
back, the library is updated and the POBs run in the pymunk physics.
Fig. 3: the same task again, in an equivalent state: the plan comes from
the library and no message is sent.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from clamr import Performative, decode
from robot.agent import AgentConfig, RobotAgent
from workstation import WorkstationConfig, running_workstation

TASK = ("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")
FIG9 = [
    "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT",
    "FOLLOW_LINE", "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT",
    "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT",
    "PUTDOWN",
]
FIG8 = (
    ("!MOVE", "ROBOT1", "NODE1", "NODE6"),
    ("!PICKUP", "ROBOT1", "BLOCK1"),
    ("!MOVE", "ROBOT1", "NODE6", "NODE11"),
    ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
)


def test_fig4_then_fig3(tmp_path: Path) -> None:
    library = tmp_path / "library.json"

    async def scenario() -> None:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            # --- Fig. 4: empty library ------------------------------------
            first = RobotAgent(AgentConfig(workstation=ws.address, library_path=library))
            await first.start()
            try:
                assert len(first.lpl.library) == 0
                outcome = await first.run_job([TASK])
            finally:
                await first.close()
            report = outcome.report
            assert report.ok, report.failure
            assert [p.source for p in report.plans] == ["workstation"]
            assert report.plans[0].steps == FIG8
            out = [r for r in first.log.records if r.direction == "out"]
            assert len(out) == 1
            request = decode(out[0].text)
            assert request.performative is Performative.REQUEST and request.action_name == "PLAN"
            assert out[0].text.endswith(
                ":state ((free node11) (blockloc block1 node6) (holding robot1 nothing) (at robot1 node1))"
                " :tasks ((unload robot1 block1 node11))))"
            )
            got = [decode(r.text) for r in first.log.records if r.direction == "in"]
            assert [m.performative for m in got] == [Performative.ACK_LEDGE, Performative.INFORM]
            assert got[1].param("steps") == 4
            # Library updated, on disk.
            assert len(first.lpl.library) == 1 and library.exists()
            # POBs executed in the physics: the robot's sensors and wheels did it.
            assert report.pobs == FIG9
            world = first.world
            assert world.nearest_node()[0] == "node11" and world.nearest_node()[1] < 0.02
            assert world.pose().compass == "south"
            assert world.box_place("block1") == "node11"
            served_after_fig4 = ws.server.stats.served

            # --- Fig. 3: same task, equivalent state, plan in the library --
            second = RobotAgent(AgentConfig(workstation=ws.address, library_path=library))
            await second.start()
            try:
                outcome2 = await second.run_job([TASK])
            finally:
                await second.close()
            assert outcome2.report.ok, outcome2.report.failure
            assert [p.source for p in outcome2.report.plans] == ["library"]
            assert second.log.sent == 0 and second.log.plan_requests_sent == 0
            assert ws.server.stats.served == served_after_fig4
            assert outcome2.report.pobs == FIG9
            assert second.world.box_place("block1") == "node11"

    asyncio.run(asyncio.wait_for(scenario(), 120))


def test_library_plan_is_revalidated_against_the_current_state(tmp_path: Path) -> None:
    """A stored plan whose assumptions no longer hold is not reused: a new request goes out."""
    library = tmp_path / "library.json"

    async def scenario() -> None:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            agent = RobotAgent(AgentConfig(workstation=ws.address, library_path=library))
            await agent.start()
            try:
                assert (await agent.run_job([TASK])).report.ok
                # Now block1 sits on node11; ask to move it to node12.
                again = await agent.run_job([("UNLOAD", "ROBOT1", "BLOCK1", "NODE12")])
            finally:
                await agent.close()
            assert again.report.ok, again.report.failure
            assert [p.source for p in again.report.plans] == ["workstation"]
            assert agent.log.plan_requests_sent == 2
            assert agent.world.box_place("block1") == "node12"

    asyncio.run(asyncio.wait_for(scenario(), 120))


def _sbcl() -> tuple[bool, str]:
    from workstation import sbcl_available

    return sbcl_available()


@pytest.mark.sbcl
@pytest.mark.skipif(not _sbcl()[0], reason=f"SHOP2 under SBCL unavailable: {_sbcl()[1]}")
def test_fig4_with_the_real_shop2_under_sbcl() -> None:
    """The same Fig. 4 flow with the workstation forking SHOP2 under SBCL per request."""

    async def scenario() -> None:
        async with running_workstation(WorkstationConfig(planner="sbcl")) as ws:
            agent = RobotAgent(AgentConfig(workstation=ws.address))
            await agent.start()
            try:
                report = (await agent.run_job([TASK])).report
            finally:
                await agent.close()
            assert report.ok, report.failure
            assert report.plans[0].steps == FIG8 and report.plans[0].source == "workstation"
            assert report.pobs == FIG9
            assert agent.world.box_place("block1") == "node11"

    asyncio.run(asyncio.wait_for(scenario(), 180))
