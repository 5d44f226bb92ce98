"""The forklift map is the paper's warehouse (Fig. 5) and fits Fig. 9's routes."""

from __future__ import annotations

from collections import Counter

import pytest

import warehouse_maps as wm
from warehouse_maps.survey import expected_tracks, track_clearance_m

KHEPERA_RADIUS_M = 0.065  # body about 130 mm across (K-Team user manual)


@pytest.fixture(scope="module")
def forklift() -> wm.WarehouseMap:
    return wm.load_map("forklift")


def test_bundled_maps_are_listed() -> None:
    names = wm.available_maps()
    assert "forklift" in names
    assert len(names) >= 2


def test_four_shelves_of_two_places_and_a_ramp_of_four(forklift: wm.WarehouseMap) -> None:
    per_obstacle = Counter(place.obstacle for place in forklift.places.values())
    kinds = {o.id: o.kind for o in forklift.obstacles}
    shelves = {oid: n for oid, n in per_obstacle.items() if kinds[oid] == "shelf"}
    ramps = {oid: n for oid, n in per_obstacle.items() if kinds[oid] == "ramp"}
    assert sorted(shelves.values()) == [2, 2, 2, 2]
    assert list(ramps.values()) == [4]
    assert sum(1 for o in forklift.obstacles if o.kind == "shelf") == 4


def test_tracks_join_nearest_neighbours_not_crossing_obstacles(forklift: wm.WarehouseMap) -> None:
    listed = {frozenset((t.a, t.b)) for t in forklift.tracks}
    assert listed == expected_tracks(forklift)


def test_every_node_is_a_place_or_a_turn(forklift: wm.WarehouseMap) -> None:
    for node_id in forklift.nodes:
        if node_id in forklift.places:
            continue
        headings = {forklift.heading_between(node_id, n) for n in forklift.neighbours(node_id)}
        # Not a place: the robot must be able to change direction there.
        assert len(headings) >= 2 and headings not in ({"north", "south"}, {"east", "west"}), node_id


def test_robot_body_clears_every_obstacle_along_every_track(forklift: wm.WarehouseMap) -> None:
    for track, clearance in track_clearance_m(forklift).items():
        assert clearance > KHEPERA_RADIUS_M + 0.05, track


def test_paper_start_and_cargo(forklift: wm.WarehouseMap) -> None:
    start = forklift.robot("robot1")
    assert (start.node, start.heading) == ("node1", "north")
    assert forklift.cargo_at_start() == {"block1": "node6"}
    assert forklift.place_at("node6") is not None and forklift.place_at("node6").side == "west"
    assert forklift.place_at("node11") is not None and forklift.place_at("node11").side == "south"
    assert "node11" not in forklift.cargo_at_start().values()  # (free node11)


def test_shortcuts_are_blocked(forklift: wm.WarehouseMap) -> None:
    assert "node11" not in forklift.neighbours("node3")  # shelf1 between them
    assert "node6" not in forklift.neighbours("node2")  # the ramp between them
    assert "node7" not in forklift.neighbours("node1")  # no way along the bottom


def test_fig9_grid_geometry(forklift: wm.WarehouseMap) -> None:
    d = forklift.distance_m("node1", "node2")
    expected = {
        "node1": (0, 0), "node2": (0, 1), "node3": (0, 2), "node4": (1, 2),
        "node5": (2, 2), "node6": (2, 1), "node11": (0, 3),
    }
    origin = forklift.node("node1")
    for node_id, (gx, gy) in expected.items():
        node = forklift.node(node_id)
        assert node.x_m - origin.x_m == pytest.approx(gx * d)
        assert node.y_m - origin.y_m == pytest.approx(gy * d)
    assert 0.4 <= d <= 0.5


def test_places_leave_room_for_a_box(forklift: wm.WarehouseMap) -> None:
    from warehouse_maps.geometry import ray_gap_to_rect

    for place in forklift.places.values():
        node = forklift.node(place.node)
        dx, dy = wm.HEADING_VECTORS[place.side]
        gap = ray_gap_to_rect(node.x_m, node.y_m, dx, dy, forklift.obstacle(place.obstacle))
        assert gap is not None and gap >= KHEPERA_RADIUS_M + 0.05, place
