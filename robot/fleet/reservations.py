"""The coordinator's reservation table: who holds which nodes and tracks, who waits, and why.

A pure object, no I/O and no clocks (like :mod:`clamr`'s connection): the
coordinator feeds it requests and releases and sends what it answers.

* A robot always holds the node it stands on.
* ``request`` asks for a whole route (nodes and tracks) at once.  It is
  granted when no other robot holds any of it and no request that comes
  earlier in the total order (task number, then robot name) and shares a
  node or track with it is still waiting; otherwise it waits, all or nothing.
  A new request from a robot replaces its old reservation (all but the node
  it stands on).
* ``release`` gives back what a robot has driven past; ``drop`` everything
  of a robot that has gone (its lease lapsed).  Both answer with the
  waiting requests that can now be granted, in the total order.
* No route may pass through another robot's home: a robot waits at home,
  so a home must never be something another robot waits for.

Why this cannot deadlock is argued in docs/fleet.md ("No deadlock").  The
table still watches the waits-for graph and counts every cycle that forms
(:attr:`ReservationTable.deadlocks`), so a broken assumption shows.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from ..cpl.fleet_speech import track_key
from ..errors import FleetError

__all__ = ["ReservationTable", "Granted", "Waiting", "Decision", "track_key", "ReservationError"]


class ReservationError(FleetError):
    """A reservation request the coordinator refuses (a route through another robot's home, an unknown robot)."""


@dataclass(frozen=True)
class Granted:
    robot: str
    resources: frozenset[str]
    task: str


@dataclass(frozen=True)
class Waiting:
    robot: str
    blocked_by: tuple[str, ...]     # robots that hold what it needs, or asked for it first
    on: tuple[str, ...]             # the nodes and tracks in dispute
    task: str


Decision = Granted | Waiting


@dataclass
class _Request:
    robot: str
    resources: frozenset[str]
    priority: tuple[int, str]
    task: str


@dataclass
class ReservationTable:
    """Reservations of a fleet whose robots start at ``homes`` (robot -> node)."""

    homes: Mapping[str, str]
    standing: dict[str, str] = field(init=False)
    held: dict[str, frozenset[str]] = field(init=False)
    waiting: dict[str, _Request] = field(init=False)
    deadlocks: int = field(init=False, default=0)
    cycles: list[tuple[str, ...]] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self.standing = dict(self.homes)
        self.held = {robot: frozenset() for robot in self.homes}
        self.waiting = {}

    # --- questions ------------------------------------------------------------------
    def holder(self, resource: str) -> str | None:
        """The robot that holds ``resource`` (standing on it, or reserved), if any."""
        for robot, node in self.standing.items():
            if node == resource:
                return robot
        for robot, resources in self.held.items():
            if resource in resources:
                return robot
        return None

    def holds(self, robot: str) -> frozenset[str]:
        """Everything ``robot`` holds: its reservation and the node it stands on."""
        return self.held.get(robot, frozenset()) | {self.standing[robot]} if robot in self.standing else frozenset()

    def waits_for(self) -> dict[str, set[str]]:
        """The waits-for graph: each waiting robot and the robots it waits for."""
        return {robot: set(self._blockers(req)[0]) for robot, req in self.waiting.items()}

    # --- changes --------------------------------------------------------------------
    def request(self, robot: str, resources: Iterable[str], priority: int, task: str = "") -> Decision:
        """Ask for ``resources`` at once for ``robot`` (task number ``priority``)."""
        self._known(robot)
        wanted = frozenset(resources) | {self.standing[robot]}
        for other, home in self.homes.items():
            if other != robot and home in wanted:
                raise ReservationError(f"expected a route that keeps off the other robots' homes, found {home}, "
                                       f"{other}'s home, in {robot}'s")
        self.held[robot] = frozenset()      # the new plan's route replaces the old one
        self.waiting.pop(robot, None)
        request = _Request(robot, wanted, (priority, robot), task)
        blockers, disputed = self._blockers(request)
        if not blockers:
            self.held[robot] = wanted
            return Granted(robot, wanted, task)
        self.waiting[robot] = request
        self._watch_for_cycles(robot)
        return Waiting(robot, tuple(sorted(blockers)), tuple(sorted(disputed)), task)

    def release(self, robot: str, resources: Iterable[str], at: str) -> list[Granted]:
        """``robot`` is done with ``resources`` and stands on ``at`` now."""
        self._known(robot)
        self.standing[robot] = at
        self.held[robot] = (self.held[robot] - frozenset(resources)) | {at}
        return self._grant_waiting()

    def release_all(self, robot: str, at: str) -> list[Granted]:
        """``robot`` keeps only the node it stands on."""
        self._known(robot)
        self.standing[robot] = at
        self.held[robot] = frozenset({at})
        self.waiting.pop(robot, None)
        return self._grant_waiting()

    def drop(self, robot: str) -> list[Granted]:
        """``robot`` has gone: everything it held or asked for is free."""
        self.standing.pop(robot, None)
        self.held.pop(robot, None)
        self.waiting.pop(robot, None)
        return self._grant_waiting()

    # --- inside ---------------------------------------------------------------------
    def _known(self, robot: str) -> None:
        if robot not in self.standing:
            raise ReservationError(f"expected a robot of the fleet among {sorted(self.standing)}, found {robot}")

    def _blockers(self, request: _Request) -> tuple[set[str], set[str]]:
        blockers: set[str] = set()
        disputed: set[str] = set()
        for other in self.standing:
            if other == request.robot:
                continue
            clash = request.resources & self.holds(other)
            if clash:
                blockers.add(other)
                disputed |= clash
        for other, earlier in self.waiting.items():
            if other != request.robot and earlier.priority < request.priority:
                clash = request.resources & earlier.resources
                if clash:
                    blockers.add(other)
                    disputed |= clash
        return blockers, disputed

    def _grant_waiting(self) -> list[Granted]:
        granted: list[Granted] = []
        for request in sorted(self.waiting.values(), key=lambda r: r.priority):
            blockers, _ = self._blockers(request)
            if not blockers:
                del self.waiting[request.robot]
                self.held[request.robot] = request.resources
                granted.append(Granted(request.robot, request.resources, request.task))
        return granted

    def _watch_for_cycles(self, start: str) -> None:
        graph = self.waits_for()
        path: list[str] = []

        def visit(robot: str) -> tuple[str, ...] | None:
            if robot in path:
                return tuple(path[path.index(robot):])
            if robot not in graph:
                return None
            path.append(robot)
            for nxt in sorted(graph[robot]):
                found = visit(nxt)
                if found:
                    return found
            path.pop()
            return None

        cycle = visit(start)
        if cycle is not None:
            self.deadlocks += 1
            self.cycles.append(cycle)

    def wanted(self) -> dict[str, dict[str, list[str]]]:
        """For the dashboard's map: what each waiting robot wants, and which of it others hold or wait for first."""
        return {robot: {"wants": sorted(req.resources), "disputed": sorted(self._blockers(req)[1])}
                for robot, req in sorted(self.waiting.items())}

    def snapshot(self) -> dict[str, object]:
        """Plain data for views: what each robot holds and what it waits for."""
        return {
            "held": {robot: sorted(self.holds(robot)) for robot in sorted(self.standing)},
            "waiting": {robot: {"blocked_by": sorted(self._blockers(req)[0]), "task": req.task}
                        for robot, req in sorted(self.waiting.items())},
            "deadlocks": self.deadlocks,
        }
