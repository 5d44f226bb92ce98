"""Read a ``warehouse_maps`` map into the plain geometry the simulator builds from.

The map model is owned by ``warehouse_maps`` (its file format: ``docs/maps.md``).
This module is the one place that reads its attributes, so a change there
touches one function here.  The result is a small frozen value of plain tuples.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot.errors import MapGeometryError, UnknownNodeError
from warehouse_maps import HEADING_VECTORS, HEADINGS, WarehouseMap

# The compass is the map's: re-exported for the simulator's modules.
__all__ = ["HEADINGS", "HEADING_VECTORS", "Rect", "FloorPlan", "floor_plan_of"]


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in metres."""

    min_x: float
    min_y: float
    max_x: float
    max_y: float


@dataclass(frozen=True)
class Obstacle:
    id: str
    kind: str
    rect: Rect


@dataclass(frozen=True)
class FloorPlan:
    """What the simulator needs from a map, in plain values."""

    name: str
    track_width_m: float
    nodes: dict[str, tuple[float, float]]
    tracks: tuple[tuple[str, str], ...]
    obstacles: tuple[Obstacle, ...]
    places: dict[str, tuple[str, str]]        # node -> (obstacle id, side heading)
    cargo: tuple[tuple[str, str], ...]        # (box id, place node)
    robots: dict[str, tuple[str, str]]        # robot id -> (node, heading)

    def node_xy(self, node: str) -> tuple[float, float]:
        try:
            return self.nodes[node]
        except KeyError:
            raise UnknownNodeError(
                f"map {self.name!r}: expected a node id among {sorted(self.nodes)}, found {node!r}"
            ) from None


def floor_plan_of(warehouse_map: WarehouseMap) -> FloorPlan:
    """Convert a ``warehouse_maps.WarehouseMap`` into a :class:`FloorPlan`, checking geometry."""
    nodes = {node_id: (float(n.x_m), float(n.y_m)) for node_id, n in warehouse_map.nodes.items()}
    tracks = tuple((t.a, t.b) for t in warehouse_map.tracks)
    for a, b in tracks:
        for end in (a, b):
            if end not in nodes:
                raise MapGeometryError(f"track {a}-{b}: expected known nodes, found unknown {end!r}")
        (ax, ay), (bx, by) = nodes[a], nodes[b]
        if abs(ax - bx) > 1e-9 and abs(ay - by) > 1e-9:
            raise MapGeometryError(f"track {a}-{b}: expected an axis-aligned segment, found a diagonal")
    obstacles = []
    for o in warehouse_map.obstacles:
        if not (o.min_x_m < o.max_x_m and o.min_y_m < o.max_y_m):
            raise MapGeometryError(f"obstacle {o.id}: expected min < max on both axes, found {o}")
        obstacles.append(Obstacle(o.id, o.kind, Rect(o.min_x_m, o.min_y_m, o.max_x_m, o.max_y_m)))
    places: dict[str, tuple[str, str]] = {}
    for p in warehouse_map.places.values():
        if p.side not in HEADING_VECTORS:
            raise MapGeometryError(f"place at {p.node}: expected a side among {HEADINGS}, found {p.side!r}")
        places[p.node] = (p.obstacle, p.side)
    return FloorPlan(
        name=warehouse_map.name,
        track_width_m=float(warehouse_map.track_width_m),
        nodes=nodes,
        tracks=tracks,
        obstacles=tuple(obstacles),
        places=places,
        cargo=tuple((c.id, c.place) for c in warehouse_map.cargo),
        robots={r.id: (r.node, r.heading) for r in warehouse_map.robots},
    )
