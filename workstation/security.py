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
remembered as that robot's.  The rule itself is :mod:`clamr.identity`'s,
shared with the robot's own ``--listen`` port; this module gives it the
workstation's words.
"""

from __future__ import annotations

import ipaddress
import ssl
from dataclasses import dataclass, field
from typing import Final

from clamr import CredentialsError, Message, Performative
from clamr.aio.auth import connection_identity
from clamr.aio.tls import server_context
from clamr.auth import TokenTable, loose_permissions
from clamr.identity import Identity
from clamr.identity import sender_refusal as shared_sender_refusal
from workstation.config import WorkstationConfig
from workstation.errors import SetupError

__all__ = ["LinkSecurity", "link_security", "is_loopback", "Identity", "connection_identity", "sender_refusal"]

_NEVER_ACTED_ON: Final = frozenset({Performative.INFORM, Performative.ACK_LEDGE})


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


def sender_refusal(identity: Identity | None, message: Message) -> str | None:
    """Why ``message`` may not be served on a connection bound to ``identity``; None when it may.

    INFORMs and ACK-LEDGEs are never acted on, so they pass; every other
    message must carry a ``:sender`` the connection speaks for (the rule is
    :func:`clamr.identity.sender_refusal`, shared with the robot's port).
    """
    return shared_sender_refusal(identity, message, outcome="nothing was planned", unchecked=_NEVER_ACTED_ON)
