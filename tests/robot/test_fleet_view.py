"""What a person watching the fleet sees: the fleet's map and table, plain lines, and the paths drawn."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import pytest

import warehouse_maps as wm
from robot.fleet.hub import FleetHub
from robot.fleet.view import LiveFleetView, PlainFleetView, fleet_map
from robot.world import WorldConfig
from robot.world.fleet_render import ROBOT_COLOURS, fleet_drawing, render_fleet_png
from robot.world.fleet_world import FleetWorld

WAREHOUSE = wm.load_map("warehouse")
ROBOTS = ["robot1", "robot2"]


def coordinator_state() -> dict[str, Any]:
    return {
        "reservations": {"held": {"robot1": ["n00", "n01", "n02"], "robot2": ["n60"]}, "waiting": {}},
        "robots": {
            "robot1": {"status": {"at": "n01", "heading": "north", "step": 1, "steps": 5, "pob": "FOLLOW_LINE",
                                  "doing": ["!move", "robot1", "n00", "n06"]}, "task": "t2", "tasks_done": 0},
            "robot2": {"status": {"at": "n60", "heading": "north", "waiting": ["robot1"]}, "task": "t3",
                       "tasks_done": 1},
        },
    }


def hub() -> FleetHub:
    h = FleetHub(coordinator_state, lambda: ["(INFORM :sender robot1 :action STATUS)"])
    h.on_world({"type": "box", "box": "box1", "place": "n06"})
    h.on_world({"type": "snapshot", "time_s": 12.5, "contacts": 0,
                "robots": {"robot1": {"x": 0.0, "y": 0.5, "heading_deg": 90.0, "load": None},
                           "robot2": {"x": 3.0, "y": 0.0, "heading_deg": 90.0, "load": None}}})
    h.note(12.5, "robot2 waits for robot1 (n02)")
    return h


def test_the_map_shows_every_robot_by_its_number_and_the_boxes() -> None:
    lines = fleet_map(WAREHOUSE, hub().snapshot(), ROBOTS)
    text = "\n".join(lines)
    assert text.count("1") == 1 and text.count("2") == 1 and "B" in text
    bottom = lines[-1]
    assert bottom.rstrip().endswith("2")       # robot2 at n60, the south-east corner
    assert "1" in lines[-3]                    # robot1 on n01, one row of nodes up the west aisle


def test_the_live_panel_lists_each_robot_its_nodes_pob_and_wait() -> None:
    from rich.console import Console

    view = LiveFleetView(hub(), WAREHOUSE, ROBOTS, "fleet of 2")
    view.console = Console(file=io.StringIO(), width=120, record=True)
    view.console.print(view._render())
    out = view.console.export_text()
    assert "fleet of 2" in out and "12.5 s simulated" in out
    assert "n00 n01 n02" in out and "FOLLOW_LINE" in out and "1/5 !move robot1 n00 n06" in out
    assert "waits for robot1" in out
    assert "robot2 waits for robot1 (n02)" in out


def test_plain_lines_carry_the_simulated_time() -> None:
    stream = io.StringIO()
    PlainFleetView(stream).line(3.25, "t1 awarded to robot2")
    assert stream.getvalue() == "[   3.25 s] t1 awarded to robot2\n"


def test_a_slow_subscriber_keeps_only_the_newest_snapshots() -> None:
    h = hub()
    queue = h.subscribe(size=2)
    for t in (1.0, 2.0, 3.0):
        h.on_world({"type": "snapshot", "time_s": t, "robots": {}, "contacts": 0})
    assert [queue.get_nowait()["time_s"] for _ in range(2)] == [2.0, 3.0]


def test_every_robots_path_is_drawn_in_its_own_colour(tmp_path: Path) -> None:
    pytest.importorskip("PIL", reason="reading the PNG back needs Pillow (the test extra)")
    from PIL import Image

    world = FleetWorld(WAREHOUSE, ROBOTS, WorldConfig(with_cargo=False))
    for m in world.members.values():
        m.body.set_wheel_speeds(0.2, 0.2)      # both straight north up their aisles
    for _ in range(400):
        world.step()
    out = render_fleet_png(world, tmp_path / "fleet.png", px_per_m=100)
    picture = fleet_drawing(world, px_per_m=100)
    image = Image.open(out).convert("RGB")
    assert (image.width, image.height) == (picture.scene.width, picture.scene.height)
    # robot1's colour lies on the west aisle, robot2's on the east one (in the scene, above the legend).
    width, rows = image.width, range(picture.scene.scene_height)
    green = [x for x in range(width) for y in rows if image.getpixel((x, y)) == ROBOT_COLOURS[0][1]]
    blue = [x for x in range(width) for y in rows if image.getpixel((x, y)) == ROBOT_COLOURS[1][1]]
    assert green and blue
    assert max(green) < width / 2 < min(blue)
    legend = [e.label.text for e in picture.scene.legend]
    assert legend[:2] == ["robot1 (green)", "robot2 (blue)"] and "shelf" in legend
    assert not any("path driven" in text for text in legend)    # the one-robot legend is not the fleet's


def test_the_pictures_title_gives_the_runs_simulated_time_not_the_worlds_later_clock() -> None:
    world = FleetWorld(WAREHOUSE, ROBOTS, WorldConfig(with_cargo=False))
    for _ in range(50):
        world.step()              # the world's clock runs on while the robots shut down after the last box
    run_time = world.time_s / 2
    titles = [label.text for label in fleet_drawing(world, px_per_m=50, time_s=run_time).scene.labels
              if label.role == "title"]
    assert titles == [f"{WAREHOUSE.name}: 2 robots, {run_time:.1f} s simulated"]
    assert f"{run_time:.1f}" != f"{world.time_s:.1f}"
