"""One line, naming the option, for a port a command cannot listen on.

The operating system's own words (``[Errno 98] error while attempting to
bind on address ('127.0.0.1', 5150): address already in use``, or
``OverflowError: bind(): port must be 0-65535``) say neither which option
was wrong nor what to do; these say both.  The workstation, the robot's
``--listen`` and ``clamr listen`` word theirs here.
"""

from __future__ import annotations

import errno
import socket

__all__ = ["MAX_PORT", "port_problem", "cannot_listen"]

MAX_PORT = 65535


def port_problem(port: int, option: str, *, listening: bool = True) -> str | None:
    """What is wrong with ``port`` as the value of ``option``, or None when it is a TCP port number.

    ``listening``: 0 is allowed (the operating system picks a free port);
    a port to connect to must be 1 or more.
    """
    lowest = 0 if listening else 1
    if lowest <= port <= MAX_PORT:
        return None
    free = " (0 picks a free one)" if listening else ""
    return f"{option}: expected a TCP port number from {lowest} to {MAX_PORT}{free}, found {port}"


def cannot_listen(host: str, port: int, exc: OSError | OverflowError, *, host_option: str, port_option: str,
                  free: str) -> str | None:
    """One line for a listening socket the operating system refused, naming the option and what would work.

    ``host_option``/``port_option`` name where the user gave the address
    (``--host``/``--port``, or ``--listen`` for both), ``free`` how to ask
    for a free port instead (``--port 0``).  None when ``exc`` is not one of
    a listening socket's known failures (the caller words it then).
    """
    where = f"cannot listen on {host}:{port}"
    if isinstance(exc, OverflowError):
        return port_problem(port, port_option) or f"{where}: {exc}"
    if exc.errno == errno.EADDRINUSE:
        return (f"{where}: the port is already in use; stop what holds it, choose another {port_option}, "
                f"or give {free} to take a free one")
    if isinstance(exc, socket.gaierror):
        return f"{where}: cannot resolve the host name {host!r} of {host_option} ({exc.strerror})"
    if exc.errno == errno.EADDRNOTAVAIL:
        return f"{where}: {host} ({host_option}) is not an address of this machine"
    if exc.errno == errno.EACCES:
        return f"{where}: permission denied (ports below 1024 need privileges; choose another {port_option})"
    return None
