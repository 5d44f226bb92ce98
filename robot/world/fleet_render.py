"""Draw a fleet's run as a PNG: the warehouse as the one renderer draws it, every robot's path in its own colour.

:func:`robot.world.drawing.draw_world` decides the warehouse's picture
(tape, shelves, ramp, boxes where they are now) for any
:class:`~robot.world.world.World`, so for a
:class:`~robot.world.fleet_world.FleetWorld` too; its one-robot path and
markers are dropped, and this adds what is the fleet's: each robot's path
from the ground-truth trajectory, in the robot's colour, with a ring where
it started and a disc where it stopped (none for a robot lost on the way),
and a legend entry per robot.  Painted with the standard library
(:mod:`robot.world.raster`), like every other picture.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from robot.world.drawing import RGB, Drawing, Point, draw_world, legend_entries, scene_pixels
from robot.world.khepera import BODY_RADIUS_M
from robot.world.render import paint

if TYPE_CHECKING:
    from robot.world.fleet_world import FleetWorld

__all__ = ["render_fleet_png", "fleet_drawing", "FleetDrawing", "RobotPath", "ROBOT_COLOURS"]

#: (name, RGB) per robot in fleet order; more robots than colours reuse them.
ROBOT_COLOURS = (("green", (20, 160, 60)), ("blue", (30, 90, 220)), ("orange", (235, 120, 20)),
                 ("purple", (150, 50, 190)), ("teal", (0, 150, 150)), ("brown", (140, 80, 30)))
PATH_WIDTH_PX = 3
LABEL_SCALE = 2


@dataclass(frozen=True)
class RobotPath:
    """One robot's driven path in scene pixels; ``ended`` is False for a robot lost mid-run."""

    robot_id: str
    rgb: RGB
    points: tuple[Point, ...]
    radius_px: float
    ended: bool


@dataclass(frozen=True)
class FleetDrawing:
    """The warehouse (without a one-robot path) and every robot's path drawn over it."""

    scene: Drawing
    paths: tuple[RobotPath, ...]


def robot_colour(index: int) -> tuple[str, RGB]:
    return ROBOT_COLOURS[index % len(ROBOT_COLOURS)]


def fleet_drawing(world: FleetWorld, px_per_m: float = 200.0, margin_m: float = 0.05,
                  time_s: float | None = None) -> FleetDrawing:
    """The fleet's picture as geometry (see :mod:`robot.world.drawing` for why geometry first).

    ``time_s``: the simulated time the title gives, the run's (when its last box came to rest, as the
    summary says) rather than the world's clock, which runs on while the robots shut down.
    """
    names = list(world.members)
    shown = world.time_s if time_s is None else time_s
    title = f"{world.plan.name}: {len(names)} robot{'s' if len(names) != 1 else ''}, {shown:.1f} s simulated"
    base = draw_world(world, px_per_m, margin_m, title)
    px, _width, _height = scene_pixels(world, px_per_m, margin_m)
    explained = [("fill", robot_colour(i)[1], f"{rid} ({robot_colour(i)[0]})") for i, rid in enumerate(names)]
    explained += [(e.kind, e.rgb, e.label.text) for e in base.legend if e.kind == "fill"]
    top = min(e.label.top for e in base.legend)
    legend = legend_entries(explained, top, base.width)
    old_bottom, new_bottom = (max(e.swatch.bottom for e in entries) for entries in (base.legend, legend))
    height = base.height + round(new_bottom) - round(old_bottom)
    scene = replace(base, height=height, legs=(), arrows=(), markers=(), legend=tuple(legend))
    paths = tuple(
        RobotPath(rid, robot_colour(i)[1], tuple(px(x, y) for _t, x, y, _a in m.trajectory),
                  BODY_RADIUS_M * px_per_m, m.lost_at_s is None)
        for i, (rid, m) in enumerate(world.members.items()) if m.trajectory
    )
    return FleetDrawing(scene, paths)


def render_fleet_png(world: FleetWorld, path: str | Path, px_per_m: float = 200.0, margin_m: float = 0.05,
                     time_s: float | None = None) -> Path:
    """Write the scene and every robot's path to ``path`` (parent folders made); returns the path."""
    picture = fleet_drawing(world, px_per_m, margin_m, time_s)
    canvas = paint(picture.scene)
    for p in picture.paths:
        canvas.polyline(p.points, p.rgb, PATH_WIDTH_PX)
        sx, sy = p.points[0]
        canvas.ring((sx, sy), p.radius_px, 2, p.rgb)
        if p.ended:
            canvas.disc(p.points[-1], p.radius_px / 2, p.rgb)
        canvas.text(sx + p.radius_px + 2, sy - p.radius_px, p.robot_id, p.rgb, LABEL_SCALE)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(canvas.png())
    return out
