"""The operator's tokens: who may act from the dashboard when the robots require tokens.

A dashboard's actions (dispatch, cancel, beliefs) reach the robots, so they
need what the robots' own CLAMR ports need: a token.  The page sends it as
``Authorization: Bearer TOKEN``; it is checked here, against every token of
a tokens file (``NAME TOKEN`` lines, the format of the workstation's
``--tokens``), or else against the robot's own token (its ``--token-file``),
each compared in constant time and all of them compared every time, so that
the answer's time says nothing about which token came close.
"""

from __future__ import annotations

import hashlib
import hmac
from pathlib import Path

from clamr import CredentialsError
from clamr.auth import TokenTable

from ..errors import DashboardError

__all__ = ["OperatorTokens"]


def _digest(token: str) -> bytes:
    return hashlib.sha256(token.encode("utf-8")).digest()


class OperatorTokens:
    """The tokens an operator may present; :meth:`refusal` says why a request is refused, or None."""

    def __init__(self, tokens: TokenTable, names: list[str], source: str) -> None:
        self._digests = [_digest(tokens.token_for(name)) for name in names]
        self.source = source
        if not self._digests:
            raise DashboardError(f"expected at least one 'NAME TOKEN' line in {source}, found none")

    @classmethod
    def robots_own(cls, robot: str, token: str, source: str) -> OperatorTokens:
        """The robot's own token only: whoever holds it may act (it lets a peer into the robot's port anyway)."""
        return cls(TokenTable({robot: token}), [robot], source)

    @classmethod
    def load(cls, path: str | Path) -> OperatorTokens:
        """Every line of a tokens file; a file that cannot be used is one :class:`DashboardError` line."""
        try:
            table = TokenTable.load(path)
            names = _names(Path(path).read_text(encoding="utf-8"))
        except (CredentialsError, OSError) as exc:
            raise DashboardError(str(exc)) from exc
        return cls(table, names, str(path))

    def refusal(self, authorization: str | None) -> str | None:
        """None when the ``Authorization`` header carries one of the tokens; else the reason, for a 401."""
        scheme, _, token = (authorization or "").strip().partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            return ("unauthorized: expected an operator token (Authorization: Bearer TOKEN; the page's token "
                    "field), found none")
        presented = _digest(token.strip())
        matched = False
        for digest in self._digests:          # no early exit: the time does not depend on which one matches
            matched |= hmac.compare_digest(digest, presented)
        if matched:
            return None
        return f"unauthorized: expected an operator token of {Path(self.source).name}, found another"


def _names(text: str) -> list[str]:
    """The names of a tokens file TokenTable has accepted, in its order."""
    return [line.split("#", 1)[0].split()[0] for line in text.splitlines() if line.split("#", 1)[0].strip()]
