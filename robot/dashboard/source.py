"""What a dashboard shows and whom it asks: the :class:`Source` protocol and the scene of a map.

A source gives the page three things: the scene (the map, once), snapshots
(the whole picture, again and again) and the operator's requests.  The
fleet's source (:mod:`robot.dashboard.fleet`) reads the runner's hub and
asks the robots through the coordinator; a single robot's
(:mod:`robot.dashboard.robot`) reads the state the robot process streams
to it and asks the robot over CLAMR.  Both give snapshots of one shape:

    {"time_s": 12.5,
     "robots": {"robot1": {"x": 0.0, "y": 1.2, "heading_deg": 90.0, "holding": "box1", "at": "n02",
                           "task": "t3", "plan": ["(!move robot1 n00 n01)", ...], "step": 2, "steps": 9,
                           "doing": "(!move robot1 n01 n02)", "pob": "FOLLOW_LINE", "queue": ["t5"],
                           "waiting": ["robot2"], "done": 1, "failed": 0, "cancelled": 0, "lost": false}},
     "boxes": {"box1": {"x": 0.0, "y": 1.2, "place": null}},
     "reserved": {"robot1": ["n00", "n00~n01", "n01"]},
     "tasks": [{"id": "t3", "robot": "robot1", "state": "awarded", "what": "box1 from n06 to n02"}],
     "messages": ["-> robot1 (REQUEST :action TASK ...)"], "events": ["[  12.50 s] t3 awarded to robot1"],
     "failures": [{"time_s": 40.1, "robot": "robot2", "task": "t4", "reason": "...", "diagnosis": null}]}
"""

from __future__ import annotations

import asyncio
from typing import Any, Protocol

import warehouse_maps as wm

__all__ = ["Source", "Snapshot", "Pages", "scene_of", "latest_only"]

Snapshot = dict[str, Any]


class Source(Protocol):
    """What :class:`~robot.dashboard.web.DashboardServer` serves."""

    def scene(self) -> dict[str, Any]: ...

    def snapshot(self) -> Snapshot: ...

    def subscribe(self) -> asyncio.Queue[Snapshot]: ...

    def unsubscribe(self, queue: asyncio.Queue[Snapshot]) -> None: ...

    async def dispatch(self, request: dict[str, Any]) -> dict[str, Any]: ...

    async def cancel(self, request: dict[str, Any]) -> dict[str, Any]: ...

    async def beliefs(self, request: dict[str, Any]) -> dict[str, Any]: ...


def scene_of(warehouse: wm.WarehouseMap, robots: list[str]) -> dict[str, Any]:
    """The map as plain data for the page's SVG: nodes and places, tracks, obstacles (shelves, ramp, walls)."""
    return {
        "name": warehouse.name,
        "nodes": [{"id": n.id, "x": n.x_m, "y": n.y_m} for n in warehouse.nodes.values()],
        "tracks": [{"a": t.a, "b": t.b} for t in warehouse.tracks],
        "obstacles": [{"id": o.id, "kind": o.kind, "min_x": o.min_x_m, "min_y": o.min_y_m, "max_x": o.max_x_m,
                       "max_y": o.max_y_m} for o in warehouse.obstacles],
        "places": sorted(warehouse.places),
        "robots": robots,
    }


def latest_only(queue: asyncio.Queue[Snapshot], snap: Snapshot) -> None:
    """Put ``snap`` in ``queue``, dropping the oldest when it is full: a slow page never holds anything up."""
    if queue.full():
        queue.get_nowait()
    queue.put_nowait(snap)


class Pages:
    """The part of a source every source shares: its scene, and the pages' queues of snapshots."""

    def __init__(self, scene: dict[str, Any]) -> None:
        self._scene = scene
        self._subscribers: list[asyncio.Queue[Snapshot]] = []

    def scene(self) -> dict[str, Any]:
        return self._scene

    def subscribe(self) -> asyncio.Queue[Snapshot]:
        queue: asyncio.Queue[Snapshot] = asyncio.Queue(maxsize=2)
        self._subscribers.append(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue[Snapshot]) -> None:
        if queue in self._subscribers:
            self._subscribers.remove(queue)

    @property
    def watched(self) -> bool:
        return bool(self._subscribers)

    def publish(self, snap: Snapshot) -> None:
        for queue in self._subscribers:
            latest_only(queue, snap)
