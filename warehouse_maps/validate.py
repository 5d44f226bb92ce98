"""Checks that a parsed map is one a robot can really drive.

The loader builds the model; this module decides whether it makes sense:
tracks straight, axis-aligned and clear of obstacles, no node left without a
track, every cargo place facing its shelf or ramp, the graph in one piece.
Each fault raises its own MapError subclass naming the map and the fault.
"""

from __future__ import annotations

from .errors import (
    DanglingNodeError,
    DisconnectedMapError,
    ObstructedNodeError,
    PlaceError,
    TrackBlockedError,
    TrackGeometryError,
    UnknownReferenceError,
)
from .geometry import point_in_rect, ray_gap_to_rect, segment_hits_rect
from .model import HEADING_VECTORS, WarehouseMap

__all__ = ["validate_map", "MAX_PLACE_GAP_M", "MIN_NODE_ROOM_M"]

#: How far a shelf face may be from its place's node: a Khepera III (130 mm)
#: with its gripper reaches a box a little ahead; farther is a map mistake.
MAX_PLACE_GAP_M = 0.5

#: Room a robot needs straight ahead of a node along every axis: a Khepera III
#: standing on the node, carrying a box in its gripper, reaches 0.11 m ahead.
#: The robot's line follower relies on this to stop on a node whatever lies
#: beyond it (a box on the place is fine: the carried box rides over it).
MIN_NODE_ROOM_M = 0.15

_EPS = 1e-9


def validate_map(warehouse: WarehouseMap) -> None:
    """Raise the first MapError found in ``warehouse``; return None when sound."""
    src = warehouse.source or warehouse.name
    _check_references(warehouse, src)
    _check_nodes_clear(warehouse, src)
    _check_tracks(warehouse, src)
    _check_dangling(warehouse, src)
    _check_places(warehouse, src)
    _check_node_room(warehouse, src)
    _check_connected(warehouse, src)


def _check_references(warehouse: WarehouseMap, src: str) -> None:
    obstacle_ids = {o.id for o in warehouse.obstacles}
    for track in warehouse.tracks:
        for end in (track.a, track.b):
            if end not in warehouse.nodes:
                raise UnknownReferenceError(src, f"track {track.a}-{track.b} names unknown node {end!r}")
    for place in warehouse.places.values():
        if place.node not in warehouse.nodes:
            raise UnknownReferenceError(src, f"place names unknown node {place.node!r}")
        if place.obstacle not in obstacle_ids:
            raise UnknownReferenceError(
                src, f"place at {place.node} names unknown obstacle {place.obstacle!r}"
            )
    occupied: dict[str, str] = {}
    for box in warehouse.cargo:
        if box.place not in warehouse.places:
            raise UnknownReferenceError(
                src, f"cargo {box.id} sits on {box.place!r}, which is not a cargo place"
            )
        if box.place in occupied:
            raise UnknownReferenceError(
                src, f"cargo {box.id} and {occupied[box.place]} both sit on place {box.place}"
            )
        occupied[box.place] = box.id
    for robot in warehouse.robots:
        if robot.node not in warehouse.nodes:
            raise UnknownReferenceError(src, f"robot {robot.id} starts on unknown node {robot.node!r}")


def _check_nodes_clear(warehouse: WarehouseMap, src: str) -> None:
    seen: dict[tuple[float, float], str] = {}
    for node in warehouse.nodes.values():
        key = (round(node.x_m, 6), round(node.y_m, 6))
        if key in seen:
            raise ObstructedNodeError(src, f"nodes {seen[key]} and {node.id} are at the same point {key}")
        seen[key] = node.id
        for obstacle in warehouse.obstacles:
            if point_in_rect(node.x_m, node.y_m, obstacle):
                raise ObstructedNodeError(src, f"node {node.id} lies inside {obstacle.kind} {obstacle.id}")


def _check_tracks(warehouse: WarehouseMap, src: str) -> None:
    half = warehouse.track_width_m / 2
    for track in warehouse.tracks:
        a, b = warehouse.nodes[track.a], warehouse.nodes[track.b]
        if track.a == track.b:
            raise TrackGeometryError(src, f"track {track.a}-{track.b} joins a node to itself")
        dx, dy = b.x_m - a.x_m, b.y_m - a.y_m
        if abs(dx) > _EPS and abs(dy) > _EPS:
            raise TrackGeometryError(
                src,
                f"track {track.a}-{track.b} is diagonal (dx={dx:.3f} m, dy={dy:.3f} m); "
                "expected an axis-aligned segment",
            )
        for node in warehouse.nodes.values():
            if node.id in (track.a, track.b):
                continue
            if _on_segment(node.x_m, node.y_m, a.x_m, a.y_m, b.x_m, b.y_m):
                raise TrackGeometryError(
                    src,
                    f"track {track.a}-{track.b} passes through node {node.id}; "
                    f"expected two tracks {track.a}-{node.id} and {node.id}-{track.b}",
                )
        for obstacle in warehouse.obstacles:
            if segment_hits_rect(a.x_m, a.y_m, b.x_m, b.y_m, obstacle, half):
                raise TrackBlockedError(
                    src, f"track {track.a}-{track.b} crosses {obstacle.kind} {obstacle.id}"
                )


def _on_segment(px: float, py: float, x1: float, y1: float, x2: float, y2: float) -> bool:
    if abs(x1 - x2) <= _EPS:
        return abs(px - x1) <= _EPS and min(y1, y2) - _EPS <= py <= max(y1, y2) + _EPS
    return abs(py - y1) <= _EPS and min(x1, x2) - _EPS <= px <= max(x1, x2) + _EPS


def _check_dangling(warehouse: WarehouseMap, src: str) -> None:
    if len(warehouse.nodes) < 2:
        return
    for node_id in warehouse.nodes:
        if not warehouse.neighbours(node_id):
            raise DanglingNodeError(src, f"node {node_id} has no track to any other node")


def _check_places(warehouse: WarehouseMap, src: str) -> None:
    for place in warehouse.places.values():
        node = warehouse.nodes[place.node]
        obstacle = warehouse.obstacle(place.obstacle)
        if obstacle.kind == "wall":
            raise PlaceError(src, f"place at {place.node} faces wall {obstacle.id}; expected a shelf or ramp")
        dx, dy = HEADING_VECTORS[place.side]
        gap = ray_gap_to_rect(node.x_m, node.y_m, dx, dy, obstacle)
        if gap is None:
            raise PlaceError(
                src,
                f"place at {place.node}: facing {place.side} does not face {obstacle.kind} "
                f"{obstacle.id}; expected the {obstacle.kind} straight ahead on that side",
            )
        if gap > MAX_PLACE_GAP_M:
            raise PlaceError(
                src,
                f"place at {place.node}: {obstacle.id} is {gap:.3f} m away facing {place.side}; "
                f"expected at most {MAX_PLACE_GAP_M} m",
            )
        for other in warehouse.obstacles:
            if other.id == obstacle.id:
                continue
            other_gap = ray_gap_to_rect(node.x_m, node.y_m, dx, dy, other)
            if other_gap is not None and other_gap < gap:
                raise PlaceError(
                    src, f"place at {place.node}: {other.id} stands between the node and {obstacle.id}"
                )


def _check_node_room(warehouse: WarehouseMap, src: str) -> None:
    for node in warehouse.nodes.values():
        for side, (dx, dy) in HEADING_VECTORS.items():
            for obstacle in warehouse.obstacles:
                gap = ray_gap_to_rect(node.x_m, node.y_m, dx, dy, obstacle)
                if gap is not None and gap < MIN_NODE_ROOM_M:
                    raise ObstructedNodeError(
                        src,
                        f"node {node.id}: {obstacle.kind} {obstacle.id} is {gap:.3f} m away facing {side}; "
                        f"expected at least {MIN_NODE_ROOM_M} m of room for a robot carrying a box",
                    )


def _check_connected(warehouse: WarehouseMap, src: str) -> None:
    if not warehouse.nodes:
        return
    start = min(warehouse.nodes)
    seen = {start}
    frontier = [start]
    while frontier:
        current = frontier.pop()
        for nxt in warehouse.neighbours(current):
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    missing = sorted(set(warehouse.nodes) - seen)
    if missing:
        raise DisconnectedMapError(
            src, f"nodes {', '.join(missing)} cannot be reached from {start} along the tracks"
        )
