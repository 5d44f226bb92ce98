"""The simulated Khepera III: drive, encoders, range sensors, gripper, noise, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import warehouse_maps as wm
from robot.errors import UnknownNodeError
from robot.world import NoiseConfig, Rect, RobotInterface, World, WorldConfig
from robot.world.khepera import (
    BODY_RADIUS_M,
    ENCODER_COUNTS_PER_TURN,
    TOP_SPEED_MPS,
    WHEEL_DIAMETER_M,
)
from robot.world.sensors import ground_positions


@pytest.fixture(scope="module")
def forklift() -> wm.WarehouseMap:
    return wm.load_map("forklift")


def _run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / world.config.dt_s)):
        world.step()


def test_starts_on_the_map_start_pose(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, "robot1")
    pose = world.pose()
    assert (pose.x_m, pose.y_m) == (0.0, 0.0)
    assert pose.compass == "north"
    assert world.nearest_node() == ("node1", 0.0)


def test_unknown_robot_or_node_is_an_error(forklift: wm.WarehouseMap) -> None:
    with pytest.raises(UnknownNodeError, match="robot id"):
        World(forklift, "robot9")
    with pytest.raises(UnknownNodeError, match="node"):
        World(forklift, start=("node99", "north"))


def test_straight_drive_matches_encoders_and_ramps_up(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, start=("node1", "north"))
    world.interface.set_wheel_speeds(0.1, 0.1)
    world.step()
    assert world.robot.wheel_mps[0] < 0.1            # the motor ramp, not a jump
    _run(world, 2.0)
    y = world.pose().y_m
    left, right = world.interface.encoders()
    travelled = (left + right) / 2 * math.pi * WHEEL_DIAMETER_M / ENCODER_COUNTS_PER_TURN
    assert travelled == pytest.approx(y, abs=0.001)
    assert 0.19 < y < 0.21
    assert world.pose().x_m == pytest.approx(0.0, abs=1e-6)


def test_speed_is_clipped_to_the_khepera_top_speed(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, start=("node1", "north"))
    world.interface.set_wheel_speeds(5.0, 5.0)
    _run(world, 1.0)
    assert max(world.robot.wheel_mps) == pytest.approx(TOP_SPEED_MPS)


def test_opposite_wheels_turn_in_place(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, start=("node2", "north"))
    world.interface.set_wheel_speeds(0.05, -0.05)
    _run(world, 1.0)
    pose = world.pose()
    assert math.hypot(pose.x_m, pose.y_m - 0.5) < 0.001
    assert pose.heading_deg < 90 - 30               # clockwise


def test_a_wall_stops_the_body_while_the_wheels_keep_counting(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, start=("node1", "north"))
    world.add_obstacle("block", Rect(-0.2, 0.15, 0.2, 0.25))
    world.interface.set_wheel_speeds(0.15, 0.15)
    _run(world, 3.0)
    assert world.pose().y_m < 0.15 - BODY_RADIUS_M + 0.005
    left, _ = world.interface.encoders()
    assert left * math.pi * WHEEL_DIAMETER_M / ENCODER_COUNTS_PER_TURN > 0.3


def test_front_range_sensors_see_an_obstacle_at_its_distance(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, start=("node1", "north"))
    robot = world.interface
    assert robot.ir(3) == pytest.approx(0.20)          # nothing within IR range ahead
    world.add_obstacle("probe", Rect(-0.2, 0.165, 0.2, 0.2))
    assert robot.ir(3) == pytest.approx(0.165 - BODY_RADIUS_M, abs=0.012)
    assert robot.ultrasonic(2) == pytest.approx(0.165 - BODY_RADIUS_M, abs=0.001)
    world.remove_obstacle("probe")
    assert robot.ir(3) == pytest.approx(0.20)
    for _ in range(5):                                 # a sonar reading lasts one echo period (50 ms)
        robot.wait_tick()
    assert robot.ultrasonic(2) > 0.5


def test_side_sensors_see_the_ramp_beside_node1(forklift: wm.WarehouseMap) -> None:
    # The ramp's west face is 0.20 m east of node1: right-hand sensors see it.
    robot = World(forklift, start=("node1", "north")).interface
    assert robot.ultrasonic(4) == pytest.approx(0.20 - BODY_RADIUS_M, abs=0.001)
    assert robot.ir(7) == pytest.approx(0.20 - BODY_RADIUS_M, abs=0.001)
    assert len(robot.ir_all()) == 9 and len(robot.ultrasonic_all()) == 5


def _face_box(forklift: wm.WarehouseMap) -> World:
    return World(forklift, start=("node6", "west"))


def test_gripper_grasps_a_box_in_its_jaws_and_carries_it(forklift: wm.WarehouseMap) -> None:
    world = _face_box(forklift)
    robot = world.interface
    start_box = world.box_positions()["block1"]
    robot.set_wheel_speeds(0.03, 0.03)
    while not robot.gripper().object_sensed:
        world.step()
        assert world.time_s < 3
    _run(world, 0.7)
    robot.stop()
    _run(world, 0.2)
    robot.gripper_close()
    assert robot.gripper().fingers == "closing"
    _run(world, 0.5)
    assert robot.gripper().holding and world.held_box() == "block1"
    # a lifted box is invisible to the range sensors and moves with the robot
    robot.set_wheel_speeds(-0.05, -0.05)
    _run(world, 1.0)
    robot.stop()
    _run(world, 0.3)
    bx, by = world.box_positions()["block1"]
    assert bx - start_box[0] > 0.04 and by == pytest.approx(0.5, abs=0.003)
    robot.gripper_open()
    _run(world, 0.5)
    assert not robot.gripper().holding and world.held_box() is None


def test_closing_on_nothing_holds_nothing(forklift: wm.WarehouseMap) -> None:
    world = World(forklift, start=("node6", "north"))
    world.interface.gripper_close()
    _run(world, 0.5)
    g = world.interface.gripper()
    assert g.fingers == "closed" and not g.object_sensed and not g.holding


def test_pushed_box_slides_then_stops_by_floor_friction(forklift: wm.WarehouseMap) -> None:
    world = _face_box(forklift)
    box = world.box("block1")
    box.body.velocity = (-0.3, 0.0)
    _run(world, 1.0)
    assert box.body.velocity.length < 1e-6
    assert 0.80 < box.position[0] < 0.875


def test_same_seed_same_run_different_seed_different_run(forklift: wm.WarehouseMap) -> None:
    def trace(seed: int) -> list[tuple[float, float, float, float]]:
        world = World(forklift, start=("node1", "north"), config=WorldConfig(noise=NoiseConfig.typical(seed)))
        world.interface.set_wheel_speeds(0.1, 0.12)
        _run(world, 1.0)
        return world.trajectory
    assert trace(7) == trace(7)
    assert trace(7) != trace(8)


def test_noise_off_is_exact_and_noise_on_perturbs_readings(forklift: wm.WarehouseMap) -> None:
    quiet_world = World(forklift, start=("node1", "north"))
    quiet = quiet_world.interface
    noisy = World(forklift, start=("node1", "north"), config=WorldConfig(noise=NoiseConfig.typical(1))).interface
    # Without noise a reading is exactly the floor's reflectance under each ground sensor, tick after tick.
    exact = tuple(quiet_world.floor.reflectance(*p) for p in ground_positions(*quiet_world.robot.pose))
    quiet_values = set()
    for _ in range(5):
        quiet_values.add(quiet.ground())
        quiet.wait_tick()
    assert quiet_values == {exact}
    values = set()
    for _ in range(5):
        values.add(noisy.ground())
        noisy.wait_tick()
    assert len(values) == 5
    assert exact not in values


def test_interface_exposes_no_ground_truth(forklift: wm.WarehouseMap) -> None:
    public = {n for n in dir(RobotInterface) if not n.startswith("_")}
    assert public == {
        "dt_s", "time_s", "wait_tick", "ground", "ir", "ir_all", "ultrasonic", "ultrasonic_all",
        "encoders", "gripper", "set_wheel_speeds", "stop", "gripper_close", "gripper_open",
    }


def test_realtime_pacing_sleeps_to_hold_simulated_time_to_wall_time(forklift: wm.WarehouseMap) -> None:
    # A fake clock: pacing asks to sleep exactly until wall time catches up.
    now = [100.0]
    slept: list[float] = []

    def sleep(seconds: float) -> None:
        slept.append(seconds)
        now[0] += seconds

    world = World(forklift, config=WorldConfig(realtime_factor=2.0), clock=lambda: now[0], sleep=sleep)
    _run(world, 1.0)
    assert now[0] == pytest.approx(100.0 + 0.5 - 0.005)   # 1 s simulated at 2x; the first step sets t0
    assert all(s == pytest.approx(0.005) for s in slept)


def test_headless_never_sleeps(forklift: wm.WarehouseMap) -> None:
    def sleep(seconds: float) -> None:
        raise AssertionError("headless stepping must not sleep")
    world = World(forklift, sleep=sleep)
    _run(world, 1.0)
    assert world.time_s == pytest.approx(1.0)


def test_render_draws_the_trajectory(forklift: wm.WarehouseMap, tmp_path: Path) -> None:
    pytest.importorskip("PIL")
    from PIL import Image

    from robot.world.render import TRAJECTORY_RGB, render_png

    world = World(forklift, start=("node3", "east"))
    world.interface.set_wheel_speeds(0.2, 0.2)
    _run(world, 1.5)
    out = render_png(world, tmp_path / "scene.png", px_per_m=200)
    image = Image.open(out).convert("RGB")
    # the trajectory runs east along y = 1.0 from x = 0; min x of the scene is -0.45 - margin 0.05
    y_px = round((1.95 + 0.05 - 1.0) * 200)
    along = {image.getpixel((round((x_m + 0.5) * 200), y_px + dy)) for x_m in (0.02, 0.05, 0.08, 0.22, 0.25)
             for dy in (-1, 0, 1)}
    assert TRAJECTORY_RGB in along
