"""The one-connection-one-robot rule (clamr.identity), as the workstation and the robot's port apply it."""

from __future__ import annotations

from clamr import Conditional, Message, Performative, Sequence, decode
from clamr.identity import Identity, sender_refusal

ROBOT1 = Identity(frozenset({"robot1"}), "the robot this connection authenticated as is robot1")


def refusal(text: str, *, unchecked: frozenset[Performative] = frozenset()) -> str | None:
    message = decode(text.encode() + b"\n")
    assert isinstance(message, (Message, Sequence, Conditional))
    return sender_refusal(ROBOT1, message, outcome="nothing was done", unchecked=unchecked)


def test_the_connections_own_robot_passes_whatever_the_case() -> None:
    assert refusal("(REQUEST :sender ROBOT1 :id r1 :action FOLLOW-LINE)") is None
    assert refusal("(SEQUENCE :sender robot1 :id s1 :messages ((REQUEST :sender robot1 :action FOLLOW-LINE) "
                   "(REQUEST :action PICKUP)))") is None


def test_another_robot_or_none_is_refused_naming_both() -> None:
    assert refusal("(REQUEST :sender robot2 :id r1 :action FOLLOW-LINE)") == (
        "expected :sender robot1 (the robot this connection authenticated as is robot1), found :sender robot2; "
        "a connection speaks for one robot, and nothing was done")
    assert "found no :sender;" in str(refusal("(QUERY :id q1 :action STATUS)"))
    news = "(INFORM :sender robot2 :action BLOCKLOC :params (:block b :node n))"
    assert "found :sender robot2;" in str(refusal(news))


def test_a_member_of_a_complex_message_may_not_name_another_robot_at_any_depth() -> None:
    nested = ("(CONDITIONAL :sender robot1 :id c1 :if (holding robot1 nothing) :then (REQUEST :action PICKUP) "
              ":else (SEQUENCE :messages ((REQUEST :action TURN :params (:direction left)) "
              "(REQUEST :sender robot2 :action PUTDOWN))))")
    assert "found :sender robot2 on a member;" in str(refusal(nested))
    assert "found no :sender;" in str(refusal("(SEQUENCE :id s1 :messages ((REQUEST :sender robot1 :action TURN)))"))


def test_unchecked_performatives_pass_and_an_unbound_connection_takes_any_sender() -> None:
    never_acted_on = frozenset({Performative.INFORM, Performative.ACK_LEDGE})
    assert refusal("(INFORM :sender robot2 :action SIGNAL :params (:name go))", unchecked=never_acted_on) is None
    assert refusal("(REQUEST :sender robot2 :id r1 :action PLAN)", unchecked=never_acted_on) is not None
    anyone = decode(b"(REQUEST :sender robot2 :id r1 :action PLAN)\n")
    assert isinstance(anyone, Message) and sender_refusal(None, anyone, outcome="nothing was planned") is None
    nobody = Identity(frozenset(), "this connection's client certificate names no robot")
    assert "expected :sender a robot named by the certificate" in str(
        sender_refusal(nobody, anyone, outcome="nothing was planned"))
