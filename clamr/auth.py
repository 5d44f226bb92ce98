"""Authentication in CLAMR: the AUTHENTICATE request, and the tokens it is checked against.

With authentication on, a connection's first message is::

    (REQUEST :sender robot1 :receiver workstation :id r1-auth
     :action AUTHENTICATE :params (:robot robot1 :token "..."))

answered by an ``ACK-LEDGE`` and ``(INFORM ... :action AUTHENTICATE
:params (:robot robot1))`` when the token is the robot's, and otherwise by
``INFORM FAILURE`` with ``:code unauthorized``, after which the connection
is closed.  Nothing else changes: with authentication off, no
AUTHENTICATE is sent and the conversation is the paper's, byte for byte.

Pure, like the rest of the package: :class:`TokenTable` parses a tokens
file (``ROBOT-ID TOKEN`` a line, ``#`` starts a comment) and compares a
presented token in constant time; reading the file is the caller's
choice (:meth:`TokenTable.load` is a convenience).

A robot holds its own token only: :func:`own_token` reads a robot's token
file (a bare token, or its own ``ROBOT-ID TOKEN`` line) and refuses a file
that holds other robots' tokens, since a robot that can read the fleet's
tokens can speak as any robot of the fleet.  :func:`certificate_names`
says which robots a client certificate names (its CN and its DNS
subjectAltNames), for binding a connection to one robot.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import os
import stat
from pathlib import Path
from typing import Final

from .errors import CredentialsError
from .model import AnyMessage, Message, Performative
from .symbols import Symbol
from .values import Params

__all__ = [
    "AUTHENTICATE",
    "UNAUTHORIZED",
    "TokenTable",
    "own_token",
    "load_own_token",
    "certificate_names",
    "request_authenticate",
    "inform_authenticated",
    "presented_credentials",
    "loose_permissions",
    "redacted",
]

#: The action of the authentication request (and of its INFORM).
AUTHENTICATE: Final = Symbol("AUTHENTICATE")
#: The failure code for a peer that has not authenticated or presented a wrong token.
UNAUTHORIZED: Final = "unauthorized"

_TOKEN_CHARS: Final = frozenset(chr(c) for c in range(0x21, 0x7F)) - {'"', "\\", "#"}


def _digest(token: str) -> bytes:
    # Comparing fixed-length digests keeps the comparison's time independent of the token's length too.
    return hashlib.sha256(token.encode("utf-8")).digest()


_NO_TOKEN: Final = _digest(os.urandom(32).hex())


class TokenTable:
    """Robot ids and their tokens; ``check`` answers in the same time whatever it is given."""

    def __init__(self, tokens: dict[str, str]) -> None:
        self._digests = {robot.lower(): _digest(token) for robot, token in tokens.items()}
        self._tokens = {robot.lower(): token for robot, token in tokens.items()}

    @classmethod
    def parse(cls, text: str, source: str = "<tokens>") -> TokenTable:
        """Read ``ROBOT-ID TOKEN`` lines; ``#`` starts a comment; errors name the line."""
        tokens: dict[str, str] = {}
        for number, raw in enumerate(text.splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            fields = line.split()
            if len(fields) != 2:
                raise CredentialsError(f"{source}:{number}: expected 'ROBOT-ID TOKEN', found {len(fields)} "
                                       "fields")
            robot, token = fields
            try:
                Symbol(robot)
            except ValueError as exc:
                raise CredentialsError(f"{source}:{number}: expected a robot id such as robot1, found "
                                       f"{robot!r}") from exc
            _check_token(token, f"{source}:{number}")
            if robot.lower() in tokens:
                raise CredentialsError(f"{source}:{number}: expected each robot once, found {robot} again")
            tokens[robot.lower()] = token
        return cls(tokens)

    @classmethod
    def load(cls, path: str | Path) -> TokenTable:
        """:meth:`parse` a file; a file that cannot be read is a :class:`~clamr.CredentialsError`."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise CredentialsError(f"expected a readable tokens file at {path}, found: {exc}") from exc
        return cls.parse(text, str(path))

    def __len__(self) -> int:
        return len(self._digests)

    def __contains__(self, robot: object) -> bool:
        return isinstance(robot, str) and robot.lower() in self._digests

    def robots(self) -> list[str]:
        """The robot ids, lower case, in the file's order."""
        return list(self._digests)

    def token_for(self, robot: str) -> str:
        """The token ``robot`` presents (for a robot reading its own line of a shared file)."""
        try:
            return self._tokens[robot.lower()]
        except KeyError:
            raise CredentialsError(f"expected a line for {robot} in the tokens file, found none") from None

    def check(self, robot: str, token: str) -> bool:
        """Whether ``token`` is ``robot``'s, compared in constant time (an unknown robot costs the same)."""
        expected = self._digests.get(robot.lower(), _NO_TOKEN)
        return hmac.compare_digest(expected, _digest(token)) and robot.lower() in self._digests


def _check_token(token: str, where: str) -> None:
    if not set(token) <= _TOKEN_CHARS:
        raise CredentialsError(f"{where}: expected a token of printable ASCII without quotes, backslashes or #, "
                               "found other characters")


def own_token(text: str, robot: str, source: str = "<token file>") -> str:
    """The token in a robot's own token file: a bare token, or the one line ``ROBOT TOKEN``.

    A file naming any other robot is refused, even when it holds ``robot``'s
    line too: that is the fleet's tokens file, which belongs to the
    workstation; a robot holding it could authenticate as every robot.
    """
    lines = [line for raw in text.splitlines() if (line := raw.split("#", 1)[0].strip())]
    expected = f"expected {robot}'s own token in {source} (a bare token, or one line '{robot} TOKEN')"
    if not lines:
        raise CredentialsError(f"{expected}, found none")
    if len(lines) == 1 and len(lines[0].split()) == 1:
        _check_token(lines[0], source)
        return lines[0]
    if any(len(line.split()) == 1 for line in lines):
        raise CredentialsError(f"{expected}, found a bare token beside other lines")
    table = TokenTable.parse(text, source)
    others = sorted(name for name in table.robots() if name != robot.lower())
    if others:
        shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        found = f"the tokens of {shown} too" if robot in table else f"only the tokens of {shown}"
        raise CredentialsError(f"{expected}, found {found}: that is a fleet's tokens file, "
                               "which only the workstation holds; give each robot a file of its own "
                               "(deploy/tls/make-certs.sh writes OUT/ROBOT.token)")
    return table.token_for(robot)


def load_own_token(path: str | Path, robot: str) -> str:
    """:func:`own_token` of a file; a file that cannot be read is a :class:`~clamr.CredentialsError`."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CredentialsError(f"expected a readable token file at {path}, found: {exc}") from exc
    return own_token(text, robot, str(path))


def certificate_names(certificate: object) -> frozenset[str]:
    """The robots a verified peer certificate names: its subject's CN and its DNS subjectAltNames, lower case.

    ``certificate`` is what :meth:`ssl.SSLSocket.getpeercert` returns (a
    dict; empty or None when no certificate was verified, which names no
    one).  IP addresses in the subjectAltName name no robot.
    """
    if not isinstance(certificate, dict):
        return frozenset()
    names: set[str] = set()
    for rdn in certificate.get("subject", ()):
        for key, value in rdn:
            if key == "commonName" and isinstance(value, str):
                names.add(value.lower())
    for kind, value in certificate.get("subjectAltName", ()):
        if kind == "DNS" and isinstance(value, str):
            names.add(value.lower())
    return frozenset(names)


def request_authenticate(robot: str, token: str, *, id: str | None = None, sender: str | None = None,
                         receiver: str | None = None) -> Message:
    """The first message of an authenticated connection."""
    return Message(Performative.REQUEST, action=AUTHENTICATE, params={"robot": Symbol(robot), "token": str(token)},
                   id=id, sender=sender, receiver=receiver)


def inform_authenticated(request: Message, robot: str, *, id: str | None = None,
                         sender: str | None = None) -> Message:
    """The INFORM that closes a successful AUTHENTICATE."""
    return Message(Performative.INFORM, action=AUTHENTICATE, params={"robot": Symbol(robot)}, id=id, sender=sender,
                   receiver=request.sender, in_reply_to=request.id)


def presented_credentials(message: object) -> tuple[str, str] | None:
    """``(robot, token)`` from a well-formed AUTHENTICATE request, else None."""
    if not (isinstance(message, Message) and message.performative is Performative.REQUEST
            and message.action is not None and message.action.is_("authenticate")):
        return None
    robot, token = message.params.get("robot"), message.params.get("token")
    if not isinstance(robot, Symbol) or not isinstance(token, str) or isinstance(token, Symbol):
        return None
    return robot.name, str(token)


def loose_permissions(path: str | Path) -> str | None:
    """A warning when a secrets file can be read by users other than its owner; None when it cannot."""
    try:
        mode = Path(path).stat().st_mode
    except OSError:
        return None
    who = [name for bit, name in ((stat.S_IRGRP, "its group"), (stat.S_IROTH, "every user")) if mode & bit]
    if not who:
        return None
    return (f"the tokens file {path} can be read by {' and '.join(who)} (mode {stat.S_IMODE(mode):o}); "
            f"make it private: chmod 600 {path}")


def redacted(message: AnyMessage) -> AnyMessage:
    """``message`` with an AUTHENTICATE token replaced, for logs and views (other messages unchanged)."""
    if presented_credentials(message) is None:
        return message
    assert isinstance(message, Message)
    params = Params([(k, "(hidden)" if k == "token" else v) for k, v in message.params.items_tuple()])
    return dataclasses.replace(message, params=params)
