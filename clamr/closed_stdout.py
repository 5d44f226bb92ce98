"""End a command quietly when whoever reads its output has gone (``... | head``).

Python ignores SIGPIPE, so a write to a pipe whose reader has closed raises
``BrokenPipeError`` wherever the program happens to print, and the interpreter
complains once more when it flushes stdout at exit.  A command-line tool
should instead stop at once, as ``cat`` or ``grep`` do.  Only a closed stdout
(or stderr) is forgiven: a ``BrokenPipeError`` from a socket is a real fault
and is raised again.

The workstation and the robot use this one too; ``shop`` keeps its own copy
because it imports nothing of ours.
"""

from __future__ import annotations

import os
import select
import sys
from collections.abc import Callable

__all__ = ["EXIT_CLOSED_STDOUT", "quiet_on_closed_stdout", "stdout_reader_gone"]

#: 128 + SIGPIPE: the status a shell reports for a tool stopped by a closed pipe.
EXIT_CLOSED_STDOUT = 141


def quiet_on_closed_stdout(main: Callable[[], int]) -> int:
    """Run ``main`` and return its exit status, or :data:`EXIT_CLOSED_STDOUT` if stdout's reader went away."""
    try:
        try:
            return main()
        finally:
            sys.stdout.flush()  # the last lines (or --help, before its SystemExit) may still sit in the buffer
    except BrokenPipeError:
        if not _silence_broken_streams():
            raise
        return EXIT_CLOSED_STDOUT


def stdout_reader_gone() -> bool:
    """Whether stdout is a pipe that nobody reads any more (so a BrokenPipeError came from it)."""
    try:
        return _reader_gone(sys.stdout.fileno())
    except (AttributeError, OSError, ValueError):
        return False


def _silence_broken_streams() -> bool:
    """Point stdout and stderr at /dev/null where their pipe has no reader; False if neither has."""
    silenced = False
    for stream in (sys.stdout, sys.stderr):
        try:
            fd = stream.fileno()
        except (AttributeError, OSError, ValueError):
            continue  # replaced by a test harness or closed: nothing to redirect
        if _reader_gone(fd):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
            silenced = True
    return silenced


def _reader_gone(fd: int) -> bool:
    """A pipe reports POLLERR on its write end once every reader has closed it."""
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _fd, events in poller.poll(0))
