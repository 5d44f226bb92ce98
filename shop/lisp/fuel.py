"""Cooperative limits: a deadline, a cancel event and a memory cap.

Lisp code is stopped only by the code that runs it: compiled loops and
function entries count steps, and every ``check_every`` steps they call
:meth:`Fuel.tick`, which raises :class:`~.errors.LispTimeLimit` once the
deadline has passed or the cancel event is set.  Allocations of Lisp data
(conses, array and string elements, hash-table entries) are counted too, in
bytes, and :meth:`Fuel.tick` (and every large allocation at once) raises
:class:`~.errors.LispMemoryLimit` when one evaluation has allocated more
than its cap.  Nothing is ever raised into another thread.

The count is of bytes allocated, not of bytes alive: it is deterministic and
cheap, and a helper that allocates more than the cap within one call (the
default cap is 256 MiB) is a runaway one.  Integers are Python integers, so
multiplication and ``expt`` check the size of their result before they
compute it.

Builtins reach the fuel of the evaluation running in their thread through
:func:`poll`, :func:`charge` and :func:`spend` (see :func:`running`).  A
builtin that walks a tree counts its nodes in a counter that every level of
the walk shares, never one per call: on a list shared 24 levels deep a
per-call counter would restart at each level and never reach its mask.
A big charge (a kibibyte or more) also looks at the clock, so a few
thousand big allocations cannot run for seconds between two ticks.

Python's cyclic collector is the one part no tick can interrupt: a full
(generation 2) pass visits every container object alive in the process,
and over half a million live conses it takes a good part of a second (a
tree of conses costs the collector about a microsecond a cell, ten times
a chain's).  A callback (:func:`_on_collection`) times every pass; a tick
that sees that the next full pass, taken as :data:`GC_LOOKAHEAD` times
the last one, would end past the deadline stops the run at once, with a
time-limit error that says so.  The collector itself is never switched
off, frozen or retuned.
"""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from .errors import LispMemoryLimit, LispTimeLimit

__all__ = ["Limits", "Fuel", "CONS_BYTES", "SLOT_BYTES", "ENTRY_BYTES", "DEFAULT_MEMORY_BYTES", "poll", "POLL_MASK",
           "running", "charge", "charge_cells", "active", "WALK_MASK", "print_circle", "spend", "GC_LOOKAHEAD"]

CONS_BYTES = 64
"""What a cons cell costs in CPython (a slotted object of two fields)."""

SLOT_BYTES = 8
"""What an array element costs (a pointer in a list)."""

ENTRY_BYTES = 240
"""What a hash-table entry costs (its entry list, its share of the index and slots, a boxed slot number)."""

DEFAULT_MEMORY_BYTES = 256 * 1024 * 1024

GC_LOOKAHEAD = 2.0
"""How many times as long as the last full collection the next one is taken to be.

CPython (3.11) starts a full pass once a quarter more objects have reached
the oldest generation since the last one, so a structure that keeps growing
makes each pass at least 1.25 times the last (more while the heap is
small: about 85,000 allocations separate two full passes).  From one
pass to the next the wall time grew up to 1.9 times on the 2-core machine
at a load of about 9, and up to 3.7 times when the load rose to 17 within
the run: the wall clock cannot be foreseen exactly, only the collector's
share of it.
"""


@dataclass(frozen=True)
class Limits:
    """What one planning run gives its Lisp code.

    ``deadline`` is a :func:`time.monotonic` value (None: no deadline);
    ``cancel`` an event that stops the run when set (as the planner's);
    ``should_stop`` any other cooperative stop test; ``memory_bytes`` the
    allocation cap of one evaluation; ``check_every`` how many steps run
    between two looks at the clock.
    """

    deadline: float | None = None
    cancel: threading.Event | None = None
    should_stop: Callable[[], bool] | None = None
    memory_bytes: int = DEFAULT_MEMORY_BYTES
    check_every: int = 4096

    @staticmethod
    def within(seconds: float, **kwargs: object) -> Limits:
        """Limits whose deadline is SECONDS from now."""
        return Limits(deadline=time.monotonic() + seconds, **kwargs)  # type: ignore[arg-type]


class Fuel:
    """The counters of one run against its :class:`Limits`."""

    __slots__ = ("limits", "cells", "bytes", "steps_checked", "globals", "circle", "since")

    def __init__(self, limits: Limits, globals_: dict[str, Any] | None = None, circle: str = "") -> None:
        self.limits = limits
        # where the run keeps *PRINT-CIRCLE*'s value (its namespace, and the name there), for the printer
        self.globals = globals_
        self.circle = circle
        self.cells = 0  # conses allocated since the evaluation began
        self.bytes = 0  # other bytes allocated since the evaluation began
        self.steps_checked = 0  # how many ticks ran (for tests and statistics)
        # full collections from before this run are not its own: their heap may be gone since
        self.since = time.monotonic()

    def reset_allocations(self) -> None:
        self.cells = 0
        self.bytes = 0

    def charge(self, nbytes: int, what: str) -> None:
        """Count NBYTES about to be allocated for WHAT; refuse it over the cap.

        A big allocation (a kibibyte and more) is also a moment to look at
        the clock: a loop of a few thousand big operations (each a big power
        or a long string) would otherwise run for seconds between two ticks.
        """
        self.bytes += nbytes
        if self.cells * CONS_BYTES + self.bytes > self.limits.memory_bytes:
            raise self._memory(what)
        if nbytes >= 1024:
            self.tick()

    def _memory(self, what: str) -> LispMemoryLimit:
        return LispMemoryLimit(
            f"memory cap of {self.limits.memory_bytes} bytes exceeded ({what}; "
            f"{self.cells * CONS_BYTES + self.bytes} bytes allocated in this evaluation)")

    def tick(self) -> None:
        """The periodic check: time, cancellation, memory."""
        self.steps_checked += 1
        lim = self.limits
        if lim.deadline is not None:
            now = time.monotonic()
            if now >= lim.deadline:
                raise LispTimeLimit("time limit reached while running Lisp code")
            if _full_ended >= self.since and now + GC_LOOKAHEAD * _full_seconds >= lim.deadline:
                raise LispTimeLimit(
                    "time limit reached while running Lisp code: the collector's next full pass would end past it "
                    f"(the last took {_full_seconds:.2f} s)")
        if lim.cancel is not None and lim.cancel.is_set():
            raise LispTimeLimit("the run was cancelled while running Lisp code")
        if lim.should_stop is not None and lim.should_stop():
            raise LispTimeLimit("the run was stopped while running Lisp code")
        if self.cells * CONS_BYTES + self.bytes > lim.memory_bytes:
            raise self._memory("conses")


_began = 0.0  # when the collection under way started
_full_seconds = 0.0  # how long the last full collection took (wall seconds)
_full_ended = float("-inf")  # when it ended


def _on_collection(phase: str, info: dict[str, int]) -> None:
    """Time each pass of the collector (a ``gc.callbacks`` entry: never raises, never stops anything).

    Passes never overlap (the collector runs one at a time, holding the
    interpreter lock), so module globals are enough; the heap is the
    process's, so a pass any thread ran tells every run what the next costs.
    """
    global _began, _full_seconds, _full_ended
    if phase == "start":
        _began = time.monotonic()
    elif info.get("generation") == 2:
        _full_ended = time.monotonic()
        _full_seconds = _full_ended - _began


gc.callbacks.append(_on_collection)


POLL_MASK = 0xFFFF
"""Builtins that walk a list call :func:`poll` when ``count & POLL_MASK == 0``."""

WALK_MASK = 0xFFF
"""Builtins that walk a tree (``equal``, ``copy-tree``, the printer) poll every 4096 nodes.

A tree walk recurses on the car and loops on the cdr, so its counter is a
module global that every level shares (a per-call counter restarts at each
level and never reaches the mask on shared structure: 24 levels of
``(setq x (list x x))`` are 2**24 nodes in two calls a level).
"""

_ACTIVE = threading.local()


def poll() -> None:
    """Tick the fuel of the evaluation running in this thread (for long builtin walks).

    A builtin walking a list it did not build (which may be circular) has
    no run to ask; the thread's running evaluation is kept here.
    """
    fuel = getattr(_ACTIVE, "fuel", None)
    if fuel is not None:
        fuel.tick()


_spent = 0  # comparisons and elements the quadratic builtins have made, in every thread


def spend(n: int) -> None:
    """Count N units of a builtin's work done at once (a pass over a list); poll at every 4096.

    For the builtins whose work is not a walk of one structure but a pass
    per element (``union``, ``remove-duplicates``, ``search``): 100,000
    elements each way are 10**10 comparisons.
    """
    global _spent
    before = _spent
    _spent += n
    if (before ^ _spent) & ~WALK_MASK:
        poll()


def active() -> Fuel | None:
    """The fuel of the evaluation running in this thread (None outside one)."""
    return getattr(_ACTIVE, "fuel", None)


def charge(nbytes: int, what: str) -> None:
    """Charge NBYTES to the evaluation running in this thread (a builtin without the runtime)."""
    fuel = getattr(_ACTIVE, "fuel", None)
    if fuel is not None:
        fuel.charge(nbytes, what)


def charge_cells(n: int) -> None:
    """Count N conses allocated by a builtin without the runtime (checked at the next tick)."""
    fuel = getattr(_ACTIVE, "fuel", None)
    if fuel is not None:
        fuel.cells += n


def print_circle() -> bool:
    """Whether ``*print-circle*`` is true in the evaluation running in this thread."""
    fuel = getattr(_ACTIVE, "fuel", None)
    if fuel is None or fuel.globals is None:
        return False
    value = fuel.globals.get(fuel.circle, ())
    return not (value == () and type(value) is tuple)


@contextmanager
def running(fuel: Fuel) -> Iterator[None]:
    """Make FUEL the one :func:`poll` ticks while the block runs in this thread."""
    saved = getattr(_ACTIVE, "fuel", None)
    _ACTIVE.fuel = fuel
    try:
        yield
    finally:
        _ACTIVE.fuel = saved
