"""The truck's manifest: which boxes come, in which order, to which ramp place.

The fleet's work is the truck's load: ``boxes`` boxes, ``box1`` first, each
put on a ramp place as soon as that place and its node are clear.  The
ramp places are dealt out round-robin in an order shuffled by ``seed``, so
every place gets its share and the run is reproducible from the seed.  The
world process (which plays the truck) and the coordinator (which, planning
jointly, plans for the whole manifest) both work it out from the same map,
count and seed.
"""

from __future__ import annotations

import random

from robot.errors import FleetError
from warehouse_maps import WarehouseMap

__all__ = ["ramp_places", "shelf_places", "manifest"]


def _natural(name: str) -> tuple[str, int, str]:
    stem = name.rstrip("0123456789")
    return (stem, int(name[len(stem):] or -1), name)


def _places_of_kind(warehouse: WarehouseMap, kind: str) -> list[str]:
    kinds = {o.id: o.kind for o in warehouse.obstacles}
    return sorted((p.node for p in warehouse.places.values() if kinds.get(p.obstacle) == kind), key=_natural)


def ramp_places(warehouse: WarehouseMap) -> list[str]:
    """The nodes of the ramp's cargo places, in natural order."""
    return _places_of_kind(warehouse, "ramp")


def shelf_places(warehouse: WarehouseMap) -> list[str]:
    """The nodes of the shelves' cargo places, in natural order."""
    return _places_of_kind(warehouse, "shelf")


def manifest(warehouse: WarehouseMap, boxes: int, seed: int) -> tuple[tuple[str, str], ...]:
    """``((box id, ramp node), ...)`` in arrival order; FleetError when the warehouse cannot take them."""
    ramp = ramp_places(warehouse)
    if not ramp:
        raise FleetError(f"map {warehouse.name!r}: expected a ramp with cargo places for the truck, found none")
    room = len(shelf_places(warehouse))
    if not 1 <= boxes <= room:
        raise FleetError(f"map {warehouse.name!r}: expected 1 to {room} boxes (its free shelf places), found {boxes}")
    order = list(ramp)
    random.Random(seed).shuffle(order)
    return tuple((f"box{i + 1}", order[i % len(order)]) for i in range(boxes))
