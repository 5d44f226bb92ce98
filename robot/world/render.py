"""Draw a world as a PNG: floor tape, shelves and ramp, boxes, the robot and the path it drove.

The one renderer for both uses: ``robot.world`` tests and experiments, and
the robot process's ``--render FILE.png`` (with a title).  It draws what the
simulator really holds -- the black tape the ground sensors read (tracks,
node markers, place marks), the obstacles, the box bodies where they are
now, and the trajectory sampled from the ground truth -- so a picture shows
what the robot did, not what the plan said.  Colours follow the paper's
Fig. 5: shelves blue, the ramp red.

Reads ground truth, so it is no part of the robot.  Needs Pillow (the
``render`` extra), imported only when called.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from robot.world.khepera import BODY_RADIUS_M, BOX_SIDE_M, NODE_MARKER_HALF_M

if TYPE_CHECKING:
    from PIL import ImageDraw

    from robot.world.world import World

__all__ = ["render_png", "TRAJECTORY_RGB"]

TRAJECTORY_RGB = (20, 160, 60)
_ROBOT_RGB = (0, 90, 0)
_TAPE_RGB = (20, 20, 20)
_FLOOR_RGB = (245, 245, 240)
_BOX_RGB = (230, 170, 30)
_LABEL_RGB = (90, 60, 20)
_COLOURS = {"shelf": (60, 90, 200), "ramp": (210, 50, 50), "wall": (110, 110, 110)}
_TITLE_BAND_PX = 24

_ToPixels = Callable[[float, float], tuple[float, float]]


def render_png(
    world: World,
    path: str | Path,
    px_per_m: float = 400.0,
    margin_m: float = 0.05,
    title: str | None = None,
) -> Path:
    """Write the scene to ``path`` (parent folders made) and return the path.

    ``title`` (default: the map's name) is written in a band below the scene,
    so the scene's own coordinates start at the image's top-left corner:
    pixel ``((x - min_x + margin_m) * px_per_m, (max_y + margin_m - y) * px_per_m)``.
    """
    from PIL import Image, ImageDraw

    plan = world.plan
    rects = [*world.floor.rects, *(o.rect for o in plan.obstacles)]
    x0 = min(r.min_x for r in rects) - margin_m
    y0 = min(r.min_y for r in rects) - margin_m
    x1 = max(r.max_x for r in rects) + margin_m
    y1 = max(r.max_y for r in rects) + margin_m
    width, height = round((x1 - x0) * px_per_m), round((y1 - y0) * px_per_m)

    def px(x: float, y: float) -> tuple[float, float]:
        return (x - x0) * px_per_m, (y1 - y) * px_per_m

    image = Image.new("RGB", (width, height + _TITLE_BAND_PX), _FLOOR_RGB)
    draw = ImageDraw.Draw(image)
    for ob in plan.obstacles:
        r = ob.rect
        left, top = px(r.min_x, r.max_y)
        draw.rectangle([left, top, *px(r.max_x, r.min_y)], fill=_COLOURS.get(ob.kind, (120, 120, 120)))
        if ob.kind != "wall" and draw.textlength(ob.id) + 6 <= (r.max_x - r.min_x) * px_per_m:
            draw.text((left + 3, top + 2), ob.id, fill=(255, 255, 255))
    for r in world.floor.rects:
        draw.rectangle([px(r.min_x, r.max_y), px(r.max_x, r.min_y)], fill=_TAPE_RGB)
    label_off = (NODE_MARKER_HALF_M + 0.006) * px_per_m   # in the quadrant beside the marker, off the tape
    for node_id, (nx, ny) in plan.nodes.items():
        cx, cy = px(nx, ny)
        draw.text((cx + label_off, cy + label_off), node_id.removeprefix("node"), fill=(0, 0, 0))
    half = BOX_SIDE_M / 2
    for box_id, (bx, by) in world.box_positions().items():
        draw.rectangle([px(bx - half, by + half), px(bx + half, by - half)], fill=_BOX_RGB, outline=(0, 0, 0))
        right, top = px(bx + half, by + half)
        draw.text((right + 3, top), box_id, fill=_LABEL_RGB)
    _draw_path(draw, world, px)
    _draw_robot(draw, world, px, px_per_m)
    draw.text((6, height + 6), title if title is not None else f"{plan.name}: the path the robot drove",
              fill=(0, 0, 0))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    image.save(out, format="PNG")
    return out


def _draw_path(draw: ImageDraw.ImageDraw, world: World, px: _ToPixels) -> None:
    points = [px(x, y) for _t, x, y, _a in world.trajectory]
    if len(points) > 1:
        draw.line(points, fill=TRAJECTORY_RGB, width=2)
    if points:
        sx, sy = points[0]
        draw.ellipse([sx - 5, sy - 5, sx + 5, sy + 5], outline=TRAJECTORY_RGB, width=2)


def _draw_robot(draw: ImageDraw.ImageDraw, world: World, px: _ToPixels, px_per_m: float) -> None:
    pose = world.pose()
    cx, cy = px(pose.x_m, pose.y_m)
    rad = BODY_RADIUS_M * px_per_m
    draw.ellipse([cx - rad, cy - rad, cx + rad, cy + rad], outline=_ROBOT_RGB, width=2)
    heading = pose.heading_rad
    tip = px(pose.x_m + BODY_RADIUS_M * math.cos(heading), pose.y_m + BODY_RADIUS_M * math.sin(heading))
    draw.line([(cx, cy), tip], fill=_ROBOT_RGB, width=3)
