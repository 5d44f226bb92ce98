"""The names of the five Patterns of Behaviour (paper, Sec. 4), spelled once.

The BBL keys its POB classes by these names, and the LPL writes them into
the POB orders it hands down; both import them from here, so the two layers
cannot drift apart.  The module imports nothing, so the LPL can name POBs
without loading the behaviours themselves.
"""

from __future__ import annotations

from typing import Final, Literal

__all__ = ["PobName", "POB_NAMES", "FOLLOW_LINE", "TURN_LEFT", "TURN_RIGHT", "PICKUP", "PUTDOWN"]

PobName = Literal["FOLLOW_LINE", "TURN_LEFT", "TURN_RIGHT", "PICKUP", "PUTDOWN"]

FOLLOW_LINE: Final[PobName] = "FOLLOW_LINE"
TURN_LEFT: Final[PobName] = "TURN_LEFT"
TURN_RIGHT: Final[PobName] = "TURN_RIGHT"
PICKUP: Final[PobName] = "PICKUP"
PUTDOWN: Final[PobName] = "PUTDOWN"

#: Every POB the BBL knows, in the order the paper lists them.
POB_NAMES: Final[tuple[PobName, ...]] = (FOLLOW_LINE, TURN_LEFT, TURN_RIGHT, PICKUP, PUTDOWN)
