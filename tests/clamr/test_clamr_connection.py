"""The sans-I/O connection, walked transition by transition (h11 style).

After each step the whole state of both ends is asserted: which requests
each side is owed replies for, and in which state.
"""

from __future__ import annotations

import gc
import itertools

import pytest

import clamr
from clamr import (
    NEED_DATA,
    Conditional,
    Connection,
    ConnectionClosed,
    LocalProtocolError,
    Message,
    ObligationState,
    ProtocolViolation,
    Sequence,
    Symbol,
    ViolationKind,
)
from clamr.codec import _ATOM_CACHE_MAX
from clamr.states import TRANSITIONS, ReplyKind, RequestKind
from clamr.testing import FakeLink

AWAIT, ACKED = ObligationState.AWAITING_ACK, ObligationState.ACKED


def state(conn: Connection) -> dict[str, dict[str, str]]:
    return {
        "awaiting": {str(k): v.state.value for k, v in conn.awaiting.items()},
        "owed": {str(k): v.state.value for k, v in conn.owed.items()},
    }


def assert_state(link: FakeLink, a_awaits: dict[str, ObligationState], b_awaits: dict[str, ObligationState]) -> None:
    """a_awaits: what b owes a (a's awaiting == b's owed), and the converse."""
    a_view = {k: v.value for k, v in a_awaits.items()}
    b_view = {k: v.value for k, v in b_awaits.items()}
    assert state(link.a) == {"awaiting": a_view, "owed": b_view}
    assert state(link.b) == {"awaiting": b_view, "owed": a_view}


def ack(to: str, id: str) -> Message:
    return clamr.acknowledge(to, id=id)


def inform(to: str, id: str) -> Message:
    return Message("INFORM", action="DONE", in_reply_to=to, id=id)


def failure(to: str, id: str) -> Message:
    return clamr.inform_failure(to, reason="cannot", id=id)


def test_request_ack_inform() -> None:
    link = FakeLink()
    assert_state(link, {}, {})
    link.deliver("a", clamr.request("FOLLOW_LINE", id="q1"))
    assert_state(link, {"q1": AWAIT}, {})
    link.deliver("b", ack("q1", "r1"))
    assert_state(link, {"q1": ACKED}, {})
    link.deliver("b", inform("q1", "r2"))
    assert_state(link, {}, {})


def test_request_refused_at_once_and_after_ack() -> None:
    link = FakeLink()
    link.deliver("a", clamr.request("X", id="q1"))
    link.deliver("a", clamr.request("Y", id="q2"))
    assert_state(link, {"q1": AWAIT, "q2": AWAIT}, {})
    link.deliver("b", failure("q1", "r1"))
    assert_state(link, {"q2": AWAIT}, {})
    link.deliver("b", ack("q2", "r2"))
    link.deliver("b", failure("q2", "r3"))
    assert_state(link, {}, {})


def test_query_answered_directly_or_after_ack() -> None:
    link = FakeLink()
    link.deliver("a", clamr.query_status(id="q1"))
    link.deliver("b", clamr.inform_status("q1", {"at": "node1"}, id="r1"))
    assert_state(link, {}, {})
    link.deliver("a", clamr.query_status(id="q2"))
    link.deliver("b", ack("q2", "r2"))
    assert_state(link, {"q2": ACKED}, {})
    link.deliver("b", clamr.inform_status("q2", {"at": "node1"}, id="r3"))
    assert_state(link, {}, {})


def test_offer_accepted_or_declined() -> None:
    link = FakeLink()
    link.deliver("a", clamr.offer_task(("unload", "r1", "b1", "n11"), id="o1"))
    link.deliver("a", clamr.offer_task(("load", "r1", "b1", "n11"), id="o2"))
    link.deliver("b", ack("o1", "r1"))
    assert_state(link, {"o2": AWAIT}, {})
    link.deliver("b", failure("o2", "r2"))
    assert_state(link, {}, {})


def test_request_quest_when_waits_for_its_signal() -> None:
    link = FakeLink()
    link.deliver("a", clamr.request_when("block-arrived", "PICKUP", id="w1"))
    link.deliver("b", ack("w1", "r1"))
    link.deliver("a", clamr.signal("block-arrived"))  # unsolicited INFORM: changes nothing
    assert_state(link, {"w1": ACKED}, {})
    link.deliver("b", inform("w1", "r2"))
    assert_state(link, {}, {})


def test_both_sides_may_ask_at_the_same_time() -> None:
    link = FakeLink()
    link.deliver("a", clamr.request("PLAN", id="a1"))
    link.deliver("b", clamr.query_status(id="b1"))
    assert_state(link, {"a1": AWAIT}, {"b1": AWAIT})
    link.deliver("a", clamr.inform_status("b1", {"ok": 1}, id="a2"))
    link.deliver("b", ack("a1", "b2"))
    assert_state(link, {"a1": ACKED}, {})


def test_complex_messages_are_one_request_when_they_have_an_id() -> None:
    link = FakeLink()
    inner = clamr.request("FOLLOW_LINE", id="inner-1")
    seq = Sequence((inner, clamr.request("TURN_LEFT")), id="s1")
    link.deliver("a", seq)
    assert_state(link, {"s1": AWAIT}, {})  # inner ids open nothing
    link.deliver("b", ack("s1", "r1"))
    link.deliver("b", inform("s1", "r2"))
    cond = Conditional(Symbol("t"), inner, id="c1")
    link.deliver("a", cond)
    assert_state(link, {"c1": AWAIT}, {})
    link.deliver("a", Sequence((inner,)))  # without an id: nothing is owed
    assert_state(link, {"c1": AWAIT}, {})
    with pytest.raises(LocalProtocolError, match="expected a reply to an open request"):
        link.b.send(ack("inner-1", "r3"))


ALL_REPLIES = {
    ReplyKind.ACK: lambda to, i: ack(to, i),
    ReplyKind.INFORM: lambda to, i: inform(to, i),
    ReplyKind.FAILURE: lambda to, i: failure(to, i),
}
OPENERS = {
    RequestKind.REQUEST: lambda i: clamr.request("X", id=i),
    RequestKind.REQUEST_QUEST_WHEN: lambda i: clamr.request_when("go", "X", id=i),
    RequestKind.QUERY: lambda i: clamr.query_status(id=i),
    RequestKind.OFFER: lambda i: clamr.offer_task(("t",), id=i),
    RequestKind.COMPLEX: lambda i: Sequence((clamr.request("X"),), id=i),
}


@pytest.mark.parametrize(
    "kind, start, reply",
    [
        (k, s, r)
        for k, s, r in itertools.product(RequestKind, (AWAIT, ACKED), ReplyKind)
        if s is AWAIT or TRANSITIONS.get((k, AWAIT, ReplyKind.ACK)) is ACKED  # reachable states only
    ],
    ids=lambda x: x.value,
)
def test_every_cell_of_the_table_on_both_sides(kind: RequestKind, start: ObligationState, reply: ReplyKind) -> None:
    link = FakeLink()
    link.deliver("a", OPENERS[kind]("q1"))
    if start is ACKED:
        link.deliver("b", ack("q1", "r0"))
    assert_state(link, {"q1": start}, {})
    message = ALL_REPLIES[reply]("q1", "r1")
    expected = TRANSITIONS.get((kind, start, reply))
    if expected is None:
        with pytest.raises(LocalProtocolError, match="expects"):
            link.b.send(message)
        assert_state(link, {"q1": start}, {})  # a refused send changes nothing
        # The same reply arriving from a careless peer is a violation event.
        link.a.receive_data(clamr.encode(message))
        event = link.a.next_event()
        assert isinstance(event, ProtocolViolation) and event.kind is ViolationKind.OUT_OF_ORDER
        assert event.message == message and "q1" in event.reason
        assert state(link.a)["awaiting"] == {"q1": start.value}
    else:
        link.deliver("b", message)
        after = {} if expected is ObligationState.DONE else {"q1": expected}
        assert_state(link, after, {})


def feed(conn: Connection, data: bytes) -> list[object]:
    conn.receive_data(data)
    return list(conn.events())


def test_violations_are_events_and_the_connection_keeps_working() -> None:
    conn = Connection()
    req = clamr.request("X", id="q1")
    conn.send(req)
    lines = [
        b"(INFORM :in-reply-to nobody :id p1)",  # reply to an unknown id
        b"(TELL :id p2)",  # unknown speech act
        b"(REQUEST :action X)",  # request without id
        b"(((",  # malformed
        b"(ACK-LEDGE :id p3 :in-reply-to q1)",  # fine
        b"(ACK-LEDGE :id p3 :in-reply-to q1)",  # duplicate id (and a second ack)
        b"(INFORM :id p4 :in-reply-to q1)",  # fine: closes q1
        b"(INFORM :id p5 :in-reply-to q1)",  # q1 already answered
        b"(REQUEST :id p6 :action X)",  # fine
        b"(REQUEST :id p6 :action Y)",  # duplicate id of an open request
    ]
    events = feed(conn, b"\n".join(lines) + b"\n")
    kinds = [e.kind.value if isinstance(e, ProtocolViolation) else type(e).__name__ for e in events]
    assert kinds == [
        "UNKNOWN_REPLY", "UNKNOWN_SPEECH_ACT", "MISSING_ID", "MALFORMED", "Message",
        "DUPLICATE_ID", "Message", "UNKNOWN_REPLY", "Message", "DUPLICATE_ID",
    ]
    v = events[0]
    assert isinstance(v, ProtocolViolation)
    assert v.line_number == 1 and v.excerpt == lines[0] and v.message is not None
    assert "nobody, which we never asked" in v.reason and str(v).startswith("line 1: UNKNOWN_REPLY: ")
    assert isinstance(events[3], ProtocolViolation) and events[3].column == 4
    assert isinstance(events[7], ProtocolViolation) and "already answered" in events[7].reason
    assert state(conn) == {"awaiting": {}, "owed": {"p6": "AWAITING_ACK"}}


def test_local_errors_raise_and_leave_the_state_alone() -> None:
    conn = Connection(max_line_bytes=200)
    conn.send(clamr.request("X", id="q1"))
    before = state(conn)
    cases = [
        (clamr.request("X"), "expected :id on a REQUEST"),
        (Sequence((clamr.request("X"),), id=None), None),  # legal: no id, no obligation
        (clamr.request("X", id="q1"), "fresh :id"),
        (ack("nobody", "z1"), "which the peer never asked"),
        (Message("INFORM", params={"big": "x" * 300}), "at most 200 bytes"),
    ]
    for message, reason in cases:
        if reason is None:
            conn.send(message)
            continue
        with pytest.raises(LocalProtocolError, match=reason):
            conn.send(message)
        assert state(conn) == before


def test_split_and_merged_reads_give_the_same_events() -> None:
    sender = Connection()
    messages = [clamr.request(f"STEP{i}", {"n": i}, id=f"q{i}") for i in range(10)]
    stream = b"".join(sender.send(m) for m in messages)
    whole = feed(Connection(), stream)
    assert whole == messages
    one_by_one = Connection()
    got: list[object] = []
    for i in range(len(stream)):
        got += feed(one_by_one, stream[i : i + 1])
    assert got == messages
    assert state(one_by_one) == state(Connection()) | {"owed": {f"q{i}": "AWAITING_ACK" for i in range(10)}}


def test_keepalives_are_ignored_and_do_not_count_as_lines() -> None:
    conn = Connection()
    ka = conn.send_keepalive()
    assert ka == b"\n"
    events = feed(conn, ka * 3 + b"  \r\n(INFORM)\n" + ka + b"(TELL)\n")
    assert isinstance(events[0], Message)
    assert isinstance(events[1], ProtocolViolation) and events[1].line_number == 2
    assert conn.lines_received == 2


def test_end_of_stream() -> None:
    conn = Connection()
    assert conn.next_event() is NEED_DATA
    conn.receive_data(b"(INFORM)\n(INFO")
    assert isinstance(conn.next_event(), Message)
    assert conn.next_event() is NEED_DATA and not conn.peer_closed
    conn.receive_data(b"")
    assert conn.peer_closed
    event = conn.next_event()
    assert isinstance(event, ProtocolViolation) and event.kind is ViolationKind.TRUNCATED
    assert conn.next_event() == ConnectionClosed()
    assert conn.next_event() == ConnectionClosed()
    assert list(conn.events()) == [ConnectionClosed()]
    conn.receive_data(b"")  # harmless
    with pytest.raises(LocalProtocolError, match="after end of stream"):
        conn.receive_data(b"more")
    # We may still send after the peer half-closed.
    assert conn.send(Message("INFORM")) == b"(INFORM)\n"


def test_overlong_frames_are_refused_with_bounded_memory() -> None:
    conn = Connection(max_line_bytes=1000)
    events: list[object] = []
    for _ in range(2000):
        events += feed(conn, b"(INFORM :params (:x " + b"a" * 500)
        assert conn.buffered_bytes <= 1000 + 520
    events += feed(conn, b"))\n(INFORM)\n")
    assert len(events) == 2
    assert isinstance(events[0], ProtocolViolation) and events[0].kind is ViolationKind.LINE_TOO_LONG
    assert "at most 1000 bytes" in events[0].reason
    assert events[1] == Message("INFORM")


def test_deep_nesting_limit_follows_the_connection_setting() -> None:
    conn = Connection(max_depth=3)
    events = feed(conn, b"(INFORM :params (:x (a)))\n(INFORM :params (:x ((a))))\n")
    assert isinstance(events[0], Message)
    assert isinstance(events[1], ProtocolViolation) and events[1].kind is ViolationKind.TOO_DEEP


def test_a_deep_frame_is_refused_before_it_is_buffered_whole() -> None:
    conn = Connection(max_depth=16)
    events: list[object] = []
    for _ in range(1000):
        events += feed(conn, b"(" * 100)
        assert conn.buffered_bytes <= 100
    assert len(events) == 1
    v = events[0]
    assert isinstance(v, ProtocolViolation) and v.kind is ViolationKind.TOO_DEEP
    assert "at most 16 deep" in v.reason and "skipping to the next line" in v.reason
    assert feed(conn, b")" * 10 + b"\n(INFORM)\n") == [Message("INFORM")]


def test_remembered_ids_are_bounded() -> None:
    conn = Connection(remembered_ids=3)
    for i in range(4):
        assert isinstance(feed(conn, b"(INFORM :id m%d)\n" % i)[0], Message)
    # m0 fell out of the memory window, m3 did not.
    assert isinstance(feed(conn, b"(INFORM :id m0)\n")[0], Message)
    dup = feed(conn, b"(INFORM :id m3)\n")[0]
    assert isinstance(dup, ProtocolViolation) and dup.kind is ViolationKind.DUPLICATE_ID


def test_a_remembered_id_is_its_canonical_name() -> None:
    conn = Connection()
    assert isinstance(feed(conn, b"(INFORM :id Robot1-7)\n")[0], Message)
    dup = feed(conn, b"(INFORM :id ROBOT1-7)\n")[0]  # the same symbol, in Lisp's case-insensitive sense
    assert isinstance(dup, ProtocolViolation) and dup.kind is ViolationKind.DUPLICATE_ID
    assert isinstance(feed(conn, b"(INFORM :id 7)\n")[0], Message)  # an integer id is not the symbol's name


def test_remembered_ids_leave_nothing_for_the_cyclic_collector() -> None:
    """A long-lived robot connection remembers up to 10,000 ids each way: as canonical names, not as
    Symbol objects the collector would walk on every full pass."""
    robot, ws = Connection(), Connection()

    def exchange(n: int) -> None:
        req = clamr.request_plan(domain="forklift", problem="p", state=[], tasks=[("unload", "r1", "b1", "n11")],
                                 id=f"r1-{n}")
        ws.receive_data(robot.send(req))
        assert ws.next_event() == req
        for reply in (clamr.acknowledge(req.id, id=f"ws-a{n}"), clamr.inform_plan(req, [("!unload", "r1", "b1")],
                                                                                   id=f"ws-i{n}")):
            robot.receive_data(ws.send(reply))
            assert robot.next_event() == reply

    exchange(0)
    gc.collect()
    before = len(gc.get_objects())
    for n in range(1, 2001):
        exchange(n)
    gc.collect()
    # 2,000 exchanges remember 6,000 ids at each end (12,000 Symbol objects if kept as such); what may grow
    # is the decoder's own bounded cache of atoms
    grown = len(gc.get_objects()) - before
    assert grown < _ATOM_CACHE_MAX + 300, f"{grown} more objects tracked by the collector: the remembered ids"
    assert not robot.awaiting and not ws.owed


def test_ids_are_per_sender() -> None:
    link = FakeLink()
    link.deliver("a", clamr.request("X", id=1))
    link.deliver("b", clamr.request("Y", id=1))  # b's own id 1 is not a's id 1
    link.deliver("b", clamr.acknowledge(1, id=2))
    assert_state(link, {"1": ACKED}, {"1": AWAIT})


def test_protocol_violation_validates() -> None:
    v = ProtocolViolation("MALFORMED", "why", 3)  # type: ignore[arg-type]
    assert v.kind is ViolationKind.MALFORMED and str(v) == "line 3: MALFORMED: why"
    with pytest.raises(ValueError):
        ProtocolViolation(ViolationKind.MALFORMED, "", 1)
    with pytest.raises(ValueError):
        ProtocolViolation("NOPE", "x", 1)  # type: ignore[arg-type]
    assert repr(NEED_DATA) == "NEED_DATA" and clamr.NeedData() is NEED_DATA
