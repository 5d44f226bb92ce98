"""POB names the BBL knows, and their spellings.

Canonical names are upper case with underscores (``FOLLOW_LINE``); the
paper's spellings with spaces (``FOLLOW LINE``, ``PUT DOWN``) and any case
are accepted and normalised.
"""

from __future__ import annotations

from robot.bbl.cargo import Pickup, Putdown
from robot.bbl.follow_line import FollowLine
from robot.bbl.pob import Pob
from robot.bbl.turn import TurnLeft, TurnRight
from robot.errors import UnknownPobError

__all__ = ["POBS", "POB_NAMES", "canonical_name"]

POBS: dict[str, type[Pob]] = {cls.name: cls for cls in (FollowLine, TurnLeft, TurnRight, Pickup, Putdown)}
POB_NAMES: tuple[str, ...] = tuple(POBS)
_ALIASES = {"PUT_DOWN": "PUTDOWN", "PICK_UP": "PICKUP", "FOLLOW": "FOLLOW_LINE"}


def canonical_name(name: str) -> str:
    key = "_".join(name.strip().upper().replace("-", " ").split())
    key = _ALIASES.get(key, key)
    if key not in POBS:
        raise UnknownPobError(f"expected a POB name among {list(POB_NAMES)}, found {name!r}")
    return key
