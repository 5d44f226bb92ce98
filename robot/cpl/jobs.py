"""Jobs: what the robot has been asked to do, and by whom."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from clamr import AnyMessage

from ..comms.peer import Peer
from ..lpl.stop import StopRequest
from ..lpl.terms import Atom

if TYPE_CHECKING:
    from .complex import Node

__all__ = ["Job", "JobOrigin"]

_numbers = itertools.count(1)


@dataclass(frozen=True)
class JobOrigin:
    """The message a job answers (None for tasks given on the command line)."""

    peer: Peer
    message: AnyMessage
    how: str  # "request", "offer", "request-when"


@dataclass
class Job:
    """Tasks to plan for, or, when ``work`` is set, a peer's actions, sequence or conditional to run."""

    tasks: tuple[Atom, ...]
    origin: JobOrigin | None = None
    number: int = field(default_factory=lambda: next(_numbers))
    on_done: Callable[[object], None] | None = None
    work: Node | None = None
    stop: StopRequest = field(default_factory=StopRequest)
