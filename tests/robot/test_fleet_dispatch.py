"""The contract net, round by round: announce to the idle robots, collect offers, award, re-announce."""

from __future__ import annotations

import pytest

from robot.errors import FleetError
from robot.fleet.dispatch import AGING_M_PER_S, Dispatcher


def test_the_lowest_offer_wins_and_the_others_are_in_the_award() -> None:
    d = Dispatcher(["robot1", "robot2", "robot3"])
    task = d.add("box1", "n26", "n25")
    rnd = d.open_round(now_s=10.0)
    assert rnd is not None and rnd.tasks == ("t1",) and rnd.invited == {"robot1", "robot2", "robot3"}
    assert rnd.deadline_s == 12.0
    d.offer("robot1", "t1", 9.0)
    d.offer("robot2", "t1", 7.0)
    for robot in ("robot1", "robot2"):
        d.answered(robot)
    assert d.close_round(now_s=10.5) is None          # robot3 has not answered, the deadline is not up
    d.answered("robot3")                                # it answers without an offer
    [award] = d.close_round(now_s=10.6) or []
    assert (award.task, award.winner, award.cost) == (task, "robot2", 7.0)
    assert award.offers == {"robot1": 9.0, "robot2": 7.0}
    assert task.state == "awarded" and d.idle == {"robot1", "robot3"}


def test_ties_go_to_the_robot_whose_name_sorts_first() -> None:
    d = Dispatcher(["robot2", "robot1"])
    d.add("box1", "n26", "n25")
    d.open_round(0.0)
    d.offer("robot2", "t1", 5.0)
    d.offer("robot1", "t1", 5.0)
    [award] = d.close_round(now_s=5.0) or []           # past the deadline
    assert award.winner == "robot1"


def test_one_task_per_robot_per_round_cheapest_pair_first() -> None:
    d = Dispatcher(["robot1", "robot2"])
    d.add("box1", "n06", "n05")
    d.add("box2", "n26", "n25")
    d.add("box3", "n46", "n45")
    d.open_round(0.0)
    for task, costs in (("t1", (6.0, 8.0)), ("t2", (8.0, 6.0)), ("t3", (5.0, 9.0))):
        d.offer("robot1", task, costs[0])
        d.offer("robot2", task, costs[1])
    d.answered("robot1")
    d.answered("robot2")
    awards = d.close_round(0.1) or []
    # robot1's cheapest is t3 (5.0); then robot2 takes t2 (6.0), t1 waits for the next round.
    assert [(a.task.id, a.winner) for a in awards] == [("t2", "robot2"), ("t3", "robot1")]
    assert d.tasks["t1"].state == "pending" and d.tasks["t1"].taken_back == 0


def test_busy_robots_are_not_asked_and_a_task_waits_for_an_idle_one() -> None:
    d = Dispatcher(["robot1"])
    d.add("box1", "n06", "n05")
    d.open_round(0.0)
    d.offer("robot1", "t1", 3.0)
    d.answered("robot1")
    d.close_round(0.0)
    d.add("box2", "n26", "n25")
    assert d.open_round(1.0) is None                    # nobody idle
    d.done("t1")
    rnd = d.open_round(2.0)
    assert rnd is not None and rnd.tasks == ("t2",) and rnd.invited == {"robot1"}


def test_a_lost_robots_task_is_announced_again() -> None:
    d = Dispatcher(["robot1", "robot2"])
    d.add("box1", "n06", "n05")
    d.open_round(0.0)
    d.offer("robot1", "t1", 3.0)
    d.offer("robot2", "t1", 4.0)
    d.close_round(5.0)
    assert d.tasks["t1"].robot == "robot1"
    assert [t.id for t in d.lost("robot1")] == ["t1"]
    d.hold("t1")                                        # its box is back on the truck
    assert d.open_round(6.0) is None
    d.ready("t1")                                       # ... and on the ramp again
    rnd = d.open_round(7.0)
    assert rnd is not None and rnd.invited == {"robot2"}
    assert d.tasks["t1"].announcements == 2 and d.tasks["t1"].taken_back == 1
    d.offer("robot1", "t1", 0.0)                        # a lost robot's offer counts for nothing
    d.offer("robot2", "t1", 4.0)
    d.answered("robot2")
    [award] = d.close_round(7.1) or []
    assert award.winner == "robot2"


def test_a_failed_task_goes_back_and_bad_costs_are_refused() -> None:
    d = Dispatcher(["robot1"])
    d.add("box1", "n06", "n05")
    d.open_round(0.0)
    with pytest.raises(FleetError, match="expected a cost of zero or more"):
        d.offer("robot1", "t1", float("nan"))
    d.offer("robot1", "t1", 1.0)
    d.close_round(9.0)
    d.failed("t1")
    # The only robot failed it: nobody is left to offer it to.
    assert d.tasks["t1"].state == "abandoned" and d.idle == {"robot1"} and not d.all_done()


def test_a_task_is_never_offered_again_to_the_robot_that_failed_it() -> None:
    d = Dispatcher(["robot1", "robot2"])
    d.add("box1", "n06", "n05")
    d.open_round(0.0)
    d.offer("robot1", "t1", 1.0)
    d.offer("robot2", "t1", 9.0)
    d.close_round(9.0)
    d.failed("t1")
    assert d.tasks["t1"].state == "pending" and d.tasks["t1"].refused_by == {"robot1"}
    d.open_round(10.0)
    d.offer("robot1", "t1", 1.0)
    d.offer("robot2", "t1", 9.0)
    [award] = d.close_round(20.0) or []
    assert award.winner == "robot2"


def test_a_task_that_has_waited_long_wins_over_a_cheaper_new_one() -> None:
    d = Dispatcher(["robot1"])
    d.add("box1", "n46", "n45", now_s=0.0)     # far from robot1: 10 m
    d.add("box2", "n06", "n05", now_s=190.0)   # near: 6 m, but new
    assert AGING_M_PER_S * 200.0 > 10.0 - 6.0  # box1 will have waited long enough to count as the cheaper
    d.open_round(200.0)
    d.offer("robot1", "t1", 10.0)
    d.offer("robot1", "t2", 6.0)
    d.answered("robot1")
    [award] = d.close_round(200.1) or []
    assert (award.task.id, award.cost) == ("t1", 10.0)


def test_a_cancelled_task_is_not_announced_again_when_its_robot_is_lost() -> None:
    d = Dispatcher(["robot1", "robot2"])
    task = d.add("box1", "n06", "n01")
    d.assign(task.id, "robot1")
    d.cancelled(task.id)
    assert d.lost("robot1") == [] and d.tasks[task.id].state == "cancelled"
    assert d.open_round(0.0) is None          # nothing pending: the operator's cancel stands


def test_a_queued_task_is_never_announced_keeps_its_robot_busy_and_is_cancelled_when_withdrawn() -> None:
    d = Dispatcher(["robot1", "robot2"])
    d.add("box1", "n06", "n05")
    running = d.add("-", "-", "-", given=[("GOTO", "ROBOT1", "N03")])
    d.assign(running.id, "robot1")
    queued = d.add("-", "-", "-", given=[("GOTO", "ROBOT1", "N00")])
    d.queue(queued.id, "robot1")
    assert (queued.state, queued.robot) == ("queued", "robot1") and d.idle == {"robot2"}
    rnd = d.open_round(0.0)
    assert rnd is not None and rnd.tasks == ("t1",) and rnd.invited == {"robot2"}     # not t3, not robot1
    d.withdraw(queued.id)
    assert queued.state == "cancelled" and d.idle == {"robot2"}      # robot1 is still busy with t2
    with pytest.raises(FleetError, match="expected t3 queued, found it cancelled"):
        d.withdraw(queued.id)
    with pytest.raises(FleetError, match="found t1, the contract net's"):
        d.queue("t1", "robot1")


def test_a_lost_robots_given_tasks_fail_with_it_and_only_the_contract_nets_go_back() -> None:
    d = Dispatcher(["robot1", "robot2"])
    won = d.add("box1", "n06", "n05")
    d.assign(won.id, "robot1")
    queued = d.add("-", "-", "-", given=[("GOTO", "ROBOT1", "N00")])
    d.queue(queued.id, "robot1")
    back = d.lost("robot1")
    assert back == [won] and won.state == "pending" and won.taken_back == 1
    assert queued.state == "failed"
