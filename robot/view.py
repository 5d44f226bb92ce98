"""What a person watching the robot process sees.

On a terminal: a rich live view (the map with the robot and the boxes, the
current plan step and POB, the messages in and out, a progress bar over the
plan).  Anywhere else (a pipe, a log file, CI): plain timestamped lines.
Both go to stderr, so stdout carries only the end-of-job summaries.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Iterable
from typing import IO, TYPE_CHECKING, Protocol

import warehouse_maps as wm

from .comms.log import MessageRecord
from .errors import LplError
from .lpl.job import JobEvent
from .lpl.layer import SOURCE_NAMES, LocalPlanningLayer
from .lpl.translate import StepPobs
from .world import World

if TYPE_CHECKING:
    from rich.console import Console, RenderableType

__all__ = ["View", "PlainView", "LiveView", "QuietView", "make_view", "ascii_map", "LEGEND"]

_ARROWS = {"north": "^", "east": ">", "south": "v", "west": "<"}


class View(Protocol):
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def on_event(self, event: JobEvent) -> None: ...
    def on_message(self, record: MessageRecord) -> None: ...
    def note(self, text: str) -> None: ...


class QuietView:
    """No progress output at all (``--quiet``)."""

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def on_event(self, event: JobEvent) -> None: ...
    def on_message(self, record: MessageRecord) -> None: ...
    def note(self, text: str) -> None: ...


class PlainView:
    """One line per event, prefixed with the robot's simulated clock."""

    def __init__(self, world: World, stream: IO[str] | None = None, verbose_pobs: bool = True) -> None:
        self.world = world
        self.stream = stream or sys.stderr
        self.verbose_pobs = verbose_pobs

    def _line(self, text: str) -> None:
        print(f"[{self.world.time_s:7.2f} s] {text}", file=self.stream, flush=True)

    def start(self) -> None: ...
    def stop(self) -> None: ...

    def on_event(self, event: JobEvent) -> None:
        if event.kind == "step" and isinstance(event.data, StepPobs):
            self._line(f"step {event.step_index + 1}/{event.step_total} {event.text}: {len(event.data.pobs)} POBs")
        elif event.kind == "pob" and self.verbose_pobs:
            self._line(f"POB {event.text}")
        elif event.kind in ("plan", "replan", "note", "done"):
            self._line(event.text)

    def on_message(self, record: MessageRecord) -> None:
        arrow = "->" if record.direction == "out" else "<-"
        self._line(f"{arrow} {record.peer}: {record.text}")
        if record.why:
            self._line(f"why no plan: {record.why}")

    def note(self, text: str) -> None:
        self._line(text)


_FILL = {"shelf": "█", "ramp": "▒"}
LEGEND = "^>v< robot  o node  # node with a cargo place  B box on it  █ shelf  ▒ ramp"


def _cell_m(coords: list[float], per_gap: int) -> float:
    """Grid cell size: the smallest gap between node coordinates, split in ``per_gap`` cells."""
    gaps = [b - a for a, b in zip(coords, coords[1:]) if b - a > 1e-9]
    return (min(gaps) if gaps else 0.5) / per_gap


def _open_range(lo: float, hi: float) -> range:
    """The whole cell indices strictly between ``lo`` and ``hi`` (in cells)."""
    return range(math.floor(lo + 1e-9) + 1, math.ceil(hi - 1e-9))


def ascii_map(
    warehouse: wm.WarehouseMap,
    world: World | None = None,
    places: Iterable[str] = (),
    marks: Iterable[tuple[float, float, str]] = (),
) -> list[str]:
    """The map as text, north up: nodes 'o' (places '#'), tracks, shelves and the ramp,
    boxes 'B' beside the place they rest on, and the robot as an arrow where it really is.
    ``places`` (nodes whose place holds a box) and ``marks`` (``(x_m, y_m, text)``, such
    as a fleet's robots) are for callers with no World at hand.

    One column is a quarter of the smallest gap between node columns, one row
    half of the smallest gap between node rows, so tracks read as ``o---o``.
    """
    xs = sorted({round(n.x_m, 6) for n in warehouse.nodes.values()})
    ys = sorted({round(n.y_m, 6) for n in warehouse.nodes.values()})
    dx, dy = _cell_m(xs, 4), _cell_m(ys, 2)

    def ci(x: float) -> float:   # column, in cells from the westmost node
        return (x - xs[0]) / dx

    def rj(y: float) -> float:   # row, in cells from the northmost node
        return (ys[-1] - y) / dy

    stock = [o for o in warehouse.obstacles if o.kind in _FILL]
    cols = [0, round(ci(xs[-1]))]
    rows = [0, round(rj(ys[0]))]
    for o in stock:
        col_span, row_span = _open_range(ci(o.min_x_m), ci(o.max_x_m)), _open_range(rj(o.max_y_m), rj(o.min_y_m))
        if col_span and row_span:
            cols += [col_span[0], col_span[-1]]
            rows += [row_span[0], row_span[-1]]
    c0, r0 = min(cols), min(rows)
    grid = [[" "] * (max(cols) - c0 + 1) for _ in range(max(rows) - r0 + 1)]

    def put(col: float, row: float, mark: str) -> None:
        c, r = round(col) - c0, round(row) - r0
        if 0 <= r < len(grid) and 0 <= c < len(grid[0]):
            grid[r][c] = mark

    for o in stock:
        for c in _open_range(ci(o.min_x_m), ci(o.max_x_m)):
            for r in _open_range(rj(o.max_y_m), rj(o.min_y_m)):
                put(c, r, _FILL[o.kind])
    for t in warehouse.tracks:
        a, b = warehouse.node(t.a), warehouse.node(t.b)
        ca, ra, cb, rb = round(ci(a.x_m)), round(rj(a.y_m)), round(ci(b.x_m)), round(rj(b.y_m))
        if ra == rb:
            for c in range(min(ca, cb) + 1, max(ca, cb)):
                put(c, ra, "-")
        else:
            for r in range(min(ra, rb) + 1, max(ra, rb)):
                put(ca, r, "|")
    boxes: set[str] = set(places)
    if world is not None:
        for box in world.box_positions():
            on = world.box_place(box)
            if on:
                boxes.add(on)
    for node in warehouse.nodes.values():
        put(ci(node.x_m), rj(node.y_m), "#" if node.id in warehouse.places else "o")
    for node_id in boxes:   # one cell from the node towards its place's side: where the box sits
        node, (ux, uy) = warehouse.node(node_id), wm.HEADING_VECTORS[warehouse.places[node_id].side]
        put(ci(node.x_m) + ux, rj(node.y_m) - uy, "B")
    if world is not None:
        pose = world.pose()
        put(ci(pose.x_m), rj(pose.y_m), _ARROWS[pose.compass])
    for x, y, mark in marks:
        put(ci(x), rj(y), mark)
    return ["".join(r).rstrip() for r in grid]


class LiveView:
    """A rich Live panel, refreshed at most ten times a second."""

    def __init__(
        self,
        world: World,
        warehouse: wm.WarehouseMap,
        robot_id: str,
        lpl: LocalPlanningLayer | None = None,
        console: Console | None = None,
    ) -> None:
        from rich.console import Console

        self.lpl = lpl
        self.world = world
        self.map = warehouse
        self.robot_id = robot_id
        self.console = console or Console(stderr=True)
        self.messages: deque[str] = deque(maxlen=6)
        self.notes: deque[str] = deque(maxlen=3)
        # The one record every count on screen is drawn from.
        self.step = "-"          # the current step's text
        self.step_number = 0     # 1-based; 0 before the first step
        self.plan_total = 0      # steps in the current plan
        self.plan_source = ""
        self.pob = "-"
        self.pobs_done = 0
        self.pobs_total = 0
        #: The workstation's last diagnosis of a "no plan" ("" until there is one).
        self.why = ""
        self._live: object | None = None
        self._last = 0.0

    def _render(self) -> RenderableType:
        from rich.console import Group
        from rich.panel import Panel
        from rich.progress_bar import ProgressBar
        from rich.table import Table
        from rich.text import Text

        pose = self.world.pose()
        info = Table.grid(padding=(0, 1))
        info.add_row("time", f"{self.world.time_s:.1f} s simulated")
        near, off_m = self.world.nearest_node()
        at = f"at {near}" if off_m < 0.02 else f"near {near}"
        info.add_row("pose", f"x {_num(pose.x_m)} m  y {_num(pose.y_m)} m  facing {pose.compass}, {at}")
        info.add_row("gripper", f"holding {self.world.held_box()}" if self.world.held_box() else "empty")
        info.add_row("step", f"{self.step_number}/{self.plan_total} {self.step}" if self.step_number else "-")
        info.add_row("POB", self.pob)
        source = f" from the {self.plan_source}" if self.plan_source else ""
        info.add_row("plan", f"{self.plan_total} steps{source}; {self.pobs_done}/{self.pobs_total} POBs done")
        total = max(1, self.pobs_total)
        info.add_row("progress", ProgressBar(total=total, completed=min(self.pobs_done, total), width=40))
        if self.why:
            info.add_row(Text("why no plan", style="bold red"), Text(self.why, style="red"))
        body = Group(
            Text("\n".join(ascii_map(self.map, self.world)), style="bold"),
            Text(LEGEND, style="dim"),
            info,
            Text("messages:", style="dim"),
            *[Text(m, overflow="ellipsis", no_wrap=True) for m in self.messages],
            *[Text(n, style="yellow") for n in self.notes],
        )
        return Panel(body, title=f"{self.robot_id} on {self.map.name}")

    def start(self) -> None:
        from rich.live import Live

        # Not transient: the last frame stays above the job's summary.
        live = Live(self._render(), console=self.console, auto_refresh=False)
        live.start()
        self._live = live

    def stop(self) -> None:
        if self._live is not None:
            self._refresh(force=True)
            self._live.stop()  # type: ignore[attr-defined]
            self._live = None

    def _refresh(self, force: bool = False) -> None:
        now = time.monotonic()
        if self._live is not None and (force or now - self._last > 0.1):
            self._last = now
            self._live.update(self._render(), refresh=True)  # type: ignore[attr-defined]

    def on_event(self, event: JobEvent) -> None:
        if self._live is None:
            self.start()  # the next job began after a summary stopped the view
        if event.kind == "plan":
            self.plan_total, self.step_number, self.step = event.step_total, 0, "-"
            outcome = event.data
            source = getattr(outcome, "source", "")
            self.plan_source = SOURCE_NAMES.get(source, source)
            try:
                planned = self.lpl.translate(outcome.steps) if self.lpl is not None else []
                self.pobs_total = self.pobs_done + sum(len(s.pobs) for s in planned)
            except LplError:  # a plan that will not translate: the runner reports it
                self.pobs_total = self.pobs_done
        elif event.kind == "step":
            self.step, self.step_number, self.plan_total = event.text, event.step_index + 1, event.step_total
        elif event.kind == "pob":
            self.pob = event.text
        elif event.kind == "pob-done":
            self.pobs_done += 1
        elif event.kind in ("note", "replan", "done"):
            self.notes.append(event.text)
        self._refresh(force=event.kind in ("done", "plan"))

    def on_message(self, record: MessageRecord) -> None:
        arrow = "->" if record.direction == "out" else "<-"
        self.messages.append(f"{arrow} {record.text}")
        if record.why:
            self.why = record.why
        self._refresh(force=True)

    def note(self, text: str) -> None:
        self.notes.append(text)
        self._refresh()


def _num(value: float) -> str:
    text = f"{value:.2f}"
    return "0.00" if text == "-0.00" else text


def make_view(
    world: World,
    warehouse: wm.WarehouseMap,
    robot_id: str,
    mode: str = "auto",
    lpl: LocalPlanningLayer | None = None,
) -> View:
    """``auto``: live on a terminal, plain otherwise; or force ``live``/``plain``/``quiet``."""
    if mode == "quiet":
        return QuietView()
    if mode == "live" or (mode == "auto" and sys.stderr.isatty()):
        return LiveView(world, warehouse, robot_id, lpl)
    return PlainView(world)
