"""What a rendered picture shows, checked on its geometry (robot.world.drawing), not on its pixels.

The world is the one the paper's job leaves behind: a real job, planned on
board, driven in the pymunk physics.  Its path goes 1-2-3-4-5-6, picks
block1 up, and comes back 6-5-4 before going up to 10 and 11: the
stretches 4-5 and 5-6 are driven out and back.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence
from pathlib import Path

import pytest

from robot.agent import AgentConfig, RobotAgent
from robot.world import World
from robot.world.drawing import (
    ARROW_MIN_LEG_PX,
    LANE_SPACING_PX,
    PATH_WIDTH_PX,
    Box,
    Drawing,
    Leg,
    draw_world,
    path_legs,
)
from robot.world.raster import Canvas
from robot.world.render import paint, render_png

Point = tuple[float, float]


@pytest.fixture(scope="module")
def world() -> World:
    async def job() -> World:
        agent = RobotAgent(AgentConfig(onboard_fallback=True))
        await agent.start()
        try:
            assert (await agent.run_job([("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")])).report.ok
        finally:
            await agent.close()
        return agent.world

    return asyncio.run(job())


@pytest.fixture(scope="module")
def drawing(world: World) -> Drawing:
    return draw_world(world)


def node_px(world: World, drawing: Drawing, node: str) -> Point:
    """A node's pixel: the start marker sits on node1, where the job starts, and the scale is 400 px per metre."""
    x, y = world.plan.nodes[node]
    start_x, start_y = world.plan.nodes["node1"]
    start = next(m for m in drawing.markers if m.kind == "start").centre   # the job starts on node1
    px_per_m = 400.0
    return start[0] + (x - start_x) * px_per_m, start[1] - (y - start_y) * px_per_m


def distance_to_polyline(p: Point, points: Sequence[Point]) -> float:
    best = math.inf
    for (ax, ay), (bx, by) in zip(points, points[1:]):
        dx, dy = bx - ax, by - ay
        t = 0.0 if dx == dy == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.dist(p, (ax + t * dx, ay + t * dy)))
    return best


def legs_over(drawing: Drawing, a: Point, b: Point) -> list[Leg]:
    """The legs that run along the stretch a-b (within a lane or two of it) for most of its length."""
    length = math.dist(a, b)
    ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
    found = []
    for leg in drawing.legs:
        side = [abs(ux * (y - a[1]) - uy * (x - a[0])) for x, y in leg.points]
        along = [ux * (x - a[0]) + uy * (y - a[1]) for x, y in leg.points]
        covered = min(length, max(along)) - max(0.0, min(along))
        if max(side) <= 2 * LANE_SPACING_PX and covered >= 0.8 * length:
            found.append(leg)
    return found


def test_every_leg_long_enough_has_arrows_on_it_pointing_the_way_it_was_driven(drawing: Drawing) -> None:
    long_legs = [leg for leg in drawing.legs if leg.length_px >= ARROW_MIN_LEG_PX]
    assert len(long_legs) == 7  # 1-3, 3-5, 5-6, 6-5, 5-4, 4-10, 10-11 (the pickup's and putdown's are short)
    for leg in long_legs:
        on_it = [a for a in drawing.arrows if distance_to_polyline(a.tip, leg.points) < 1.0
                 and a.direction[0] * leg.direction[0] + a.direction[1] * leg.direction[1] > 0.99]
        assert on_it, f"no arrow along the leg from sample {leg.first_sample} to {leg.last_sample}"
    for arrow in drawing.arrows:
        assert any(distance_to_polyline(arrow.tip, leg.points) < 1.0 for leg in drawing.legs)
    first = drawing.legs[0]   # node1 to node3, north: up the picture
    assert first.direction == pytest.approx((0.0, -1.0), abs=0.01)


@pytest.mark.parametrize(("a", "b"), [("node4", "node5"), ("node5", "node6")])
def test_a_stretch_driven_out_and_back_is_two_separate_lines(world: World, drawing: Drawing, a: str,
                                                              b: str) -> None:
    pa, pb = node_px(world, drawing, a), node_px(world, drawing, b)
    out, back = legs_over(drawing, pa, pb)
    assert out.direction[0] * back.direction[0] + out.direction[1] * back.direction[1] < -0.99  # opposite ways
    assert (out.lane, back.lane, out.lanes) == (0, 1, 2)
    assert abs(out.offset_px - back.offset_px) == pytest.approx(LANE_SPACING_PX)
    # Every point of one line keeps clear of the other, line widths included.
    gap = min(distance_to_polyline(p, back.points) for p in out.points)
    assert gap >= LANE_SPACING_PX - 1 > 2 * PATH_WIDTH_PX


def test_a_stretch_driven_once_stays_on_its_tape(world: World, drawing: Drawing) -> None:
    for a, b in [("node1", "node3"), ("node4", "node10"), ("node10", "node11")]:
        (leg,) = legs_over(drawing, node_px(world, drawing, a), node_px(world, drawing, b))
        assert (leg.lane, leg.lanes, leg.offset_px) == (0, 1, 0.0)


def test_no_marker_covers_a_label_and_labels_stay_beside_their_node(world: World, drawing: Drawing) -> None:
    end = next(m for m in drawing.markers if m.kind == "end")
    assert math.dist(end.centre, node_px(world, drawing, "node11")) < 5  # the job ends on node11 ...
    eleven = drawing.label("node:node11")
    assert not eleven.box.overlaps(end.box)                                # ... and its number stays readable
    assert math.dist(end.centre, (eleven.box.left, eleven.box.top)) < end.radius_px + 30
    scene = Box(0, 0, drawing.width, drawing.scene_height)
    placed = [label for label in drawing.labels if label.role.startswith(("node:", "box:", "obstacle:"))]
    assert len([label for label in placed if label.role.startswith("node:")]) == len(world.plan.nodes)
    for label in placed:
        assert label.box.within(scene), label
        assert not any(label.box.overlaps(m.box) for m in drawing.markers), label
    for i, one in enumerate(placed):
        for other in placed[i + 1:]:
            assert not one.box.overlaps(other.box), (one, other)


def test_the_legend_explains_each_kind_of_thing_drawn_below_the_scene(drawing: Drawing) -> None:
    words = {entry.label.text.split(" (")[0]: entry for entry in drawing.legend}
    assert {"path driven", "start", "robot at the end", "black tape", "shelf", "ramp", "box"} <= set(words)
    assert "arrows: direction" in words["path driven"].label.text
    assert words["path driven"].kind == "path" and words["start"].kind == "start"
    band = Box(0, drawing.scene_height, drawing.width, drawing.height)
    boxes = [entry.swatch for entry in drawing.legend] + [entry.label.box for entry in drawing.legend]
    boxes.append(drawing.label("title").box)
    for i, one in enumerate(boxes):
        assert one.within(band), one
        assert not any(one.overlaps(other) for other in boxes[i + 1:]), one


def test_path_legs_lanes_on_a_hand_made_path() -> None:
    def to_px(x: float, y: float) -> Point:
        return x * 100.0, -y * 100.0

    east = [(i * 0.01, 0.0) for i in range(51)]           # 0.5 m east
    north = [(0.5, i * 0.01) for i in range(1, 31)]        # then 0.3 m north
    back = [(0.5, 0.3 - i * 0.01) for i in range(1, 31)]   # back south the same way
    west = [(0.5 - i * 0.01, 0.0) for i in range(1, 21)]   # and 0.2 m west over the first stretch
    legs = path_legs(east + north + back + west, to_px)
    assert [(round(leg.direction[0]), round(leg.direction[1])) for leg in legs] == [(1, 0), (0, -1), (0, 1), (-1, 0)]
    assert [(leg.lane, leg.lanes) for leg in legs] == [(0, 2), (0, 2), (1, 2), (1, 2)]
    assert [leg.offset_px for leg in legs] == [-LANE_SPACING_PX / 2, -LANE_SPACING_PX / 2,
                                               LANE_SPACING_PX / 2, LANE_SPACING_PX / 2]
    single = path_legs(east, to_px)
    assert [(leg.lane, leg.lanes, leg.offset_px) for leg in single] == [(0, 1, 0.0)]


def test_the_painted_png_shows_the_drawing(world: World, drawing: Drawing, tmp_path: Path) -> None:
    """The PNG is read back by an independent decoder; arrows and markers sit where the drawing says."""
    from PIL import Image

    from robot.world.drawing import ARROW_RGB, ROBOT_RGB

    out = render_png(world, tmp_path / "scene.png")
    with Image.open(out) as image:
        assert image.format == "PNG" and image.size == (drawing.width, drawing.height)
        rgb = image.convert("RGB")
        for arrow in drawing.arrows:
            (tx, ty), (dx, dy) = arrow.tip, arrow.direction
            inside = (tx - dx * 5, ty - dy * 5)   # a little behind the tip, inside the triangle
            assert rgb.getpixel((int(inside[0]), int(inside[1]))) == ARROW_RGB
        end = next(m for m in drawing.markers if m.kind == "end")
        ring = (int(end.centre[0] + end.radius_px - 1), int(end.centre[1]))
        assert rgb.getpixel(ring) == ROBOT_RGB
    canvas = paint(drawing)
    assert isinstance(canvas, Canvas) and canvas.png() == out.read_bytes()
