"""Values, symbols and messages validate themselves when built."""

from __future__ import annotations

import dataclasses
import pickle

import pytest

import clamr
from clamr import (
    Conditional,
    Keyword,
    LocalProtocolError,
    Message,
    Params,
    Performative,
    Sequence,
    Symbol,
    ValidationError,
)


@pytest.mark.parametrize(
    "name", ["robot1", "ROBOT1", "!move", "!!assert", "?x", "node-11", "block_1", "a", "<=", "+", "-", "/="]
)
def test_valid_symbols(name: str) -> None:
    assert clamr.is_valid_symbol(name)
    assert clamr.check_symbol(name) == name
    assert Symbol(name).name == name


@pytest.mark.parametrize(
    "name",
    [
        "", "1abc", "#.(x)", "|foo|", "a|b", "foo:bar", ":key", "cl-user::x", "a b", "a(b", "'x", "`x", ",x",
        "a;b", "a\\b", '"s"', ".", "!!!x", "?", "!", "x.y", "a\nb", "é", "-1", "1+", "x" * 129, "?!x",
    ],
)
def test_invalid_symbols_are_refused_with_the_reason(name: str) -> None:
    assert not clamr.is_valid_symbol(name)
    with pytest.raises(ValidationError, match="expected a symbol"):
        clamr.check_symbol(name)
    with pytest.raises(LocalProtocolError):
        Symbol(name)


def test_check_symbol_refuses_non_strings() -> None:
    with pytest.raises(ValidationError, match="found int"):
        clamr.check_symbol(5)  # type: ignore[arg-type]
    assert not clamr.is_valid_symbol(None)  # type: ignore[arg-type]


def test_symbols_compare_case_insensitively_but_keep_their_spelling() -> None:
    a, b = Symbol("Robot1"), Symbol("ROBOT1")
    assert a == b and hash(a) == hash(b)
    assert str(a) == "Robot1" and a.upper == "ROBOT1"
    assert a.is_("robot1")
    assert a != "ROBOT1"  # a symbol is not a string
    assert Keyword("ordered") == Keyword(":ORDERED")
    assert Keyword("x") != Symbol("x")
    with pytest.raises(AttributeError):
        a.name = "x"  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(a)) == a and pickle.loads(pickle.dumps(Keyword("k"))) == Keyword("k")


def test_plain_conversion_both_ways() -> None:
    step = ("!MOVE", "ROBOT1", "NODE1", "NODE6")
    value = clamr.from_plain(step)
    assert value == (Symbol("!move"), Symbol("robot1"), Symbol("node1"), Symbol("node6"))
    assert clamr.to_plain(value) == step
    assert clamr.to_plain(clamr.from_plain(["a", [":ordered", 3, 2.5]])) == ("A", (":ORDERED", 3, 2.5))
    assert clamr.fact("at", "robot1", "node1") == clamr.from_plain(("at", "robot1", "node1"))
    assert clamr.facts([("a",), ("b", 1)]) == ((Symbol("a"),), (Symbol("b"), 1))
    with pytest.raises(ValidationError):
        clamr.from_plain(("at", "robot 1"))


@pytest.mark.parametrize(
    "bad", [True, None, 1 + 2j, float("nan"), float("inf"), 10**60, -(10**60), "a\nb", "a\rb", "\ud800", {1: 2}, b"x"]
)
def test_invalid_values_are_refused(bad: object) -> None:
    with pytest.raises(ValidationError, match="expected"):
        Params({"x": bad})


def test_values_nested_too_deep_are_refused() -> None:
    v: object = ()
    for _ in range(clamr.values.MAX_VALUE_DEPTH + 1):
        v = (v,)
    with pytest.raises(ValidationError, match="nested at most"):
        Params({"x": v})


def test_params_are_ordered_case_insensitive_immutable_and_hashable() -> None:
    p = Params({"Domain": Symbol("forklift"), ":steps": 4, "plan": [(Symbol("a"),)]})
    assert list(p) == ["domain", "steps", "plan"]
    assert p["DOMAIN"] == p[":domain"] == p["domain"] == Symbol("forklift")
    assert "Steps" in p and "nope" not in p and 3 not in p and "bad key!" not in p
    assert p["plan"] == ((Symbol("a"),),)  # lists became tuples
    assert hash(p) == hash(Params(p.items_tuple()))
    assert p != Params([("steps", 4), ("domain", Symbol("forklift")), ("plan", ((Symbol("a"),),))])  # order matters
    assert p == {"domain": Symbol("forklift"), "steps": 4, "plan": ((Symbol("a"),),)}
    assert p.updated({"steps": 5, "extra": 1})["steps"] == 5 and list(p.updated({"extra": 1}))[-1] == "extra"
    with pytest.raises(ValidationError, match="twice"):
        Params([("a", 1), ("A", 2)])
    with pytest.raises(ValidationError, match="keyword name"):
        Params({"1x": 1})
    with pytest.raises(KeyError):
        p["missing"]


def test_message_coerces_strings_and_validates() -> None:
    m = Message("request", action="plan", sender="robot1", id="r1-7", params={"a": 1})
    assert m.performative is Performative.REQUEST
    assert m.action == Symbol("PLAN") and m.action_name == "PLAN"
    assert m.id == Symbol("r1-7") and isinstance(m.params, Params)
    assert m.param("A") == 1 and m.param("b", 7) == 7
    assert Message(Performative.INFORM, id=7).id == 7
    assert Performative.parse("ack-ledge") is Performative.ACK_LEDGE
    assert Performative.parse("REQUEST_QUEST_WHEN") is Performative.REQUEST_QUEST_WHEN
    assert str(Performative.ACK_LEDGE) == "ACK-LEDGE"
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.id = "x"  # type: ignore[misc]
    assert hash(m) == hash(Message("REQUEST", action="PLAN", sender="ROBOT1", id="R1-7", params={"a": 1}))


@pytest.mark.parametrize(
    "kwargs, reason",
    [
        ({"performative": "TELL"}, "expected a speech act"),
        ({"performative": 3}, "expected a speech act"),
        ({"performative": "ACK-LEDGE"}, "in-reply-to"),
        ({"performative": "REQUEST-QUEST-WHEN", "id": "x"}, ":signal"),
        ({"performative": "REQUEST", "signal": "go"}, "only on REQUEST-QUEST-WHEN"),
        ({"performative": "INFORM", "sender": "robot 1"}, "expected a symbol"),
        ({"performative": "INFORM", "sender": 5}, "symbol for the sender"),
        ({"performative": "INFORM", "id": 2.5}, "symbol for the id"),
        ({"performative": "INFORM", "reply_by": "soon"}, "reply_by"),
        ({"performative": "INFORM", "reply_by": float("nan")}, "reply_by"),
        ({"performative": "INFORM", "extra": {"sender": Symbol("x")}}, "other than :sender"),
    ],
)
def test_invalid_messages_are_refused(kwargs: dict[str, object], reason: str) -> None:
    with pytest.raises(ValidationError, match=reason):
        Message(**kwargs)  # type: ignore[arg-type]


def test_complex_messages_validate() -> None:
    a = Message("REQUEST", action="FOLLOW_LINE")
    seq = Sequence([a, a], id="s1")  # type: ignore[arg-type]
    assert seq.messages == (a, a) and seq.in_reply_to is None
    cond = Conditional(["holding", "robot1"], a, seq, id="c1")  # type: ignore[arg-type]
    assert cond.condition == ("holding", "robot1")  # plain strings stay CLAMR strings here
    assert cond.in_reply_to is None
    with pytest.raises(ValidationError, match="at least one"):
        Sequence(())
    with pytest.raises(ValidationError, match="tuple of messages"):
        Sequence("abc")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="expected a message"):
        Sequence((a, 5))  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="expected a message for the :then"):
        Conditional(Symbol("x"), "nope")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="other than :messages"):
        Sequence((a,), extra={"messages": 1})
    deep: clamr.AnyMessage = a
    for _ in range(64):
        deep = Sequence((deep,))
    with pytest.raises(ValidationError, match="nested at most"):
        Sequence((deep,))


def test_constructors_cover_every_common_message() -> None:
    req = clamr.request_plan(domain="forklift", problem="p1", state=[], tasks=[("unload", "r1", "b1", "n11")],
                             id="r1-1", sender="robot1", receiver="workstation", conversation_id="job-1",
                             reply_by=1_900_000_000, max_steps=100)
    assert req.params["max-steps"] == 100 and req.reply_by == 1_900_000_000
    ack = clamr.acknowledge(req, id="ws-1")
    assert (ack.sender, ack.receiver, ack.in_reply_to, ack.conversation_id) == (
        Symbol("workstation"), Symbol("robot1"), Symbol("r1-1"), Symbol("job-1"))
    none = clamr.inform_plan(req, None, id="ws-2", reason="no plan")
    assert none.params["steps"] == 0 and clamr.plan_steps(none) is None and none.params["reason"] == "no plan"
    empty = clamr.inform_plan(req, [], id="ws-3")
    assert clamr.plan_steps(empty) == [] and clamr.encode_text(empty).endswith(":params (:steps 0 :plan ()))")
    fail = clamr.inform_failure(req, reason="bad\r\nsymbol", id="ws-4", code=3)
    assert fail.is_failure and fail.params["reason"] == "bad symbol" and fail.params["code"] == 3
    assert clamr.plan_steps(fail) is None and clamr.plan_of(fail) is None
    loose = clamr.inform_failure(None, reason="could not decode your line", sender="workstation")
    assert loose.in_reply_to is None and loose.is_failure
    q = clamr.query_status(id="ws-9", about="robot1", sender="workstation", receiver="robot1")
    assert q.performative is Performative.QUERY and q.action_name == "STATUS" and q.params["about"] == Symbol("robot1")
    st = clamr.inform_status(q, {"at": "node6", "battery": 80}, id="r1-9")
    assert st.in_reply_to == Symbol("ws-9") and st.receiver == Symbol("workstation") and st.params["battery"] == 80
    off = clamr.offer_task(("unload", "r1", "b1", "n11"), id="r1-2")
    assert off.performative is Performative.OFFER and off.action_name == "TASK"
    sig = clamr.signal("block-arrived", sender="ramp", where="node11")
    assert sig.action_name == "SIGNAL" and sig.params["name"] == Symbol("block-arrived") and sig.id is None
    when = clamr.request_when("block-arrived", "PICKUP", {"block": "block1"}, id="ws-5")
    assert when.performative is Performative.REQUEST_QUEST_WHEN and when.signal == Symbol("block-arrived")
    r = clamr.request("TURN_LEFT", {"degrees": 90}, id="ws-6")
    assert r.action_name == "TURN_LEFT" and r.params["degrees"] == 90
    with pytest.raises(ValidationError, match="to have an :id"):
        clamr.acknowledge(Message("REQUEST"))
    with pytest.raises(ValidationError, match="plan step to be a list"):
        clamr.plan_steps(Message("INFORM", action="PLAN", params={"plan": (Symbol("x"),)}))
    seq = Sequence((r,), id="s1", sender="ws", receiver="robot1")
    assert clamr.acknowledge(seq, id="r1-3").receiver == Symbol("ws")


def test_text_in_plain_data_is_a_clamr_string_and_a_bare_str_a_symbol() -> None:
    step = clamr.from_plain(("!label", "box1", clamr.Text("fragile goods")))
    assert step == (clamr.Symbol("!label"), clamr.Symbol("box1"), "fragile goods")
    assert type(step[2]) is str  # the plain str form of a CLAMR string, not the marker
    line = clamr.encode(clamr.inform_plan("r1", [("!label", "box1", clamr.Text("fragile goods"))]))
    assert b'(!label box1 "fragile goods")' in line
    assert clamr.plan_steps(clamr.decode(line)) == [("!LABEL", "BOX1", "fragile goods")]
    with pytest.raises(clamr.ValidationError, match="expected a string without CR or LF"):
        clamr.from_plain(clamr.Text("line\nbreak"))
