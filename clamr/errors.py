"""The clamr exception hierarchy.

Errors are split by whose fault they are, as h11 does it: a
:class:`LocalProtocolError` means *we* tried to build or send something
illegal (a bug in our caller), a :class:`RemoteProtocolError` means the
*peer* sent something illegal.  Every message says what was expected and
what was found.
"""

from __future__ import annotations

__all__ = [
    "ClamrError",
    "ValidationError",
    "ProtocolError",
    "LocalProtocolError",
    "RemoteProtocolError",
    "DecodeError",
    "ClamrConnectionClosed",
    "ClamrTimeout",
    "RequestFailed",
    "UsageError",
    "CredentialsError",
    "Unauthorized",
    "SlowPeer",
]


class ClamrError(Exception):
    """Base class of every error raised by the clamr package."""


class ProtocolError(ClamrError):
    """A violation of the CLAMR wire format or conversation rules."""


class LocalProtocolError(ProtocolError, ValueError):
    """We tried to build or send something the protocol forbids.

    Raised from constructors (an invalid symbol, a newline in a string, a
    REQUEST without an id) and from ``Connection.send`` (a reply to an id the
    peer never asked about, a duplicate id, an INFORM before its ACK-LEDGE).
    """


class ValidationError(LocalProtocolError):
    """A value or message failed validation when it was built."""


class RemoteProtocolError(ProtocolError):
    """The peer sent something the protocol forbids."""


class DecodeError(RemoteProtocolError):
    """A frame could not be decoded into a message.

    ``kind`` is a :class:`clamr.ViolationKind` value name (``"MALFORMED"``,
    ``"TOO_DEEP"`` ...) and ``column`` the 1-based character column of the
    problem in the line, when known.
    """

    def __init__(self, reason: str, kind: str = "MALFORMED", column: int | None = None) -> None:
        where = f" (column {column})" if column is not None else ""
        super().__init__(f"{reason}{where}")
        self.reason = reason
        self.kind = kind
        self.column = column


class ClamrConnectionClosed(ClamrError, ConnectionError):
    """The connection closed while we were waiting for something."""


class ClamrTimeout(ClamrError, TimeoutError):
    """A read or a request did not complete in time."""


class RequestFailed(ClamrError):
    """A request was answered with ``INFORM :action FAILURE``.

    Only raised by helpers asked to raise (``ClamrClient.request(...,
    raise_on_failure=True)``); the failure message is in ``reply``.
    """

    def __init__(self, reply: object, reason: str) -> None:
        super().__init__(f"request failed: {reason}")
        self.reply = reply
        self.reason = reason


class UsageError(ClamrError, ValueError):
    """A caller passed an argument that cannot work: a limit below one, an address without a port.

    Not a protocol matter (nothing was sent or received); a ``ValueError``
    too, because that is what such a mistake has always been in Python.
    """


class CredentialsError(UsageError):
    """A certificate, key or tokens file cannot be used: missing, unreadable, or not what it should be."""


class Unauthorized(ClamrError):
    """A peer did not authenticate, or its credentials were refused (ours by the peer, or the peer's by us)."""


class SlowPeer(ClamrTimeout):
    """A peer started a line and did not finish it in time (one byte a second, a line that never ends)."""
