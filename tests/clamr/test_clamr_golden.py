"""The paper's exchange (docs/design.md, "CLAMR on the wire"), byte for byte.

The canonical one-line form of each message is the design's text joined on
one line with single spaces.
"""

from __future__ import annotations

import clamr
from clamr import Connection, ObligationState, Performative, Symbol

DESIGN_REQUEST = """(REQUEST :sender robot1 :receiver workstation :id r1-7 :action PLAN
  :params (:domain forklift :problem example
           :state ((free node11) (blockloc block1 node6)
                   (holding robot1 nothing) (at robot1 node1))
           :tasks ((unload robot1 block1 node11))))"""
DESIGN_ACK = "(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)"
DESIGN_INFORM = """(INFORM :sender workstation :receiver robot1 :id ws-32 :in-reply-to r1-7
  :action PLAN :params (:steps 4 :plan ((!move robot1 node1 node6)
  (!pickup robot1 block1) (!move robot1 node6 node11)
  (!putdown robot1 block1 node11))))"""


def one_line(text: str) -> bytes:
    return (" ".join(text.split()) + "\n").encode()


REQUEST_LINE = one_line(DESIGN_REQUEST)
ACK_LINE = one_line(DESIGN_ACK)
INFORM_LINE = one_line(DESIGN_INFORM)

STATE = [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
         ("at", "robot1", "node1")]
TASKS = [("unload", "robot1", "block1", "node11")]
PLAN = [
    ("!move", "robot1", "node1", "node6"),
    ("!pickup", "robot1", "block1"),
    ("!move", "robot1", "node6", "node11"),
    ("!putdown", "robot1", "block1", "node11"),
]
FIG8 = [
    ("!MOVE", "ROBOT1", "NODE1", "NODE6"),
    ("!PICKUP", "ROBOT1", "BLOCK1"),
    ("!MOVE", "ROBOT1", "NODE6", "NODE11"),
    ("!PUTDOWN", "ROBOT1", "BLOCK1", "NODE11"),
]


def build_exchange() -> tuple[clamr.Message, clamr.Message, clamr.Message]:
    req = clamr.request_plan(
        domain="forklift", problem="example", state=STATE, tasks=TASKS,
        id="r1-7", sender="robot1", receiver="workstation",
    )
    ack = clamr.acknowledge(req, id="ws-31")
    inform = clamr.inform_plan(req, PLAN, id="ws-32")
    return req, ack, inform


def test_constructors_produce_the_design_bytes() -> None:
    req, ack, inform = build_exchange()
    assert clamr.encode(req) == REQUEST_LINE
    assert clamr.encode(ack) == ACK_LINE
    assert clamr.encode(inform) == INFORM_LINE


def test_design_lines_decode_to_the_constructed_messages_and_back() -> None:
    for line, built in zip((REQUEST_LINE, ACK_LINE, INFORM_LINE), build_exchange()):
        decoded = clamr.decode(line)
        assert decoded == built
        assert clamr.encode(decoded) == line


def test_design_text_with_its_line_breaks_is_one_message_once_joined() -> None:
    # The multi-line rendering is the same message; only the wire needs one line.
    assert clamr.decode(" ".join(DESIGN_REQUEST.split())) == clamr.decode(REQUEST_LINE)


def test_request_fields_and_plan_steps_in_the_planners_form() -> None:
    req = clamr.decode(REQUEST_LINE)
    assert isinstance(req, clamr.Message)
    assert req.performative is Performative.REQUEST
    assert req.action_name == "PLAN"
    assert list(req.params) == ["domain", "problem", "state", "tasks"]
    assert clamr.to_plain(req.params["state"]) == tuple(tuple(s.upper() for s in f) for f in STATE)
    inform = clamr.decode(INFORM_LINE)
    assert isinstance(inform, clamr.Message)
    assert inform.params["steps"] == 4
    assert clamr.plan_steps(inform) == FIG8


def test_upper_case_plan_from_shop_is_the_same_message() -> None:
    req, _, inform = build_exchange()
    upper = clamr.inform_plan(req, FIG8, id="ws-32")
    assert upper == inform  # symbols compare case-insensitively
    assert b"(!MOVE ROBOT1 NODE1 NODE6)" in clamr.encode(upper)


def test_the_exchange_walks_both_state_machines() -> None:
    robot, ws = Connection(), Connection()
    req, ack, inform = build_exchange()

    assert robot.send(req) == REQUEST_LINE
    assert dict(robot.awaiting).keys() == {Symbol("r1-7")} and not robot.owed
    ws.receive_data(REQUEST_LINE)
    assert ws.next_event() == req
    assert ws.next_event() is clamr.NEED_DATA
    assert ws.owed[Symbol("r1-7")].state is ObligationState.AWAITING_ACK and not ws.awaiting

    assert ws.send(ack) == ACK_LINE
    assert ws.owed[Symbol("r1-7")].state is ObligationState.ACKED
    robot.receive_data(ACK_LINE)
    assert robot.next_event() == ack
    assert robot.awaiting[Symbol("r1-7")].state is ObligationState.ACKED

    assert ws.send(inform) == INFORM_LINE
    assert not ws.owed and not ws.awaiting
    robot.receive_data(INFORM_LINE)
    assert robot.next_event() == inform
    assert not robot.awaiting and not robot.owed
