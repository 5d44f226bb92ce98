"""Map surveys: facts about a map that are true of a good warehouse but are
not errors in themselves (the loader does not enforce them).

``expected_tracks`` derives the paper's rule "a track from each node to its
nearest neighbours that does not cross a shelf or the ramp"; tests compare
it with the tracks a map lists.  ``track_clearance_m`` says how much room a
robot body has beside each track.
"""

from __future__ import annotations

from .geometry import segment_hits_rect
from .model import HEADING_VECTORS, WarehouseMap

__all__ = ["expected_tracks", "track_clearance_m", "nearest_in_direction"]

_EPS = 1e-9


def nearest_in_direction(warehouse: WarehouseMap, node_id: str, heading: str) -> str | None:
    """The closest node straight ahead of ``node_id`` on ``heading``, if any."""
    origin = warehouse.node(node_id)
    dx, dy = HEADING_VECTORS[heading]
    best: tuple[float, str] | None = None
    for other in warehouse.nodes.values():
        if other.id == node_id:
            continue
        ox, oy = other.x_m - origin.x_m, other.y_m - origin.y_m
        along = ox * dx + oy * dy
        across = ox * dy - oy * dx
        ahead = along > _EPS and abs(across) <= _EPS
        if ahead and (best is None or along < best[0]):
            best = (along, other.id)
    return best[1] if best else None


def expected_tracks(warehouse: WarehouseMap) -> set[frozenset[str]]:
    """Every nearest-neighbour pair on an axis whose segment clears all obstacles."""
    half = warehouse.track_width_m / 2
    out: set[frozenset[str]] = set()
    for node_id in warehouse.nodes:
        for heading in ("north", "east"):
            other_id = nearest_in_direction(warehouse, node_id, heading)
            if other_id is None:
                continue
            a, b = warehouse.node(node_id), warehouse.node(other_id)
            if not any(
                segment_hits_rect(a.x_m, a.y_m, b.x_m, b.y_m, o, half) for o in warehouse.obstacles
            ):
                out.add(frozenset((node_id, other_id)))
    return out


def track_clearance_m(warehouse: WarehouseMap) -> dict[tuple[str, str], float]:
    """For each track, the free distance from its centre line to the nearest obstacle."""
    out: dict[tuple[str, str], float] = {}
    for track in warehouse.tracks:
        a, b = warehouse.node(track.a), warehouse.node(track.b)
        lo_x, hi_x = min(a.x_m, b.x_m), max(a.x_m, b.x_m)
        lo_y, hi_y = min(a.y_m, b.y_m), max(a.y_m, b.y_m)
        best = float("inf")
        for o in warehouse.obstacles:
            gx = max(o.min_x_m - hi_x, lo_x - o.max_x_m, 0.0)
            gy = max(o.min_y_m - hi_y, lo_y - o.max_y_m, 0.0)
            best = min(best, (gx * gx + gy * gy) ** 0.5)
        out[(track.a, track.b)] = best
    return out
