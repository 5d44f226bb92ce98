"""The BBL queue runner: events, order, failure reporting, misuse."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from robot.bbl import (
    POB_NAMES,
    POBS,
    BehaviourLayer,
    Event,
    FailureReason,
    PobFailed,
    PobStarted,
    PobSucceeded,
    QueueFinished,
    QueueStarted,
    canonical_name,
)
from robot.errors import PobFailedError, QueueBusyError, UnknownPobError
from robot.world import World


@pytest.fixture
def world() -> World:
    return World(wm.load_map("forklift"), "robot1")


def test_one_list_of_names_for_the_bbl_and_the_lpl() -> None:
    import robot.lpl
    from robot.bbl import names

    # Every POB class is keyed by its own name, in the order of the one list.
    assert tuple(POBS) == POB_NAMES == names.POB_NAMES
    assert all(cls.name == name for name, cls in POBS.items())
    assert robot.lpl.POB_NAMES is names.POB_NAMES


def test_names_are_normalised_from_the_papers_spelling() -> None:
    assert canonical_name("FOLLOW LINE") == "FOLLOW_LINE"
    assert canonical_name("put down") == "PUTDOWN"
    assert canonical_name("Turn_Right") == "TURN_RIGHT"
    with pytest.raises(UnknownPobError, match="expected a POB name among .* found 'JUMP'"):
        canonical_name("JUMP")


def test_unknown_name_is_rejected_before_anything_runs(world: World) -> None:
    bbl = BehaviourLayer(world.interface)
    with pytest.raises(UnknownPobError):
        bbl.submit(["FOLLOW_LINE", "FLY"])
    assert not bbl.busy and world.steps == 0


def test_queue_events_in_order(world: World) -> None:
    seen: list[Event] = []
    bbl = BehaviourLayer(world.interface, listener=seen.append)
    result = bbl.run(["FOLLOW LINE", "FOLLOW LINE", "TURN RIGHT"])
    assert result.ok and result.executed == ("FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT")
    kinds = [type(e).__name__ for e in seen]
    assert kinds == ["QueueStarted", "PobStarted", "PobSucceeded", "PobStarted", "PobSucceeded",
                     "PobStarted", "PobSucceeded", "QueueFinished"]
    assert list(result.events) == seen
    starts = [e for e in seen if isinstance(e, PobStarted)]
    assert [(e.index, e.total) for e in starts] == [(0, 3), (1, 3), (2, 3)]
    times = [e.time_s for e in seen]
    assert times == sorted(times)
    done = [e for e in seen if isinstance(e, PobSucceeded)]
    assert all(e.duration_s > 0.5 for e in done)
    assert result.duration_s == pytest.approx(world.time_s)
    assert world.nearest_node()[0] == "node3" and world.pose().compass == "east"


def test_stepwise_driving_and_busy_guard(world: World) -> None:
    bbl = BehaviourLayer(world.interface)
    bbl.submit(["FOLLOW_LINE"])
    assert bbl.busy
    with pytest.raises(QueueBusyError):
        bbl.submit(["TURN_LEFT"])
    first = bbl.tick()
    assert [type(e) for e in first] == [QueueStarted, PobStarted] and bbl.current == "FOLLOW_LINE"
    events: list[Event] = []
    for _ in range(2000):
        events.extend(bbl.tick())
        if not bbl.busy:
            break
    assert isinstance(events[-1], QueueFinished) and events[-1].ok
    assert world.nearest_node()[0] == "node2"


def test_failure_ends_the_queue_and_is_reported(world: World) -> None:
    bbl = BehaviourLayer(world.interface)
    result = bbl.run(["FOLLOW_LINE", "PUTDOWN", "FOLLOW_LINE"])   # PUTDOWN with an empty gripper
    assert not result.ok and result.executed == ("FOLLOW_LINE",)
    assert result.failed_pob == "PUTDOWN"
    assert result.failure is not None and result.failure.reason is FailureReason.NOT_APPLICABLE
    failed = [e for e in result.events if isinstance(e, PobFailed)]
    assert len(failed) == 1 and failed[0].index == 1
    assert isinstance(result.events[-1], QueueFinished) and not result.events[-1].ok
    with pytest.raises(PobFailedError, match="PUTDOWN failed: NOT_APPLICABLE"):
        result.raise_for_failure()
    assert world.nearest_node()[0] == "node2" and not bbl.busy


def test_empty_queue_finishes_at_once(world: World) -> None:
    result = BehaviourLayer(world.interface).run([])
    assert result.ok and result.executed == ()
    assert [type(e) for e in result.events] == [QueueStarted, QueueFinished]


def test_max_time_cancels(world: World) -> None:
    result = BehaviourLayer(world.interface).run(["FOLLOW_LINE"], max_time_s=0.5)
    assert not result.ok and result.failure is not None
    assert result.failure.reason is FailureReason.CANCELLED
