"""The POB class behind each name, and the spellings a name may come in.

The names themselves are :mod:`robot.bbl.names`'s; this module only maps
each to its class.  Canonical names are upper case with underscores
(``FOLLOW_LINE``); the paper's spellings with spaces (``FOLLOW LINE``,
``PUT DOWN``) and any case are accepted and normalised.
"""

from __future__ import annotations

from robot.bbl.cargo import Pickup, Putdown
from robot.bbl.follow_line import FollowLine
from robot.bbl.names import POB_NAMES, PobName
from robot.bbl.pob import Pob
from robot.bbl.turn import TurnLeft, TurnRight
from robot.errors import UnknownPobError

__all__ = ["POBS", "POB_NAMES", "canonical_name"]

#: Class of each POB, in the order of :data:`POB_NAMES` (a test holds the two together).
POBS: dict[str, type[Pob]] = {cls.name: cls for cls in (FollowLine, TurnLeft, TurnRight, Pickup, Putdown)}
_ALIASES = {"PUT_DOWN": "PUTDOWN", "PICK_UP": "PICKUP", "FOLLOW": "FOLLOW_LINE"}


def canonical_name(name: str) -> PobName:
    """``name`` in its canonical spelling; UnknownPobError when it names no POB."""
    key = "_".join(name.strip().upper().replace("-", " ").split())
    key = _ALIASES.get(key, key)
    for known in POB_NAMES:
        if key == known:
            return known
    raise UnknownPobError(f"expected a POB name among {list(POB_NAMES)}, found {name!r}")
