"""The coordinator over real loopback CLAMR, with scripted robots: the fleet's speech acts one by one.

No world and no robot processes: each "robot" is a CLAMR client that says
what a fleet member would; simulated time is fed to the coordinator as the
runner does from the world's snapshots.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

import warehouse_maps as wm
from clamr import Message, Performative, Symbol, acknowledge, to_plain
from clamr.aio import ClamrClient
from robot.cpl import fleet_speech as speech
from robot.cpl.fleet_layout import FleetLayout
from robot.errors import FleetError
from robot.fleet.coordinator import Coordinator, CoordinatorConfig

WAREHOUSE = wm.load_map("warehouse")


def run(body: Callable[[Coordinator, dict[str, ClamrClient]], Awaitable[None]], robots: int = 2) -> None:
    async def main() -> None:
        said: list[str] = []
        coordinator = Coordinator(FleetLayout.of(WAREHOUSE, robots), CoordinatorConfig(lease_s=5.0),
                                  notify=lambda t, text: said.append(text))
        host, port = await coordinator.start()
        clients = {}
        try:
            for i in range(1, robots + 1):
                rid = f"robot{i}"
                clients[rid] = await ClamrClient.connect(host, port, sender=rid, receiver="coordinator",
                                                         id_prefix=f"r{i}", keepalive_s=None)
                await clients[rid].send(speech.status({"time-s": 0.0, "at": WAREHOUSE.robot(rid).node}, sender=rid))
            await asyncio.wait_for(coordinator.begin(), 10)
            await body(coordinator, clients)
        finally:
            for client in clients.values():
                await client.aclose()
            await coordinator.close()

    asyncio.run(asyncio.wait_for(main(), 60))


async def incoming(client: ClamrClient, action: str, performative: Performative = Performative.INFORM) -> Message:
    while True:
        event = await client.next_incoming(timeout=10)
        if isinstance(event, Message) and event.performative is performative and event.action_name == action:
            return event


def params(message: Message) -> dict[str, Any]:
    return {k: to_plain(v) for k, v in message.params.items()}


def test_an_announced_box_goes_to_the_cheapest_offer_and_the_other_is_told() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        await coordinator.on_box("box1", "n66", arrived=True)
        for client in robots.values():
            assert params(await incoming(client, "BLOCKLOC")) == {"block": "BOX1", "node": "N66"}
        announced = {rid: speech.read_announce(await incoming(c, "ANNOUNCE")) for rid, c in robots.items()}
        assert announced["robot1"][2] == [("t1", "box1", "n66", "n65")] == announced["robot2"][2]
        cost = {"robot1": 12.0, "robot2": 6.0}
        offers = {rid: asyncio.ensure_future(c.request(speech.offer(
            "t1", ("deliver", rid, "box1", "n65", WAREHOUSE.robot(rid).node), cost[rid], id=f"o-{rid}", sender=rid)))
            for rid, c in robots.items()}
        assert (await offers["robot2"]).performative is Performative.ACK_LEDGE      # won
        lost = await offers["robot1"]
        assert lost.action_name == "AWARD" and params(lost) == {"task-id": "T1", "winner": "ROBOT2", "cost": 6.0}
        task = await incoming(robots["robot2"], "TASK", Performative.REQUEST)
        assert params(task) == {"task": ("DELIVER", "ROBOT2", "BOX1", "N65", "N60"), "task-id": "T1"}
        await robots["robot2"].send(acknowledge(task, id="a-1"))
        await robots["robot2"].send(Message(Performative.INFORM, action="TASK", sender="robot2", id="d-1",
                                            in_reply_to=task.id, params={"status": Symbol("done")}))
        await asyncio.wait_for(coordinator.until(lambda: coordinator.dispatcher.tasks["t1"].state == "done"), 10)
        assert coordinator.dispatcher.tasks["t1"].state == "done" and coordinator.robots["robot2"].tasks_done == 1

    run(body)


def test_a_route_waits_for_the_robot_that_holds_it_and_is_granted_on_release() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        first = await robots["robot1"].request(speech.reserve("x1", ["n00", "n20", "n40", "n41"],
                                                              [("n00", "n20"), ("n20", "n40"), ("n40", "n41")],
                                                              id="v-1", sender="robot1"))
        assert first.action_name == "RESERVE" and params(first) == {"granted": "T"}
        second = asyncio.ensure_future(robots["robot2"].request(speech.reserve(
            "x2", ["n60", "n40", "n20", "n21"], [("n40", "n60"), ("n20", "n40"), ("n20", "n21")],
            id="v-2", sender="robot2")))
        notice = await incoming(robots["robot2"], "WAITING")
        blocked_by, on = speech.read_waiting(notice)
        assert blocked_by == ["robot1"] and on == ["n20", "n20~n40", "n40"]
        assert not second.done()
        await robots["robot1"].send(speech.release([], [], "n41", sender="robot1", everything=True))
        grant = await asyncio.wait_for(second, 10)
        assert grant.action_name == "RESERVE"
        assert coordinator.robots["robot2"].waits == 1

    run(body)


def test_a_route_through_another_robots_home_is_refused() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        answer = await robots["robot1"].request(speech.reserve("x1", ["n00", "n20", "n40", "n60"],
                                                               [("n00", "n20"), ("n20", "n40"), ("n40", "n60")],
                                                               id="v-1", sender="robot1"))
        assert answer.is_failure and "n60, robot2's home" in str(answer.param("reason"))

    run(body)


def test_a_silent_robot_loses_its_lease_its_route_and_its_task() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        await robots["robot1"].request(speech.reserve("x1", ["n00", "n01", "n02"], [("n00", "n01"), ("n01", "n02")],
                                                      id="v-1", sender="robot1"))
        waiting = asyncio.ensure_future(robots["robot2"].request(speech.reserve(
            "x2", ["n60", "n61", "n62", "n63", "n43", "n23", "n03", "n02"],
            [("n60", "n61"), ("n61", "n62"), ("n62", "n63"), ("n43", "n63"), ("n23", "n43"), ("n03", "n23"),
             ("n02", "n03")], id="v-2", sender="robot2")))
        await incoming(robots["robot2"], "WAITING")
        # The world's clock alone lapses nobody: the robots' messages may be behind it.
        await coordinator.on_clock(30.0)
        assert coordinator.robots["robot1"].lost_at_s is None
        # robot2 keeps reporting; robot1 has gone quiet.
        await robots["robot2"].send(speech.status({"time-s": 4.0, "at": "n60"}, sender="robot2"))
        await asyncio.wait_for(coordinator.until(lambda: coordinator.robots["robot2"].last_seen_s == 4.0), 10)
        assert not waiting.done() and coordinator.robots["robot1"].lost_at_s is None
        await robots["robot2"].send(speech.status({"time-s": 5.5, "at": "n60"}, sender="robot2"))
        # robot1 last heard at 0.0: past the 5 s lease
        await asyncio.wait_for(coordinator.until(lambda: coordinator.robots["robot1"].lost_at_s is not None), 10)
        assert coordinator.robots["robot1"].lost_at_s == 5.5
        assert (await asyncio.wait_for(waiting, 10)).action_name == "RESERVE"
        refused = await robots["robot1"].request(speech.reserve("x3", ["n00"], [], id="v-3", sender="robot1"))
        assert refused.is_failure and refused.param("code") == Symbol("lease-lapsed")

    run(body)


def test_a_backlog_read_one_connection_after_the_other_lapses_nobody() -> None:
    """A busy coordinator reads a whole backlog of one robot's connection before the next robot's.

    Both robots report, turn by turn, 12 simulated seconds while the
    coordinator's loop gets no turn (a send that the kernel takes at once
    does not yield), as a starved coordinator process meets them: robot1's
    reports then reach the coordinator's inbox before any of robot2's, though
    robot2 had said each as early.  Nobody is silent, so nobody's lease lapses.
    """
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        for tick in range(1, 25):
            for rid in ("robot1", "robot2"):
                await robots[rid].send(speech.status({"time-s": tick / 2, "at": WAREHOUSE.robot(rid).node},
                                                     sender=rid))
        for i, rid in enumerate(("robot1", "robot2")):       # an answer: the coordinator has read all before it
            answer = await robots[rid].request(speech.reserve("x", [WAREHOUSE.robot(rid).node], [], id=f"b-{i}",
                                                              sender=rid))
            assert not answer.is_failure, answer
        assert [coordinator.robots[rid].lost_at_s for rid in robots] == [None, None]
        assert [coordinator.robots[rid].last_seen_s for rid in robots] == [12.0, 12.0]

    run(body)


def test_messages_from_outside_the_fleet_are_refused() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        assert coordinator.server is not None
        stranger = await ClamrClient.connect(coordinator.server.host, coordinator.server.port, sender="robot9",
                                             receiver="coordinator", keepalive_s=None)
        try:
            answer = await stranger.request(speech.reserve("x", ["n00"], [], id="s-1", sender="robot9"))
            assert answer.is_failure and "found sender robot9" in str(answer.param("reason"))
        finally:
            await stranger.aclose()

    run(body)


def test_a_fleet_of_one_still_runs_the_contract_net() -> None:
    async def body(coordinator: Coordinator, clients: dict[str, ClamrClient]) -> None:
        await coordinator.on_box("box1", "n26", arrived=True)
        _round, _deadline, tasks = speech.read_announce(await incoming(clients["robot1"], "ANNOUNCE"))
        assert tasks == [("t1", "box1", "n26", "n25")]

    run(body, robots=1)


def test_a_lost_robots_box_back_on_the_truck_is_announced_again_when_it_arrives() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        await coordinator.on_box("box1", "n66", arrived=True)
        for rid, client in robots.items():
            await incoming(client, "ANNOUNCE")
            asyncio.ensure_future(client.request(speech.offer(
                "t1", ("deliver", rid, "box1", "n65", WAREHOUSE.robot(rid).node), 6.0 if rid == "robot2" else 12.0,
                id=f"o-{rid}", sender=rid)))
        task = await incoming(robots["robot2"], "TASK", Performative.REQUEST)
        await robots["robot2"].send(acknowledge(task, id="a-1"))
        await coordinator.on_box("box1", None)                  # robot2 picked it up ...
        await robots["robot1"].send(speech.status({"time-s": 6.0, "at": "n00"}, sender="robot1"))
        # ... and went silent: its lease lapses
        await asyncio.wait_for(coordinator.until(lambda: coordinator.robots["robot2"].lost_at_s is not None), 10)
        assert coordinator.robots["robot2"].lost_at_s == 6.0
        assert coordinator.dispatcher.tasks["t1"].state == "held"   # box1 is on its way back to the ramp
        await coordinator.on_box("box1", "n66", arrived=True)    # the truck brings it again
        _round, _deadline, tasks = speech.read_announce(await incoming(robots["robot1"], "ANNOUNCE"))
        assert tasks == [("t1", "box1", "n66", "n65")]
        assert coordinator.dispatcher.tasks["t1"].taken_back == 1

    run(body)


async def _job(client: ClamrClient) -> Message:
    """The next job the coordinator sends ``client``'s robot, acknowledged."""
    task = await incoming(client, "TASK", Performative.REQUEST)
    await client.send(acknowledge(task, id=f"a-{task.id}"))
    return task


async def _done(client: ClamrClient, task: Message, rid: str) -> None:
    await client.send(Message(Performative.INFORM, action="TASK", sender=rid, id=f"d-{task.id}",
                              in_reply_to=task.id, params={"status": Symbol("done")}))


def test_an_operators_job_for_a_busy_robot_is_queued_in_order_sent_when_it_is_free_or_withdrawn() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        first = await coordinator.dispatch("robot1", [("GOTO", "ROBOT1", "N03")])
        assert (first.task.id, first.place) == ("t1", 0)
        sent = await _job(robots["robot1"])
        assert params(sent)["task-id"] == "T1"
        second = await coordinator.dispatch("robot1", [("GOTO", "ROBOT1", "N01")])
        third = await coordinator.dispatch("robot1", [("GOTO", "ROBOT1", "N00")])
        assert [(d.task.id, d.place, d.task.state) for d in (second, third)] == [("t2", 1, "queued"),
                                                                                   ("t3", 2, "queued")]
        assert coordinator.snapshot()["tasks"]["t3"]["place"] == 2
        assert coordinator.snapshot()["robots"]["robot1"]["queued"] == ["t2", "t3"]
        # robot2 is idle: its job goes at once, whatever robot1's queue holds.
        other = await coordinator.dispatch("robot2", [("GOTO", "ROBOT2", "N61")])
        assert other.place == 0 and params(await _job(robots["robot2"]))["task-id"] == "T4"
        # Withdrawn before it began: cancelled at the coordinator, and t3 moves up.
        assert coordinator.queued_for("t2") == "robot1"
        withdrawn = await coordinator.withdraw("robot1", "t2")
        assert withdrawn.state == "cancelled" and coordinator.queued_for("t2") is None
        assert coordinator.snapshot()["tasks"]["t3"]["place"] == 1
        with pytest.raises(FleetError, match=r"expected a task queued for robot2, found t3 queued for robot1"):
            await coordinator.withdraw("robot2", "t3")
        # robot1 ends t1: its next job is t3 (t2 never reaches it), sent before any contract net could award it.
        await _done(robots["robot1"], sent, "robot1")
        following = await _job(robots["robot1"])
        assert params(following)["task-id"] == "T3" and params(following)["tasks"] == (("GOTO", "ROBOT1", "N00"),)
        assert coordinator.dispatcher.tasks["t1"].state == "done"
        await asyncio.wait_for(coordinator.until(lambda: coordinator.dispatcher.tasks["t3"].state == "awarded"), 10)
        assert coordinator.robots["robot1"].current == "t3" and not coordinator.robots["robot1"].queued

    run(body)


def test_a_lost_robots_queued_jobs_fail_with_it_each_with_an_alert() -> None:
    async def body(coordinator: Coordinator, robots: dict[str, ClamrClient]) -> None:
        await coordinator.dispatch("robot1", [("GOTO", "ROBOT1", "N03")])
        await _job(robots["robot1"])
        queued = await coordinator.dispatch("robot1", [("GOTO", "ROBOT1", "N00")])
        assert queued.place == 1
        await robots["robot2"].send(speech.status({"time-s": 6.0, "at": "n60"}, sender="robot2"))
        await asyncio.wait_for(coordinator.until(lambda: coordinator.robots["robot1"].lost_at_s is not None), 10)
        assert [coordinator.dispatcher.tasks[t].state for t in ("t1", "t2")] == ["failed", "failed"]
        alerts = [(f["kind"], f["text"]) for f in coordinator.failures]
        assert ("failed", "t2 (queued for robot1) not run: robot1 is lost") in alerts, alerts
        assert coordinator.robots["robot1"].queued == deque()

    run(body)
