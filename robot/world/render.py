"""Draw a world (floor tape, obstacles, boxes, the robot and its trajectory) as a PNG.

For reports and demos; reads ground truth, so it is no part of the robot.
Needs Pillow (the ``render`` extra); imported only when called.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from robot.world.khepera import BODY_RADIUS_M, BOX_SIDE_M

if TYPE_CHECKING:
    from robot.world.world import World

__all__ = ["render_png", "TRAJECTORY_RGB"]

TRAJECTORY_RGB = (220, 40, 40)
_COLOURS = {"shelf": (150, 110, 60), "ramp": (90, 140, 200), "wall": (80, 80, 80)}


def render_png(world: "World", path: str | Path, px_per_m: float = 400.0, margin_m: float = 0.05) -> Path:
    """Write the scene to ``path`` and return it."""
    from PIL import Image, ImageDraw

    xs = [r.min_x for r in world.floor.rects] + [o.rect.min_x for o in world.plan.obstacles]
    ys = [r.min_y for r in world.floor.rects] + [o.rect.min_y for o in world.plan.obstacles]
    xe = [r.max_x for r in world.floor.rects] + [o.rect.max_x for o in world.plan.obstacles]
    ye = [r.max_y for r in world.floor.rects] + [o.rect.max_y for o in world.plan.obstacles]
    x0, y0, x1, y1 = min(xs) - margin_m, min(ys) - margin_m, max(xe) + margin_m, max(ye) + margin_m
    size = (round((x1 - x0) * px_per_m), round((y1 - y0) * px_per_m))

    def px(x: float, y: float) -> tuple[float, float]:
        return (x - x0) * px_per_m, (y1 - y) * px_per_m

    image = Image.new("RGB", size, (245, 245, 240))
    draw = ImageDraw.Draw(image)
    for ob in world.plan.obstacles:
        r = ob.rect
        draw.rectangle([px(r.min_x, r.max_y), px(r.max_x, r.min_y)], fill=_COLOURS.get(ob.kind, (120, 120, 120)))
    for r in world.floor.rects:
        draw.rectangle([px(r.min_x, r.max_y), px(r.max_x, r.min_y)], fill=(20, 20, 20))
    half = BOX_SIDE_M / 2
    for box_id, (bx, by) in world.box_positions().items():
        draw.rectangle([px(bx - half, by + half), px(bx + half, by - half)], fill=(230, 170, 30), outline=(0, 0, 0))
    points = [px(x, y) for _t, x, y, _a in world.trajectory]
    if len(points) > 1:
        draw.line(points, fill=TRAJECTORY_RGB, width=2)
    pose = world.pose()
    cx, cy = px(pose.x_m, pose.y_m)
    rad = BODY_RADIUS_M * px_per_m
    draw.ellipse([cx - rad, cy - rad, cx + rad, cy + rad], outline=(0, 90, 0), width=2)
    hx, hy = px(pose.x_m + BODY_RADIUS_M * math.cos(pose.heading_rad), pose.y_m + BODY_RADIUS_M * math.sin(pose.heading_rad))
    draw.line([(cx, cy), (hx, hy)], fill=(0, 90, 0), width=2)
    out = Path(path)
    image.save(out)
    return out
