"""Draw a fleet's run as a PNG: the scene as the one renderer draws it, every robot's path in its own colour.

:func:`robot.world.render.render_png` draws the warehouse (tape, shelves,
ramp, boxes where they are now) for any :class:`~robot.world.world.World`,
so for a :class:`~robot.world.fleet_world.FleetWorld` too; this adds what
is the fleet's: each robot's path from the ground-truth trajectory, in the
robot's colour, with a ring where it started and a disc where it stopped,
and the colours named in the title.  Needs Pillow, imported only when
called.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from robot.world.khepera import BODY_RADIUS_M
from robot.world.render import render_png

if TYPE_CHECKING:
    from robot.world.fleet_world import FleetWorld

__all__ = ["render_fleet_png", "ROBOT_COLOURS"]

#: (name, RGB) per robot in fleet order; more robots than colours reuse them.
ROBOT_COLOURS = (("green", (20, 160, 60)), ("blue", (30, 90, 220)), ("orange", (235, 120, 20)),
                 ("purple", (150, 50, 190)), ("teal", (0, 150, 150)), ("brown", (140, 80, 30)))


def render_fleet_png(world: FleetWorld, path: str | Path, px_per_m: float = 200.0, margin_m: float = 0.05) -> Path:
    """Write the scene and every robot's path to ``path``; returns the path."""
    from PIL import Image, ImageDraw

    names = list(world.members)
    legend = ", ".join(f"{rid} {ROBOT_COLOURS[i % len(ROBOT_COLOURS)][0]}" for i, rid in enumerate(names))
    out = render_png(world, path, px_per_m, margin_m,
                     title=f"{world.plan.name}: {len(names)} robots, {world.time_s:.1f} s simulated; {legend}")
    rects = [*world.floor.rects, *(o.rect for o in world.plan.obstacles)]
    x0 = min(r.min_x for r in rects) - margin_m
    y1 = max(r.max_y for r in rects) + margin_m

    def px(x: float, y: float) -> tuple[float, float]:
        return (x - x0) * px_per_m, (y1 - y) * px_per_m

    image = Image.open(out).convert("RGB")
    draw = ImageDraw.Draw(image)
    radius = BODY_RADIUS_M * px_per_m
    for i, (rid, member) in enumerate(world.members.items()):
        rgb = ROBOT_COLOURS[i % len(ROBOT_COLOURS)][1]
        points = [px(x, y) for _t, x, y, _a in member.trajectory]
        if len(points) > 1:
            draw.line(points, fill=rgb, width=3)
        sx, sy = points[0]
        draw.ellipse([sx - radius, sy - radius, sx + radius, sy + radius], outline=rgb, width=2)
        ex, ey = points[-1]
        if member.lost_at_s is None:
            draw.ellipse([ex - radius / 2, ey - radius / 2, ex + radius / 2, ey + radius / 2], fill=rgb)
        draw.text((sx + radius + 2, sy - radius), rid, fill=rgb)
    image.save(out, format="PNG")
    return out
