"""The BBL's cooperative stop: a queue asked to stop ends when the running POB ends (real physics)."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from robot.bbl import BehaviourLayer, FailureReason, PobStarted, PobSucceeded, QueueFinished
from robot.world import World


@pytest.fixture
def world() -> World:
    return World(wm.load_map("forklift"), "robot1")


def drive_until_started(bbl: BehaviourLayer, index: int) -> list[object]:
    """Tick until the POB at ``index`` has started; every event seen so far."""
    seen: list[object] = []
    while not any(isinstance(e, PobStarted) and e.index == index for e in seen):
        assert bbl.busy
        seen += bbl.tick()
    return seen


def finish(bbl: BehaviourLayer) -> QueueFinished:
    events: list[object] = []
    while bbl.busy:
        events += bbl.tick()
    return next(e for e in events if isinstance(e, QueueFinished))


def test_a_stop_lets_the_running_pob_end_on_its_node_and_starts_no_more(world: World) -> None:
    bbl = BehaviourLayer(world.interface)
    bbl.submit(["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT"])
    drive_until_started(bbl, 0)
    for _ in range(20):  # well inside the first track
        bbl.tick()
    assert world.nearest_node()[1] > 0.02  # between node1 and node2 now
    bbl.request_stop("stopped by a test")
    done = finish(bbl)
    assert not done.ok and done.failed_pob is None
    assert done.failure is not None and done.failure.reason is FailureReason.CANCELLED
    assert done.failure.detail == "stopped by a test"
    assert done.executed == ("FOLLOW_LINE",)
    node, off_m = world.nearest_node()
    assert node == "node2" and off_m < 0.01 and world.pose().compass == "north"


def test_a_stop_never_leaves_the_robot_halfway_through_a_reversal(world: World) -> None:
    # Two right turns are a reversal: the first is a pass-through turn that may end facing no line.
    bbl = BehaviourLayer(world.interface)
    bbl.submit(["FOLLOW_LINE", "TURN_RIGHT", "TURN_RIGHT", "FOLLOW_LINE"])
    drive_until_started(bbl, 1)
    bbl.request_stop("stop mid-reversal")
    done = finish(bbl)
    assert done.executed == ("FOLLOW_LINE", "TURN_RIGHT", "TURN_RIGHT")  # the second half ran, the follow did not
    assert done.failure is not None and done.failure.reason is FailureReason.CANCELLED
    assert world.pose().compass == "south" and world.nearest_node()[0] == "node2"


def test_a_stop_before_the_first_pob_runs_nothing_and_an_idle_bbl_ignores_it(world: World) -> None:
    bbl = BehaviourLayer(world.interface)
    bbl.request_stop("nothing to stop")
    assert not bbl.busy
    bbl.submit(["FOLLOW_LINE"])
    bbl.request_stop("at once")
    done = finish(bbl)
    assert done.executed == () and done.failed_pob is None
    node, off_m = world.nearest_node()
    assert node == "node1" and off_m < 1e-6


def test_the_next_queue_after_a_stop_runs_normally(world: World) -> None:
    bbl = BehaviourLayer(world.interface)
    bbl.submit(["FOLLOW_LINE", "FOLLOW_LINE"])
    drive_until_started(bbl, 0)
    bbl.request_stop("first queue stopped")
    finish(bbl)
    result = bbl.run(["FOLLOW_LINE"])
    assert result.ok and [e.name for e in result.events if isinstance(e, PobSucceeded)] == ["FOLLOW_LINE"]
    assert world.nearest_node()[0] == "node3"
