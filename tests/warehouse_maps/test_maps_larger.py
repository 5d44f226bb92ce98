"""The larger bundled map follows the same rules (the code is not tied to one layout)."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from warehouse_maps.survey import expected_tracks, track_clearance_m


@pytest.fixture(scope="module")
def warehouse() -> wm.WarehouseMap:
    return wm.load_map("warehouse")


def test_bigger_than_the_paper(warehouse: wm.WarehouseMap) -> None:
    forklift = wm.load_map("forklift")
    assert len(warehouse.nodes) > len(forklift.nodes)
    assert len(warehouse.places) > len(forklift.places)
    assert len(warehouse.robots) >= 2


def test_tracks_follow_the_nearest_neighbour_rule(warehouse: wm.WarehouseMap) -> None:
    assert {frozenset((t.a, t.b)) for t in warehouse.tracks} == expected_tracks(warehouse)


def test_clear_of_obstacles(warehouse: wm.WarehouseMap) -> None:
    assert min(track_clearance_m(warehouse).values()) > 0.1


def test_cargo_sits_on_places(warehouse: wm.WarehouseMap) -> None:
    for box in warehouse.cargo:
        assert box.place in warehouse.places


def test_neighbours_are_in_natural_order(warehouse: wm.WarehouseMap) -> None:
    for node_id in warehouse.nodes:
        ns = warehouse.neighbours(node_id)
        digits = "0123456789"
        assert list(ns) == sorted(ns, key=lambda s: (s.rstrip(digits), int(s[len(s.rstrip(digits)):] or -1)))
