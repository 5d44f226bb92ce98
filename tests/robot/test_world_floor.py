"""The floor as the ground sensors see it: tape, node markers, place stubs, erasing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import warehouse_maps as wm
from robot.errors import MapGeometryError
from robot.world import Rect, World
from robot.world.floor import Floor, place_stub_length_m
from robot.world.khepera import FLOOR_REFLECTANCE, NODE_MARKER_HALF_M, TAPE_REFLECTANCE
from robot.world.mapview import floor_plan_of


def _map_file(tmp_path: Path, **overrides: object) -> Path:
    doc: dict[str, object] = {
        "name": "small", "description": "two tracks and one shelf place", "track_width_m": 0.02,
        "nodes": {"n1": [0.0, 0.0], "n2": [0.0, 0.6], "n3": [0.6, 0.6]},
        "tracks": [["n1", "n2"], ["n2", "n3"]],
        "obstacles": [{"id": "shelf", "kind": "shelf", "min": [0.8, 0.4], "max": [0.9, 0.8]}],
        "places": [{"node": "n3", "obstacle": "shelf", "side": "east"}],
        "cargo": [{"id": "box1", "place": "n3"}],
        "robots": [{"id": "r1", "node": "n1", "heading": "north"}],
    }
    doc.update(overrides)
    path = tmp_path / "small.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture
def floor(tmp_path: Path) -> Floor:
    return Floor.from_plan(floor_plan_of(wm.load_map(_map_file(tmp_path))))


def test_line_centre_is_half_black_for_each_sensor_footprint(floor: Floor) -> None:
    # Ground sensors sit 10 mm either side of the centre line; the tape is 20 mm wide.
    assert floor.black_fraction(-0.010, 0.3) == pytest.approx(0.5)
    assert floor.black_fraction(0.010, 0.3) == pytest.approx(0.5)
    assert floor.black_fraction(0.0, 0.3) == pytest.approx(1.0)
    assert floor.black_fraction(0.05, 0.3) == 0.0


def test_node_marker_is_black_where_a_line_alone_is_not(floor: Floor) -> None:
    for dx in (-0.010, 0.010):
        assert floor.black_fraction(dx, 0.6) == pytest.approx(1.0)
    assert floor.black_fraction(NODE_MARKER_HALF_M + 0.006, 0.6 + 0.02) == 0.0


def test_place_stub_runs_from_the_node_towards_the_place_side(floor: Floor) -> None:
    stub = place_stub_length_m()
    assert 0.05 < stub < 0.15
    assert floor.black_fraction(0.6 + stub - 0.01, 0.6) == pytest.approx(1.0)
    assert floor.black_fraction(0.6 + stub + 0.006, 0.6) == 0.0
    # nothing painted on the other sides of n3 (no track south or north)
    assert floor.black_fraction(0.6, 0.6 - 0.06) == 0.0


def test_reflectance_interpolates_floor_and_tape(floor: Floor) -> None:
    assert floor.reflectance(0.3, 0.3) == pytest.approx(FLOOR_REFLECTANCE)
    assert floor.reflectance(0.0, 0.3) == pytest.approx(TAPE_REFLECTANCE)
    assert floor.reflectance(0.010, 0.3) == pytest.approx((FLOOR_REFLECTANCE + TAPE_REFLECTANCE) / 2)


def test_erase_breaks_the_line_and_keeps_the_rest(floor: Floor) -> None:
    floor.erase(Rect(-0.05, 0.25, 0.05, 0.35))
    assert floor.black_fraction(0.0, 0.3) == 0.0
    assert floor.black_fraction(0.0, 0.2) == pytest.approx(1.0)
    assert floor.black_fraction(0.0, 0.4) == pytest.approx(1.0)


def test_paint_adds_tape(floor: Floor) -> None:
    floor.paint(Rect(0.2, 0.2, 0.3, 0.3))
    assert floor.black_fraction(0.25, 0.25) == pytest.approx(1.0)


def test_tracks_shorter_than_two_markers_are_rejected(tmp_path: Path) -> None:
    path = _map_file(tmp_path, nodes={"n1": [0.0, 0.54], "n2": [0.0, 0.6], "n3": [0.6, 0.6]})
    with pytest.raises(MapGeometryError, match="track n1-n2: expected longer"):
        World(wm.load_map(path))


def test_track_wider_than_the_marker_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(MapGeometryError, match="track width"):
        World(wm.load_map(_map_file(tmp_path, track_width_m=0.08)))


def test_box_sits_on_its_place_short_of_the_shelf(tmp_path: Path) -> None:
    world = World(wm.load_map(_map_file(tmp_path)))
    x, y = world.box_positions()["box1"]
    assert y == pytest.approx(0.6)
    assert 0.6 + 0.09 < x < 0.8 - 0.02
    assert world.box_place("box1") == "n3"
