"""The warehouse map as frozen data (the file format: ``docs/maps.md`` in the repository).

Coordinates are metres, x east, y north; headings are "north", "east",
"south", "west".  The model knows only geometry and topology; routing lives
in the robot's Local Planning Layer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .errors import MapLookupError, NoHeadingError

__all__ = [
    "HEADINGS",
    "HEADING_VECTORS",
    "Heading",
    "ObstacleKind",
    "Node",
    "Track",
    "Obstacle",
    "Place",
    "Cargo",
    "RobotStart",
    "WarehouseMap",
]

Heading = Literal["north", "east", "south", "west"]
ObstacleKind = Literal["shelf", "ramp", "wall"]

#: Clockwise order: turning right moves one step forward in this tuple.
HEADINGS: tuple[Heading, ...] = ("north", "east", "south", "west")

#: Unit vector (dx, dy) of each heading; north is +y.
HEADING_VECTORS: dict[str, tuple[int, int]] = {
    "north": (0, 1),
    "east": (1, 0),
    "south": (0, -1),
    "west": (-1, 0),
}


@dataclass(frozen=True)
class Node:
    """A marked point on the floor: a cargo place, a turn or a junction."""

    id: str
    x_m: float
    y_m: float


@dataclass(frozen=True)
class Track:
    """A straight black line between two nodes, drivable both ways."""

    a: str
    b: str

    def other(self, node_id: str) -> str:
        """The end of this track that is not ``node_id``."""
        if node_id == self.a:
            return self.b
        if node_id == self.b:
            return self.a
        raise MapLookupError(
            f"track {self.a}-{self.b}", f"expected one of its ends {self.a} or {self.b}, found {node_id!r}"
        )


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned rectangle the robot cannot drive through."""

    id: str
    kind: ObstacleKind
    min_x_m: float
    min_y_m: float
    max_x_m: float
    max_y_m: float

    @property
    def width_m(self) -> float:
        return self.max_x_m - self.min_x_m

    @property
    def depth_m(self) -> float:
        return self.max_y_m - self.min_y_m


@dataclass(frozen=True)
class Place:
    """A cargo place: standing on ``node`` and facing ``side`` puts ``obstacle`` ahead."""

    node: str
    obstacle: str
    side: Heading


@dataclass(frozen=True)
class Cargo:
    """A box sitting on a cargo place at the start."""

    id: str
    place: str


@dataclass(frozen=True)
class RobotStart:
    """Where a robot stands, and which way it faces, when the world begins."""

    id: str
    node: str
    heading: Heading


@dataclass(frozen=True)
class WarehouseMap:
    """A whole warehouse: nodes joined by tracks, obstacles, places, cargo, robots."""

    name: str
    description: str
    track_width_m: float
    nodes: dict[str, Node]
    tracks: tuple[Track, ...]
    obstacles: tuple[Obstacle, ...]
    places: dict[str, Place]
    cargo: tuple[Cargo, ...]
    robots: tuple[RobotStart, ...]
    source: str = ""
    _adjacency: dict[str, tuple[str, ...]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        adjacency: dict[str, list[str]] = {node_id: [] for node_id in self.nodes}
        for track in self.tracks:
            adjacency.setdefault(track.a, []).append(track.b)
            adjacency.setdefault(track.b, []).append(track.a)
        # Sorted so every walk over the graph is deterministic.
        frozen = {k: tuple(sorted(v, key=_natural_key)) for k, v in adjacency.items()}
        object.__setattr__(self, "_adjacency", frozen)

    def node(self, node_id: str) -> Node:
        """The node called ``node_id``; MapLookupError (a KeyError) names the map when it is missing."""
        try:
            return self.nodes[node_id]
        except KeyError:
            known = sorted(self.nodes, key=_natural_key)
            raise MapLookupError(f"map {self.name!r}", f"expected a node among {known}, found {node_id!r}") from None

    def neighbours(self, node_id: str) -> tuple[str, ...]:
        """Nodes one track away from ``node_id``, in natural-sort order."""
        self.node(node_id)
        return self._adjacency.get(node_id, ())

    def heading_between(self, a: str, b: str) -> Heading:
        """The heading of the straight segment from node ``a`` to node ``b``."""
        na, nb = self.node(a), self.node(b)
        dx, dy = nb.x_m - na.x_m, nb.y_m - na.y_m
        if abs(dx) >= abs(dy):
            if dx == 0:
                raise NoHeadingError(
                    f"map {self.name!r}",
                    f"expected nodes {a} and {b} at two points, found both at ({na.x_m:g}, {na.y_m:g})",
                )
            return "east" if dx > 0 else "west"
        return "north" if dy > 0 else "south"

    def distance_m(self, a: str, b: str) -> float:
        """Straight-line distance between two nodes."""
        na, nb = self.node(a), self.node(b)
        return float(((nb.x_m - na.x_m) ** 2 + (nb.y_m - na.y_m) ** 2) ** 0.5)

    def obstacle(self, obstacle_id: str) -> Obstacle:
        """The obstacle called ``obstacle_id``."""
        for obstacle in self.obstacles:
            if obstacle.id == obstacle_id:
                return obstacle
        known = [o.id for o in self.obstacles]
        raise MapLookupError(f"map {self.name!r}", f"expected an obstacle among {known}, found {obstacle_id!r}")

    def place_at(self, node_id: str) -> Place | None:
        """The cargo place at ``node_id``, or None when the node is only a turn."""
        return self.places.get(node_id)

    def cargo_at_start(self) -> dict[str, str]:
        """Box id -> node of its place, as the map starts."""
        return {c.id: c.place for c in self.cargo}

    def robot(self, robot_id: str) -> RobotStart:
        """The start pose of ``robot_id``."""
        for start in self.robots:
            if start.id == robot_id:
                return start
        known = [r.id for r in self.robots]
        raise MapLookupError(f"map {self.name!r}", f"expected a robot among {known}, found {robot_id!r}")



def _natural_key(name: str) -> tuple[str, int, str]:
    """Sort node10 after node9: split a trailing number off the name."""
    stem = name.rstrip("0123456789")
    digits = name[len(stem):]
    return (stem, int(digits) if digits else -1, name)
