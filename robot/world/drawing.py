"""A world as a drawing: the primitives of its picture, in pixels, with no pixels set.

:func:`draw_world` decides everything a rendered PNG shows -- floor tape,
shelves and ramp, boxes, the path the robot drove, arrows along it, the
start and end markers, labels and a legend -- and returns it as plain
geometry (:class:`Drawing`), which :mod:`robot.world.render` paints.  Kept
apart from the painting so that what the picture says can be checked
without looking at pixels.

The driven path comes from the simulator's ground truth.  It is cut into
straight legs where the direction of travel changes; legs that run over the
same stretch of floor (the paper's job drives 4-5-6 out and back) are
drawn side by side, in lanes a few pixels apart in the order they were
driven, so that each traversal is seen.  Node labels take the first corner
beside their node that no marker, box or other label covers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from robot.world.glyphs import text_size
from robot.world.khepera import BODY_RADIUS_M, BOX_SIDE_M, NODE_MARKER_HALF_M
from warehouse_maps import WarehouseMap

from .world import World

__all__ = [
    "Box", "Fill", "Label", "Leg", "Arrow", "Marker", "LegendEntry", "Drawing", "draw_world", "path_legs",
    "picture_bytes", "scene_pixels", "legend_entries",
    "TRAJECTORY_RGB", "LANE_SPACING_PX", "PATH_WIDTH_PX",
]

RGB = tuple[int, int, int]
Point = tuple[float, float]

TRAJECTORY_RGB: RGB = (20, 160, 60)
ARROW_RGB: RGB = (0, 105, 40)
ROBOT_RGB: RGB = (0, 90, 0)
TAPE_RGB: RGB = (20, 20, 20)
FLOOR_RGB: RGB = (245, 245, 240)
BOX_RGB: RGB = (230, 170, 30)
BOX_LABEL_RGB: RGB = (90, 60, 20)
TEXT_RGB: RGB = (0, 0, 0)
OBSTACLE_RGB: dict[str, RGB] = {"shelf": (60, 90, 200), "ramp": (210, 50, 50), "wall": (110, 110, 110)}
OTHER_OBSTACLE_RGB: RGB = (120, 120, 120)

PATH_WIDTH_PX = 2
#: Centre-to-centre distance of the lanes of legs driven over the same floor.
LANE_SPACING_PX = 12.0
ARROW_LENGTH_PX = 14.0
ARROW_HALF_WIDTH_PX = 5.0
#: A leg shorter than this gets no arrow (the pickup's few centimetres in and out).
ARROW_MIN_LEG_PX = 3 * ARROW_LENGTH_PX
#: A long leg gets one arrow per this many pixels.
ARROW_EVERY_PX = 160.0
START_RADIUS_PX = 6.0
TEXT_SCALE = 2
_GAP_PX = 3.0
_BAND_PAD_PX = 8.0
_LEGEND_SWATCH = (26.0, 14.0)

#: Travel shorter than this between samples is standing still (a turn on the spot).
_STEP_M = 0.005
#: Travel that turns by more than this starts a new leg.
_MAX_BEND_RAD = math.radians(30)
#: Legs closer than this, side to side, run over the same tape.
_SAME_LINE_M = 0.025
#: ... if they also share at least this much of their length.
_SHARED_M = 0.02


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in pixels (y grows downwards)."""

    left: float
    top: float
    right: float
    bottom: float

    @classmethod
    def around(cls, centre: Point, half: float) -> Box:
        return cls(centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half)

    def overlaps(self, other: Box) -> bool:
        return (self.left < other.right and other.left < self.right
                and self.top < other.bottom and other.top < self.bottom)

    def within(self, other: Box) -> bool:
        return (other.left <= self.left and self.right <= other.right
                and other.top <= self.top and self.bottom <= other.bottom)


@dataclass(frozen=True)
class Fill:
    """A filled rectangle: the floor's tape, an obstacle, a box."""

    box: Box
    rgb: RGB
    outline: RGB | None = None


@dataclass(frozen=True)
class Label:
    """Text in the bitmap font; ``role`` says what it names (``node:node11``, ``box:block1``, ``title`` ...)."""

    text: str
    left: float
    top: float
    rgb: RGB
    role: str
    scale: int = TEXT_SCALE

    @property
    def box(self) -> Box:
        w, h = text_size(self.text, self.scale)
        return Box(self.left, self.top, self.left + w, self.top + h)


@dataclass(frozen=True)
class Leg:
    """One straight stretch of the driven path, as drawn: moved ``offset_px`` along ``normal`` into its lane.

    ``lane`` counts, in the order they were driven, the legs over the same floor (``lanes`` of them).
    """

    points: tuple[Point, ...]
    direction: Point
    normal: Point
    offset_px: float
    first_sample: int
    last_sample: int
    lane: int = 0
    lanes: int = 1

    @property
    def length_px(self) -> float:
        return sum(math.dist(a, b) for a, b in zip(self.points, self.points[1:]))


@dataclass(frozen=True)
class Arrow:
    """A filled triangle pointing along ``direction`` with its tip at ``tip``."""

    tip: Point
    direction: Point

    def corners(self) -> tuple[Point, Point, Point]:
        (tx, ty), (dx, dy) = self.tip, self.direction
        bx, by = tx - dx * ARROW_LENGTH_PX, ty - dy * ARROW_LENGTH_PX
        nx, ny = -dy * ARROW_HALF_WIDTH_PX, dx * ARROW_HALF_WIDTH_PX
        return (tx, ty), (bx + nx, by + ny), (bx - nx, by - ny)


@dataclass(frozen=True)
class Marker:
    """``start``: a ring where the path begins; ``end``: the robot's body where it stopped, with its heading."""

    kind: str
    centre: Point
    radius_px: float
    heading: Point | None = None

    @property
    def box(self) -> Box:
        return Box.around(self.centre, self.radius_px + PATH_WIDTH_PX)


@dataclass(frozen=True)
class LegendEntry:
    """A swatch drawn like the thing it explains (``kind`` path, start, end or fill) and its words."""

    kind: str
    rgb: RGB
    swatch: Box
    label: Label


@dataclass(frozen=True)
class Drawing:
    """Everything the picture shows, in paint order: fills, path, arrows, markers, labels, legend."""

    width: int
    height: int
    scene_height: int
    background: RGB
    fills: tuple[Fill, ...]
    legs: tuple[Leg, ...]
    arrows: tuple[Arrow, ...]
    markers: tuple[Marker, ...]
    labels: tuple[Label, ...]
    legend: tuple[LegendEntry, ...]

    @property
    def path(self) -> tuple[Point, ...]:
        """The driven path as one polyline: each leg in its lane, joined where the robot turned."""
        return tuple(p for leg in self.legs for p in leg.points)

    def label(self, role: str) -> Label:
        return next(label for label in self.labels if label.role == role)


# --- the driven path -------------------------------------------------------------------------------


def _straight_runs(xy: Sequence[Point]) -> list[tuple[int, int]]:
    """(first, last) sample indices of each stretch driven in one direction."""
    runs: list[tuple[int, int]] = []
    anchor, start, heading = 0, 0, None
    for i in range(1, len(xy)):
        dx, dy = xy[i][0] - xy[anchor][0], xy[i][1] - xy[anchor][1]
        step = math.hypot(dx, dy)
        if step < _STEP_M:
            continue
        unit = (dx / step, dy / step)
        if heading is not None and unit[0] * heading[0] + unit[1] * heading[1] < math.cos(_MAX_BEND_RAD):
            runs.append((start, anchor))
            start = anchor
        heading = unit if heading is None or start == anchor else heading
        anchor = i
    if heading is not None:
        runs.append((start, len(xy) - 1))
    return runs


def _same_floor(a: tuple[Point, Point], b: tuple[Point, Point]) -> bool:
    """Whether two straight stretches (in metres) lie along the same line and share some length."""
    (ax, ay), (bx, by) = a
    length = math.hypot(bx - ax, by - ay)
    if length < 1e-9:
        return False
    ux, uy = (bx - ax) / length, (by - ay) / length
    (cx, cy), (dx, dy) = b
    other = math.hypot(dx - cx, dy - cy)
    if other < 1e-9 or abs(ux * (dy - cy) - uy * (dx - cx)) / other > math.sin(math.radians(15)):
        return False  # not parallel
    if max(abs(ux * (py - ay) - uy * (px - ax)) for px, py in b) > _SAME_LINE_M:
        return False  # parallel, but beside each other
    along = sorted((ux * (px - ax) + uy * (py - ay)) for px, py in b)
    return min(length, along[1]) - max(0.0, along[0]) >= _SHARED_M


def _lanes(chords: Sequence[tuple[Point, Point]]) -> list[tuple[int, int, int]]:
    """For each stretch: (the first stretch over the same floor, its place among them in time, how many)."""
    group = list(range(len(chords)))

    def root(i: int) -> int:
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    for i in range(len(chords)):
        for j in range(i + 1, len(chords)):
            if _same_floor(chords[i], chords[j]) or _same_floor(chords[j], chords[i]):
                group[root(j)] = root(i)
    members: dict[int, list[int]] = {}
    for i in range(len(chords)):
        members.setdefault(root(i), []).append(i)
    out = []
    for i in range(len(chords)):
        mates = members[root(i)]
        out.append((mates[0], mates.index(i), len(mates)))
    return out


def path_legs(samples_m: Sequence[Point], to_px: Callable[[float, float], Point]) -> list[Leg]:
    """The driven path (ground-truth positions, metres) as legs in pixels, overlapping ones in lanes."""
    runs = _straight_runs(samples_m)
    chords = [(samples_m[first], samples_m[last]) for first, last in runs]
    lanes = _lanes(chords)
    legs: list[Leg] = []
    for (first, last), (leader, place, size) in zip(runs, lanes):
        pixels = [to_px(x, y) for x, y in samples_m[first:last + 1]]
        direction = _unit(pixels[0], pixels[-1])
        # Every leg of a group shares the normal of the group's first leg, so lanes are parallel.
        g_first, g_last = runs[leader]
        gd = _unit(to_px(*samples_m[g_first]), to_px(*samples_m[g_last]))
        normal = (-gd[1], gd[0])
        offset = (place - (size - 1) / 2) * LANE_SPACING_PX
        moved = tuple((x + normal[0] * offset, y + normal[1] * offset) for x, y in pixels)
        legs.append(Leg(moved, direction, normal, offset, first, last, place, size))
    return legs


def _unit(a: Point, b: Point) -> Point:
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    return (dx / length, dy / length) if length > 1e-12 else (1.0, 0.0)


def _arrows(legs: Iterable[Leg]) -> list[Arrow]:
    """Arrows along every leg long enough to hold one: evenly spaced, on the leg's line.

    Legs in neighbouring lanes have their arrows moved on by two arrow lengths
    per lane, so that arrows of an out-and-back do not sit side by side.
    """
    arrows = []
    for leg in legs:
        length = leg.length_px
        if length < ARROW_MIN_LEG_PX:
            continue
        count = max(1, int(length // ARROW_EVERY_PX))
        stagger = leg.lane * 2 * ARROW_LENGTH_PX
        for n in range(count):
            at = (length * (n + 0.5) / count + ARROW_LENGTH_PX / 2 + stagger) % length
            arrows.append(Arrow(_point_along(leg.points, max(at, ARROW_LENGTH_PX)), leg.direction))
    return arrows


def _point_along(points: Sequence[Point], distance: float) -> Point:
    for a, b in zip(points, points[1:]):
        step = math.dist(a, b)
        if step >= distance and step > 0:
            t = distance / step
            return a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t
        distance -= step
    return points[-1]


# --- labels ------------------------------------------------------------------------------------------


def _free_spot(text: str, role: str, rgb: RGB, candidates: Iterable[Point], taken: Sequence[Box],
               bounds: Box) -> Label:
    """The label at the first candidate top-left corner whose box is inside ``bounds`` and clear of ``taken``."""
    first: Label | None = None
    for left, top in candidates:
        label = Label(text, left, top, rgb, role)
        first = first or label
        if label.box.within(bounds) and not any(label.box.overlaps(t) for t in taken):
            return label
    assert first is not None, "expected at least one place to try"
    return first


def _corners(centre: Point, w: float, h: float, near: float, far: float) -> Iterable[Point]:
    """Top-left corners for a w x h box diagonally beside ``centre``: SE, NE, SW, NW, then further out."""
    cx, cy = centre
    d = near
    while d <= far:
        yield cx + d, cy + d
        yield cx + d, cy - d - h
        yield cx - d - w, cy + d
        yield cx - d - w, cy - d - h
        d += 2.0


# --- the whole picture -------------------------------------------------------------------------------


def draw_world(world: World, px_per_m: float = 400.0, margin_m: float = 0.05, title: str | None = None) -> Drawing:
    """The picture of ``world`` as geometry; the scene fills the top, the title and legend a band below it.

    Scene pixel of a point in metres: ``((x - min_x + margin_m) * px_per_m, (max_y + margin_m - y) * px_per_m)``
    over the floor's tape and the obstacles.
    """
    plan = world.plan
    px, width, scene_height = scene_pixels(world, px_per_m, margin_m)

    def box_m(min_x: float, min_y: float, max_x: float, max_y: float) -> Box:
        (left, top), (right, bottom) = px(min_x, max_y), px(max_x, min_y)
        return Box(left, top, right, bottom)

    scene = Box(0, 0, width, scene_height)
    fills: list[Fill] = []
    labels: list[Label] = []
    for ob in plan.obstacles:
        r = ob.rect
        area = box_m(r.min_x, r.min_y, r.max_x, r.max_y)
        fills.append(Fill(area, OBSTACLE_RGB.get(ob.kind, OTHER_OBSTACLE_RGB)))
        name = Label(ob.id, area.left + _GAP_PX, area.top + _GAP_PX, (255, 255, 255), f"obstacle:{ob.id}")
        if ob.kind != "wall" and name.box.within(area):
            labels.append(name)
    fills += [Fill(box_m(r.min_x, r.min_y, r.max_x, r.max_y), TAPE_RGB) for r in world.floor.rects]
    half = BOX_SIDE_M / 2
    boxes = {box_id: box_m(bx - half, by - half, bx + half, by + half)
             for box_id, (bx, by) in world.box_positions().items()}
    fills += [Fill(b, BOX_RGB, outline=TEXT_RGB) for b in boxes.values()]

    samples = [(x, y) for _t, x, y, _a in world.trajectory]
    legs = path_legs(samples, px) if len(samples) > 1 else []
    pose = world.pose()
    markers = [Marker("end", px(pose.x_m, pose.y_m), BODY_RADIUS_M * px_per_m,
                      (math.cos(pose.heading_rad), -math.sin(pose.heading_rad)))]
    if samples:
        markers.insert(0, Marker("start", px(*samples[0]), START_RADIUS_PX))

    taken = [m.box for m in markers] + list(boxes.values()) + [label.box for label in labels]
    near = (NODE_MARKER_HALF_M + 0.006) * px_per_m
    for node_id, (nx, ny) in plan.nodes.items():
        text = node_id.removeprefix("node")
        w, h = text_size(text, TEXT_SCALE)
        spot = _free_spot(text, f"node:{node_id}", TEXT_RGB, _corners(px(nx, ny), w, h, near, near + 80), taken,
                          scene)
        labels.append(spot)
        taken.append(spot.box)
    for box_id, b in boxes.items():
        w, h = text_size(box_id, TEXT_SCALE)
        spots = [(b.right + _GAP_PX, b.top), (b.left - _GAP_PX - w, b.top), (b.left, b.bottom + _GAP_PX),
                 (b.left, b.top - _GAP_PX - h)]
        spot = _free_spot(box_id, f"box:{box_id}", BOX_LABEL_RGB, spots, taken, scene)
        labels.append(spot)
        taken.append(spot.box)

    kinds = dict.fromkeys(ob.kind for ob in plan.obstacles)
    band_top = scene_height + _BAND_PAD_PX
    heading = title if title is not None else f"{plan.name}: the path the robot drove"
    labels.append(Label(heading, _BAND_PAD_PX, band_top, TEXT_RGB, "title"))
    explained = [("path", TRAJECTORY_RGB, "path driven (arrows: direction; a stretch driven twice: two lines)"),
                 ("start", TRAJECTORY_RGB, "start"), ("end", ROBOT_RGB, "robot at the end"),
                 ("fill", TAPE_RGB, "black tape (tracks, nodes)")]
    explained += [("fill", OBSTACLE_RGB.get(k, OTHER_OBSTACLE_RGB), k) for k in kinds]
    if boxes:
        explained.append(("fill", BOX_RGB, "box"))
    legend = legend_entries(explained, band_top + text_size(heading, TEXT_SCALE)[1] + _BAND_PAD_PX, width)
    height = round(max(e.swatch.bottom for e in legend) + _BAND_PAD_PX)
    return Drawing(width, height, scene_height, FLOOR_RGB, tuple(fills), tuple(legs), tuple(_arrows(legs)),
                   tuple(markers), tuple(labels), tuple(legend))


def scene_pixels(world: World, px_per_m: float, margin_m: float) -> tuple[Callable[[float, float], Point], int, int]:
    """The scene's metres-to-pixels map, its width and its height: the floor's tape and the obstacles, with a margin."""
    rects = [*world.floor.rects, *(o.rect for o in world.plan.obstacles)]
    x0 = min(r.min_x for r in rects) - margin_m
    y1 = max(r.max_y for r in rects) + margin_m
    width = round((max(r.max_x for r in rects) + margin_m - x0) * px_per_m)
    height = round((y1 - (min(r.min_y for r in rects) - margin_m)) * px_per_m)

    def px(x: float, y: float) -> Point:
        return (x - x0) * px_per_m, (y1 - y) * px_per_m

    return px, width, height


def picture_bytes(warehouse: WarehouseMap, px_per_m: float = 400.0, margin_m: float = 0.05) -> int:
    """About how much memory painting a picture of ``warehouse`` takes (its canvas), known before any job.

    The robot quotes it when a memory cap is too small for a job with ``--render``.
    """
    pad = NODE_MARKER_HALF_M + margin_m
    xs = [n.x_m for n in warehouse.nodes.values()] + [v for o in warehouse.obstacles for v in (o.min_x_m, o.max_x_m)]
    ys = [n.y_m for n in warehouse.nodes.values()] + [v for o in warehouse.obstacles for v in (o.min_y_m, o.max_y_m)]
    width = (max(xs) - min(xs) + 2 * pad) * px_per_m
    height = (max(ys) - min(ys) + 2 * pad) * px_per_m + 4 * text_size("X", TEXT_SCALE)[1]  # the band
    return math.ceil(width * height * 3)


def legend_entries(entries: Sequence[tuple[str, RGB, str]], top: float, width: int) -> list[LegendEntry]:
    """Swatch and words for each entry, left to right, wrapping before the right edge."""
    sw, sh = _LEGEND_SWATCH
    row_h = max(sh, text_size("X", TEXT_SCALE)[1]) + _BAND_PAD_PX
    x, y = _BAND_PAD_PX, top
    out = []
    for kind, rgb, text in entries:
        tw, th = text_size(text, TEXT_SCALE)
        if x > _BAND_PAD_PX and x + sw + _GAP_PX * 2 + tw > width - _BAND_PAD_PX:
            x, y = _BAND_PAD_PX, y + row_h
        swatch = Box(x, y + (th - sh) / 2, x + sw, y + (th + sh) / 2)
        out.append(LegendEntry(kind, rgb, swatch, Label(text, swatch.right + _GAP_PX * 2, y, TEXT_RGB, "legend")))
        x = swatch.right + _GAP_PX * 2 + tw + 6 * _GAP_PX
    return out
