"""Several robots in one pymunk space: they see and bump into each other; the truck and the operator."""

from __future__ import annotations

import math

import pytest

import warehouse_maps as wm
from robot.errors import FleetError
from robot.world import World, WorldConfig
from robot.world.fleet_world import FleetWorld
from robot.world.interface import IR_FRONT, US_FRONT
from robot.world.khepera import BODY_RADIUS_M, IR_RANGE_M
from robot.world.truck import manifest, ramp_places, shelf_places
from robot.world.wire import ALWAYS_MEASURED

WAREHOUSE = wm.load_map("warehouse")
EMPTY = WorldConfig(with_cargo=False)


def _run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / world.config.dt_s)):
        world.step()


def _facing(gap_nodes: tuple[str, str] = ("n20", "n40")) -> FleetWorld:
    """robot1 on the first node facing east, robot2 on the second facing west: one track between them."""
    a, b = gap_nodes
    return FleetWorld(WAREHOUSE, ["robot1", "robot2"], EMPTY, starts={"robot1": (a, "east"), "robot2": (b, "west")})


def test_robots_see_each_other_and_a_lone_robot_sees_nothing_there() -> None:
    world = _facing()
    r1 = world.members["robot1"]
    ranges = world.measure(r1, ALWAYS_MEASURED)
    # robot2's body is 1 m away: beyond the IR, within the sonar.
    assert ranges[IR_FRONT[0]] == IR_RANGE_M
    assert ranges[9 + US_FRONT] == pytest.approx(1.0 - 2 * BODY_RADIUS_M, abs=0.002)
    lone = World(WAREHOUSE, start=("n20", "east"), config=EMPTY)
    assert lone.interface.ultrasonic(US_FRONT) > 1.5   # nothing in the way to the east wall


def test_driving_into_each_other_is_counted_once_as_a_contact() -> None:
    world = _facing()
    for m in world.members.values():
        m.body.set_wheel_speeds(0.2, 0.2)
    _run(world, 2.0)
    assert world.contacts == []
    ranges = world.measure(world.members["robot1"], ALWAYS_MEASURED)
    assert ranges[IR_FRONT[0]] < 0.2                    # the IR sees robot2 before they touch
    _run(world, 2.0)
    assert len(world.contacts) == 1 and world.contacts[0].robots == ("robot1", "robot2")
    assert {"type": "contact", "time_s": pytest.approx(world.contacts[0].time_s), "robots": ["robot1", "robot2"]} \
        in world.drain_events()
    x1, x2 = world.members["robot1"].body.pose[0], world.members["robot2"].body.pose[0]
    assert x2 - x1 >= 2 * BODY_RADIUS_M - 0.005       # bodies push back: no overlap


def test_a_robot_never_sees_its_own_body() -> None:
    world = FleetWorld(WAREHOUSE, ["robot1", "robot2", "robot3", "robot4"], EMPTY)
    for m in world.members.values():
        ranges = world.measure(m, (1 << 14) - 1)
        assert min(ranges) > 0.05   # on the south aisle, 1 m apart: nothing touching any sensor


def test_the_truck_fills_each_ramp_place_and_refills_it_once_clear() -> None:
    boxes = manifest(WAREHOUSE, 6, seed=3)
    assert [node for _b, node in boxes[:4]] and {node for _b, node in boxes[:4]} == set(ramp_places(WAREHOUSE))
    world = FleetWorld(WAREHOUSE, ["robot1"], EMPTY, boxes)
    arrived = [e for e in world.drain_events() if e.get("arrived")]
    assert [(e["box"], e["place"]) for e in arrived] == list(boxes[:4])
    fifth_box, its_place = boxes[4]
    first = next(b for b, n in boxes[:4] if n == its_place)
    world.remove_box(first)            # taken from the ramp (by hand, here)
    world.resting.pop(first)
    world.survey()
    assert [(e["box"], e["place"]) for e in world.drain_events()] == [(fifth_box, its_place)]
    assert world.resting[fifth_box] == its_place


def test_the_truck_waits_while_a_robot_stands_on_the_place() -> None:
    boxes = (("box1", "n26"), ("box2", "n26"))
    world = FleetWorld(WAREHOUSE, ["robot1"], EMPTY, boxes, starts={"robot1": ("n26", "north")})
    assert world.resting == {} and list(world.truck["n26"]) == ["box1", "box2"]   # the robot stands there
    world.members["robot1"].body.body.position = (1.0, 2.0)   # gone down the aisle
    world.members["robot1"].body.after_step()
    world.survey()
    assert world.resting["box1"] == "n26"


def test_the_operator_lifts_a_lost_robot_and_returns_its_box_to_the_truck() -> None:
    boxes = (("box1", "n26"), ("box2", "n26"))
    world = FleetWorld(WAREHOUSE, ["robot1", "robot2"], EMPTY, boxes,
                       starts={"robot1": ("n26", "west"), "robot2": ("n46", "west")})
    r1 = world.members["robot1"]
    assert world.boxes == []   # robot1 stands on n26: the truck waits
    # robot1 steps off; box1 arrives; robot1 takes it by hand (the box put into its jaws, fingers closed).
    world.members["robot1"].body.body.position = (1.0, 2.5)
    r1.body.after_step()
    world.survey()
    box1 = world.box("box1")
    x, y, a = r1.body.pose
    box1.body.position = (x + 0.09 * math.cos(a), y + 0.09 * math.sin(a))
    r1.gripper.close()
    _run(world, 0.5)
    assert r1.gripper.held is box1
    world.lift_off("robot1")
    assert r1.lost_at_s is not None and "box1" not in [b.id for b in world.boxes]
    assert [e["type"] for e in world.drain_events()][-1] == "robot-lost"
    assert list(world.truck["n26"]) == ["box1", "box2"]   # first in the queue again
    world.survey()
    assert world.resting["box1"] == "n26"
    # robot2 drives west through where robot1 was: nothing left to bump into.
    world.members["robot2"].body.set_wheel_speeds(0.2, 0.2)
    _run(world, 6.0)
    assert world.contacts == [] and world.members["robot2"].body.pose[0] < 1.0


def test_manifest_checks_the_room_on_the_shelves() -> None:
    assert len(shelf_places(WAREHOUSE)) == 16
    assert manifest(WAREHOUSE, 5, seed=1) == manifest(WAREHOUSE, 5, seed=1)
    assert manifest(WAREHOUSE, 5, seed=1) != manifest(WAREHOUSE, 5, seed=2)
    with pytest.raises(FleetError, match="expected 1 to 16 boxes"):
        manifest(WAREHOUSE, 17, seed=1)
    with pytest.raises(FleetError, match="distinct robot ids"):
        FleetWorld(WAREHOUSE, ["robot1", "robot1"], EMPTY)
