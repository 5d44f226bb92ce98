"""Test helpers for clamr and for the parts built on it.

- Hypothesis strategies for values and messages (this module needs
  ``hypothesis``; the rest of clamr does not import it).
- :class:`FakeLink`, the h11-style helper that passes bytes between two
  connections and checks that what arrives equals what was sent.
- :func:`fill_handoff_channel`, which fills a channel of handed-over
  connections (``clamr.aio.server.handoff_channel``) that nobody reads.
"""

from __future__ import annotations

import random
import socket
from typing import Any

from hypothesis import strategies as st

from .connection import Connection, Event, NeedData
from .model import ENVELOPE_KEYS, AnyMessage, Conditional, Message, Performative, Sequence
from .symbols import Keyword, Symbol
from .values import MAX_INT_DIGITS, Params, Value

__all__ = [
    "symbol_names",
    "symbols",
    "keywords",
    "values",
    "params",
    "messages",
    "simple_messages",
    "FakeLink",
    "random_value",
    "random_message",
    "fill_handoff_channel",
]

_FIRST = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
_REST = _FIRST + "0123456789_-"

_names = st.builds(
    lambda first, rest: first + rest,
    st.sampled_from(_FIRST),
    st.text(alphabet=_REST, max_size=12),
)

#: Valid symbol names (strings), prefixes and operators included.
symbol_names: st.SearchStrategy[str] = st.one_of(
    st.builds(lambda p, n: p + n, st.sampled_from(["", "", "", "!", "!!", "?"]), _names),
    st.sampled_from(["+", "-", "*", "/", "<", ">", "=", "<=", ">=", "/="]),
)
symbols: st.SearchStrategy[Symbol] = symbol_names.map(Symbol)
keywords: st.SearchStrategy[Keyword] = _names.map(Keyword)
_key_names = st.builds(lambda f, r: f + r, st.sampled_from("abcdefghijklmnopqrstuvwxyz"),
                       st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789-_", max_size=10))

_leaves: st.SearchStrategy[Value] = st.one_of(
    symbols,
    keywords,
    st.integers(min_value=-(10**MAX_INT_DIGITS) + 1, max_value=10**MAX_INT_DIGITS - 1),
    st.integers(min_value=-1000, max_value=1000),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(st.characters(exclude_categories=["Cs"], exclude_characters="\r\n"), max_size=12),
)

#: Any valid value, nested lists included.
values: st.SearchStrategy[Value] = st.recursive(
    _leaves, lambda inner: st.lists(inner, max_size=4).map(tuple), max_leaves=12
)


def params(keys: st.SearchStrategy[str] = _key_names, max_size: int = 4) -> st.SearchStrategy[Params]:
    """Parameter lists with distinct lower-case keys."""
    return st.dictionaries(keys, values, max_size=max_size).map(Params)


_extra_keys = _key_names.filter(lambda k: k not in ENVELOPE_KEYS)
_ids = st.one_of(symbols, st.integers(min_value=0, max_value=10**9))
_opt_sym = st.none() | symbols
_opt_id = st.none() | _ids


@st.composite
def simple_messages(draw: Any) -> Message:
    """Any valid simple message."""
    perf = draw(st.sampled_from(list(Performative)))
    in_reply_to = draw(_ids) if perf is Performative.ACK_LEDGE else draw(_opt_id)
    signal = draw(symbols) if perf is Performative.REQUEST_QUEST_WHEN else None
    return Message(
        perf,
        action=draw(_opt_sym),
        params=draw(params()),
        sender=draw(_opt_sym),
        receiver=draw(_opt_sym),
        id=draw(_opt_id),
        in_reply_to=in_reply_to,
        conversation_id=draw(_opt_id),
        reply_by=draw(st.none() | st.integers(0, 2**40) | st.floats(0, 2e9)),
        signal=signal,
        extra=draw(params(_extra_keys, max_size=1)),
    )


def _complex(inner: st.SearchStrategy[AnyMessage]) -> st.SearchStrategy[AnyMessage]:
    envelope = {"sender": _opt_sym, "receiver": _opt_sym, "id": _opt_id, "conversation_id": _opt_id}
    return st.one_of(
        st.builds(Sequence, st.lists(inner, min_size=1, max_size=3).map(tuple), **envelope),
        st.builds(Conditional, values, inner, st.none() | inner, **envelope),
    )


#: Any valid message, complex ones (nested) included.
messages: st.SearchStrategy[AnyMessage] = st.recursive(simple_messages(), _complex, max_leaves=4)


# --------------------------------------------------------------------------- fast random corpus

def _rand_name(rng: random.Random) -> str:
    first = rng.choice(_FIRST)
    rest = "".join(rng.choice(_REST) for _ in range(rng.randrange(0, 10)))
    return rng.choice(["", "", "", "!", "!!", "?"]) + first + rest


def random_value(rng: random.Random, depth: int = 0) -> Value:
    """A random value, without hypothesis (for building large corpora fast)."""
    r = rng.random()
    if r < 0.35 and depth < 6:
        return tuple(random_value(rng, depth + 1) for _ in range(rng.randrange(0, 5)))
    if r < 0.6:
        return Symbol(_rand_name(rng))
    if r < 0.7:
        return rng.randrange(-(10**rng.randrange(1, MAX_INT_DIGITS + 1)) + 1, 10**rng.randrange(1, MAX_INT_DIGITS + 1))
    if r < 0.8:
        return rng.uniform(-1e6, 1e6) * 10.0 ** rng.randrange(-30, 30)
    if r < 0.9:
        return Keyword(_rand_name(rng).lstrip("!?") or "k")
    chars = 'abc "\\()#|;\t\u00e9\u2713'
    return "".join(rng.choice(chars) for _ in range(rng.randrange(0, 12)))


def random_message(rng: random.Random, depth: int = 0) -> AnyMessage:
    """A random valid message (complex ones included), without hypothesis."""
    def sym() -> Symbol | None:
        return Symbol(_rand_name(rng)) if rng.random() < 0.6 else None

    def ident() -> Symbol | int | None:
        r = rng.random()
        return None if r < 0.3 else rng.randrange(10**6) if r < 0.5 else Symbol(_rand_name(rng).lstrip("!?") or "i")

    r = rng.random()
    if depth < 3 and r < 0.1:
        return Sequence(tuple(random_message(rng, depth + 1) for _ in range(rng.randrange(1, 4))),
                        sender=sym(), receiver=sym(), id=ident(), conversation_id=ident())
    if depth < 3 and r < 0.2:
        other = random_message(rng, depth + 1) if rng.random() < 0.5 else None
        return Conditional(random_value(rng), random_message(rng, depth + 1), other,
                           sender=sym(), receiver=sym(), id=ident(), conversation_id=ident())
    perf = rng.choice(list(Performative))
    in_reply_to = ident()
    if perf is Performative.ACK_LEDGE and in_reply_to is None:
        in_reply_to = rng.randrange(100)
    names = ["domain", "problem", "state", "tasks", "steps", "plan", "reason", "x-1", "a_b"]
    keys = rng.sample(names, rng.randrange(0, 5))
    return Message(
        perf,
        action=sym(),
        params=Params({k: random_value(rng) for k in keys}),
        sender=sym(),
        receiver=sym(),
        id=ident(),
        in_reply_to=in_reply_to,
        conversation_id=ident(),
        reply_by=rng.choice([None, None, rng.randrange(2**40), rng.uniform(0, 2e9)]),
        signal=Symbol(_rand_name(rng)) if perf is Performative.REQUEST_QUEST_WHEN else None,
        extra=Params({"note": random_value(rng)}) if rng.random() < 0.2 else Params(),
    )


class FakeLink:
    """Two connections joined by an in-memory link (h11's test idiom).

    ``send(side, message)`` encodes on one side, feeds the bytes to the
    other and returns the events that came out there.
    """

    def __init__(self, **kwargs: Any) -> None:
        self.a = Connection(**kwargs)
        self.b = Connection(**kwargs)

    def _pair(self, side: str) -> tuple[Connection, Connection]:
        return (self.a, self.b) if side == "a" else (self.b, self.a)

    def send(self, side: str, message: AnyMessage) -> list[Event]:
        src, dst = self._pair(side)
        dst.receive_data(src.send(message))
        events: list[Event] = []
        while not isinstance(event := dst.next_event(), NeedData):
            events.append(event)
        return events

    def deliver(self, side: str, message: AnyMessage) -> AnyMessage:
        """Send and assert the peer got exactly that message back."""
        events = self.send(side, message)
        assert events == [message], f"sent {message!r}, received {events!r}"
        return message


def fill_handoff_channel(channel: socket.socket, most: int = 100_000) -> int:
    """Hand one loopback connection down CHANNEL until it refuses; how many it took (0: it refuses at once).

    For the tests of a handing process whose reader does not read (stopped, or not started): the
    channel holds what the kernel's buffer holds, and :func:`clamr.aio.server.hand_over` must then
    say so at once rather than wait. Raises ``AssertionError`` if it takes MOST without refusing.
    """
    from .aio.server import hand_over

    listener = socket.create_server(("127.0.0.1", 0))
    client = socket.create_connection(listener.getsockname()[:2])
    connection, _ = listener.accept()
    try:
        taken = 0
        while hand_over(channel, connection):
            taken += 1
            assert taken < most, f"expected the channel to refuse a connection within {most}, found it took them all"
        return taken
    finally:
        for sock in (listener, client, connection):
            sock.close()
