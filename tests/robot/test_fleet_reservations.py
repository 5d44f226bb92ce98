"""The reservation table, walked request by request (no I/O: the coordinator's rules on their own)."""

from __future__ import annotations

import pytest

from robot.fleet.reservations import Granted, ReservationError, ReservationTable, Waiting, track_key

HOMES = {"robot1": "n00", "robot2": "n60", "robot3": "n06"}


def route(*nodes: str) -> list[str]:
    """The nodes of a route and the tracks between them."""
    return [*nodes, *(track_key(a, b) for a, b in zip(nodes, nodes[1:]))]


def test_track_names_do_not_depend_on_the_direction() -> None:
    assert track_key("n20", "n40") == track_key("n40", "n20") == "n20~n40"


def test_head_on_the_second_robot_waits_until_the_shared_track_is_released() -> None:
    table = ReservationTable(HOMES)
    east = route("n00", "n20", "n40", "n41")
    west = route("n60", "n40", "n20", "n21")
    first = table.request("robot1", east, priority=1, task="t1")
    assert isinstance(first, Granted) and first.resources == frozenset(east)
    second = table.request("robot2", west, priority=2, task="t2")
    assert second == Waiting("robot2", ("robot1",), tuple(sorted({"n20", "n40", "n20~n40"})), "t2")
    assert table.waits_for() == {"robot2": {"robot1"}}
    # robot1 drives: n00 -> n20, then n20 -> n40; robot2 still waits for n40 and the track.
    assert table.release("robot1", ["n00", track_key("n00", "n20")], at="n20") == []
    assert table.release("robot1", ["n20", "n20~n40"], at="n40") == []
    granted = table.release("robot1", ["n40", track_key("n40", "n41")], at="n41")
    assert granted == [Granted("robot2", frozenset(west), "t2")]
    assert table.holds("robot1") == {"n41"} and table.waiting == {}
    assert table.deadlocks == 0


def test_no_request_overtakes_an_earlier_one_it_shares_a_node_with() -> None:
    table = ReservationTable(HOMES)
    table.request("robot1", route("n00", "n01", "n02", "n03"), priority=1)
    b = table.request("robot2", route("n60", "n63", "n03", "n23"), priority=2)   # waits for n03
    assert isinstance(b, Waiting) and b.blocked_by == ("robot1",)
    # robot3's route is free of anything held, but shares n23 with robot2's earlier request.
    c = table.request("robot3", route("n06", "n26", "n23", "n22"), priority=3)
    assert isinstance(c, Waiting) and c.blocked_by == ("robot2",) and "n23" in c.on
    assert table.release_all("robot1", at="n03") == []   # robot1 still stands on n03, which robot2 needs
    granted = table.release_all("robot1", at="n00")         # (and now it is home again)
    assert [g.robot for g in granted] == ["robot2"]
    assert table.waiting.keys() == {"robot3"} and table.holder("n23") == "robot2"


def test_the_earliest_waiting_request_goes_first_once_free() -> None:
    table = ReservationTable(HOMES)
    table.request("robot1", route("n00", "n20", "n40"), priority=1)
    table.request("robot3", route("n06", "n26", "n46", "n40"), priority=5)
    table.request("robot2", route("n60", "n40"), priority=2)
    granted = table.release_all("robot1", at="n00")
    assert [g.robot for g in granted] == ["robot2"]              # robot3 asked later for n40
    assert [g.robot for g in table.release_all("robot2", at="n40")] == []   # robot2 stands on n40
    assert [g.robot for g in table.release_all("robot2", at="n60")] == ["robot3"]


def test_a_route_through_another_robots_home_is_refused() -> None:
    table = ReservationTable(HOMES)
    with pytest.raises(ReservationError, match="n60, robot2's home, in robot1's"):
        table.request("robot1", route("n00", "n20", "n40", "n60", "n61"), priority=1)
    with pytest.raises(ReservationError, match="expected a robot of the fleet"):
        table.request("robot9", route("n00"), priority=1)


def test_a_robot_that_has_gone_frees_everything_it_held() -> None:
    table = ReservationTable(HOMES)
    table.request("robot1", route("n00", "n20", "n40"), priority=1)
    assert isinstance(table.request("robot2", route("n60", "n40", "n41"), priority=2), Waiting)
    assert table.drop("robot1") == [Granted("robot2", frozenset(route("n60", "n40", "n41")), "")]
    assert table.holder("n00") is None


def test_a_new_request_replaces_the_robots_old_reservation() -> None:
    table = ReservationTable(HOMES)
    table.request("robot1", route("n00", "n20", "n40"), priority=1)
    table.release("robot1", ["n00", "n00~n20"], at="n20")
    table.request("robot1", route("n20", "n21", "n22"), priority=1)
    assert table.holds("robot1") == frozenset(route("n20", "n21", "n22"))
    assert table.holder("n40") is None


def test_a_cycle_of_waits_is_counted_as_a_deadlock() -> None:
    """Robots standing away from home, each on the other's way: what the argument rules out, seen."""
    table = ReservationTable(HOMES)
    table.release_all("robot1", at="n23")
    table.release_all("robot2", at="n43")
    assert isinstance(table.request("robot1", route("n23", "n43", "n44"), priority=1), Waiting)
    assert isinstance(table.request("robot2", route("n43", "n23", "n22"), priority=2), Waiting)
    assert table.deadlocks == 1 and table.cycles == [("robot2", "robot1")]
    assert table.snapshot()["waiting"] == {"robot1": {"blocked_by": ["robot2"], "task": ""},
                                           "robot2": {"blocked_by": ["robot1"], "task": ""}}
