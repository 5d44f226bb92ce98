"""Heading arithmetic: which turn POBs take the robot from one heading to another."""

from __future__ import annotations

from warehouse_maps import HEADINGS

from ..bbl.names import TURN_LEFT, TURN_RIGHT, PobName

__all__ = ["turns_between", "turn_right", "turn_left", "TURN_LEFT", "TURN_RIGHT"]


def turn_right(heading: str) -> str:
    """The heading after a 90 degree clockwise turn."""
    return HEADINGS[(HEADINGS.index(heading) + 1) % 4]


def turn_left(heading: str) -> str:
    """The heading after a 90 degree counter-clockwise turn."""
    return HEADINGS[(HEADINGS.index(heading) + 3) % 4]


def turns_between(current: str, wanted: str) -> tuple[PobName, ...]:
    """The shortest list of turn POBs from ``current`` to ``wanted``.

    A reversal is two right turns: the BBL has no U-turn POB, and always
    turning the same way keeps the sequence deterministic.
    """
    steps = (HEADINGS.index(wanted) - HEADINGS.index(current)) % 4
    return {0: (), 1: (TURN_RIGHT,), 2: (TURN_RIGHT, TURN_RIGHT), 3: (TURN_LEFT,)}[steps]
