"""Property tests and fuzzing (hypothesis).

Round trips over generated messages (complex ones included), and hostile
input of every sort: random bytes, mutated and truncated frames, oversized
frames, deep nesting, bad UTF-8, unbalanced parentheses, Lisp reader tricks,
huge numbers.  The decoder must never raise anything but DecodeError, the
connection never anything at all, memory must stay bounded, and every error
must say what was wrong.

Example counts add up to tens of thousands; scale them with the environment
variable CLAMR_FUZZ_SCALE (e.g. 0.1 for a quick run, 10 for a long one).
"""

from __future__ import annotations

import os
import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.stateful import Bundle, RuleBasedStateMachine, consumes, invariant, rule

import clamr
from clamr import (
    NEED_DATA,
    Connection,
    ConnectionClosed,
    DecodeError,
    LocalProtocolError,
    Message,
    ProtocolViolation,
    Symbol,
)
from clamr.states import TRANSITIONS, ObligationState, reply_kind, request_kind
from clamr.testing import messages, random_message, symbol_names, values

SCALE = float(os.environ.get("CLAMR_FUZZ_SCALE", "1"))


def n(base: int) -> int:
    return max(10, int(base * SCALE))


def fuzz(base: int) -> settings:
    return settings(
        max_examples=n(base),
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


MESSAGE_TYPES = (clamr.Message, clamr.Sequence, clamr.Conditional)

#: A fixed corpus of random valid messages (fast to draw from, unlike building each with hypothesis).
CORPUS: list[clamr.AnyMessage] = [random_message(random.Random(seed)) for seed in range(400)]


def all_symbols(value: object) -> list[Symbol]:
    if isinstance(value, Symbol):
        return [value]
    if isinstance(value, tuple):
        return [s for v in value for s in all_symbols(v)]
    return []


def check_decoded_is_safe(message: clamr.AnyMessage) -> None:
    """Whatever decodes re-encodes exactly and holds only strict symbols."""
    line = clamr.encode(message)
    assert clamr.decode(line) == message
    assert clamr.encode(clamr.decode(line)) == line
    for sym in all_symbols(clamr.codec.read_sexpr(line.decode()[:-1])):
        assert clamr.is_valid_symbol(sym.name)


def decode_or_reason(data: bytes) -> clamr.AnyMessage | None:
    try:
        message = clamr.decode(data)
    except DecodeError as exc:
        assert exc.reason and exc.kind in clamr.ViolationKind.__members__
        return None
    check_decoded_is_safe(message)
    return message


# --------------------------------------------------------------------------- round trips

@fuzz(250)
@given(messages)
def test_encode_decode_are_exact_inverses(message: clamr.AnyMessage) -> None:
    line = clamr.encode(message)
    assert line.endswith(b"\n") and b"\n" not in line[:-1]
    assert clamr.decode(line) == message
    assert clamr.encode(clamr.decode(line)) == line


@fuzz(400)
@given(values)
def test_values_round_trip(value: clamr.Value) -> None:
    text = clamr.encode_value(value)
    assert clamr.encode_value(clamr.decode_value(text, max_depth=10**4)) == text
    assert clamr.decode_value(text, max_depth=10**4) == value


@fuzz(200)
@given(st.lists(st.tuples(symbol_names, st.lists(symbol_names, max_size=4)), max_size=30))
def test_plain_steps_survive_the_wire(steps: list[tuple[str, list[str]]]) -> None:
    plan = [(head, *args) for head, args in steps]
    reply = clamr.decode(clamr.encode(clamr.inform_plan("r1-1", plan, id="ws-1")))
    assert isinstance(reply, Message)
    assert clamr.plan_steps(reply) == [tuple(s.upper() for s in step) for step in plan]
    assert reply.params["steps"] == len(plan)


def test_a_large_random_corpus_round_trips() -> None:
    for seed in range(n(3000)):
        message = random_message(random.Random(10_000 + seed))
        line = clamr.encode(message)
        assert clamr.decode(line) == message and clamr.encode(clamr.decode(line)) == line


# --------------------------------------------------------------------------- hostile input

@fuzz(1500)
@given(st.lists(st.binary(max_size=300), min_size=1, max_size=8))
def test_random_bytes_never_crash_the_decoder(batch: list[bytes]) -> None:
    for data in batch:
        decode_or_reason(data)
        decode_or_reason(b"(INFORM :params (:x " + data + b"))")


@fuzz(500)
@given(st.lists(st.binary(max_size=120), max_size=8), st.integers(1, 64))
def test_random_byte_streams_only_ever_give_events(chunks: list[bytes], cap: int) -> None:
    conn = Connection(max_line_bytes=cap * 4)
    for chunk in chunks:
        conn.receive_data(chunk or b" ")
        for event in conn.events():
            assert isinstance(event, (*MESSAGE_TYPES, ProtocolViolation))
            if isinstance(event, ProtocolViolation):
                assert event.reason
        assert conn.buffered_bytes <= cap * 4 + 120
    conn.receive_data(b"")
    events = list(conn.events())
    assert events and events[-1] == ConnectionClosed()


_TRICKS = ["#.", "#+", "#-", "#'", "#\\", "#(", "#:", "#x", "'", "`", ",", ",@", "|", "\\", ";", ":", "::", ".",
           " . ", "(", ")", '"', "\x00", "\t", "\r", "\u2028", "é", "1e999", "9" * 80, "-", "+", "?", "!", "!!"]


@fuzz(1000)
@given(st.sampled_from(CORPUS), st.data())
def test_mutated_frames_decode_or_say_why(message: clamr.AnyMessage, data: st.DataObject) -> None:
    for _ in range(4):
        mutate_and_decode(clamr.encode_text(message), data)


def mutate_and_decode(line: str, data: st.DataObject) -> None:
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.integers(0, len(line)))
        how = data.draw(st.sampled_from(["insert", "delete", "truncate", "replace"]))
        trick = data.draw(st.sampled_from(_TRICKS))
        if how == "insert":
            line = line[:where] + trick + line[where:]
        elif how == "delete":
            line = line[:where] + line[where + 1 :]
        elif how == "truncate":
            line = line[:where]
        else:
            line = line[:where] + trick + line[where + len(trick) :]
    decode_or_reason(line.encode("utf-8", "surrogatepass"))


@fuzz(500)
@given(st.sampled_from(CORPUS), st.data())
def test_bad_utf8_inside_a_frame_is_reported(message: clamr.AnyMessage, data: st.DataObject) -> None:
    line = clamr.encode(message)[:-1]
    for _ in range(4):
        where = data.draw(st.integers(0, len(line)))
        bad_utf8 = [b"\xff", b"\xc3", b"\xed\xa0\x80", b"\xf4\x90\x80\x80", b"\x80", b"\xc0\xaf"]
        junk = data.draw(st.sampled_from(bad_utf8))
        try:
            clamr.decode(line[:where] + junk + line[where:])
        except DecodeError as exc:
            assert exc.kind == "BAD_UTF8" and "expected UTF-8" in exc.reason
        else:
            raise AssertionError("invalid UTF-8 was accepted")


@fuzz(500)
@given(st.integers(1, 3000), st.integers(0, 3000), st.sampled_from(["(", "((a ", "(:x "]))
def test_deep_and_unbalanced_nesting(opens: int, closes: int, unit: str) -> None:
    text = "(INFORM :params (:x " + unit * opens + ")" * closes + "))"
    try:
        clamr.decode(text)
    except DecodeError as exc:
        assert exc.kind in ("TOO_DEEP", "MALFORMED", "UNKNOWN_SPEECH_ACT")
        # (INFORM and (:x make two levels; each unit opens one or two more.
        if 2 + opens * unit.count("(") > clamr.DEFAULT_MAX_DEPTH:
            assert exc.kind == "TOO_DEEP"


@fuzz(500)
@given(st.integers(1, 20_000), st.sampled_from(["", "-", "+", "0.", "1.5e", "1e"]), st.sampled_from(["9", "0", "7"]))
def test_huge_numbers_are_refused_cleanly(digits: int, prefix: str, digit: str) -> None:
    text = f"(INFORM :params (:n {prefix}{digit * digits}))"
    result = decode_or_reason(text.encode())
    if result is not None:
        value = result.params["n"]  # type: ignore[union-attr]
        assert isinstance(value, (int, float, Symbol)) and len(str(value)) <= 80


@fuzz(300)
@given(st.integers(1, 200), st.lists(st.integers(0, 3000), min_size=1, max_size=6))
def test_oversized_frames_are_refused_with_bounded_memory(cap: int, lengths: list[int]) -> None:
    conn = Connection(max_line_bytes=cap)
    stream = b"".join(b"(INFORM :params (:s \"" + b"x" * k + b"\"))\n" for k in lengths)
    got: list[object] = []
    for i in range(0, len(stream), 97):
        conn.receive_data(stream[i : i + 97])
        got += conn.events()
        assert conn.buffered_bytes <= cap + 97
    assert len(got) == len(lengths)
    for k, event in zip(lengths, got):
        if len(b"(INFORM :params (:s \"\"))") + k > cap:
            assert isinstance(event, ProtocolViolation) and event.kind is clamr.ViolationKind.LINE_TOO_LONG
        else:
            assert isinstance(event, Message) and event.params["s"] == "x" * k


@fuzz(300)
@given(st.lists(st.sampled_from(CORPUS), min_size=1, max_size=6), st.data())
def test_any_split_of_a_stream_gives_the_same_events(batch: list[clamr.AnyMessage], data: st.DataObject) -> None:
    stream = b"".join(clamr.encode(m) for m in batch)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    whole = Connection()
    whole.receive_data(stream)
    expected = list(whole.events())
    pieces = Connection()
    got: list[object] = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)]):
        if a < b:
            pieces.receive_data(stream[a:b])
            got += pieces.events()
    assert got == expected
    assert len(expected) == len(batch)
    assert {str(k) for k in pieces.owed} == {str(k) for k in whole.owed}


_SOUP = st.lists(
    st.sampled_from(["(", ")", " ", "\t", "\x1c", "\u2028", "a", "!b", "?c", ":k", "::k", "1", "-2", "3.5", "1e5",
                     "#.", "'", "|", "\\", ";", ".", "é", "x:y", "9" * 70, "REQUEST", "INFORM", ":params", ":id"]),
    max_size=40,
).map("".join)


@fuzz(1500)
@given(_SOUP, st.integers(1, 8))
def test_fast_reader_agrees_with_the_exact_reader(text: str, depth: int) -> None:
    try:
        fast = clamr.codec._read_fast(text, depth)
    except DecodeError:
        fast = None
    try:
        exact = clamr.codec._read_exact(text, depth)
    except DecodeError:
        exact = None
        assert fast is None, f"fast path accepted {text!r} that the exact path refuses"
    if fast is not None:
        assert fast == exact and clamr.encode_value(fast) == clamr.encode_value(exact)  # type: ignore[arg-type]


@fuzz(1000)
@given(st.sampled_from(CORPUS), st.integers(1, 10), st.integers(1, 64), st.data())
def test_depth_prescan_never_refuses_what_the_reader_accepts(
    message: clamr.AnyMessage, depth: int, chunk: int, data: st.DataObject
) -> None:
    line = clamr.encode(message)
    if data.draw(st.booleans()):
        where = data.draw(st.integers(0, len(line) - 1))
        line = line[:where] + data.draw(st.sampled_from([b"(", b")", b'"', b"\\", b"((((("])) + line[where:-1] + b"\n"
    try:
        clamr.decode(line, max_depth=depth)
        accepted = True
    except DecodeError:
        accepted = False
    buf = clamr.framing.LineBuffer(10**6, depth)
    items: list[object] = []
    for i in range(0, len(line), chunk):
        buf.feed(line[i : i + chunk])
        while (item := buf.next_line()) is not None:
            items.append(item)
    assert len(items) == 1
    if accepted:
        assert isinstance(items[0], bytes) and items[0] == line[:-1]


# --------------------------------------------------------------------------- the state machine

class Conversation(RuleBasedStateMachine):
    """Two connections and a reference model of who owes whom what.

    Each rule either sends a legal message (both ends must agree with the
    model afterwards) or tries an illegal one (the sender must refuse it and,
    injected raw, the receiver must report it and stay unchanged).
    """

    requests = Bundle("requests")

    def __init__(self) -> None:
        super().__init__()
        self.ends = {"a": Connection(), "b": Connection()}
        self.model: dict[str, dict[str, tuple[str, ObligationState]]] = {"a": {}, "b": {}}  # side -> id -> (kind, st)
        self.counter = 0

    def fresh(self, side: str) -> str:
        self.counter += 1
        return f"{side}-{self.counter}"

    def other(self, side: str) -> str:
        return "b" if side == "a" else "a"

    def travel(self, side: str, message: clamr.AnyMessage) -> None:
        data = self.ends[side].send(message)
        peer = self.ends[self.other(side)]
        peer.receive_data(data)
        events = list(peer.events())
        assert events == [message]

    @rule(target=requests, side=st.sampled_from("ab"),
          kind=st.sampled_from(["REQUEST", "QUERY", "OFFER", "REQUEST-QUEST-WHEN", "COMPLEX"]))
    def ask(self, side: str, kind: str) -> tuple[str, str]:
        mid = self.fresh(side)
        message: clamr.AnyMessage
        if kind == "COMPLEX":
            message = clamr.Sequence((clamr.request("X"),), id=mid)
        elif kind == "REQUEST-QUEST-WHEN":
            message = clamr.request_when("go", "X", id=mid)
        else:
            message = Message(kind, action="X", id=mid)
        rk = request_kind(message)
        assert rk is not None
        self.travel(side, message)
        self.model[side][mid] = (rk.value, ObligationState.AWAITING_ACK)
        return side, mid

    @rule(req=consumes(requests), how=st.sampled_from(["ack", "inform", "failure"]), data=st.data())
    def answer(self, req: tuple[str, str], how: str, data: st.DataObject) -> None:
        asker, mid = req
        replier = self.other(asker)
        reply = {
            "ack": clamr.acknowledge(mid, id=self.fresh(replier)),
            "inform": Message("INFORM", in_reply_to=mid, id=self.fresh(replier)),
            "failure": clamr.inform_failure(mid, reason="no", id=self.fresh(replier)),
        }[how]
        open_ = self.model[asker].get(mid)
        if open_ is None:
            # Already closed: illegal both ways.
            with_raised = False
            try:
                self.ends[replier].send(reply)
            except LocalProtocolError:
                with_raised = True
            assert with_raised
            return
        kind, st_ = open_
        rk = reply_kind(reply)
        assert rk is not None
        nxt = TRANSITIONS.get((clamr.RequestKind(kind), st_, rk))
        if nxt is None:
            try:
                self.ends[replier].send(reply)
            except LocalProtocolError:
                pass
            else:
                raise AssertionError("an illegal reply was sent")
            peer = self.ends[asker]
            peer.receive_data(clamr.encode(reply))
            (event,) = list(peer.events())
            assert isinstance(event, ProtocolViolation) and event.kind is clamr.ViolationKind.OUT_OF_ORDER
            return
        self.travel(replier, reply)
        if nxt is ObligationState.DONE:
            del self.model[asker][mid]
        else:
            self.model[asker][mid] = (kind, nxt)

    @rule(side=st.sampled_from("ab"))
    def stray_reply(self, side: str) -> None:
        reply = clamr.acknowledge("never-asked", id=self.fresh(side))
        try:
            self.ends[side].send(reply)
        except LocalProtocolError:
            pass
        else:
            raise AssertionError("a stray reply was sent")
        peer = self.ends[self.other(side)]
        peer.receive_data(clamr.encode(reply))
        (event,) = list(peer.events())
        assert isinstance(event, ProtocolViolation) and event.kind is clamr.ViolationKind.UNKNOWN_REPLY

    @rule(side=st.sampled_from("ab"), noise=st.binary(max_size=40))
    def noise(self, side: str, noise: bytes) -> None:
        peer = self.ends[side]
        peer.receive_data(noise.replace(b"\n", b" ") + b"\n")
        for event in peer.events():
            assert isinstance(event, (*MESSAGE_TYPES, ProtocolViolation))
            if isinstance(event, MESSAGE_TYPES) and (request_kind(event) or reply_kind(event)):
                # Random noise that happens to be a legal message would desync the
                # model; it cannot be (ids like 'a-1' are never produced by noise this short
                # with a valid envelope), but keep the check honest.
                raise AssertionError(f"noise decoded as a conversational message: {event!r}")

    @invariant()
    def ends_agree_with_the_model(self) -> None:
        for side in "ab":
            mine = {str(k): (v.kind.value, v.state) for k, v in self.ends[side].awaiting.items()}
            theirs = {str(k): (v.kind.value, v.state) for k, v in self.ends[self.other(side)].owed.items()}
            assert mine == theirs == self.model[side]
        assert self.ends["a"].next_event() is NEED_DATA and self.ends["b"].next_event() is NEED_DATA


Conversation.TestCase.settings = settings(
    max_examples=n(100), stateful_step_count=30, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
test_conversation_state_machine = Conversation.TestCase
