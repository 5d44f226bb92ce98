"""The fleet's snapshot hub: the latest picture of the whole fleet, for the views and the dashboard.

The runner feeds it what it already has: the world's snapshots (every
robot's pose, heading and load), the world's events (boxes, contacts,
robots lifted off), and the coordinator's state (tasks, reservations and
waits, each robot's STATUS: its task, plan step, POB and queue), plus the
last CLAMR messages the coordinator exchanged.  Nothing extra is asked of
the robots, so a viewer costs the memory-capped robot processes nothing.

A subscriber gets a bounded queue; when it falls behind, its oldest
snapshot is dropped, so a slow viewer never holds up the world.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from typing import Any

__all__ = ["FleetHub", "Snapshot"]

Snapshot = dict[str, Any]


class FleetHub:
    """Merges the world's and the coordinator's views of the fleet into one snapshot."""

    def __init__(self, coordinator_state: Callable[[], dict[str, Any]], messages: Callable[[], list[str]],
                 keep_events: int = 200) -> None:
        self._coordinator_state = coordinator_state
        self._messages = messages
        self.world: dict[str, Any] = {"time_s": 0.0, "robots": {}, "contacts": 0}
        self.boxes: dict[str, str | None] = {}
        self.events: deque[str] = deque(maxlen=keep_events)
        #: Where each robot the world took off the floor was last seen (its marker stays there).
        self.last_poses: dict[str, dict[str, Any]] = {}
        self._subscribers: list[asyncio.Queue[Snapshot]] = []

    def on_world(self, message: dict[str, Any]) -> None:
        """A line of the world's stream."""
        kind = message.get("type")
        if kind == "snapshot":
            self.world = message
            self.publish()
        elif kind == "robot-lost":
            pose = self.world.get("robots", {}).get(message.get("robot"))
            if pose is not None:
                self.last_poses[message["robot"]] = dict(pose, load=None)
        elif kind == "box":
            self.boxes[message["box"]] = message.get("place")

    def note(self, time_s: float, text: str) -> None:
        self.events.append(f"[{time_s:7.2f} s] {text}")

    def snapshot(self) -> Snapshot:
        return {
            "time_s": self.world.get("time_s", 0.0),
            "poses": {**self.last_poses, **self.world.get("robots", {})},
            "gone": sorted(self.last_poses),
            "contacts": self.world.get("contacts", 0),
            "boxes": dict(self.boxes),
            "coordinator": self._coordinator_state(),
            "events": list(self.events)[-20:],
            "messages": self._messages(),
        }

    def subscribe(self, size: int = 8) -> asyncio.Queue[Snapshot]:
        """A queue of snapshots (the newest ``size``; older ones are dropped when it is full)."""
        queue: asyncio.Queue[Snapshot] = asyncio.Queue(maxsize=size)
        self._subscribers.append(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue[Snapshot]) -> None:
        if queue in self._subscribers:
            self._subscribers.remove(queue)

    def publish(self) -> None:
        if not self._subscribers:
            return
        snap = self.snapshot()
        for queue in self._subscribers:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(snap)
