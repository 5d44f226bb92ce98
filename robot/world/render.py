"""Draw a world as a PNG: floor tape, shelves and ramp, boxes, the robot and the path it drove.

The one renderer for both uses: ``robot.world`` tests and experiments, and
the robot process's ``--render FILE.png`` (with a title).  It draws what the
simulator really holds -- the black tape the ground sensors read (tracks,
node markers, place marks), the obstacles, the box bodies where they are
now, and the trajectory sampled from the ground truth -- so a picture shows
what the robot did, not what the plan said.  Colours follow the paper's
Fig. 5: shelves blue, the ramp red.

Reads ground truth, so it is no part of the robot.  What to draw is decided
by :func:`robot.world.drawing.draw_world`; this module only paints it, with
the standard library (:mod:`robot.world.raster`), so the plain install can
render.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from robot.world.drawing import (
    ARROW_RGB,
    PATH_WIDTH_PX,
    ROBOT_RGB,
    TRAJECTORY_RGB,
    Drawing,
    LegendEntry,
    Marker,
    draw_world,
)
from robot.world.raster import Canvas

if TYPE_CHECKING:
    from robot.world.world import World

__all__ = ["render_png", "paint", "TRAJECTORY_RGB"]


def render_png(
    world: World,
    path: str | Path,
    px_per_m: float = 400.0,
    margin_m: float = 0.05,
    title: str | None = None,
) -> Path:
    """Write the scene to ``path`` (parent folders made) and return the path.

    ``title`` (default: the map's name) and a legend are written in a band
    below the scene, so the scene's own coordinates start at the image's
    top-left corner: pixel ``((x - min_x + margin_m) * px_per_m, (max_y + margin_m - y) * px_per_m)``.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(paint(draw_world(world, px_per_m, margin_m, title)).png())
    return out


def paint(drawing: Drawing) -> Canvas:
    """Set the pixels of ``drawing``, in its order: fills, path, arrows, markers, labels, legend."""
    canvas = Canvas(drawing.width, drawing.height, drawing.background)
    for fill in drawing.fills:
        b = fill.box
        canvas.fill_rect(b.left, b.top, b.right, b.bottom, fill.rgb)
        if fill.outline is not None:
            canvas.outline_rect(b.left, b.top, b.right, b.bottom, fill.outline)
    canvas.polyline(drawing.path, TRAJECTORY_RGB, PATH_WIDTH_PX)
    for arrow in drawing.arrows:
        canvas.polygon(arrow.corners(), ARROW_RGB)
    for marker in drawing.markers:
        _marker(canvas, marker)
    for label in drawing.labels:
        canvas.text(label.left, label.top, label.text, label.rgb, label.scale)
    for entry in drawing.legend:
        _swatch(canvas, entry)
        canvas.text(entry.label.left, entry.label.top, entry.label.text, entry.label.rgb, entry.label.scale)
    return canvas


def _marker(canvas: Canvas, marker: Marker) -> None:
    canvas.ring(marker.centre, marker.radius_px, PATH_WIDTH_PX, TRAJECTORY_RGB if marker.kind == "start" else ROBOT_RGB)
    if marker.heading is not None:
        (cx, cy), (hx, hy) = marker.centre, marker.heading
        tip = (cx + hx * marker.radius_px, cy + hy * marker.radius_px)
        canvas.polyline([marker.centre, tip], ROBOT_RGB, PATH_WIDTH_PX + 1)


def _swatch(canvas: Canvas, entry: LegendEntry) -> None:
    b = entry.swatch
    cy = (b.top + b.bottom) / 2
    if entry.kind == "path":
        canvas.polyline([(b.left, cy), (b.right, cy)], entry.rgb, PATH_WIDTH_PX)
        canvas.polygon([(b.right, cy), (b.right - 10, cy - 5), (b.right - 10, cy + 5)], ARROW_RGB)
    elif entry.kind in ("start", "end"):
        heading = (1.0, 0.0) if entry.kind == "end" else None
        _marker(canvas, Marker(entry.kind, ((b.left + b.right) / 2, cy), (b.bottom - b.top) / 2, heading))
    else:
        canvas.fill_rect(b.left, b.top, b.right, b.bottom, entry.rgb)
