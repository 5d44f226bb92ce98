"""Jobs: what the robot has been asked to do, and by whom."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

from clamr import Message

from ..comms.peer import Peer
from ..lpl.terms import Atom

__all__ = ["Job", "JobOrigin"]

_numbers = itertools.count(1)


@dataclass(frozen=True)
class JobOrigin:
    """The message a job answers (None for tasks given on the command line)."""

    peer: Peer
    message: Message
    how: str  # "request", "offer", "request-when"


@dataclass
class Job:
    tasks: tuple[Atom, ...]
    origin: JobOrigin | None = None
    number: int = field(default_factory=lambda: next(_numbers))
    on_done: Callable[[object], None] | None = None
