"""Driving the robot by hand over CLAMR: actions, sequences, conditionals, STOP and CANCEL.

A real agent in this process (real pymunk physics, real loopback socket);
the test is the peer.  Where nothing may move, the simulator's own ground
truth is compared before and after: the pose, bit for bit, and the physics
step counter (no step at all was taken).
"""

from __future__ import annotations

import asyncio
from typing import Any

from robot_peer_kit import Client, with_robot

from clamr import AnyMessage, Conditional, Message, Performative, Sequence, Symbol, from_plain, request
from robot.agent import RobotAgent


def act(name: str, ident: str | None = None, **params: object) -> Message:
    return request(name, params, id=ident, sender="operator")


def field(outcome: Any, key: str) -> Any:
    """One property of an outcome (a plist such as ``(:action turn :status done ...)``)."""
    return dict(zip(outcome[::2], outcome[1::2]))[from_plain(f":{key}")]


def listed(answer: Message, key: str = "outcomes") -> Any:
    value = answer.param(key)
    assert isinstance(value, tuple), answer
    return value


def statuses(answer: Message) -> list[str]:
    return [str(field(o, "status")) for o in listed(answer)]


def test_bad_actions_and_parameters_are_refused_and_nothing_moves() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        world = agent.world
        pose, steps = world.pose(), world.steps
        refused: list[tuple[AnyMessage, str | None, str]] = [
            (act("TURN", "b1", direction="sideways"), "bad-request", "expected right or left, found sideways"),
            (act("GOTO", "b2", node="node99"), "bad-request", "expected a node of map 'forklift'"),
            (act("JUMP", "b3"), None, "found REQUEST :action JUMP"),
            (act("FOLLOW-LINE", "b4", speed=3), "bad-request", "FOLLOW-LINE takes no parameters, found :speed"),
            # Two good members and a bad third: refused whole, so not even the first moves.
            (Sequence((act("FOLLOW-LINE"), act("FOLLOW-LINE"), act("TURN", direction="up")), id="b5",
                      sender="operator"), "bad-request", "member 3: TURN :direction"),
            (Conditional(from_plain(("holding", "robot1", "blok1")), act("PICKUP"), id="b6", sender="operator"),
             "bad-request", ":if: expected (holding robot1 blok1) to name robots, nodes or boxes"),
        ]
        for message, code, reason in refused:
            await c.send(message)
            answer = await c.receive()  # no ACK-LEDGE: refused before it was accepted
            assert answer.is_failure and answer.in_reply_to == message.id, answer
            assert reason in str(answer.param("reason"))
            if code is not None:
                assert answer.param("code") == Symbol(code)
        # Well formed, but impossible from here (no line to the west of node1): accepted, then refused
        # when its turn comes, before any POB starts.
        answer = await c.ask(act("TURN", "b7", direction="left"))
        assert answer.is_failure and answer.param("code") == Symbol("not-possible")
        assert "expected a line to the west for the turn to find" in str(answer.param("reason"))
        assert world.pose() == pose and world.steps == steps  # not one physics step was taken
        assert agent.lpl.world.pose.node == "node1" and agent.lpl.world.pose.heading == "north"

    with_robot(body)


def test_a_failing_member_stops_its_sequence_and_the_rest_is_skipped() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        # Turn to face node1's (empty) ramp place and try to pick block1 up there: the PICKUP POB's own
        # reactive check finds no box in reach; the FOLLOW-LINE after it never starts.
        seq = Sequence((act("TURN", direction="right"), act("PICKUP", block="block1"), act("FOLLOW-LINE")),
                       id="s1", sender="operator")
        answer = await c.ask(seq)
        assert answer.is_failure and answer.param("code") == Symbol("pob-failed")
        reason = str(answer.param("reason"))
        assert reason.startswith("member 2 (pickup) failed: PICKUP at node1 failed: no box in reach"), reason
        assert statuses(answer) == ["done", "failed", "skipped"]
        assert answer.param("executed") == (Symbol("TURN_RIGHT"),)  # the failed PICKUP is not counted as run
        world = agent.world
        assert world.nearest_node()[0] == "node1" and world.pose().compass == "east"
        assert world.box_place("block1") == "node6" and world.held_box() is None
        # The belief about block1 (on node6) is not forgotten for a failure at another place.
        assert agent.lpl.world.cargo == {"BLOCK1": "node6"}

    with_robot(body)


def test_a_sequence_may_hold_tasks_and_a_conditional_picks_its_branch_from_the_beliefs() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        task = request("TASK", {"task": ("unload", "robot1", "block1", "node12")})
        back = Conditional(from_plain(("blockloc", "block1", "node12")), act("GOTO", node="node1"),
                           act("GOTO", node="node6"))
        answer = await c.ask(Sequence((task, back), id="s2", sender="operator"))
        assert answer.action_name == "SEQUENCE" and answer.param("status") == Symbol("done"), answer
        first, second = listed(answer)
        assert first[:4] == from_plain((":action", "task", ":status", "done"))
        assert field(second, "branch") == Symbol("then")
        assert agent.world.box_place("block1") == "node12" and agent.world.nearest_node()[0] == "node1"
        # A false test and no :else: nothing runs, and the answer says so.
        none = await c.ask(Conditional(from_plain(("holding", "robot1", "block1")), act("PICKUP"), id="c1",
                                       sender="operator"))
        assert none.action_name == "CONDITIONAL" and none.param("branch") == Symbol("none")
        assert none.param("status") == Symbol("done") and none.param("pobs") == 0

    with_robot(body)


def test_beliefs_answer_holds_and_beliefs_queries() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        holds = await c.ask(Message(Performative.QUERY, action="HOLDS", id="q1", sender="operator",
                                    params={"literal": from_plain(("blockloc", "block1", "node6"))}))
        assert holds.action_name == "HOLDS" and holds.param("holds") == Symbol("t")
        conj = from_plain(("and", ("at", "robot1", "node1"), ("not", ("holding", "robot1", "nothing"))))
        nope = await c.ask(Message(Performative.QUERY, action="HOLDS", id="q2", sender="operator",
                                   params={"literal": conj}))
        assert nope.param("holds") == Symbol("nil")
        beliefs = await c.ask(Message(Performative.QUERY, action="BELIEFS", id="q3", sender="operator"))
        facts = beliefs.param("facts")
        assert facts == from_plain(tuple(tuple(p.lower() for p in f) for f in agent.lpl.world.facts()))
        assert from_plain(("at", "robot1", "node1")) in facts  # type: ignore[operator]
        bad = await c.ask(Message(Performative.QUERY, action="HOLDS", id="q4", sender="operator"))
        assert bad.is_failure and "expected :literal" in str(bad.param("reason"))

    with_robot(body)


def test_stop_and_cancel_get_through_while_a_long_sequence_runs() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        laps = [act("GOTO", node=n) for n in ("node14", "node1") * 16]
        long = Sequence(tuple(laps), id="long", sender="operator")
        await c.send(long)
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        queued = act("GOTO", "later", node="node6")
        await c.send(queued)
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        kept = act("FOLLOW-LINE", "kept")
        await c.send(kept)
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        # CANCEL one queued job by its id: answered at once, and that job ends cancelled when its turn comes.
        await c.send(act("CANCEL", "x1", id=Symbol("later")))
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        cancel_done = await c.receive()
        assert cancel_done.action_name == "CANCEL" and cancel_done.param("cancelled") == Symbol("later")
        # Wait until the long sequence is really driving, then STOP: the running sequence and the queue stop.
        while True:
            status = await c.ask(Message(Performative.QUERY, action="STATUS", id=f"q{agent.world.steps}",
                                         sender="operator"))
            if status.param("running") == Symbol("long") and agent.world.steps > 0:
                break
            await asyncio.sleep(0)
        await c.send(act("STOP", "halt"))
        assert (await c.receive()).performative is Performative.ACK_LEDGE  # acknowledged at once
        # Then, in the order the work comes to rest: the sequence, the STOP itself, the two queued jobs.
        replies = {}
        for _ in range(4):
            message = await c.receive()
            replies[str(message.in_reply_to)] = message
        seq = replies["long"]
        assert seq.action_name == "SEQUENCE" and seq.param("status") == Symbol("cancelled"), seq
        assert "stopped by REQUEST :action STOP from operator (halt)" in str(seq.param("reason"))
        assert statuses(seq)[-1] == "skipped"  # it did not run to its end
        for ident in ("later", "kept"):
            assert replies[ident].param("status") == Symbol("cancelled") and replies[ident].param("pobs") == 0
        stop_done = replies["halt"]
        assert stop_done.action_name == "STOP" and stop_done.param("stopped") == 2
        # The robot came to rest on a node, and its beliefs say which.
        node, off_m = agent.world.nearest_node()
        assert off_m < 0.01 and agent.lpl.world.pose.node == node
        assert stop_done.param("at") == Symbol(node) and agent.cpl.status.jobs_cancelled == 3
        # Nothing left to cancel: a clear refusal naming what runs.
        idle = await c.ask(act("CANCEL", "x2"))
        assert idle.is_failure and "found the robot idle (running nothing; queued nothing)" in str(
            idle.param("reason"))

    with_robot(body)


def test_a_complex_message_without_an_id_is_refused_unsolicited_and_not_run() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        await c.send(Sequence((act("FOLLOW-LINE"),), sender="operator"))
        answer = await c.receive()
        assert answer.is_failure and answer.in_reply_to is None
        assert "expected :id on a SEQUENCE so its outcome can be reported" in str(answer.param("reason"))
        assert agent.world.steps == 0

    with_robot(body)


def test_cancel_stops_a_running_task_between_pobs_and_it_is_answered_cancelled() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        task = request("TASK", {"task": ("unload", "robot1", "block1", "node11")}, id="t1", sender="operator")
        await c.send(task)
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        while True:  # until the job is running and the robot has moved
            status = await c.ask(Message(Performative.QUERY, action="STATUS", id=f"q{agent.world.steps}",
                                         sender="operator"))
            if status.param("running") == Symbol("t1") and agent.world.steps > 0:
                break
            await asyncio.sleep(0)
        await c.send(act("CANCEL", "k1"))  # no :id: the running job
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        first, second = await c.receive(), await c.receive()
        done = {str(m.in_reply_to): m for m in (first, second)}
        answer = done["t1"]
        assert answer.action_name == "TASK" and answer.param("status") == Symbol("cancelled"), answer
        assert "cancelled by REQUEST :action CANCEL from operator (k1)" in str(answer.param("reason"))
        pobs = answer.param("pobs")
        assert isinstance(pobs, int) and 0 < pobs < 19  # stopped part of the way through Fig. 9's 19
        assert done["k1"].action_name == "CANCEL" and done["k1"].param("cancelled") == Symbol("t1")
        node, off_m = agent.world.nearest_node()
        assert off_m < 0.01 and agent.lpl.world.pose.node == node  # at rest on a node it knows
        assert agent.cpl.status.jobs_cancelled == 1 and agent.cpl.status.jobs_failed == 0

    with_robot(body)
