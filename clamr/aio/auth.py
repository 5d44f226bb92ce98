"""The AUTHENTICATE exchange on a live connection: :func:`admit` serves it, :func:`authenticate` asks.

The messages and the token check are :mod:`clamr.auth`'s; this module only
runs them on a stream, with a deadline, so that a peer which says nothing,
says something else first, or presents a wrong token is answered
``INFORM FAILURE :code unauthorized`` and let go before anything it sent is
acted on.  Over mutual TLS the token is not enough: the client certificate
must name the robot too (:func:`clamr.auth.certificate_names`), so robot2's
certificate cannot carry robot1's token.  :func:`connection_identity` then
says which robots the admitted connection speaks for.
"""

from __future__ import annotations

from collections.abc import Callable

from ..auth import (
    UNAUTHORIZED,
    TokenTable,
    certificate_names,
    inform_authenticated,
    presented_credentials,
    request_authenticate,
)
from ..connection import ConnectionClosed
from ..constructors import acknowledge, inform_failure
from ..errors import ClamrConnectionClosed, ClamrError, ClamrTimeout, Unauthorized
from ..identity import Identity
from ..model import Message
from .client import ClamrClient
from .stream import ClamrStream

__all__ = ["admit", "authenticate", "peer_certificate_names", "connection_identity"]


def peer_certificate_names(stream: ClamrStream) -> frozenset[str] | None:
    """The robots the peer's verified client certificate names; None when it showed none (no mutual TLS)."""
    certificate = stream.writer.get_extra_info("peercert")
    return certificate_names(certificate) if certificate else None


def connection_identity(stream: ClamrStream, robot: str | None) -> Identity | None:
    """Who ``stream`` speaks for: ``robot`` when it authenticated (tokens on), else its certificate's names.

    None when neither binds it (no tokens, no client certificate): then any
    ``:sender`` is taken at its word, as in the paper.  A certificate naming
    no robot binds the connection to no one, and every checked message is
    refused (:func:`clamr.identity.sender_refusal`).
    """
    if robot is not None:
        return Identity(frozenset({robot.lower()}), f"the robot this connection authenticated as is {robot}")
    names = peer_certificate_names(stream)
    if names is None:
        return None
    shown = ", ".join(sorted(names)) or "no robot"
    return Identity(names, f"this connection's client certificate names {shown}")


async def admit(stream: ClamrStream, tokens: TokenTable, *, next_id: Callable[[], str],
                sender: str | None = None, timeout_s: float = 10.0) -> str | None:
    """Read the peer's first message; the robot id when it authenticates, None when it was refused.

    A refused peer has been told why; the caller closes the connection and
    reads nothing more from it.
    """
    saved, stream.read_timeout_s = stream.read_timeout_s, timeout_s
    try:
        event = await stream.next_event()
    except ClamrTimeout:
        await _refuse(stream, None, next_id, sender,
                      f"expected AUTHENTICATE within {timeout_s:g} s of connecting, found silence")
        return None
    finally:
        stream.read_timeout_s = saved
    if isinstance(event, ConnectionClosed):
        return None
    credentials = presented_credentials(event)
    owed = event if isinstance(event, Message) and _owed(stream, event) else None
    if credentials is None:
        found = (f"{event.performative.value} {event.action.name if event.action else ''}".rstrip()
                 if isinstance(event, Message) else type(event).__name__)
        await _refuse(stream, owed, next_id, sender,
                      f"expected REQUEST AUTHENTICATE :params (:robot ID :token \"...\") first, found {found}")
        return None
    robot, token = credentials
    if not tokens.check(robot, token):
        await _refuse(stream, owed, next_id, sender, f"expected a token this workstation knows for {robot}, "
                                                     "found another; check the robot's token file")
        return None
    names = peer_certificate_names(stream)
    if names is not None and robot.lower() not in names:
        await _refuse(stream, owed, next_id, sender,
                      f"expected a client certificate naming {robot} (its CN or a DNS subjectAltName), found one "
                      f"naming {', '.join(sorted(names)) or 'no robot'}; a robot authenticates with its own "
                      "certificate")
        return None
    assert isinstance(event, Message)
    try:
        await stream.send(acknowledge(event, id=next_id(), sender=sender))
        await stream.send(inform_authenticated(event, robot, id=next_id(), sender=sender))
    except ClamrConnectionClosed:
        return None
    return robot


def _owed(stream: ClamrStream, message: Message) -> bool:
    return message.id is not None and message.id in stream.connection.owed


async def _refuse(stream: ClamrStream, to: Message | None, next_id: Callable[[], str], sender: str | None,
                  detail: str) -> None:
    try:
        await stream.send(inform_failure(to, reason=f"{UNAUTHORIZED}: {detail}", id=next_id(), sender=sender,
                                         code=UNAUTHORIZED))
    except ClamrError:
        pass


async def authenticate(client: ClamrClient, robot: str, token: str, *, timeout_s: float = 10.0) -> None:
    """Send AUTHENTICATE as the first message; raise :class:`~clamr.Unauthorized` when it is refused."""
    try:
        reply = await client.request(request_authenticate(robot, token, sender=robot), timeout=timeout_s)
    except ClamrConnectionClosed as exc:
        raise Unauthorized(f"expected the peer to answer AUTHENTICATE for {robot}, found the connection "
                           f"closed ({exc})") from exc
    if reply.is_failure:
        reason = reply.params.get("reason")
        raise Unauthorized(f"expected the peer to accept {robot}'s token, found it refused: "
                           f"{reason if isinstance(reason, str) else 'no reason given'}")
    if reply.action is None or not reply.action.is_("authenticate"):
        raise Unauthorized(f"expected INFORM AUTHENTICATE in answer, found {reply.action}")
