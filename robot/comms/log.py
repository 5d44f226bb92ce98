"""A record of every CLAMR line in and out, for the live view and the tests.

The paper's Fig. 3 flow is defined by a *missing* message (a library hit
sends nothing); counting what went out is how a test sees that.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from clamr import AnyMessage, Message, Performative, encode_text
from clamr.auth import redacted

__all__ = ["MessageRecord", "MessageLog"]

Direction = Literal["out", "in"]


@dataclass(frozen=True)
class MessageRecord:
    """One message as it crossed the wire."""

    direction: Direction
    peer: str
    text: str
    performative: str
    action: str | None
    wall_time_s: float
    why: str | None = None
    """A FAILURE's ``:diagnosis``: why the workstation has no plan, for the operator."""


class MessageLog:
    """Counters plus the last ``keep`` messages; listeners see each as it passes."""

    def __init__(self, keep: int = 200) -> None:
        self.records: deque[MessageRecord] = deque(maxlen=keep)
        self.sent = 0
        self.received = 0
        self.plan_requests_sent = 0
        self.listeners: list[Callable[[MessageRecord], None]] = []

    def note(self, direction: Direction, peer: str, message: AnyMessage) -> MessageRecord:
        perf = message.performative.value if isinstance(message, Message) else type(message).__name__.upper()
        action = message.action_name if isinstance(message, Message) else None
        why = message.param("diagnosis") if isinstance(message, Message) and action == "FAILURE" else None
        # A token never reaches a log or a view.
        record = MessageRecord(direction, peer, encode_text(redacted(message)), perf, action, time.time(),
                               str(why) if why is not None else None)
        self.records.append(record)
        if direction == "out":
            self.sent += 1
            if isinstance(message, Message) and message.performative is Performative.REQUEST and action == "PLAN":
                self.plan_requests_sent += 1
        else:
            self.received += 1
        for listener in list(self.listeners):
            listener(record)
        return record
