"""The robot's link security options: TLS towards the workstation and on ``--listen``, and its token.

``--tls-ca FILE`` turns TLS on and trusts that CA; ``--tls-cert``/``--tls-key``
are the robot's certificate (shown to the workstation, and served on the
robot's own ``--listen`` port, where peers with certificates from
``--tls-ca`` are required); ``--token-file`` holds the robot's own token
(a bare token, or its own ``ROBOT-ID TOKEN`` line): it is what the robot
presents to the workstation, and what a peer on ``--listen`` (its own
dashboard, an operator with ``clamr send``) must present.  A file holding
other robots' tokens is refused: a robot that could read the fleet's tokens
could speak as any robot of the fleet.
"""

from __future__ import annotations

import argparse
import ssl
from dataclasses import dataclass
from pathlib import Path

from clamr import CredentialsError
from clamr.aio.tls import client_context, server_context
from clamr.auth import TokenTable, load_own_token, loose_permissions

from ..errors import AuthenticationError

__all__ = ["add_security_options", "RobotSecurity", "robot_security"]


def add_security_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("link security (see 'Running on a real network' in the README)")
    group.add_argument("--tls-ca", type=Path, metavar="FILE",
                       help="use TLS, trusting certificates signed by this CA (the workstation's, and peers' on "
                            "--listen)")
    group.add_argument("--tls-cert", type=Path, metavar="FILE",
                       help="the robot's certificate: shown to the workstation (mutual TLS) and served on --listen")
    group.add_argument("--tls-key", type=Path, metavar="FILE", help="the private key of --tls-cert")
    group.add_argument("--token-file", type=Path, metavar="FILE",
                       help="this robot's own token (a bare token, or one 'ROBOT-ID TOKEN' line; never the fleet's "
                            "tokens file): sent to the workstation, and required of peers on --listen")


@dataclass(frozen=True)
class RobotSecurity:
    """What the options amount to; every field None means the paper's plain, open link."""

    client_tls: ssl.SSLContext | None = None
    token: str | None = None
    listen_tls: ssl.SSLContext | None = None
    listen_tokens: TokenTable | None = None
    warnings: tuple[str, ...] = ()


def robot_security(args: argparse.Namespace, robot_id: str) -> RobotSecurity:
    """Load the files the options name; one :class:`AuthenticationError` line for any that cannot be used."""
    ca, cert, key, token_file = args.tls_ca, args.tls_cert, args.tls_key, args.token_file
    try:
        if (cert is None) != (key is None):
            raise CredentialsError("expected --tls-cert and --tls-key together, found only one")
        if cert is not None and ca is None:
            raise CredentialsError("expected --tls-ca with --tls-cert (TLS needs a CA to trust), found none")
        client_tls = client_context(ca, cert, key) if ca is not None else None
        listen_tls = server_context(cert, key, ca) if cert is not None and key is not None else None
        token = load_own_token(token_file, robot_id) if token_file is not None else None
        tokens = TokenTable({robot_id: token}) if token is not None else None
    except CredentialsError as exc:
        raise AuthenticationError(str(exc)) from exc
    warnings = []
    if token_file is not None and (loose := loose_permissions(token_file)) is not None:
        warnings.append(loose)
    if token is not None and client_tls is None:
        warnings.append("the token travels in clear without TLS: give --tls-ca")
    return RobotSecurity(client_tls, token, listen_tls, tokens, tuple(warnings))
