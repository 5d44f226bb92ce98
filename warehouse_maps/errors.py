"""Errors raised while loading or validating a warehouse map.

Every message names the map file and the fault, so a person editing a map
by hand can find the mistake without reading the loader.  Lookups on a
loaded map (a node, obstacle or robot it does not have) are errors of the
caller, not of the map: they name the map and raise :class:`MapLookupError`.
"""

from __future__ import annotations

__all__ = [
    "MapError",
    "MapNotFoundError",
    "MapSyntaxError",
    "MapSchemaError",
    "DuplicateIdError",
    "UnknownReferenceError",
    "DanglingNodeError",
    "ObstructedNodeError",
    "TrackGeometryError",
    "TrackBlockedError",
    "PlaceError",
    "DisconnectedMapError",
    "MapLookupError",
    "NoHeadingError",
]


class MapError(Exception):
    """Base class: something is wrong with a warehouse map."""

    def __init__(self, source: str, fault: str) -> None:
        super().__init__(f"{source}: {fault}")
        self.source = source
        self.fault = fault


class MapNotFoundError(MapError):
    """No bundled map of that name and no such file."""


class MapSyntaxError(MapError):
    """The file is not valid JSON (the message carries line and column)."""


class MapSchemaError(MapError):
    """A field is missing, has the wrong type or an impossible value."""


class DuplicateIdError(MapError):
    """Two nodes, obstacles, cargo boxes, robots, tracks or places share an id."""


class UnknownReferenceError(MapError):
    """A track, place, cargo box or robot names something that does not exist."""


class DanglingNodeError(MapError):
    """A node no track reaches: the robot could never get there."""


class ObstructedNodeError(MapError):
    """A node lies inside a shelf, the ramp or a wall."""


class TrackGeometryError(MapError):
    """A track is not a straight axis-aligned segment, or passes through a node."""


class TrackBlockedError(MapError):
    """A track crosses a shelf, the ramp or a wall."""


class PlaceError(MapError):
    """A cargo place whose named side does not face its obstacle."""


class DisconnectedMapError(MapError):
    """The track graph falls apart into pieces the robot cannot drive between."""


class MapLookupError(MapError, KeyError):
    """A caller asked a map for a node, obstacle, robot or track end it does not have.

    Also a KeyError, so code written as a dictionary lookup keeps working.
    """

    def __str__(self) -> str:
        # KeyError would print the message quoted, as if it were the missing key.
        return f"{self.source}: {self.fault}"


class NoHeadingError(MapError, ValueError):
    """A heading was asked for between two nodes at the same point."""
