"""POB orders: what the LPL hands the BBL.

A POB order names one of the five Patterns of Behaviour (paper, Sec. 4:
their names are :mod:`robot.bbl.names`'s) and
carries what the LPL expects it to achieve (the node it should end on, the
heading after it, the box it handles), so a failure or a surprise can be
compared with the plan.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..bbl.names import FOLLOW_LINE, PICKUP, POB_NAMES, PUTDOWN, TURN_LEFT, TURN_RIGHT, PobName

# The names are the BBL's (robot.bbl.names); re-exported for the LPL's modules.
__all__ = ["PobName", "POB_NAMES", "PobOrder", "FOLLOW_LINE", "TURN_LEFT", "TURN_RIGHT", "PICKUP", "PUTDOWN"]


@dataclass(frozen=True)
class PobOrder:
    """One POB, with the pose the LPL expects before and after it.

    ``node`` is where the POB starts and ``end_node`` where it should end (they
    differ only for FOLLOW_LINE); ``heading`` is the heading after it.
    ``step_index`` points back at the plan step it came from.
    """

    name: PobName
    node: str
    end_node: str
    heading: str
    step_index: int
    block: str | None = None

    def __str__(self) -> str:
        return self.name
