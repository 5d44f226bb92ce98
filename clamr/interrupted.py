"""End a command in one line when Ctrl-C (SIGINT) or SIGTERM stops it.

Python turns SIGINT into ``KeyboardInterrupt`` wherever the program happens
to be, and the user gets a traceback; SIGTERM kills it outright, so no
``finally`` block runs and its children outlive it.  A command-line tool
should instead stop what it started, say ``interrupted`` once, and exit
with 128 + the signal's number, the status a shell reports for it (130 for
SIGINT, 143 for SIGTERM).

SIGTERM is made to take Ctrl-C's path: whatever handles SIGINT at that
moment handles it (``asyncio.run`` cancels its main task, so the same
clean-up runs; an event loop's own SIGINT handler is woken; plain code gets
``KeyboardInterrupt``), and the first signal is remembered for the exit
status.

The workstation and the robot use this one too; ``shop`` keeps its own copy
because it imports nothing of ours.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import TextIO

__all__ = ["EXIT_SIGINT", "EXIT_SIGTERM", "quiet_on_interrupt", "note_signal", "first_signal", "interrupted_status",
           "report_interrupted"]

#: 128 + SIGINT: the status a shell reports for a command stopped by Ctrl-C.
EXIT_SIGINT = 128 + signal.SIGINT
#: 128 + SIGTERM: the status a shell reports for a command stopped by ``kill``.
EXIT_SIGTERM = 128 + signal.SIGTERM

_first: list[int] = []   # the first of SIGINT/SIGTERM this run received (empty: none yet)


def note_signal(signum: int) -> None:
    """Remember ``signum`` unless an earlier signal was noted: the exit status names the first one."""
    if not _first:
        _first.append(signum)


def first_signal() -> int | None:
    """The first of SIGINT/SIGTERM received since :func:`quiet_on_interrupt` started (None: neither)."""
    return _first[0] if _first else None


def report_interrupted(prog: str, stream: TextIO | None = None) -> int:
    """Print ``PROG: interrupted`` once and return the exit status of the signal that came first."""
    print(f"{prog}: interrupted", file=stream or sys.stderr, flush=True)
    return interrupted_status()


def quiet_on_interrupt(prog: str, main: Callable[[], int]) -> int:
    """Run ``main``; on Ctrl-C or SIGTERM print one line and return 130 or 143 instead of a traceback."""
    _first.clear()
    if threading.current_thread() is not threading.main_thread():
        return main()   # signals reach the main thread only: there, not here, they are handled
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        try:
            return main()
        except KeyboardInterrupt:
            note_signal(signal.SIGINT)
            return report_interrupted(prog)
    except KeyboardInterrupt:   # a second Ctrl-C while the first was being reported
        return interrupted_status()
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupted_status() -> int:
    """The exit status for the first signal received: 143 for SIGTERM, else 130."""
    return EXIT_SIGTERM if first_signal() == signal.SIGTERM else EXIT_SIGINT


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    """Hand SIGTERM to whatever handles SIGINT now, so both end the program the same way."""
    note_signal(signum)
    handler = signal.getsignal(signal.SIGINT)
    if handler in (signal.SIG_IGN, signal.SIG_DFL, None):
        raise KeyboardInterrupt   # SIGINT ignored (a background job): SIGTERM must still end the program
    signal.raise_signal(signal.SIGINT)
