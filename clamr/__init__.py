"""CLAMR speech acts for the robot and the workstation, the way h11 does HTTP.

A pure library: messages are frozen, validated dataclasses; the codec turns
one message into one UTF-8 line and back; :class:`Connection` is a sans-I/O
state machine (bytes in, events out) that tracks what each side owes the
other.  :mod:`clamr.aio` holds thin asyncio wrappers; nothing else here
touches a socket or a clock.
"""

from __future__ import annotations

from .codec import DEFAULT_MAX_DEPTH, decode, decode_value, encode, encode_text, encode_value
from .connection import (
    NEED_DATA,
    Connection,
    ConnectionClosed,
    Event,
    NeedData,
    Obligation,
    ProtocolViolation,
    ViolationKind,
)
from .constructors import (
    PLAN,
    SIGNAL,
    STATUS,
    TASK,
    acknowledge,
    inform_failure,
    inform_plan,
    inform_status,
    offer_task,
    plan_of,
    plan_steps,
    query_status,
    request,
    request_plan,
    request_when,
    signal,
)
from .errors import (
    ClamrConnectionClosed,
    ClamrError,
    ClamrTimeout,
    CredentialsError,
    DecodeError,
    LocalProtocolError,
    ProtocolError,
    RemoteProtocolError,
    RequestFailed,
    SlowPeer,
    Unauthorized,
    UsageError,
    ValidationError,
)
from .framing import DEFAULT_MAX_LINE_BYTES
from .model import FAILURE, AnyMessage, Conditional, Id, Message, Performative, Sequence
from .states import ObligationState, ReplyKind, RequestKind
from .symbols import (
    KEYWORD_PATTERN,
    MAX_SYMBOL_CHARS,
    SYMBOL_PATTERN,
    Keyword,
    Symbol,
    check_symbol,
    is_valid_symbol,
)
from .values import MAX_INT_DIGITS, Params, PlainValue, Text, Value, fact, facts, from_plain, to_plain

__all__ = [
    # model
    "Performative", "Message", "Sequence", "Conditional", "AnyMessage", "Id", "FAILURE",
    "Symbol", "Keyword", "Params", "Text", "Value", "PlainValue",
    "SYMBOL_PATTERN", "KEYWORD_PATTERN", "MAX_SYMBOL_CHARS", "MAX_INT_DIGITS",
    "check_symbol", "is_valid_symbol", "from_plain", "to_plain", "fact", "facts",
    # constructors
    "request", "request_plan", "inform_plan", "acknowledge", "inform_failure", "inform_status",
    "query_status", "offer_task", "signal", "request_when", "plan_steps", "plan_of",
    "PLAN", "STATUS", "SIGNAL", "TASK",
    # codec
    "encode", "encode_text", "decode", "encode_value", "decode_value",
    "DEFAULT_MAX_DEPTH", "DEFAULT_MAX_LINE_BYTES",
    # connection
    "Connection", "Event", "ProtocolViolation", "ViolationKind", "ConnectionClosed",
    "NEED_DATA", "NeedData", "Obligation", "ObligationState", "RequestKind", "ReplyKind",
    # errors
    "ClamrError", "ProtocolError", "LocalProtocolError", "RemoteProtocolError", "ValidationError",
    "DecodeError", "ClamrConnectionClosed", "ClamrTimeout", "RequestFailed", "UsageError",
    "CredentialsError", "Unauthorized", "SlowPeer",
]
