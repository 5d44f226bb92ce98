"""Routing on the warehouse's track graph.

The LPL holds "plans for moving from one node to another" (paper, Sec. 4):
here they are computed, not stored.  A route is the shortest path by track
length; ties are broken first by fewer turns (each turn is a POB and a
chance to lose the line), then by the natural order of node names, so the
same question always gets the same answer.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

from warehouse_maps import WarehouseMap

from ..errors import NoRouteError
from .heading import turns_between

__all__ = ["Route", "MapIndex", "route", "count_shortest_paths"]


@dataclass(frozen=True)
class Route:
    """A path of nodes from its first to its last element."""

    nodes: tuple[str, ...]
    length_m: float
    turns: int

    @property
    def hops(self) -> tuple[tuple[str, str], ...]:
        return tuple(zip(self.nodes, self.nodes[1:]))


class MapIndex:
    """Case-insensitive node lookup: plans say NODE6, the map says node6."""

    def __init__(self, warehouse: WarehouseMap) -> None:
        self.map = warehouse
        self._by_upper = {node_id.upper(): node_id for node_id in warehouse.nodes}

    def node_id(self, symbol: str) -> str:
        """The map's spelling of ``symbol``; NoRouteError when it is not a node."""
        try:
            return self._by_upper[symbol.upper()]
        except KeyError:
            raise NoRouteError(
                f"map {self.map.name!r}: expected a node such as {next(iter(self.map.nodes))}, found {symbol!r}"
            ) from None

    def has_node(self, symbol: str) -> bool:
        return symbol.upper() in self._by_upper


def _mm(length_m: float) -> int:
    # Integer millimetres: equal-length paths must compare equal exactly.
    return round(length_m * 1000)


def _natural(name: str) -> tuple[str, int, str]:
    stem = name.rstrip("0123456789")
    digits = name[len(stem):]
    return (stem, int(digits) if digits else -1, name)


def route(
    warehouse: WarehouseMap,
    start: str,
    goal: str,
    heading: str | None = None,
    avoid: frozenset[frozenset[str]] = frozenset(),
) -> Route:
    """The route from ``start`` to ``goal`` (map spellings), starting on ``heading``.

    ``avoid`` holds tracks (as two-node sets) the robot found blocked.

    Dijkstra over (node, heading) states: the number of turns depends on the
    way the robot faces when it arrives, so the heading is part of the state.
    """
    warehouse.node(start)
    warehouse.node(goal)
    if start == goal:
        return Route((start,), 0.0, 0)
    # Entries: (length_mm, turns, natural path key, path, heading on arrival).
    Entry = tuple[int, int, tuple[tuple[str, int, str], ...], tuple[str, ...], str | None]
    frontier: list[Entry] = [(0, 0, (_natural(start),), (start,), heading)]
    settled: set[tuple[str, str | None]] = set()
    while frontier:
        length, turns, key, path, facing = heapq.heappop(frontier)
        here = path[-1]
        if (here, facing) in settled:
            continue
        settled.add((here, facing))
        if here == goal:
            return Route(path, length / 1000, turns)
        for nxt in warehouse.neighbours(here):
            if nxt in path or (avoid and frozenset((here, nxt)) in avoid):
                continue
            towards = warehouse.heading_between(here, nxt)
            extra = 0 if facing is None else len(turns_between(facing, towards))
            heapq.heappush(
                frontier,
                (
                    length + _mm(warehouse.distance_m(here, nxt)),
                    turns + extra,
                    key + (_natural(nxt),),
                    path + (nxt,),
                    towards,
                ),
            )
    raise NoRouteError(f"map {warehouse.name!r}: expected a track path from {start} to {goal}, found none")


def count_shortest_paths(warehouse: WarehouseMap, start: str, goal: str) -> int:
    """How many distinct paths share the minimum track length (turns ignored).

    Used to check that a map's routes do not depend on tie-breaking.
    """
    dist: dict[str, int] = {start: 0}
    ways: dict[str, int] = {start: 1}
    frontier: list[tuple[int, str]] = [(0, start)]
    done: set[str] = set()
    while frontier:
        d, here = heapq.heappop(frontier)
        if here in done:
            continue
        done.add(here)
        for nxt in warehouse.neighbours(here):
            nd = d + _mm(warehouse.distance_m(here, nxt))
            if nd < dist.get(nxt, 1 << 62):
                dist[nxt] = nd
                ways[nxt] = ways[here]
                heapq.heappush(frontier, (nd, nxt))
            elif nd == dist[nxt]:
                ways[nxt] += ways[here]
    return ways.get(goal, 0)
