"""What protects the workstation's CLAMR port: TLS, robot tokens, and the warnings for what is left open.

Built once from the configuration, before the server listens, so that a
certificate, key or tokens file that cannot be used stops it with one line
(:class:`~workstation.errors.SetupError`) instead of failing the first robot.
The warnings are for setups that work but expose something: plain TCP on
an address other machines can reach, tokens sent without TLS, a tokens
file others can read.

One connection speaks for one robot (:class:`Identity`): the robot it
authenticated as with its token, or, with client certificates but no
tokens, the robot its certificate names.  :func:`sender_refusal` is the
check every request passes before anything else looks at it, so that a
request claiming another robot's ``:sender`` is never planned, logged or
remembered as that robot's.
"""

from __future__ import annotations

import ipaddress
import ssl
from dataclasses import dataclass, field

from clamr import CredentialsError, Message, Performative
from clamr.aio import ClamrStream
from clamr.aio.auth import peer_certificate_names
from clamr.aio.tls import server_context
from clamr.auth import TokenTable, loose_permissions
from workstation.config import WorkstationConfig
from workstation.errors import SetupError

__all__ = ["LinkSecurity", "link_security", "is_loopback", "Identity", "connection_identity", "sender_refusal"]


def is_loopback(host: str) -> bool:
    """Whether only this machine can reach ``host`` (``127.0.0.1``, ``::1``, ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass
class LinkSecurity:
    """The TLS context (None: plain TCP), the tokens (None: no authentication) and the warnings."""

    ssl: ssl.SSLContext | None = None
    tokens: TokenTable | None = None
    warnings: list[str] = field(default_factory=list)


def link_security(config: WorkstationConfig) -> LinkSecurity:
    """Load what ``config`` names; refuse what cannot be used; say what stays open."""
    security = LinkSecurity()
    try:
        if config.tls_cert is not None and config.tls_key is not None:
            security.ssl = server_context(config.tls_cert, config.tls_key, config.tls_client_ca)
        if config.tokens_file is not None:
            security.tokens = TokenTable.load(config.tokens_file)
    except CredentialsError as exc:
        raise SetupError(str(exc)) from exc
    if security.tokens is not None and not len(security.tokens):
        raise SetupError(f"expected at least one 'ROBOT-ID TOKEN' line in {config.tokens_file}, found none; "
                         "no robot could connect")
    if security.ssl is None and not is_loopback(config.host):
        security.warnings.append(
            f"listening on {config.host} without TLS: anyone who can reach this port can read the plans and ask "
            "for more; give --tls-cert and --tls-key (see 'Running on a real network' in the README)")
    if security.tokens is not None and security.ssl is None:
        security.warnings.append("robot tokens travel in clear without TLS: anyone on the path can read and "
                                 "reuse them; give --tls-cert and --tls-key")
    if config.tokens_file is not None:
        loose = loose_permissions(config.tokens_file)
        if loose is not None:
            security.warnings.append(loose)
    return security


@dataclass(frozen=True)
class Identity:
    """The robots a connection may speak for (lower case), and how it came by them, for the refusal's words."""

    names: frozenset[str]
    proof: str


def connection_identity(stream: ClamrStream, robot: str | None) -> Identity | None:
    """Who ``stream`` speaks for: ``robot`` when it authenticated (tokens on), else its certificate's names.

    None when neither binds it (no tokens, no client certificate): then any
    ``:sender`` is taken at its word, as in the paper.  A certificate naming
    no robot binds the connection to no one, and every request is refused.
    """
    if robot is not None:
        return Identity(frozenset({robot.lower()}), f"the robot this connection authenticated as is {robot}")
    names = peer_certificate_names(stream)
    if names is None:
        return None
    shown = ", ".join(sorted(names)) or "no robot"
    return Identity(names, f"this connection's client certificate names {shown}")


def sender_refusal(identity: Identity | None, message: Message) -> str | None:
    """Why ``message`` may not be served on a connection bound to ``identity``; None when it may.

    INFORMs and ACK-LEDGEs are never acted on, so they pass; every other
    message must carry a ``:sender`` the connection speaks for.
    """
    if identity is None or message.performative in (Performative.INFORM, Performative.ACK_LEDGE):
        return None
    sender = message.sender
    if sender is not None and sender.name.lower() in identity.names:
        return None
    wanted = " or ".join(sorted(identity.names)) or "a robot named by the certificate"
    found = f":sender {sender.name}" if sender is not None else "no :sender"
    return (f"expected :sender {wanted} ({identity.proof}), found {found}; a connection speaks for one robot, "
            "and nothing was planned")
