"""What a person watching ``fleet-demo`` sees: the whole fleet, not one robot.

On a terminal, a rich live panel refreshed a few times a second from the
hub's snapshot: the map with every robot as its number where it really is
and the boxes on their places, then one row per robot (where it is, the
nodes it holds, its task and plan step, its POB, whom it waits for), then
the coordinator's last words.  Anywhere else, plain lines with the
simulated time: tasks announced and awarded, waits and grants, boxes
arriving and delivered, contacts, robots lost and their leases lapsing.
Both go to stderr; stdout carries the summary.
"""

from __future__ import annotations

import sys
import time
from typing import IO, TYPE_CHECKING, Any, Protocol

import warehouse_maps as wm

from ..view import ascii_map
from .hub import FleetHub

if TYPE_CHECKING:
    from rich.console import RenderableType

__all__ = ["FleetView", "PlainFleetView", "LiveFleetView", "QuietFleetView", "make_fleet_view", "fleet_map"]

LEGEND = "1-9 robot  o node  # node with a cargo place  B box on it  █ shelf  ▒ ramp"


class FleetView(Protocol):
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def line(self, time_s: float, text: str) -> None: ...
    def refresh(self) -> None: ...


class QuietFleetView:
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def line(self, time_s: float, text: str) -> None: ...
    def refresh(self) -> None: ...


class PlainFleetView:
    """One line per event, prefixed with the simulated time."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = stream or sys.stderr

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def refresh(self) -> None: ...

    def line(self, time_s: float, text: str) -> None:
        print(f"[{time_s:7.2f} s] {text}", file=self.stream, flush=True)


def fleet_map(warehouse: wm.WarehouseMap, snapshot: dict[str, Any], robots: list[str]) -> list[str]:
    """The map as text with every robot of ``snapshot`` drawn as its number (1 for the first robot)."""
    places = [node for node in snapshot.get("boxes", {}).values() if node]
    marks = []
    for rid, pose in snapshot.get("poses", {}).items():
        number = robots.index(rid) + 1 if rid in robots else 0
        marks.append((pose["x"], pose["y"], str(number % 10)))
    return ascii_map(warehouse, None, places, marks)


def _nodes(held: list[str], shown: int = 4) -> str:
    """The nodes a robot holds, briefly: ``n00 n01 n02 n03 +5``."""
    nodes = [r for r in held if "~" not in r]
    if not nodes:
        return "-"
    more = f" +{len(nodes) - shown}" if len(nodes) > shown else ""
    return " ".join(nodes[:shown]) + more


def _robot_rows(snapshot: dict[str, Any], robots: list[str]) -> list[list[str]]:
    coordinator = snapshot.get("coordinator", {})
    held = coordinator.get("reservations", {}).get("held", {})
    rows = []
    for number, rid in enumerate(robots, start=1):
        record = coordinator.get("robots", {}).get(rid, {})
        status = record.get("status", {})
        if record.get("lost_at_s") is not None:
            rows.append([f"{number} {rid}", "lost", "", "", "", f"lease lapsed at {record['lost_at_s']:.1f} s"])
            continue
        doing = " ".join(status.get("doing") or []) or "-"
        step = f"{status.get('step', 0)}/{status.get('steps', 0)} {doing}" if status.get("steps") else "-"
        waiting = status.get("waiting")
        rows.append([
            f"{number} {rid}",
            f"{status.get('at', '?')} {status.get('heading', '')}",
            _nodes(held.get(rid, [])),
            f"{record.get('task') or '-'}  {step}",
            status.get("pob") or "-",
            f"waits for {' '.join(waiting)}" if waiting else f"{record.get('tasks_done', 0)} done",
        ])
    return rows


class LiveFleetView:
    """A rich Live panel of the whole fleet, redrawn from the hub at most four times a second."""

    def __init__(self, hub: FleetHub, warehouse: wm.WarehouseMap, robots: list[str], title: str) -> None:
        from rich.console import Console

        self.hub = hub
        self.map = warehouse
        self.robots = robots
        self.title = title
        self.console = Console(stderr=True)
        self._live: Any = None
        self._last = 0.0

    def _render(self) -> RenderableType:
        from rich.console import Group
        from rich.panel import Panel
        from rich.table import Table
        from rich.text import Text

        snap = self.hub.snapshot()
        table = Table(box=None, padding=(0, 1), show_edge=False)
        for name in ("robot", "at", "holds", "task / step", "POB", "state"):
            table.add_column(name, no_wrap=True, overflow="ellipsis")
        for row in _robot_rows(snap, self.robots):
            table.add_row(*row)
        body = Group(
            Text("\n".join(fleet_map(self.map, snap, self.robots)), style="bold"),
            Text(LEGEND, style="dim"),
            Text(f"time {snap['time_s']:.1f} s simulated, robot-robot contacts {snap['contacts']}"),
            table,
            *[Text(line, overflow="ellipsis", no_wrap=True) for line in snap["events"][-6:]],
        )
        return Panel(body, title=self.title)

    def start(self) -> None:
        from rich.live import Live

        self._live = Live(self._render(), console=self.console, auto_refresh=False)
        self._live.start()

    def stop(self) -> None:
        if self._live is not None:
            self._live.update(self._render(), refresh=True)
            self._live.stop()
            self._live = None

    def refresh(self) -> None:
        now = time.monotonic()
        if self._live is not None and now - self._last > 0.25:
            self._last = now
            self._live.update(self._render(), refresh=True)

    def line(self, time_s: float, text: str) -> None:
        self.refresh()


def make_fleet_view(mode: str, hub: FleetHub, warehouse: wm.WarehouseMap, robots: list[str],
                    title: str) -> FleetView:
    """``auto``: live on a terminal, plain otherwise; or ``live``, ``plain``, ``quiet``."""
    if mode == "quiet":
        return QuietFleetView()
    if mode == "live" or (mode == "auto" and sys.stderr.isatty()):
        return LiveFleetView(hub, warehouse, robots, title)
    return PlainFleetView()
