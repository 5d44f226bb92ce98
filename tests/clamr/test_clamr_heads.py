"""The bounded scan that finds a refused line's request id from its first bytes."""

from __future__ import annotations

from clamr import Connection, Symbol, inform_failure
from clamr.connection import ProtocolViolation, ViolationKind
from clamr.heads import request_id_in_head


def test_the_top_level_id_of_a_request_is_found() -> None:
    assert request_id_in_head(b"(REQUEST :sender robot1 :id r1-7 :action PLAN :params (:state ((a") == Symbol("r1-7")
    assert request_id_in_head(b'(query :action STATUS :id 42 :params (:x "y"))') == 42


def test_an_id_that_cannot_be_read_for_sure_is_not_taken() -> None:
    assert request_id_in_head(b"(REQUEST :sender robot1 :id r1-7") is None          # may be cut short
    assert request_id_in_head(b'(REQUEST :note ":id r9" :action PLAN :params (:state') is None  # in a string
    assert request_id_in_head(b"(REQUEST :params (:id r9 :state ((a b") is None        # not top level
    assert request_id_in_head(b"(INFORM :id ws-1 :in-reply-to r1 :action DONE)") is None  # not a request
    assert request_id_in_head(b"(REQUEST :id (r1) :action PLAN") is None


def test_a_connection_allows_one_failure_in_reply_to_an_over_long_request() -> None:
    ws = Connection(max_line_bytes=60)
    ws.receive_data(b"(REQUEST :sender robot1 :id r1-7 :action PLAN :params (:state ((junk a) (junk b))))\n")
    event = ws.next_event()
    assert isinstance(event, ProtocolViolation) and event.kind is ViolationKind.LINE_TOO_LONG
    assert event.request_id == Symbol("r1-7")
    data = ws.send(inform_failure(event.request_id, reason="limit: too long", id="ws-1", code="limit"))
    assert b":in-reply-to r1-7 " in data
