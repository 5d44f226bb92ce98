"""Every bundled map is drivable: each track both ways, each box picked up and put back."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from robot.bbl import BehaviourLayer
from robot.world import World

ARRIVAL_TOLERANCE_M = 0.005


@pytest.mark.parametrize("name", wm.available_maps())
def test_every_track_both_ways(name: str) -> None:
    m = wm.load_map(name)
    for track in m.tracks:
        for a, b in ((track.a, track.b), (track.b, track.a)):
            world = World(m, start=(a, m.heading_between(a, b)))
            result = BehaviourLayer(world.interface).run(["FOLLOW_LINE"])
            assert result.ok, f"{name} {a}->{b}: {result.failure}"
            node, dist = world.nearest_node()
            assert node == b and dist <= ARRIVAL_TOLERANCE_M, f"{name} {a}->{b}: {node} {dist}"


@pytest.mark.parametrize("name", wm.available_maps())
def test_every_box_can_be_picked_up_and_put_back(name: str) -> None:
    m = wm.load_map(name)
    for box in m.cargo:
        place = m.place_at(box.place)
        assert place is not None
        world = World(m, start=(box.place, place.side))
        result = BehaviourLayer(world.interface).run(["PICKUP"])
        assert result.ok and world.held_box() == box.id, f"{name} {box.id}: {result.failure}"
        result = BehaviourLayer(world.interface).run(["PUTDOWN"])
        assert result.ok, f"{name} {box.id}: {result.failure}"
        assert world.box_place(box.id) == box.place and world.held_box() is None
