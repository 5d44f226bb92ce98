"""The conversation state machine, as data.

Each request a peer makes opens an *obligation* for the other side.  Its
kind is the kind of request; its state moves as replies arrive, following
:data:`TRANSITIONS`, a table from (request kind, state, reply kind) to the
next state.  :func:`transition` is the only function that reads the table;
a missing key is a protocol violation.  Both directions of a connection use
the same table (CLAMR peers are symmetric; either side may ask).

    REQUEST, REQUEST-QUEST-WHEN, SEQUENCE/CONDITIONAL with an id:
        AWAITING_ACK --ACK-LEDGE--> ACKED --INFORM--> DONE
        AWAITING_ACK --INFORM FAILURE--> DONE   (refused at once)
        ACKED --INFORM FAILURE--> DONE
    QUERY:
        AWAITING_ACK --INFORM/FAILURE--> DONE   (an ACK-LEDGE first is allowed)
    OFFER:
        AWAITING_ACK --ACK-LEDGE--> DONE (accepted)
        AWAITING_ACK --INFORM (FAILURE or other)--> DONE (declined / answered)
"""

from __future__ import annotations

from enum import Enum
from typing import Final

from .errors import ProtocolError
from .model import AnyMessage, Conditional, Message, Performative, Sequence

__all__ = [
    "RequestKind",
    "ReplyKind",
    "ObligationState",
    "TRANSITIONS",
    "transition",
    "request_kind",
    "reply_kind",
    "TransitionError",
]


class RequestKind(str, Enum):
    """What opened an obligation."""

    REQUEST = "REQUEST"
    REQUEST_QUEST_WHEN = "REQUEST-QUEST-WHEN"
    QUERY = "QUERY"
    OFFER = "OFFER"
    COMPLEX = "COMPLEX"


class ReplyKind(str, Enum):
    """What a reply does to an obligation."""

    ACK = "ACK-LEDGE"
    INFORM = "INFORM"
    FAILURE = "FAILURE"


class ObligationState(str, Enum):
    """Where an open obligation stands."""

    AWAITING_ACK = "AWAITING_ACK"
    ACKED = "ACKED"
    DONE = "DONE"


_R, _W, _Q, _O, _C = (
    RequestKind.REQUEST,
    RequestKind.REQUEST_QUEST_WHEN,
    RequestKind.QUERY,
    RequestKind.OFFER,
    RequestKind.COMPLEX,
)
_AWAIT, _ACKED, _DONE = ObligationState.AWAITING_ACK, ObligationState.ACKED, ObligationState.DONE
_ACK, _INF, _FAIL = ReplyKind.ACK, ReplyKind.INFORM, ReplyKind.FAILURE

#: (request kind, state, reply kind) -> next state.  DONE closes the obligation.
TRANSITIONS: Final[dict[tuple[RequestKind, ObligationState, ReplyKind], ObligationState]] = {}
for _kind in (_R, _W, _C):
    TRANSITIONS[(_kind, _AWAIT, _ACK)] = _ACKED
    TRANSITIONS[(_kind, _AWAIT, _FAIL)] = _DONE
    TRANSITIONS[(_kind, _ACKED, _INF)] = _DONE
    TRANSITIONS[(_kind, _ACKED, _FAIL)] = _DONE
TRANSITIONS[(_Q, _AWAIT, _ACK)] = _ACKED
TRANSITIONS[(_Q, _AWAIT, _INF)] = _DONE
TRANSITIONS[(_Q, _AWAIT, _FAIL)] = _DONE
TRANSITIONS[(_Q, _ACKED, _INF)] = _DONE
TRANSITIONS[(_Q, _ACKED, _FAIL)] = _DONE
TRANSITIONS[(_O, _AWAIT, _ACK)] = _DONE
TRANSITIONS[(_O, _AWAIT, _INF)] = _DONE
TRANSITIONS[(_O, _AWAIT, _FAIL)] = _DONE
del _kind


class TransitionError(ProtocolError):
    """A (kind, state, reply) with no entry in the table: a reply out of order.

    Neither local nor remote by itself: the connection, which knows who sent
    the reply, turns it into a violation of the right side.
    """

    def __init__(self, kind: RequestKind, state: ObligationState, reply: ReplyKind) -> None:
        expected = sorted(r.value for (k, s, r) in TRANSITIONS if k is kind and s is state)
        what = "an INFORM FAILURE" if reply is ReplyKind.FAILURE else f"an {reply.value}"
        super().__init__(
            f"{kind.value} in state {state.value} expects {' or '.join(expected) or 'nothing'}, found {what}"
        )


def transition(kind: RequestKind, state: ObligationState, reply: ReplyKind) -> ObligationState:
    """The next state, or :class:`TransitionError` when the table has no entry."""
    try:
        return TRANSITIONS[(kind, state, reply)]
    except KeyError:
        raise TransitionError(kind, state, reply) from None


_REQUEST_KINDS: Final = {
    Performative.REQUEST: _R,
    Performative.REQUEST_QUEST_WHEN: _W,
    Performative.QUERY: _Q,
    Performative.OFFER: _O,
}


def request_kind(message: AnyMessage) -> RequestKind | None:
    """The obligation a top-level message opens, or None (INFORM, ACK-LEDGE, complex without id)."""
    if type(message) is Message:
        return _REQUEST_KINDS.get(message.performative)
    if type(message) is Sequence or type(message) is Conditional:
        return _C if message.id is not None else None
    return None


def reply_kind(message: AnyMessage) -> ReplyKind | None:
    """What a top-level message does as a reply, or None if it is not one."""
    if type(message) is not Message or message.in_reply_to is None:
        return None
    if message.performative is Performative.ACK_LEDGE:
        return _ACK
    if message.performative is Performative.INFORM:
        return _FAIL if message.is_failure else _INF
    return None
