"""POBs on the forklift map, through the physics: every track, every turn, cargo, failures, Fig. 9.

Tolerances (stated once, used everywhere):
  * FOLLOW_LINE ends within ARRIVAL_TOLERANCE_M of the target node's centre,
    heading within HEADING_TOLERANCE_DEG of the track's direction;
  * a turn ends within HEADING_TOLERANCE_DEG of the compass heading 90 degrees on.
Noise runs use ``NoiseConfig.typical(seed)`` (3 % ground noise, 3 % slip per
step, 1 % wheel-diameter error, 3 mm range noise).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

import warehouse_maps as wm
from robot.bbl import (
    BehaviourLayer,
    Event,
    FailureReason,
    QueueFinished,
    ReactiveResume,
    ReactiveStop,
)
from robot.bbl.status import Status
from robot.bbl.turn import TurnLeft
from robot.world import NoiseConfig, Rect, World, WorldConfig

ARRIVAL_TOLERANCE_M = 0.005
HEADING_TOLERANCE_DEG = 3.0
SEEDS = (1, 2, 3)
HEADINGS = ("north", "east", "south", "west")   # clockwise
# Fig. 9 of the paper, in its own spelling.
FIG9_PAPER = ["FOLLOW LINE", "FOLLOW LINE", "TURN RIGHT", "FOLLOW LINE", "FOLLOW LINE", "TURN RIGHT",
              "FOLLOW LINE", "TURN RIGHT", "PICKUP", "TURN RIGHT", "FOLLOW LINE", "TURN LEFT",
              "FOLLOW LINE", "TURN RIGHT", "FOLLOW LINE", "TURN LEFT", "FOLLOW LINE", "TURN LEFT", "PUT DOWN"]
# The same 19 POBs as docs/design.md ("The paper's example") spells them.
FIG9_DESIGN = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT",
               "FOLLOW_LINE", "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT",
               "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]

FORKLIFT = wm.load_map("forklift")
DIRECTED_TRACKS = [(t.a, t.b) for t in FORKLIFT.tracks] + [(t.b, t.a) for t in FORKLIFT.tracks]


def _world(start: tuple[str, str], seed: int | None = None, **kw: bool) -> World:
    noise = NoiseConfig.off() if seed is None else NoiseConfig.typical(seed)
    return World(FORKLIFT, start=start, config=WorldConfig(noise=noise, **kw))


def _heading_error_deg(world: World, heading: str) -> float:
    return abs(math.degrees(world.pose().heading_error_rad(heading)))


def _at(world: World, node: str) -> bool:
    """The robot stands on ``node``, within the arrival tolerance."""
    nearest, dist = world.nearest_node()
    return nearest == node and dist <= ARRIVAL_TOLERANCE_M


def _line_towards(node: str, heading: str) -> bool:
    place = FORKLIFT.place_at(node)
    return (any(FORKLIFT.heading_between(node, n) == heading for n in FORKLIFT.neighbours(node))
            or (place is not None and place.side == heading))


def _assert_follow(a: str, b: str, seed: int | None) -> None:
    heading = FORKLIFT.heading_between(a, b)
    world = _world((a, heading), seed)
    result = BehaviourLayer(world.interface).run(["FOLLOW_LINE"])
    assert result.ok, f"{a}->{b} seed {seed}: {result.failure}"
    node, dist = world.nearest_node()
    assert node == b and dist <= ARRIVAL_TOLERANCE_M, f"{a}->{b} seed {seed}: at {node}, {dist * 1000:.1f} mm off"
    assert _heading_error_deg(world, heading) <= HEADING_TOLERANCE_DEG


@pytest.mark.parametrize(("a", "b"), DIRECTED_TRACKS, ids=[f"{a}-{b}" for a, b in DIRECTED_TRACKS])
def test_follow_line_along_every_track_both_ways(a: str, b: str) -> None:
    _assert_follow(a, b, None)


@pytest.mark.parametrize("seed", SEEDS)
def test_follow_line_every_track_with_noise(seed: int) -> None:
    for a, b in DIRECTED_TRACKS:
        _assert_follow(a, b, seed)


TURN_CASES = [(n, h, pob) for n in FORKLIFT.nodes for h in HEADINGS for pob in ("TURN_LEFT", "TURN_RIGHT")]


@pytest.mark.parametrize("seed", (None, *SEEDS))
def test_turns_at_every_node_align_with_a_line_or_fail_for_want_of_one(seed: int | None) -> None:
    for node, heading, pob in TURN_CASES:
        step = 1 if pob == "TURN_RIGHT" else -1
        target = HEADINGS[(HEADINGS.index(heading) + step) % 4]
        world = _world((node, heading), seed)
        result = BehaviourLayer(world.interface).run([pob])
        case = f"{pob} at {node} from {heading} (seed {seed})"
        if _line_towards(node, target):
            assert result.ok, f"{case}: {result.failure}"
            assert _heading_error_deg(world, target) <= HEADING_TOLERANCE_DEG, case
            assert world.nearest_node()[1] <= ARRIVAL_TOLERANCE_M, case
        else:
            assert result.failure is not None and result.failure.reason is FailureReason.NO_LINE_FOUND, case


@pytest.mark.parametrize("seed", (None, *SEEDS))
def test_reversal_passes_through_a_heading_without_a_line(seed: int | None) -> None:
    # node4 has no line to the south: a lone TURN_RIGHT from east fails there (above),
    # but as the first half of the LPL's reversal (two right turns) it passes through.
    world = _world(("node4", "east"), seed)
    result = BehaviourLayer(world.interface).run(["TURN_RIGHT", "TURN_RIGHT", "FOLLOW_LINE"])
    assert result.ok, result.failure
    assert _at(world, "node3")
    assert _heading_error_deg(world, "west") <= HEADING_TOLERANCE_DEG


@pytest.mark.parametrize("seed", (None, *SEEDS))
def test_pickup_lifts_the_real_box_and_carries_it(seed: int | None) -> None:
    world = _world(("node6", "west"), seed)
    before = world.box_positions()["block1"]
    result = BehaviourLayer(world.interface).run(["PICKUP"])
    assert result.ok, result.failure
    assert world.held_box() == "block1" and world.interface.gripper().holding
    node, dist = world.nearest_node()
    assert node == "node6" and dist <= ARRIVAL_TOLERANCE_M
    # carried: the box body moves with the robot to node5
    result = BehaviourLayer(world.interface).run(["TURN_RIGHT", "FOLLOW_LINE"])
    assert result.ok, result.failure
    bx, by = world.box_positions()["block1"]
    assert math.hypot(bx - before[0], by - before[1]) > 0.4
    assert math.hypot(bx - 1.0, by - 1.0) < 0.12


def _with_cargo(*boxes: tuple[str, str]) -> wm.WarehouseMap:
    """The forklift map with other boxes on other places (``(box, place)`` pairs)."""
    return dataclasses.replace(FORKLIFT, cargo=tuple(wm.Cargo(box, place) for box, place in boxes))


@pytest.mark.parametrize("seed", (None, *SEEDS))
@pytest.mark.parametrize("carrying", (False, True), ids=("empty", "carrying"))
def test_follow_line_into_a_node_whose_occupied_place_lies_straight_ahead(carrying: bool, seed: int | None) -> None:
    """node6 -> node5 heading north: node5's place (shelf2, north side) holds block2.

    The box sits on the place beyond the node: the robot stops on the node
    before it, so the reactive stop must not fire -- also when it carries
    block1, whose lifted body rides over floor cargo.
    """
    cargo = (("block1", "node6"), ("block2", "node5")) if carrying else (("block2", "node5"),)
    world = World(_with_cargo(*cargo), start=("node6", "west" if carrying else "north"),
                  config=WorldConfig(noise=NoiseConfig.off() if seed is None else NoiseConfig.typical(seed)))
    block2 = world.box_positions()["block2"]
    events: list[Event] = []
    pobs = ["PICKUP", "TURN_RIGHT", "FOLLOW_LINE"] if carrying else ["FOLLOW_LINE"]
    result = BehaviourLayer(world.interface, listener=events.append).run(pobs)
    assert result.ok, f"{result.failed_pob}: {result.failure}"
    assert not any(isinstance(e, ReactiveStop) for e in events)
    assert _at(world, "node5") and _heading_error_deg(world, "north") <= HEADING_TOLERANCE_DEG
    assert world.held_box() == ("block1" if carrying else None)
    bx, by = world.box_positions()["block2"]
    assert math.hypot(bx - block2[0], by - block2[1]) < 1e-3    # not pushed
    assert world.box_place("block2") == "node5"


@pytest.mark.parametrize("seed", (None, *SEEDS))
def test_putdown_leaves_the_box_on_another_place(seed: int | None) -> None:
    world = _world(("node6", "west"), seed)
    result = BehaviourLayer(world.interface).run(["PICKUP", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "PUTDOWN"])
    assert result.ok, result.failure
    assert world.held_box() is None and not world.interface.gripper().holding
    assert world.box_place("block1") == "node7"
    assert _at(world, "node7")


@pytest.mark.parametrize("seed", (None, *SEEDS))
def test_fig9_pobs_end_at_node11_facing_south_with_block1_on_its_place(seed: int | None) -> None:
    world = World(FORKLIFT, "robot1", config=WorldConfig(
        noise=NoiseConfig.off() if seed is None else NoiseConfig.typical(seed)))
    start = world.pose()
    assert world.nearest_node()[0] == "node1" and start.compass == "north"
    result = BehaviourLayer(world.interface).run(FIG9_PAPER)
    assert result.ok, f"{result.failed_pob}: {result.failure}"
    assert list(result.executed) == FIG9_DESIGN
    node, dist = world.nearest_node()
    assert node == "node11" and dist <= ARRIVAL_TOLERANCE_M
    assert world.pose().compass == "south"
    assert _heading_error_deg(world, "south") <= HEADING_TOLERANCE_DEG
    assert world.box_place("block1") == "node11"
    assert world.held_box() is None


# --- failures with their reasons ----------------------------------------------------
def test_broken_line_makes_follow_line_fail_line_lost() -> None:
    world = _world(("node1", "north"))
    world.floor.erase(Rect(-0.05, 0.20, 0.05, 0.32))
    result = BehaviourLayer(world.interface).run(["FOLLOW_LINE", "FOLLOW_LINE"])
    assert result.failed_pob == "FOLLOW_LINE" and result.executed == ()
    assert result.failure is not None and result.failure.reason is FailureReason.LINE_LOST
    assert "expected black tape" in result.failure.detail
    sensors_y = world.pose().y_m + 0.06             # ground sensors are 60 mm ahead of the axle
    assert 0.20 < sensors_y < 0.32                  # stopped over the gap, not at node2


def test_small_gap_is_bridged() -> None:
    world = _world(("node1", "north"))
    world.floor.erase(Rect(-0.05, 0.25, 0.05, 0.27))
    assert BehaviourLayer(world.interface).run(["FOLLOW_LINE"]).ok
    assert world.nearest_node()[0] == "node2"


def test_missing_box_makes_pickup_fail_no_box_in_reach() -> None:
    world = _world(("node6", "west"), with_cargo=False)
    result = BehaviourLayer(world.interface).run(["PICKUP"])
    assert result.failure is not None and result.failure.reason is FailureReason.NO_BOX_IN_REACH
    node, dist = world.nearest_node()
    assert node == "node6" and dist <= ARRIVAL_TOLERANCE_M       # backed off to the node first
    assert not world.interface.gripper().holding


def test_box_taken_away_mid_run_is_noticed() -> None:
    world = _world(("node1", "north"))
    world.remove_box("block1")
    result = BehaviourLayer(world.interface).run(FIG9_DESIGN)
    assert result.failed_pob == "PICKUP" and len(result.executed) == 8
    assert result.failure is not None and result.failure.reason is FailureReason.NO_BOX_IN_REACH


def test_blocked_track_makes_follow_line_fail_blocked_without_touching() -> None:
    world = _world(("node1", "north"))
    world.add_obstacle("crate", Rect(-0.05, 0.30, 0.05, 0.34))
    events: list[Event] = []
    result = BehaviourLayer(world.interface, listener=events.append).run(["FOLLOW_LINE"])
    assert result.failure is not None and result.failure.reason is FailureReason.BLOCKED
    assert any(isinstance(e, ReactiveStop) for e in events)
    front = world.pose().y_m + 0.065
    assert 0.30 - 0.06 < front < 0.30 - 0.005


def test_reactive_stop_resumes_when_the_track_clears() -> None:
    world = _world(("node1", "north"))
    world.add_obstacle("person", Rect(-0.05, 0.30, 0.05, 0.34))
    bbl = BehaviourLayer(world.interface)
    bbl.submit(["FOLLOW_LINE"])
    events: list[Event] = []
    while not any(isinstance(e, ReactiveStop) for e in events):
        events.extend(bbl.tick())
        assert world.time_s < 5
    stopped_at = world.time_s
    while world.time_s < stopped_at + 1.5:
        events.extend(bbl.tick())
    assert bbl.busy and world.pose().y_m < 0.30       # still waiting
    world.remove_obstacle("person")
    while bbl.busy:
        events.extend(bbl.tick())
        assert world.time_s < 20
    assert any(isinstance(e, ReactiveResume) for e in events)
    final = events[-1]
    assert isinstance(final, QueueFinished) and final.ok
    assert _at(world, "node2")


def test_putdown_where_there_is_no_place_fails_place_not_found() -> None:
    world = _world(("node6", "west"))
    result = BehaviourLayer(world.interface).run(["PICKUP", "TURN_RIGHT", "PUTDOWN"])
    assert result.failed_pob == "PUTDOWN"
    assert result.failure is not None and result.failure.reason is FailureReason.PLACE_NOT_FOUND
    assert world.held_box() == "block1"


def test_pickup_while_holding_is_not_applicable() -> None:
    world = _world(("node6", "west"))
    result = BehaviourLayer(world.interface).run(["PICKUP", "PICKUP"])
    assert result.executed == ("PICKUP",)
    assert result.failure is not None and result.failure.reason is FailureReason.NOT_APPLICABLE


def test_turn_towards_no_line_fails() -> None:
    world = _world(("node1", "north"))
    result = BehaviourLayer(world.interface).run(["TURN_LEFT"])
    assert result.failure is not None and result.failure.reason is FailureReason.NO_LINE_FOUND
    assert "expected a line within" in result.failure.detail


@pytest.mark.parametrize("seed", (None, *SEEDS))
def test_a_turn_built_as_pass_through_stops_at_ninety_degrees_where_there_is_no_line(seed: int | None) -> None:
    # node1 has no line to the west: the same turn that fails above succeeds when
    # built with find_line=False, ending by its encoders on the new heading.
    world = _world(("node1", "north"), seed)
    turn = TurnLeft(world.interface, find_line=False)
    status = Status.RUNNING
    while status is Status.RUNNING and world.time_s < turn.timeout_s:
        status = turn.tick()
        world.interface.wait_tick()
    assert status is Status.SUCCESS, turn.failure_info
    assert _heading_error_deg(world, "west") <= HEADING_TOLERANCE_DEG
    assert _at(world, "node1")
