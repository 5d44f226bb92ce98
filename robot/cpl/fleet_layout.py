"""The fleet's warehouse as the coordinator and the robots reason about it: homes, ramp, shelves, distances.

Every robot's home is the node it starts on.  No route may pass through
another robot's home (docs/fleet.md, "No deadlock"), so each robot routes
with the tracks around the other homes avoided; the distances used for
offers and for joint planning are the lengths of those routes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache

from warehouse_maps import WarehouseMap

from ..errors import FleetError, NoRouteError
from ..lpl.routing import route
from ..world.truck import ramp_places, shelf_places

__all__ = ["FleetLayout"]


@dataclass(frozen=True, eq=False)   # compared (and cached) by identity
class FleetLayout:
    """A map and the robots of one fleet on it."""

    map: WarehouseMap
    robots: tuple[str, ...]
    homes: dict[str, str] = field(init=False)
    ramp: tuple[str, ...] = field(init=False)
    shelves: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        if not self.robots:
            raise FleetError("expected at least one robot in the fleet, found none")
        homes: dict[str, str] = {}
        for robot in self.robots:
            try:
                homes[robot] = self.map.robot(robot).node
            except KeyError:
                raise FleetError(
                    f"map {self.map.name!r}: expected a robot among {[r.id for r in self.map.robots]}, found {robot}"
                ) from None
        object.__setattr__(self, "homes", homes)
        object.__setattr__(self, "ramp", tuple(ramp_places(self.map)))
        object.__setattr__(self, "shelves", tuple(shelf_places(self.map)))

    @classmethod
    def of(cls, warehouse: WarehouseMap, count: int) -> FleetLayout:
        """The first ``count`` robots of the map."""
        ids = [r.id for r in warehouse.robots]
        if not 1 <= count <= len(ids):
            raise FleetError(f"map {warehouse.name!r}: expected 1 to {len(ids)} robots (it has that many homes), "
                             f"found {count}")
        return cls(warehouse, tuple(ids[:count]))

    def avoid(self, robot: str | None) -> frozenset[frozenset[str]]:
        """The tracks ``robot`` must keep off: every track touching another robot's home (all homes for None)."""
        return _avoid(self, robot)

    def avoid_for(self, robot: str | None, start: str, goal: str) -> frozenset[frozenset[str]]:
        """``avoid(robot)``, except the tracks a route must use because it starts or ends at a home."""
        blocked = self.avoid(robot)
        if robot is None:
            ends = {start, goal}
            blocked = frozenset(t for t in blocked if not t & ends)
        return blocked

    def distance_m(self, start: str, goal: str, robot: str | None = None) -> float:
        """Track length of ``robot``'s route from ``start`` to ``goal``; FleetError when there is none."""
        return _distance(self, start, goal, robot)

    def distance_dm(self, start: str, goal: str, robot: str | None = None) -> int:
        """The same in whole decimetres (the joint planner's unit)."""
        return round(self.distance_m(start, goal, robot) * 10)

    def nearest_shelf(self, source: str, free: Iterable[str]) -> str | None:
        """The free shelf place nearest ``source`` by track length; ties to the first in natural order."""
        candidates = [s for s in self.shelves if s in set(free)]
        if not candidates:
            return None
        return min(candidates, key=lambda s: (self.distance_dm(source, s), self.shelves.index(s)))

    def trip_m(self, robot: str, at: str, source: str, target: str) -> float:
        """A delivery's length for ``robot`` standing on ``at``: to ``source``, to ``target``, home."""
        home = self.homes[robot]
        return (self.distance_m(at, source, robot) + self.distance_m(source, target, robot)
                + self.distance_m(target, home, robot))


@lru_cache(maxsize=64)
def _avoid(layout: FleetLayout, robot: str | None) -> frozenset[frozenset[str]]:
    others = {home for r, home in layout.homes.items() if r != robot}
    return frozenset(frozenset((t.a, t.b)) for t in layout.map.tracks if t.a in others or t.b in others)


@lru_cache(maxsize=4096)
def _distance(layout: FleetLayout, start: str, goal: str, robot: str | None) -> float:
    try:
        return route(layout.map, start, goal, None, layout.avoid_for(robot, start, goal)).length_m
    except NoRouteError as exc:
        raise FleetError(f"no route from {start} to {goal} for {robot or 'any robot'} that keeps off the "
                         f"other robots' homes: {exc}") from exc
