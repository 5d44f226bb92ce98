"""Small plane-geometry helpers for map validation (axis-aligned only)."""

from __future__ import annotations

from .model import Obstacle

__all__ = ["segment_hits_rect", "point_in_rect", "ray_gap_to_rect"]


def point_in_rect(x: float, y: float, rect: Obstacle, margin_m: float = 0.0) -> bool:
    """True when (x, y) is inside ``rect`` grown by ``margin_m`` on every side."""
    return (
        rect.min_x_m - margin_m < x < rect.max_x_m + margin_m
        and rect.min_y_m - margin_m < y < rect.max_y_m + margin_m
    )


def segment_hits_rect(
    x1: float, y1: float, x2: float, y2: float, rect: Obstacle, half_width_m: float
) -> bool:
    """True when an axis-aligned segment of the given half width overlaps ``rect``.

    A track is a strip, not a line: growing the rectangle by the half width
    and testing the centre line is the same test, and stays exact.
    """
    lo_x, hi_x = min(x1, x2) - half_width_m, max(x1, x2) + half_width_m
    lo_y, hi_y = min(y1, y2) - half_width_m, max(y1, y2) + half_width_m
    return lo_x < rect.max_x_m and hi_x > rect.min_x_m and lo_y < rect.max_y_m and hi_y > rect.min_y_m


def ray_gap_to_rect(x: float, y: float, dx: int, dy: int, rect: Obstacle) -> float | None:
    """Distance from (x, y) along the unit axis direction (dx, dy) to ``rect``'s face.

    None when the ray misses the rectangle (the node is not level with it)
    or the rectangle lies behind the point.
    """
    if dx != 0:
        if not rect.min_y_m < y < rect.max_y_m:
            return None
        gap = (rect.min_x_m - x) if dx > 0 else (x - rect.max_x_m)
    else:
        if not rect.min_x_m < x < rect.max_x_m:
            return None
        gap = (rect.min_y_m - y) if dy > 0 else (y - rect.max_y_m)
    return gap if gap >= 0 else None
