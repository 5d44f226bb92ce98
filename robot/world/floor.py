"""The warehouse floor as the ground IR sensors see it: white, with black tape.

Black tape is painted as non-overlapping axis-aligned rectangles:
  * a track line of the map's width between the edges of its two node markers,
  * a node marker, a black square wider than the line, on every node (both
    ground sensors read black at once only there, which is how FOLLOW_LINE
    knows it reached a node),
  * a place stub, a short line from a node towards its cargo place, ending
    where the ground sensors are when the gripper holds a box on the place
    (so PICKUP/PUTDOWN find the place by the end of the line, and a turn
    towards a place finds a line to align with).

A sensor averages reflectance over a small square footprint, so readings are
analog across the line edge: that gives FOLLOW_LINE a proportional error signal.
"""

from __future__ import annotations

from collections import defaultdict

from robot.errors import MapGeometryError
from robot.world.khepera import (
    FLOOR_REFLECTANCE,
    GRIPPER_HOLD_AHEAD_M,
    GROUND_FOOTPRINT_HALF_M,
    GROUND_SENSOR_AHEAD_M,
    NODE_MARKER_HALF_M,
    PLACE_BOX_OFFSET_M,
    TAPE_REFLECTANCE,
)
from robot.world.mapview import HEADING_VECTORS, FloorPlan, Rect

__all__ = ["Floor", "place_stub_length_m"]

_CELL_M = 0.10


def place_stub_length_m() -> float:
    """Distance from a node to the end of its place stub (where the ground sensors stop)."""
    return PLACE_BOX_OFFSET_M - GRIPPER_HOLD_AHEAD_M + GROUND_SENSOR_AHEAD_M


def _subtract(r: Rect, cut: Rect) -> list[Rect]:
    """``r`` minus ``cut`` as up to four disjoint rectangles."""
    if cut.max_x <= r.min_x or cut.min_x >= r.max_x or cut.max_y <= r.min_y or cut.min_y >= r.max_y:
        return [r]
    out: list[Rect] = []
    if cut.min_y > r.min_y:
        out.append(Rect(r.min_x, r.min_y, r.max_x, cut.min_y))
    if cut.max_y < r.max_y:
        out.append(Rect(r.min_x, cut.max_y, r.max_x, r.max_y))
    lo_y, hi_y = max(r.min_y, cut.min_y), min(r.max_y, cut.max_y)
    if cut.min_x > r.min_x:
        out.append(Rect(r.min_x, lo_y, cut.min_x, hi_y))
    if cut.max_x < r.max_x:
        out.append(Rect(cut.max_x, lo_y, r.max_x, hi_y))
    return out


def _segment_rect(x0: float, y0: float, x1: float, y1: float, half_w: float) -> Rect:
    return Rect(min(x0, x1) - half_w if x0 == x1 else min(x0, x1),
                min(y0, y1) - half_w if y0 == y1 else min(y0, y1),
                max(x0, x1) + half_w if x0 == x1 else max(x0, x1),
                max(y0, y1) + half_w if y0 == y1 else max(y0, y1))


class Floor:
    """Black tape on a white floor, queried by sensor footprint."""

    def __init__(self, rects: list[Rect]) -> None:
        self._rects = list(rects)
        self._index()

    @classmethod
    def from_plan(cls, plan: FloorPlan) -> Floor:
        half_w = plan.track_width_m / 2
        if not 0 < half_w < NODE_MARKER_HALF_M:
            raise MapGeometryError(
                f"map {plan.name!r}: expected a track width between 0 and {2 * NODE_MARKER_HALF_M} m, "
                f"found {plan.track_width_m}"
            )
        m = NODE_MARKER_HALF_M
        rects = [Rect(x - m, y - m, x + m, y + m) for x, y in plan.nodes.values()]
        for a, b in plan.tracks:
            (ax, ay), (bx, by) = plan.nodes[a], plan.nodes[b]
            length = abs(bx - ax) + abs(by - ay)
            if length <= 2 * m + 0.02:
                raise MapGeometryError(f"track {a}-{b}: expected longer than {2 * m + 0.02} m, found {length:.3f} m")
            ux, uy = (bx - ax) / length, (by - ay) / length
            rects.append(_segment_rect(ax + ux * m, ay + uy * m, bx - ux * m, by - uy * m, half_w))
        stub = place_stub_length_m()
        for node, (_obstacle, side) in plan.places.items():
            x, y = plan.node_xy(node)
            ux, uy = HEADING_VECTORS[side]
            rects.append(_segment_rect(x + ux * m, y + uy * m, x + ux * stub, y + uy * stub, half_w))
        return cls(rects)

    @property
    def rects(self) -> tuple[Rect, ...]:
        return tuple(self._rects)

    def erase(self, cut: Rect) -> None:
        """Paint ``cut`` white (a broken line, a worn patch)."""
        pieces: list[Rect] = []
        for r in self._rects:
            pieces.extend(_subtract(r, cut))
        self._rects = pieces
        self._index()

    def paint(self, rect: Rect) -> None:
        """Add black tape (must not overlap existing tape: it is erased first)."""
        self.erase(rect)
        self._rects.append(rect)
        self._index()

    def _index(self) -> None:
        grid: dict[tuple[int, int], list[Rect]] = defaultdict(list)
        pad = GROUND_FOOTPRINT_HALF_M
        for r in self._rects:
            for i in range(int((r.min_x - pad) // _CELL_M), int((r.max_x + pad) // _CELL_M) + 1):
                for j in range(int((r.min_y - pad) // _CELL_M), int((r.max_y + pad) // _CELL_M) + 1):
                    grid[(i, j)].append(r)
        self._grid = dict(grid)

    def black_fraction(self, x: float, y: float) -> float:
        """Share of a sensor footprint centred at (x, y) that is black tape, 0..1."""
        cell = self._grid.get((int(x // _CELL_M), int(y // _CELL_M)))
        if not cell:
            return 0.0
        h = GROUND_FOOTPRINT_HALF_M
        x0, x1, y0, y1 = x - h, x + h, y - h, y + h
        area = 0.0
        for r in cell:
            w = min(x1, r.max_x) - max(x0, r.min_x)
            if w <= 0:
                continue
            d = min(y1, r.max_y) - max(y0, r.min_y)
            if d > 0:
                area += w * d
        return min(1.0, area / (4 * h * h))

    def reflectance(self, x: float, y: float) -> float:
        """Normalised reflectance a ground sensor at (x, y) would read, without noise."""
        f = self.black_fraction(x, y)
        return FLOOR_REFLECTANCE + (TAPE_REFLECTANCE - FLOOR_REFLECTANCE) * f
