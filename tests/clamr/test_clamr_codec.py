"""The s-expression codec: canonical encoding, exact round trips, strict reading."""

from __future__ import annotations

import re

import pytest

import clamr
from clamr import Conditional, DecodeError, Keyword, Message, Performative, Sequence, Symbol, decode, encode


def roundtrip(message: clamr.AnyMessage) -> bytes:
    line = encode(message)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert decode(line) == message
    assert encode(decode(line)) == line
    return line


EVERY_SPEECH_ACT = [
    Message("INFORM", action="STATUS", sender="robot1", params={"at": Symbol("node6")}),
    Message("REQUEST", action="FOLLOW_LINE", id="ws-1"),
    Message("QUERY", action="STATUS", id="ws-2", receiver="robot1"),
    Message("ACK-LEDGE", id="r1-3", in_reply_to="ws-1"),
    Message("OFFER", action="TASK", id="r1-4", params={"task": (Symbol("unload"), Symbol("b1"))}),
    Message("REQUEST-QUEST-WHEN", signal="block-arrived", action="PICKUP", id="ws-5", reply_by=1.7e9),
]


@pytest.mark.parametrize("message", EVERY_SPEECH_ACT, ids=lambda m: m.performative.value)
def test_every_speech_act_round_trips(message: Message) -> None:
    line = roundtrip(message)
    assert line.startswith(b"(" + message.performative.value.encode() + b" ")


def test_every_envelope_field_in_canonical_order() -> None:
    m = Message("REQUEST-QUEST-WHEN", action="PICKUP", params={"block": Symbol("b1")}, sender="ws",
                receiver="robot1", id=12, in_reply_to="r1-2", conversation_id="job-3", reply_by=1700000000,
                signal="go", extra={"language": Symbol("clamr"), "note": "hi"})
    assert roundtrip(m) == (
        b"(REQUEST-QUEST-WHEN :sender ws :receiver robot1 :id 12 :in-reply-to r1-2 :conversation-id job-3 "
        b':reply-by 1700000000 :signal go :action PICKUP :params (:block b1) :language clamr :note "hi")\n'
    )


def test_complex_forms_round_trip_and_nest() -> None:
    a = Message("REQUEST", action="FOLLOW_LINE")
    b = Message("REQUEST", action="TURN_LEFT")
    seq = Sequence((a, b), sender="ws", receiver="robot1", id="s1", conversation_id="c")
    assert roundtrip(seq) == (
        b"(SEQUENCE :sender ws :receiver robot1 :id s1 :conversation-id c "
        b":messages ((REQUEST :action FOLLOW_LINE) (REQUEST :action TURN_LEFT)))\n"
    )
    cond = Conditional(clamr.from_plain(("holding", "robot1", "nothing")), a, b, id="c1")
    assert roundtrip(cond) == (
        b"(CONDITIONAL :id c1 :if (holding robot1 nothing) :then (REQUEST :action FOLLOW_LINE) "
        b":else (REQUEST :action TURN_LEFT))\n"
    )
    nested = Sequence((cond, Conditional(Symbol("t"), seq), Sequence((seq,))), id="n1", extra={"why": 1})
    roundtrip(nested)
    assert roundtrip(Conditional(Symbol("t"), a)).endswith(b":then (REQUEST :action FOLLOW_LINE))\n")


def test_decoding_is_case_insensitive_for_speech_acts_and_keywords() -> None:
    m = decode(b"(ack-ledge :SENDER ws :In-Reply-To R1-7 :PARAMS (:Steps 4) :X-Extra 1)")
    assert isinstance(m, Message)
    assert m.performative is Performative.ACK_LEDGE
    assert m.in_reply_to == Symbol("r1-7") and m.params["steps"] == 4 and m.extra["x-extra"] == 1
    assert encode(m) == b"(ACK-LEDGE :sender ws :in-reply-to R1-7 :params (:steps 4) :x-extra 1)\n"
    assert isinstance(decode("(sequence :messages ((inform)))"), Sequence)


def test_atoms_of_every_type() -> None:
    line = (b'(INFORM :params (:a 1 :b -2 :c +3 :d 2.5 :e -1.5e-07 :f 1e+16 :g "say \\"hi\\" \\\\ there" '
            b':h :ordered :i () :j nil :k < :l (nested (deep 1))))')
    m = decode(line)
    assert isinstance(m, Message)
    p = m.params
    assert (p["a"], p["b"], p["c"], p["d"], p["e"], p["f"]) == (1, -2, 3, 2.5, -1.5e-07, 1e16)
    assert type(p["f"]) is float and type(p["c"]) is int
    assert p["g"] == 'say "hi" \\ there'
    assert p["h"] == Keyword("ordered") and p["i"] == () and p["j"] == Symbol("nil") and p["k"] == Symbol("<")
    assert p["l"] == (Symbol("nested"), (Symbol("deep"), 1))
    roundtrip(m)


def test_strings_with_any_printable_unicode_round_trip() -> None:
    roundtrip(Message("INFORM", params={"text": 'ünïcødé ✓ \t "q" \\ (paren) ; #. |x|'}))


def test_params_nil_and_crlf_and_whitespace_are_accepted() -> None:
    m = decode(b"  (INFORM\t:params nil  :action  PLAN )\r\n")
    assert isinstance(m, Message) and not m.params and m.action_name == "PLAN"


def test_floats_round_trip_exactly() -> None:
    for f in (0.1, 1 / 3, -0.0, 5e-324, 1.7976931348623157e308, 123456789.125, 1e22):
        m = Message("INFORM", params={"x": f})
        back = decode(encode(m))
        assert isinstance(back, Message) and repr(back.params["x"]) == repr(f)


@pytest.mark.parametrize(
    "line, kind, reason",
    [
        (b"", "MALFORMED", "empty line"),
        (b"   ", "MALFORMED", "empty line"),
        (b"REQUEST", "MALFORMED", "expected '('"),
        (b"#.(run-program \"rm\")", "MALFORMED", "reader macros"),
        (b"(REQUEST :action #.(evil))", "MALFORMED", "reader macros"),
        (b"(REQUEST :action #'car)", "MALFORMED", "reader macros"),
        (b"(REQUEST :action #+sbcl x)", "MALFORMED", "reader macros"),
        (b"(REQUEST :action 'x)", "MALFORMED", "quote"),
        (b"(REQUEST :action `x)", "MALFORMED", "quote"),
        (b"(REQUEST :params (:a ,x))", "MALFORMED", "quote"),
        (b"(REQUEST :action |weird sym|)", "MALFORMED", "escapes"),
        (b"(REQUEST :action a\\ b)", "MALFORMED", "escapes"),
        (b"(REQUEST :action cl-user::x)", "MALFORMED", "package"),
        (b"(REQUEST :action sb-ext:quit)", "MALFORMED", "package"),
        (b"(REQUEST :action x;comment)", "MALFORMED", "comments"),
        (b"(REQUEST :params (:a (x . y)))", "MALFORMED", "dotted"),
        (b"(REQUEST :params (:a 1.))", "MALFORMED", "expected a symbol"),
        (b"(REQUEST :params (:a 1e999))", "MALFORMED", "finite float"),
        (b"(REQUEST :params (:a " + b"9" * 61 + b"))", "MALFORMED", "at most 60 digits"),
        (b"(REQUEST :params (:a " + b"9" * 5000 + b"))", "MALFORMED", "at most 60 digits"),
        (b"(REQUEST :params (:a \"unterminated))", "MALFORMED", "unterminated string"),
        (b"(REQUEST :action PLAN", "MALFORMED", "1 '(' not closed"),
        (b"(REQUEST))", "MALFORMED", "more after"),
        (b"(REQUEST) (INFORM)", "MALFORMED", "more after"),
        (b")", "MALFORMED", "')' without '('"),
        (b"()", "MALFORMED", "found ()"),
        (b"(TELL :action x)", "UNKNOWN_SPEECH_ACT", "found TELL"),
        (b"(42 :action x)", "UNKNOWN_SPEECH_ACT", "found 42"),
        (b"((REQUEST))", "UNKNOWN_SPEECH_ACT", "found (REQUEST)"),
        (b"(REQUEST :action)", "MALFORMED", "without a partner"),
        (b"(REQUEST action x)", "MALFORMED", "expected a keyword"),
        (b"(REQUEST :id a :id b)", "MALFORMED", "twice"),
        (b"(REQUEST :sender \"robot1\")", "MALFORMED", "expected a symbol after :sender"),
        (b"(REQUEST :id 1.5)", "MALFORMED", "symbol or integer after :id"),
        (b"(REQUEST :reply-by soon)", "MALFORMED", "number after :reply-by"),
        (b"(REQUEST :params 5)", "MALFORMED", "list of keyword/value pairs"),
        (b"(REQUEST :params (:a))", "MALFORMED", "without a partner"),
        (b"(ACK-LEDGE :id x)", "INVALID_MESSAGE", "in-reply-to"),
        (b"(REQUEST-QUEST-WHEN :id x)", "INVALID_MESSAGE", ":signal"),
        (b"(INFORM :signal x)", "INVALID_MESSAGE", "only on REQUEST-QUEST-WHEN"),
        (b"(SEQUENCE :id s)", "MALFORMED", "non-empty list"),
        (b"(SEQUENCE :messages ())", "MALFORMED", "non-empty list"),
        (b"(SEQUENCE :messages (x))", "MALFORMED", "expected a message after :messages"),
        (b"(SEQUENCE :messages ((TELL)))", "UNKNOWN_SPEECH_ACT", "TELL"),
        (b"(SEQUENCE :messages ((INFORM)) :then (INFORM))", "MALFORMED", "expected :messages"),
        (b"(CONDITIONAL :if x)", "MALFORMED", "expected :if and :then"),
        (b"(CONDITIONAL)", "MALFORMED", "neither"),
        (b"(CONDITIONAL :if x :then (INFORM) :messages ((INFORM)))", "MALFORMED", "found :messages"),
        (b"(CONDITIONAL :if x :then y)", "MALFORMED", "expected a message after :then"),
        (b"(INFORM :params (:s \"a\rb\"))", "MALFORMED", "without CR or LF"),
        (b"(INFORM)\n(INFORM)", "MALFORMED", "line feed inside"),
        (b"(INFORM :sender \xff)", "BAD_UTF8", "expected UTF-8"),
        (b"(INFORM :params (:s \"\xc3\"))", "BAD_UTF8", "expected UTF-8"),
        (b"(INFORM :params (:s \"\xed\xa0\x80\"))", "BAD_UTF8", "expected UTF-8"),
        (b"(INFORM :action caf\xc3\xa9)", "MALFORMED", "expected a symbol"),
        (b"(INFORM :params (:x " + b"(" * 70 + b")" * 70 + b"))", "TOO_DEEP", "at most 64 deep"),
    ],
)
def test_bad_lines_say_what_was_wrong(line: bytes, kind: str, reason: str) -> None:
    with pytest.raises(DecodeError, match=re.escape(reason)) as info:
        decode(line)
    assert info.value.kind == kind
    assert info.value.reason


def test_errors_carry_the_column() -> None:
    with pytest.raises(DecodeError) as info:
        decode(b"(REQUEST :action #.(evil))")
    assert info.value.column == 18 and "(column 18)" in str(info.value)


def test_depth_limit_is_configurable_and_deep_input_is_not_recursed() -> None:
    line = b"(INFORM :params (:x (((a)))))"
    assert decode(line, max_depth=5)
    with pytest.raises(DecodeError, match="at most 4 deep"):
        decode(line, max_depth=4)
    with pytest.raises(DecodeError) as info:
        decode(b"(" * 200_000, max_depth=10**6)
    assert "not closed" in info.value.reason  # no RecursionError on 200,000 levels


def test_decode_value_and_encode_value() -> None:
    step = clamr.decode_value("(!move robot1 node1 node6)")
    assert clamr.to_plain(step) == ("!MOVE", "ROBOT1", "NODE1", "NODE6")
    assert clamr.decode_value(" 42 ") == 42 and clamr.decode_value(":k") == Keyword("k")
    assert clamr.decode_value('"s"') == "s"
    with pytest.raises(DecodeError, match="one value"):
        clamr.decode_value("a b")
    assert clamr.encode_value((Symbol("a"), 1, 2.0, "s", Keyword("k"), ())) == '(a 1 2.0 "s" :k ())'
    with pytest.raises(clamr.ValidationError):
        clamr.encode_value(object())  # type: ignore[arg-type]
    with pytest.raises(clamr.ValidationError):
        clamr.encode_text("not a message")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        (b"(INFORM :sender \xff)", "expected UTF-8 text, found the byte 0xff, which cannot start a UTF-8 character"),
        (b'(INFORM :params (:s "\xc3"))',
         "expected UTF-8 text, found the byte 0xc3 starting a UTF-8 character that the next byte does not continue"),
        (b"(INFORM :sender \xc3",
         "expected UTF-8 text, found the byte 0xc3 starting a UTF-8 character that the line ends before completing"),
    ],
)
def test_bad_utf8_is_worded_as_a_sentence(line: bytes, reason: str) -> None:
    with pytest.raises(DecodeError) as info:
        decode(line)
    assert info.value.reason == reason
