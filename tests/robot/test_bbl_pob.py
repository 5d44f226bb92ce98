"""The POB lifecycle (py_trees style), ticked by hand with scripted behaviours."""

from __future__ import annotations

import pytest

import warehouse_maps as wm
from robot.bbl import FailureReason, Pob, PobFailure, Status
from robot.world import RobotInterface, World


@pytest.fixture
def robot() -> RobotInterface:
    return World(wm.load_map("forklift")).interface


class Scripted(Pob):
    """Returns the scripted statuses one per tick and records every hook call."""

    name = "SCRIPTED"
    timeout_s = 1.0

    def __init__(self, robot: RobotInterface, script: list[Status], *, active: bool = True,
                 fail_at: int | None = None) -> None:
        super().__init__(robot)
        self.script = list(script)
        self.active = active
        self.fail_at = fail_at
        self.calls: list[str] = []
        self.ticks = 0

    def setup(self) -> None:
        self.calls.append("setup")

    def activation(self) -> PobFailure | None:
        self.calls.append("activation")
        return None if self.active else PobFailure(FailureReason.NOT_APPLICABLE, "scripted inactive")

    def initialise(self) -> None:
        self.calls.append("initialise")

    def failure(self) -> PobFailure | None:
        self.calls.append("failure")
        if self.fail_at is not None and self.ticks == self.fail_at:
            return PobFailure(FailureReason.BLOCKED, "scripted failure condition")
        return None

    def update(self) -> Status:
        self.calls.append("update")
        self.ticks += 1
        status = self.script.pop(0)
        if status is Status.FAILURE:
            return self.fail(FailureReason.LINE_LOST, "scripted update failure")
        return status

    def terminate(self, status: Status) -> None:
        self.calls.append(f"terminate:{status.value}")
        super().terminate(status)


def _tick(pob: Pob, robot: RobotInterface) -> Status:
    status = pob.tick()
    robot.wait_tick()
    return status


def test_runs_then_succeeds_with_every_hook_in_order(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.RUNNING, Status.RUNNING, Status.SUCCESS])
    assert pob.status is Status.INVALID
    assert _tick(pob, robot) is Status.RUNNING
    assert pob.calls == ["setup", "activation", "initialise", "failure", "update"]
    assert _tick(pob, robot) is Status.RUNNING
    assert _tick(pob, robot) is Status.SUCCESS
    assert pob.calls[-3:] == ["failure", "update", "terminate:SUCCESS"]
    assert pob.failure_info is None
    # finished: further ticks change nothing and call no hook
    n = len(pob.calls)
    assert _tick(pob, robot) is Status.SUCCESS and len(pob.calls) == n


def test_false_activation_condition_fails_without_initialise(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.SUCCESS], active=False)
    assert _tick(pob, robot) is Status.FAILURE
    assert pob.calls == ["setup", "activation", "terminate:FAILURE"]
    assert pob.failure_info is not None and pob.failure_info.reason is FailureReason.NOT_APPLICABLE


def test_failure_condition_is_checked_every_tick_before_update(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.RUNNING] * 5, fail_at=2)
    statuses = [_tick(pob, robot) for _ in range(3)]
    assert statuses == [Status.RUNNING, Status.RUNNING, Status.FAILURE]
    assert pob.calls.count("update") == 2
    assert pob.calls[-2:] == ["failure", "terminate:FAILURE"]
    assert pob.failure_info == PobFailure(FailureReason.BLOCKED, "scripted failure condition")


def test_update_failure_carries_its_reason(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.RUNNING, Status.FAILURE])
    assert [_tick(pob, robot) for _ in range(2)] == [Status.RUNNING, Status.FAILURE]
    assert pob.failure_info is not None
    assert str(pob.failure_info) == "line lost: scripted update failure"


def test_timeout_on_the_robot_clock(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.RUNNING] * 200)
    statuses = [_tick(pob, robot) for _ in range(120)]
    assert Status.FAILURE in statuses
    assert pob.failure_info is not None and pob.failure_info.reason is FailureReason.TIMEOUT
    assert statuses.index(Status.FAILURE) == pytest.approx(1.0 / robot.dt_s, abs=2)


def test_cancel_terminates_a_running_pob(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.RUNNING] * 3)
    _tick(pob, robot)
    pob.cancel()
    assert pob.status is Status.FAILURE and pob.calls[-1] == "terminate:FAILURE"
    assert pob.failure_info is not None and pob.failure_info.reason is FailureReason.CANCELLED


def test_terminate_stops_the_wheels(robot: RobotInterface) -> None:
    pob = Scripted(robot, [Status.SUCCESS])
    robot.set_wheel_speeds(0.1, 0.1)
    _tick(pob, robot)
    for _ in range(30):
        robot.wait_tick()
    a = robot.encoders()
    robot.wait_tick()
    assert robot.encoders() == a


def test_bbl_modules_reach_the_world_only_through_the_interface() -> None:
    # The BBL may know its robot's specifications (khepera) and its interface;
    # nothing that holds ground truth (World, body, floor, sensors' internals).
    import ast
    from pathlib import Path

    import robot.bbl

    allowed = {"robot.world.interface", "robot.world.khepera"}
    for path in Path(robot.bbl.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("robot.world"):
                assert node.module in allowed, f"{path.name} imports {node.module}"
            if isinstance(node, ast.Import):
                for alias in node.names:
                    assert not alias.name.startswith("robot.world") or alias.name in allowed, path.name
