"""The Cooperative Planning Layer answers peers' speech acts (real loopback sockets)."""

from __future__ import annotations

import asyncio

from robot_peer_kit import Client, with_robot

from clamr import Message, Performative, Sequence, Symbol, encode, from_plain, offer_task, request
from robot.agent import AgentConfig, RobotAgent


def test_request_task_is_acknowledged_done_and_answered() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        await c.send(request("TASK", {"task": ("unload", "robot1", "block1", "node11")}, id="p-1", sender="robot2"))
        ack = await c.receive()
        assert ack.performative is Performative.ACK_LEDGE and ack.in_reply_to == Symbol("p-1")
        done = await c.receive()
        assert done.action_name == "TASK" and done.in_reply_to == Symbol("p-1")
        assert done.param("pobs") == 19 and done.param("at") == Symbol("node11")
        assert agent.world.box_place("block1") == "node11"

    with_robot(body)


def test_offer_for_this_robot_is_accepted() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        await c.send(offer_task(("unload", "robot1", "block1", "node12"), id="o-1", sender="robot2"))
        assert (await c.receive()).performative is Performative.ACK_LEDGE
        done = await c.receive()  # news in the offer's conversation: the ACK closed the offer
        assert done.action_name == "TASK" and done.param("status") == Symbol("done")
        assert done.in_reply_to is None and done.conversation_id == Symbol("o-1")
        assert agent.world.box_place("block1") == "node12"

    with_robot(body)


def test_refusals_say_what_was_expected() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        await c.send(request("TASK", {"task": ("unload", "robot1", "block1", "node99")}, id="b-1", sender="p"))
        bad = await c.receive()
        assert bad.is_failure and "NODE99 is not a robot, node or box" in str(bad.param("reason"))
        await c.send(request("TASK", {}, id="b-2", sender="p"))
        assert "expected :task" in str((await c.receive()).param("reason"))
        await c.send(request("DANCE", id="b-3", sender="p"))
        unsupported = await c.receive()
        assert unsupported.is_failure and "expected REQUEST/OFFER/REQUEST-QUEST-WHEN :action TASK" in str(
            unsupported.param("reason"))
        # A sequence is refused whole, before anything runs, when one member is not work the robot can do.
        await c.send(Sequence((request("TASK", {"task": ("unload", "robot1", "block1", "node11")}, id="x-1"),
                               Message(Performative.QUERY, action="STATUS")), id="seq-1", sender="p"))
        seq = await c.receive()
        assert seq.is_failure and seq.in_reply_to == Symbol("seq-1")
        assert "member 2: expected an action request" in str(seq.param("reason"))
        assert "found QUERY :action status" in str(seq.param("reason"))
        assert agent.cpl.jobs.qsize() == 0 and agent.outcomes == []

    with_robot(body)


def test_malformed_lines_from_a_peer_get_an_error_and_the_connection_stays_up() -> None:
    lines = [
        b"this is not CLAMR\n",
        b"(REQUEST :sender p :id m-1 :action TASK :params (:task #.(sb-ext:quit)))\n",
        b"(REQUEST :sender p :id m-2 :action TASK :params (:task (unload robot1 a|b node11)))\n",
        b"(REQUEST :sender p :id m-3 :action TASK :params (:task (unload robot1 foo:bar node11)))\n",
        b"(REQUEST :sender p :id m-4 :action TASK :params (:task (unload robot1 block1 node11))\n",
        b"(" * 300 + b")" * 300 + b"\n",
    ]

    async def body(agent: RobotAgent, c: Client) -> None:
        for number, line in enumerate(lines, 1):
            c.writer.write(line)
            await c.writer.drain()
            answer = await c.receive()
            assert answer.is_failure and answer.param("code") == Symbol("bad-request"), encode(answer)
            assert f"line {number}:" in str(answer.param("reason")) and "found" in str(answer.param("reason"))
            assert answer.in_reply_to is None  # nothing decoded, so nothing to reply to
        await c.send(Message(Performative.QUERY, action="STATUS", id="q-1", sender="p"))
        status = await c.receive()
        assert status.action_name == "STATUS" and status.in_reply_to == Symbol("q-1")
        assert agent.cpl.jobs.qsize() == 0 and agent.outcomes == []

    with_robot(body)


EXPECTED_TASK = "a task is a list whose head is a symbol naming a task of domain forklift"


def test_tasks_whose_head_is_not_a_task_name_are_refused_before_anything_runs() -> None:
    """A string, nil or t as the head, or a task that is not a list: INFORM FAILURE bad-request, no ACK."""
    cases = [
        ('REQUEST', ':task ("unload" robot1 block1 node11)', 'found the string "unload" as the head'),
        ('REQUEST', ':task (nil robot1 block1 node11)', "found the constant nil as the head"),
        ('REQUEST', ':task (T robot1 block1 node11)', "found the constant T as the head"),
        ('REQUEST', ':task (:unload robot1 block1 node11)', "found the keyword :unload as the head"),
        ('REQUEST', ':task ((unload) robot1 block1 node11)', "found the list (unload) as the head"),
        ('REQUEST', ':task (dance robot1 block1 node11)', "which is not a task of domain forklift"),
        ('REQUEST', ':task unload', "found the symbol unload, which is not a list"),
        ('REQUEST', ':task nil', "found the constant nil, which is not a list"),
        ('REQUEST', ':task "(unload robot1 block1 node11)"',
         'found the string "(unload robot1 block1 node11)", which is not a list'),
        ('REQUEST', ':task ()', "found the empty list ()"),
        ('REQUEST', ':tasks ((unload robot1 block1 node11) ("load" robot1 block1 node7))',
         'found the string "load" as the head'),
        ('REQUEST', ':tasks (unload robot1 block1 node11)', "found the symbol unload, which is not a list"),
        ('REQUEST', ':task (unload robot1 "block1" node11)', 'to be symbols like robot1 or node11, found the string'),
        ('OFFER', ':task ("unload" robot1 block1 node12)', 'found the string "unload" as the head'),
        ('REQUEST-QUEST-WHEN :signal go', ':task ("unload" robot1 block1 node11)',
         'found the string "unload" as the head'),
    ]

    async def body(agent: RobotAgent, c: Client) -> None:
        for number, (performative, params, found) in enumerate(cases, 1):
            line = f"({performative} :sender p :id h-{number} :action TASK :params ({params}))\n"
            c.writer.write(line.encode())
            await c.writer.drain()
            answer = await c.receive()  # the refusal itself: no ACK-LEDGE comes first
            reason = str(answer.param("reason"))
            assert answer.is_failure and answer.in_reply_to == Symbol(f"h-{number}"), (line, encode(answer))
            assert answer.param("code") == Symbol("bad-request"), (line, reason)
            assert reason.startswith("bad-request: expected"), (line, reason)
            assert found in reason, (line, reason)
            if "arguments" not in reason and ":tasks is a list" not in reason:
                assert EXPECTED_TASK in reason and "(!move, !pickup, !putdown, goto, load, unload)" in reason, reason
        await c.send(Message(Performative.QUERY, action="STATUS", id="q-1", sender="p"))
        status = await c.receive()
        assert status.param("queued") == 0 and status.param("waiting") == 0 and status.param("busy") == Symbol("nil")
        assert agent.cpl.jobs.qsize() == 0 and agent.cpl.waiting == {} and agent.outcomes == []
        assert agent.log.plan_requests_sent == 0

    with_robot(body)


def test_a_request_with_both_task_and_tasks_is_refused_as_ambiguous() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        both = {"task": ("unload", "robot1", "block1", "node11"), "tasks": (("unload", "robot1", "block1", "node12"),)}
        await c.send(request("TASK", both, id="a-1", sender="p"))
        answer = await c.receive()
        reason = str(answer.param("reason"))
        assert answer.is_failure and answer.in_reply_to == Symbol("a-1") and answer.param("code") == Symbol(
            "bad-request"), encode(answer)
        assert "expected :task (head args...) or :tasks ((head args...) ...), not both" in reason, reason
        assert "found :task (unload robot1 block1 node11) and :tasks ((unload robot1 block1 node12))" in reason, reason
        await c.send(Message(Performative.OFFER, action="TASK", id="a-2", sender="p",
                             params={k: from_plain(v) for k, v in both.items()}))
        offered = await c.receive()
        assert offered.is_failure and "not both" in str(offered.param("reason")), encode(offered)
        assert agent.cpl.jobs.qsize() == 0 and agent.outcomes == []
        assert agent.world.box_place("block1") == "node6"  # nothing ran

    with_robot(body)


def test_blockloc_news_changes_the_world_model() -> None:
    async def body(agent: RobotAgent, c: Client) -> None:
        await c.send(Message(Performative.INFORM, action="BLOCKLOC", sender="ramp1",
                             params={"block": from_plain("block1"), "node": from_plain("node7")}))
        await c.send(Message(Performative.QUERY, action="STATUS", id="q-1", sender="ramp1"))
        status = await c.receive()
        assert status.action_name == "STATUS"
        assert agent.lpl.world.cargo == {"BLOCK1": "node7"}
        assert agent.runner.world_version == 1

    with_robot(body)


def test_one_robot_offers_a_task_to_another() -> None:
    """robot1's CPL offers work to robot2 (on the larger map); robot2 accepts and does it."""
    from robot.comms import MessageLog, Peer

    async def scenario() -> None:
        robot2 = RobotAgent(AgentConfig(map_name="warehouse", robot_id="robot2", listen="127.0.0.1:0",
                                        onboard_fallback=True))
        robot1 = RobotAgent(AgentConfig(map_name="warehouse", robot_id="robot1", onboard_fallback=True))
        bound = await robot2.start()
        assert bound is not None
        serving = asyncio.ensure_future(robot2.serve(lambda outcome: None, idle_exit_s=30))
        reader, writer = await asyncio.open_connection(*bound)
        inbox: asyncio.Queue[object] = asyncio.Queue()
        link = Peer.over(reader, writer, "robot2", MessageLog(), inbox)  # type: ignore[arg-type]
        try:
            assert await robot1.cpl.offer(link, ("UNLOAD", "ROBOT2", "BLOCK2", "N64")) is True
            assert await robot1.cpl.offer(link, ("UNLOAD", "ROBOT1", "BLOCK2", "N64")) is False  # not robot2's
            news = await asyncio.wait_for(inbox.get(), 60)
            assert news.message.action_name == "TASK"  # type: ignore[attr-defined]
            assert robot2.world.box_place("block2") == "n64"
        finally:
            robot2.cpl.shutdown_requested.set()
            await asyncio.wait_for(serving, 60)
            await link.close()
            await robot2.close()
            await robot1.close()

    asyncio.run(asyncio.wait_for(scenario(), 120))
