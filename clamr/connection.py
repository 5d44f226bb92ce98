"""The sans-I/O CLAMR connection: bytes in, events out; messages in, bytes out.

No sockets, no clocks, no asyncio.  Feed received bytes to
:meth:`Connection.receive_data` and pull :meth:`Connection.next_event`
until it returns :data:`NEED_DATA`; give messages to :meth:`Connection.send`
and write the bytes it returns.  The connection tracks, for each direction,
which requests are still owed replies (the table is in :mod:`clamr.states`)
and reports what the peer got wrong as :class:`ProtocolViolation` events,
then carries on with the next line.  What *we* get wrong raises
:class:`~clamr.LocalProtocolError` and leaves the state unchanged.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Final, TypeAlias

from .codec import DEFAULT_MAX_DEPTH, decode, encode
from .errors import DecodeError, LocalProtocolError, ValidationError
from .framing import DEFAULT_MAX_LINE_BYTES, LineBuffer, Overlong, TooDeep, Truncated
from .heads import request_id_in_head
from .model import AnyMessage, Conditional, Id, Message, Sequence
from .states import (
    ObligationState,
    RequestKind,
    TransitionError,
    reply_kind,
    request_kind,
    transition,
)
from .symbols import Symbol

__all__ = [
    "Connection",
    "ProtocolViolation",
    "ViolationKind",
    "ConnectionClosed",
    "NEED_DATA",
    "NeedData",
    "Event",
    "Obligation",
    "DEFAULT_REMEMBERED_IDS",
]

#: How many past ids per direction are remembered to catch duplicates.
DEFAULT_REMEMBERED_IDS: Final = 10_000
_EXCERPT_BYTES: Final = 120
_MAX_UNREAD: Final = 64


class ViolationKind(str, Enum):
    """What the peer got wrong."""

    MALFORMED = "MALFORMED"  # not a well-formed CLAMR s-expression
    BAD_UTF8 = "BAD_UTF8"
    LINE_TOO_LONG = "LINE_TOO_LONG"
    TOO_DEEP = "TOO_DEEP"
    TRUNCATED = "TRUNCATED"  # the stream ended inside a line
    UNKNOWN_SPEECH_ACT = "UNKNOWN_SPEECH_ACT"
    INVALID_MESSAGE = "INVALID_MESSAGE"  # well-formed but breaks a message rule
    MISSING_ID = "MISSING_ID"  # a request without :id cannot be answered
    DUPLICATE_ID = "DUPLICATE_ID"
    UNKNOWN_REPLY = "UNKNOWN_REPLY"  # reply to an id with no open request
    OUT_OF_ORDER = "OUT_OF_ORDER"  # e.g. INFORM before ACK-LEDGE


@dataclass(frozen=True, slots=True)
class ProtocolViolation:
    """The peer sent something wrong; the connection skipped it and goes on.

    ``line_number`` counts received lines from 1; ``excerpt`` is the start of
    the offending line; ``message`` is the decoded message when the line was
    well-formed but broke a conversation rule.
    """

    kind: ViolationKind
    reason: str
    line_number: int
    excerpt: bytes = b""
    message: AnyMessage | None = None
    column: int | None = None
    #: A line refused unread (too long or too deep) whose start shows a request's ``:id``: that id. The
    #: connection then allows one INFORM FAILURE in reply to it, so its sender is not left waiting.
    request_id: Id | None = None

    def __post_init__(self) -> None:
        if type(self.kind) is not ViolationKind:
            object.__setattr__(self, "kind", ViolationKind(self.kind))
        if not self.reason:
            raise ValidationError("a ProtocolViolation needs a reason")

    def __str__(self) -> str:
        col = f", column {self.column}" if self.column is not None else ""
        return f"line {self.line_number}{col}: {self.kind.value}: {self.reason}"


@dataclass(frozen=True, slots=True)
class ConnectionClosed:
    """The peer closed its side; no more events will follow."""


class NeedData:
    """Sentinel type of :data:`NEED_DATA`."""

    _instance: NeedData | None = None

    def __new__(cls) -> NeedData:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "NEED_DATA"


#: Returned by :meth:`Connection.next_event` when it needs more bytes.
NEED_DATA: Final = NeedData()

Event: TypeAlias = Message | Sequence | Conditional | ProtocolViolation | ConnectionClosed


@dataclass(frozen=True, slots=True)
class Obligation:
    """One open request: what opened it and where it stands."""

    kind: RequestKind
    state: ObligationState
    request: AnyMessage


def _memory_key(key: Id) -> str | int:
    """What the ledgers remember an id as: a symbol's canonical name, or the integer.

    A plain string (or int) rather than the :class:`Symbol` itself, because a
    connection remembers thousands of ids: strings are not tracked by the
    cyclic garbage collector (a ``Symbol`` is), and they hash without building
    a tuple.  Symbols start with a letter or ``!``/``?``, so no name collides
    with an integer id.
    """
    return key.upper if isinstance(key, Symbol) else key


class _Ledger:
    """The open obligations of one direction plus a bounded memory of used ids."""

    __slots__ = ("open", "seen", "closed", "limit")

    def __init__(self, limit: int) -> None:
        self.open: dict[Id, Obligation] = {}
        self.seen: dict[str | int, None] = {}
        self.closed: dict[str | int, None] = {}
        self.limit = limit

    @staticmethod
    def _remember(store: dict[str | int, None], key: Id, limit: int) -> None:
        store[_memory_key(key)] = None
        if len(store) > limit:
            del store[next(iter(store))]

    def id_used(self, key: Id) -> bool:
        return _memory_key(key) in self.seen

    def use_id(self, key: Id) -> None:
        self._remember(self.seen, key, self.limit)

    def close(self, key: Id) -> None:
        del self.open[key]
        self._remember(self.closed, key, self.limit)

    def was_closed(self, key: Id) -> bool:
        """Whether the obligation ``key`` opened was answered (within the remembered ids)."""
        return _memory_key(key) in self.closed


class Connection:
    """One end of a CLAMR conversation, as a pure state machine.

    >>> robot, ws = Connection(), Connection()
    >>> from clamr import request_plan, acknowledge
    >>> req = request_plan(domain="forklift", problem="p", state=[], tasks=[("unload", "r1", "b1", "n11")], id="r1-7")
    >>> ws.receive_data(robot.send(req))
    >>> ws.next_event() == req
    True
    >>> robot.awaiting[req.id].state
    <ObligationState.AWAITING_ACK: 'AWAITING_ACK'>
    """

    def __init__(
        self,
        *,
        max_line_bytes: int = DEFAULT_MAX_LINE_BYTES,
        max_depth: int = DEFAULT_MAX_DEPTH,
        remembered_ids: int = DEFAULT_REMEMBERED_IDS,
    ) -> None:
        self.max_line_bytes = max_line_bytes
        self.max_depth = max_depth
        self._lines = LineBuffer(max_line_bytes, max_depth)
        self._ours = _Ledger(remembered_ids)  # requests we sent: the peer owes us replies
        self._theirs = _Ledger(remembered_ids)  # requests the peer sent: we owe replies
        self._lines_received = 0
        # Ids of requests refused unread (see ProtocolViolation.request_id): each may get one FAILURE.
        self._unread: dict[Id, None] = {}

    # ----------------------------------------------------------------- inspection

    @property
    def awaiting(self) -> Mapping[Id, Obligation]:
        """Requests we sent that the peer still owes replies to, by id (read-only view)."""
        return MappingProxyType(self._ours.open)

    @property
    def owed(self) -> Mapping[Id, Obligation]:
        """Requests the peer sent that we still owe replies to, by id (read-only view)."""
        return MappingProxyType(self._theirs.open)

    @property
    def lines_received(self) -> int:
        return self._lines_received

    @property
    def peer_closed(self) -> bool:
        """Whether the peer's end-of-stream has been fed (``receive_data(b"")``)."""
        return self._lines.at_eof

    @property
    def mid_line(self) -> bool:
        """True while the peer has started a line and not ended it (for a deadline against slow peers)."""
        return self._lines.mid_line

    @property
    def buffered_bytes(self) -> int:
        """Received bytes not yet turned into events (bounded by ``max_line_bytes``)."""
        return self._lines.buffered_bytes

    # ----------------------------------------------------------------- receiving

    def receive_data(self, data: bytes) -> None:
        """Feed bytes from the peer; ``b""`` means the peer closed its side."""
        if self._lines.at_eof:
            if data:
                raise LocalProtocolError("expected no data after end of stream, found more")
            return
        self._lines.feed(bytes(data))

    def next_event(self) -> Event | NeedData:
        """The next event, or :data:`NEED_DATA`; after end of stream, :class:`ConnectionClosed`."""
        while True:
            item = self._lines.next_line()
            if item is None:
                if self._lines.at_eof:
                    return ConnectionClosed()
                return NEED_DATA
            self._lines_received += 1
            if isinstance(item, Overlong):
                return self._unread_violation(
                    ViolationKind.LINE_TOO_LONG,
                    f"expected a line of at most {item.limit} bytes, found {item.seen} bytes without a "
                    "line feed; skipping to the next line",
                    item.head,
                )
            if isinstance(item, TooDeep):
                return self._unread_violation(
                    ViolationKind.TOO_DEEP,
                    f"expected nesting at most {item.limit} deep, found deeper after {item.seen} bytes; "
                    "skipping to the next line",
                    item.head,
                )
            if isinstance(item, Truncated):
                return self._violation(
                    ViolationKind.TRUNCATED,
                    f"expected a line feed at the end of the last line, found end of stream after "
                    f"{item.partial_bytes} bytes",
                )
            if not item.strip():
                self._lines_received -= 1  # a keep-alive, not a line
                continue
            try:
                message = decode(item, max_depth=self.max_depth)
            except DecodeError as exc:
                return self._violation(ViolationKind(exc.kind), exc.reason, item, column=exc.column)
            return self._accept(message, item)

    def events(self) -> Iterator[Event]:
        """Every event available now (stops at NEED_DATA or after ConnectionClosed)."""
        while True:
            event = self.next_event()
            if isinstance(event, NeedData):
                return
            yield event
            if isinstance(event, ConnectionClosed):
                return

    def _violation(
        self,
        kind: ViolationKind,
        reason: str,
        line: bytes = b"",
        message: AnyMessage | None = None,
        column: int | None = None,
    ) -> ProtocolViolation:
        return ProtocolViolation(kind, reason, self._lines_received, bytes(line[:_EXCERPT_BYTES]), message, column)

    def _unread_violation(self, kind: ViolationKind, reason: str, head: bytes) -> ProtocolViolation:
        """A line skipped without decoding; names its request's id when its first bytes show one that is fresh."""
        rid = request_id_in_head(head)
        if rid is not None and (rid in self._theirs.open or self._theirs.id_used(rid)):
            rid = None  # a reply to it would answer (or repeat) another request
        if rid is not None:
            self._unread[rid] = None
            if len(self._unread) > _MAX_UNREAD:
                del self._unread[next(iter(self._unread))]
        violation = self._violation(kind, reason)
        if rid is None:
            return violation
        return ProtocolViolation(violation.kind, violation.reason, violation.line_number, bytes(head[:_EXCERPT_BYTES]),
                                 request_id=rid)

    def _accept(self, message: AnyMessage, line: bytes) -> Event:
        problem = _check(message, requests=self._theirs, replies=self._ours, peer="the peer")
        if problem is not None:
            kind, reason = problem
            return self._violation(kind, reason, line, message)
        _apply(message, requests=self._theirs, replies=self._ours)
        return message

    # ----------------------------------------------------------------- sending

    def send(self, message: AnyMessage, encoded: bytes | None = None) -> bytes:
        """The bytes to write for ``message``, after checking it is legal now.

        ``encoded`` is ``encode(message)`` when the caller has it already (a
        server that keeps its answers encodes each once): it is checked and
        returned as it is instead of encoding the message again.

        Raises :class:`~clamr.LocalProtocolError` (state unchanged) for a
        request without an id, a duplicate id, a reply to an id the peer never
        asked about, a reply out of order, or a line over ``max_line_bytes`` (except the one
        FAILURE allowed in reply to a request refused unread, see ProtocolViolation.request_id).
        """
        target = message.in_reply_to if type(message) is Message and message.is_failure else None
        if target is not None and target in self._unread and target not in self._theirs.open:
            # Not held to max_line_bytes: the peer's own cap is what counts, and a small cap here must not
            # swallow the one answer that tells the peer its line was too long.
            data = encode(message) if encoded is None else encoded
            del self._unread[target]
            if message.id is not None:
                self._ours.use_id(message.id)
            return data
        problem = _check(message, requests=self._ours, replies=self._theirs, peer="we")
        if problem is not None:
            raise LocalProtocolError(problem[1])
        data = encode(message) if encoded is None else encoded
        if len(data) - 1 > self.max_line_bytes:
            raise LocalProtocolError(
                f"expected an encoded message of at most {self.max_line_bytes} bytes, found {len(data) - 1}"
            )
        _apply(message, requests=self._ours, replies=self._theirs)
        return data

    def send_keepalive(self) -> bytes:
        """An empty line: keeps an idle connection alive; the peer ignores it."""
        return b"\n"


def _check(
    message: AnyMessage, *, requests: _Ledger, replies: _Ledger, peer: str
) -> tuple[ViolationKind, str] | None:
    """Why ``message`` may not travel now, or None.

    ``requests`` is the ledger a request from the sender opens an obligation
    in; ``replies`` the ledger a reply from the sender answers into.
    """
    qk = request_kind(message)
    mid = message.id
    if qk is not None and mid is None:
        what = message.performative.value if type(message) is Message else type(message).__name__.upper()
        return ViolationKind.MISSING_ID, f"expected :id on a {what} so it can be answered, found none"
    if mid is not None and (requests.id_used(mid) or mid in requests.open):
        return ViolationKind.DUPLICATE_ID, (
            f"expected a fresh :id, found {mid}, which {peer} used before on this connection"
        )
    rk = reply_kind(message)
    if rk is not None:
        target = message.in_reply_to
        assert target is not None
        ob = replies.open.get(target)
        if ob is None:
            if replies.was_closed(target):
                why = f"expected a reply to an open request, found one to {target}, which is already answered"
            else:
                asked = "we never asked" if peer == "the peer" else "the peer never asked"
                why = f"expected a reply to an open request, found one to {target}, which {asked}"
            return ViolationKind.UNKNOWN_REPLY, why
        try:
            transition(ob.kind, ob.state, rk)
        except TransitionError as exc:
            return ViolationKind.OUT_OF_ORDER, f"reply to {target}: {exc}"
    return None


def _apply(message: AnyMessage, *, requests: _Ledger, replies: _Ledger) -> None:
    """Record ``message`` (already checked) in the ledgers."""
    mid = message.id
    if mid is not None:
        requests.use_id(mid)
    rk = reply_kind(message)
    if rk is not None:
        target = message.in_reply_to
        assert target is not None
        ob = replies.open[target]
        new = transition(ob.kind, ob.state, rk)
        if new is ObligationState.DONE:
            replies.close(target)
        else:
            replies.open[target] = Obligation(ob.kind, new, ob.request)
    qk = request_kind(message)
    if qk is not None:
        assert mid is not None
        requests.open[mid] = Obligation(qk, ObligationState.AWAITING_ACK, message)
