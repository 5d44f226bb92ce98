"""Warehouse maps: plain JSON files and the loader that validates them.

``load_map("forklift")`` gives the paper's warehouse (Fig. 5), designed so
that the paper's plan translates to exactly the 19 POBs of Fig. 9.
"""

from __future__ import annotations

from .errors import (
    DanglingNodeError,
    DisconnectedMapError,
    DuplicateIdError,
    MapError,
    MapLookupError,
    MapNotFoundError,
    MapSchemaError,
    MapSyntaxError,
    NoHeadingError,
    ObstructedNodeError,
    PlaceError,
    TrackBlockedError,
    TrackGeometryError,
    UnknownReferenceError,
)
from .loader import available_maps, load_map, map_path, parse_map
from .model import (
    HEADING_VECTORS,
    HEADINGS,
    Cargo,
    Heading,
    Node,
    Obstacle,
    Place,
    RobotStart,
    Track,
    WarehouseMap,
)
from .validate import MAX_PLACE_GAP_M, MIN_NODE_ROOM_M, validate_map

__all__ = [
    "HEADINGS",
    "HEADING_VECTORS",
    "MAX_PLACE_GAP_M",
    "MIN_NODE_ROOM_M",
    "Cargo",
    "DanglingNodeError",
    "DisconnectedMapError",
    "DuplicateIdError",
    "Heading",
    "MapError",
    "MapLookupError",
    "MapNotFoundError",
    "MapSchemaError",
    "MapSyntaxError",
    "NoHeadingError",
    "Node",
    "Obstacle",
    "ObstructedNodeError",
    "Place",
    "PlaceError",
    "RobotStart",
    "Track",
    "TrackBlockedError",
    "TrackGeometryError",
    "UnknownReferenceError",
    "WarehouseMap",
    "available_maps",
    "load_map",
    "map_path",
    "parse_map",
    "validate_map",
]
