"""The message model: speech acts, their envelope, and complex messages.

Every class here is a frozen dataclass that validates (and, for
convenience, coerces) its fields when built, so an invalid message cannot
exist: a ``str`` given for a symbol field becomes a :class:`Symbol` (and must
match the strict pattern), a ``dict`` of parameters becomes :class:`Params`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Final, TypeAlias

from .errors import ValidationError
from .symbols import Symbol
from .values import Params, Value, check_value, coerce_value

__all__ = [
    "Performative",
    "Id",
    "Message",
    "Sequence",
    "Conditional",
    "AnyMessage",
    "COMPLEX_HEADS",
    "ENVELOPE_ORDER",
    "ENVELOPE_KEYS",
    "COMPLEX_KEYS",
    "FAILURE",
]


class Performative(str, Enum):
    """The six CLAMR speech-act types, spelled as on the wire."""

    INFORM = "INFORM"
    REQUEST = "REQUEST"
    QUERY = "QUERY"
    ACK_LEDGE = "ACK-LEDGE"
    OFFER = "OFFER"
    REQUEST_QUEST_WHEN = "REQUEST-QUEST-WHEN"

    @classmethod
    def parse(cls, name: str) -> Performative:
        """Case-insensitive lookup by wire name (``'ack-ledge'``) or Python name."""
        try:
            return _PERFORMATIVES[name.upper()]
        except KeyError:
            raise ValidationError(
                f"expected a speech act ({', '.join(p.value for p in cls)}), found {name[:60]!r}"
            ) from None

    def __str__(self) -> str:
        return self.value


_PERFORMATIVES: Final[dict[str, Performative]] = {p.value: p for p in Performative}
_PERFORMATIVES.update({p.name: p for p in Performative})

#: Head symbols of the two complex forms on the wire.
COMPLEX_HEADS: Final = ("SEQUENCE", "CONDITIONAL")
#: The action of an ``INFORM`` that reports a failure.
FAILURE: Final = Symbol("FAILURE")

Id: TypeAlias = Symbol | int

#: Envelope keywords of a simple message, in canonical (encoding) order.
ENVELOPE_ORDER: Final = (
    "sender", "receiver", "id", "in-reply-to", "conversation-id", "reply-by", "signal", "action", "params",
)
ENVELOPE_KEYS: Final = frozenset(ENVELOPE_ORDER)
#: Keywords of the complex forms.
COMPLEX_KEYS: Final = frozenset({"sender", "receiver", "id", "conversation-id", "messages", "if", "then", "else"})


def _symbol(value: object, what: str, optional: bool = True) -> Symbol | None:
    if value is None:
        if optional:
            return None
        raise ValidationError(f"expected {what}, found nothing")
    if type(value) is Symbol:
        return value
    if type(value) is str:
        return Symbol(value)
    raise ValidationError(f"expected a symbol for {what}, found {type(value).__name__} {value!r:.60}")


def _id(value: object, what: str) -> Id | None:
    if value is None:
        return None
    if type(value) is int:
        check_value(value)
        return value
    return _symbol(value, what)


def _deadline(value: object) -> int | float | None:
    if value is None:
        return None
    if type(value) is int or (type(value) is float and math.isfinite(value)):
        return value
    raise ValidationError(f"expected a number (UNIX time in seconds) for reply_by, found {value!r:.60}")


def _params(value: ParamsLike) -> Params:
    if type(value) is Params:
        return value
    if value is None:
        return _NO_PARAMS
    return Params(value)


_NO_PARAMS: Final = Params()


SymbolLike: TypeAlias = Symbol | str | None
IdLike: TypeAlias = Symbol | int | str | None
ParamsLike: TypeAlias = Params | Mapping[str, object] | Iterable[tuple[str, object]] | None


@dataclass(frozen=True, slots=True, init=False)
class Message:
    """One speech act with its KQML/FIPA-ACL style envelope.

    ``params`` holds the keyword/value pairs of ``:params (...)``;
    ``extra`` holds envelope keywords this library does not know (kept, in
    order, so that nothing a peer adds is lost).  ``signal`` is the signal
    that triggers a ``REQUEST-QUEST-WHEN`` and is only allowed there.
    ``reply_by`` is a deadline in UNIX seconds.  Strings given for symbol
    fields become :class:`Symbol` (and must match the strict pattern);
    a mapping given for ``params`` becomes :class:`Params`.

    >>> Message("REQUEST", action="STATUS", sender="robot1", id="r1-1")  # doctest: +ELLIPSIS
    Message(performative=<Performative.REQUEST: 'REQUEST'>, action=Symbol('STATUS'), ...)
    """

    performative: Performative
    action: Symbol | None
    params: Params
    sender: Symbol | None
    receiver: Symbol | None
    id: Id | None
    in_reply_to: Id | None
    conversation_id: Id | None
    reply_by: int | float | None
    signal: Symbol | None
    extra: Params

    def __init__(
        self,
        performative: Performative | str,
        action: SymbolLike = None,
        params: ParamsLike = None,
        sender: SymbolLike = None,
        receiver: SymbolLike = None,
        id: IdLike = None,
        in_reply_to: IdLike = None,
        conversation_id: IdLike = None,
        reply_by: int | float | None = None,
        signal: SymbolLike = None,
        extra: ParamsLike = None,
    ) -> None:
        s = object.__setattr__
        perf = performative
        if type(perf) is not Performative:
            if not isinstance(perf, str):
                raise ValidationError(f"expected a speech act name, found {perf!r:.60}")
            perf = Performative.parse(perf)
        s(self, "performative", perf)
        s(self, "action", _symbol(action, "the action"))
        s(self, "params", _params(params))
        s(self, "sender", _symbol(sender, "the sender"))
        s(self, "receiver", _symbol(receiver, "the receiver"))
        s(self, "id", _id(id, "the id"))
        s(self, "in_reply_to", _id(in_reply_to, "in-reply-to"))
        s(self, "conversation_id", _id(conversation_id, "the conversation id"))
        s(self, "reply_by", _deadline(reply_by))
        s(self, "signal", _symbol(signal, "the signal"))
        s(self, "extra", _params(extra))
        self._check_shape()

    def _check_shape(self) -> None:
        perf = self.performative
        if perf is Performative.ACK_LEDGE and self.in_reply_to is None:
            raise ValidationError("expected :in-reply-to on an ACK-LEDGE, found none")
        if perf is Performative.REQUEST_QUEST_WHEN:
            if self.signal is None:
                raise ValidationError("expected :signal on a REQUEST-QUEST-WHEN, found none")
        elif self.signal is not None:
            raise ValidationError(f"expected :signal only on REQUEST-QUEST-WHEN, found it on {perf.value}")
        for key in self.extra:
            if key in ENVELOPE_KEYS:
                raise ValidationError(f"expected extra envelope keywords other than :{key}, found :{key}")

    @property
    def action_name(self) -> str | None:
        """The action as an upper-case ``str`` (``'PLAN'``), or None."""
        return self.action.upper if self.action is not None else None

    @property
    def is_failure(self) -> bool:
        """Whether this is ``INFORM :action FAILURE``."""
        return self.performative is Performative.INFORM and self.action == FAILURE

    @property
    def is_reply(self) -> bool:
        """Whether the state machine treats this as a reply (ACK-LEDGE or INFORM with in-reply-to)."""
        return self.in_reply_to is not None and self.performative in (Performative.ACK_LEDGE, Performative.INFORM)

    def param(self, name: str, default: Value | None = None) -> Value | None:
        """One parameter by name (case-insensitive, colon optional), or ``default``."""
        try:
            return self.params[name]
        except KeyError:
            return default


def _set_envelope(
    obj: Sequence | Conditional,
    sender: SymbolLike,
    receiver: SymbolLike,
    id: IdLike,
    conversation_id: IdLike,
    extra: ParamsLike,
) -> None:
    s = object.__setattr__
    s(obj, "sender", _symbol(sender, "the sender"))
    s(obj, "receiver", _symbol(receiver, "the receiver"))
    s(obj, "id", _id(id, "the id"))
    s(obj, "conversation_id", _id(conversation_id, "the conversation id"))
    params = _params(extra)
    s(obj, "extra", params)
    for key in params:
        if key in COMPLEX_KEYS:
            raise ValidationError(f"expected extra keywords other than :{key}, found :{key}")


def _check_message(value: object, what: str) -> None:
    if type(value) not in (Message, Sequence, Conditional):
        raise ValidationError(f"expected a message for {what}, found {type(value).__name__} {value!r:.60}")


_MAX_COMPLEX_DEPTH: Final = 64


def _complex_depth(m: AnyMessage) -> int:
    if type(m) is Sequence:
        return 1 + max((_complex_depth(x) for x in m.messages), default=0)
    if type(m) is Conditional:
        d = _complex_depth(m.then)
        if m.otherwise is not None:
            d = max(d, _complex_depth(m.otherwise))
        return 1 + d
    return 0


@dataclass(frozen=True, slots=True, init=False)
class Sequence:
    """Messages to be performed in order: ``(SEQUENCE :id s1 :messages (m1 m2 ...))``.

    The whole sequence is one request for the state machine when it has an
    id: the peer acknowledges it and later informs (or fails) once.
    """

    messages: tuple[AnyMessage, ...]
    sender: Symbol | None
    receiver: Symbol | None
    id: Id | None
    conversation_id: Id | None
    extra: Params

    def __init__(
        self,
        messages: tuple[AnyMessage, ...] | list[AnyMessage],
        sender: SymbolLike = None,
        receiver: SymbolLike = None,
        id: IdLike = None,
        conversation_id: IdLike = None,
        extra: ParamsLike = None,
    ) -> None:
        msgs = messages
        if not isinstance(msgs, tuple):
            if not isinstance(msgs, list):
                raise ValidationError(f"expected a tuple of messages, found {type(msgs).__name__}")
            msgs = tuple(msgs)
        object.__setattr__(self, "messages", msgs)
        if not msgs:
            raise ValidationError("expected at least one message in a SEQUENCE, found none")
        for i, m in enumerate(msgs):
            _check_message(m, f"SEQUENCE item {i}")
        if _complex_depth(self) > _MAX_COMPLEX_DEPTH:
            raise ValidationError(f"expected complex messages nested at most {_MAX_COMPLEX_DEPTH} deep, found deeper")
        _set_envelope(self, sender, receiver, id, conversation_id, extra)

    @property
    def in_reply_to(self) -> None:
        """Complex messages never reply (kept for a uniform envelope)."""
        return None


@dataclass(frozen=True, slots=True, init=False)
class Conditional:
    """If ``condition`` holds, perform ``then``, else ``otherwise`` (optional).

    On the wire: ``(CONDITIONAL :id c1 :if (holding robot1 nothing)
    :then (REQUEST ...) :else (REQUEST ...))``.  The condition is a value (a
    fact or expression); it is data to be checked, never evaluated as code.
    """

    condition: Value
    then: AnyMessage
    otherwise: AnyMessage | None
    sender: Symbol | None
    receiver: Symbol | None
    id: Id | None
    conversation_id: Id | None
    extra: Params

    def __init__(
        self,
        condition: object,
        then: AnyMessage,
        otherwise: AnyMessage | None = None,
        sender: SymbolLike = None,
        receiver: SymbolLike = None,
        id: IdLike = None,
        conversation_id: IdLike = None,
        extra: ParamsLike = None,
    ) -> None:
        object.__setattr__(self, "condition", coerce_value(condition))
        _check_message(then, "the :then branch")
        object.__setattr__(self, "then", then)
        if otherwise is not None:
            _check_message(otherwise, "the :else branch")
        object.__setattr__(self, "otherwise", otherwise)
        if _complex_depth(self) > _MAX_COMPLEX_DEPTH:
            raise ValidationError(f"expected complex messages nested at most {_MAX_COMPLEX_DEPTH} deep, found deeper")
        _set_envelope(self, sender, receiver, id, conversation_id, extra)

    @property
    def in_reply_to(self) -> None:
        """Complex messages never reply (kept for a uniform envelope)."""
        return None


AnyMessage: TypeAlias = Message | Sequence | Conditional
