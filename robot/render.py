"""``--render FILE.png``: the map and the path the robot really drove.

Colours follow the paper's Fig. 5: shelves blue, the ramp red, tracks black,
nodes as numbered circles.  The trajectory is the simulator's ground truth
(sampled every 0.05 s), drawn in green from start (circle) to end (arrow).
"""

from __future__ import annotations

import math
from pathlib import Path

import warehouse_maps as wm

from .world import World

__all__ = ["render_png"]

_COLOURS = {"shelf": (60, 90, 200), "ramp": (210, 50, 50), "wall": (120, 120, 120)}


def render_png(path: Path, warehouse: wm.WarehouseMap, world: World, title: str = "", px_per_m: int = 300) -> Path:
    """Draw ``warehouse`` and ``world``'s trajectory into a PNG file at ``path``."""
    from PIL import Image, ImageDraw

    min_x, min_y, max_x, max_y = warehouse.bounds_m()
    margin = 0.15
    width = int((max_x - min_x + 2 * margin) * px_per_m)
    height = int((max_y - min_y + 2 * margin) * px_per_m) + 30

    def p(x: float, y: float) -> tuple[float, float]:
        return ((x - min_x + margin) * px_per_m, (max_y - y + margin) * px_per_m + 30)

    image = Image.new("RGB", (width, height), (250, 250, 245))
    draw = ImageDraw.Draw(image)
    for o in warehouse.obstacles:
        x0, y0 = p(o.min_x_m, o.max_y_m)
        x1, y1 = p(o.max_x_m, o.min_y_m)
        draw.rectangle([x0, y0, x1, y1], fill=_COLOURS.get(o.kind, (100, 100, 100)))
        if o.kind != "wall":
            draw.text((x0 + 3, y0 + 3), o.id, fill=(255, 255, 255))
    line_px = max(2, int(warehouse.track_width_m * px_per_m))
    for t in warehouse.tracks:
        a, b = warehouse.node(t.a), warehouse.node(t.b)
        draw.line([p(a.x_m, a.y_m), p(b.x_m, b.y_m)], fill=(0, 0, 0), width=line_px)
    track = [p(x, y) for _, x, y, _ in world.trajectory]
    if len(track) >= 2:
        draw.line(track, fill=(20, 160, 60), width=3)
    if world.trajectory:
        _, sx, sy, _ = world.trajectory[0]
        cx, cy = p(sx, sy)
        draw.ellipse([cx - 6, cy - 6, cx + 6, cy + 6], outline=(20, 160, 60), width=3)
    r = 0.045 * px_per_m
    for node in warehouse.nodes.values():
        cx, cy = p(node.x_m, node.y_m)
        fill = (255, 240, 200) if node.id in warehouse.places else (255, 255, 255)
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=fill, outline=(0, 0, 0), width=2)
        draw.text((cx - r + 2, cy - 6), node.id.replace("node", ""), fill=(0, 0, 0))
    pose = world.pose()
    ex, ey = p(pose.x_m, pose.y_m)
    tip = (ex + 18 * math.cos(pose.heading_rad), ey - 18 * math.sin(pose.heading_rad))
    draw.line([(ex, ey), tip], fill=(20, 120, 40), width=4)
    for box, (bx, by) in world.box_positions().items():
        x0, y0 = p(bx - 0.025, by + 0.025)
        x1, y1 = p(bx + 0.025, by - 0.025)
        draw.rectangle([x0, y0, x1, y1], fill=(150, 100, 40), outline=(0, 0, 0))
        draw.text((x1 + 2, y0), box, fill=(90, 60, 20))
    draw.text((8, 8), title or f"{warehouse.name}: trajectory of the robot", fill=(0, 0, 0))
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path, format="PNG")
    return path
