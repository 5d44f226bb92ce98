"""The dashboard's source for a fleet: the runner's hub for what it shows, the coordinator for whom it asks.

It runs in the runner's process (fleet-demo's), beside the capped robots,
never in them.  The robots send nothing for it that they would not send
anyway, but for their plan once per plan and their queue in their STATUS.
Snapshots are taken from the hub at most :data:`FRAME_S` apart (the world
publishes hundreds a wall second at 40x real time; a page needs ten).
"""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import Awaitable, Callable, Mapping, Sequence
from typing import Any

import warehouse_maps as wm
from clamr import Message, Performative, Symbol, encode_text, encode_value, request, to_plain

from ..dashboard.source import Pages, Snapshot, scene_of
from ..dashboard.web import DashboardServer, parse_dashboard_address
from ..errors import BadTaskError, CommsError, DashboardError, FleetError
from ..lpl.onboard import domain_task_names
from ..lpl.terms import Atom, format_atom, parse_atom
from ..stopping import cancel_and_wait
from .coordinator import Coordinator
from .hub import FleetHub

__all__ = ["FleetSource", "FRAME_S", "fleet_snapshot", "fleet_dashboard"]

#: Wall seconds between two snapshots sent to the pages.
FRAME_S = 0.1
#: The states a task ends in.
_ENDED = ("done", "delivered", "failed", "cancelled", "abandoned")
_OPERATOR = "operator"
#: The planning domain of a fleet's robots (robot.fleet.member's default).
FLEET_DOMAIN = "fleet"


def fleet_dashboard(address: str, warehouse: wm.WarehouseMap, announce: Callable[[str], None],
                    allow_hosts: Sequence[str] = ()) -> Callable[[FleetHub, Coordinator], Awaitable[None]]:
    """The runner's attachment that serves the fleet's dashboard on ``address`` until the run ends.

    ``announce`` gets the page's address (``http://HOST:PORT/``) once it listens; ``allow_hosts``: the
    names besides the address's that a ``Host`` header may give (``--dashboard-allow-host``).
    """
    console = FleetConsole(address, warehouse, announce, allow_hosts)

    async def dashboard(hub: FleetHub, coordinator: Coordinator) -> None:
        try:
            await console.attach(hub, coordinator)
        finally:
            await console.close()

    return dashboard


class FleetConsole:
    """fleet-demo's dashboard, which outlives the run: :meth:`attach` serves it beside the fleet (the
    runner's attachment); when the run is over, :meth:`end` shows its result and the page stays up
    until :meth:`close` (fleet-demo keeps serving until Ctrl-C, so the result can be read)."""

    def __init__(self, address: str, warehouse: wm.WarehouseMap, announce: Callable[[str], None],
                 allow_hosts: Sequence[str] = ()) -> None:
        self.host, self.port = parse_dashboard_address(address)
        self.map = warehouse
        self.announce = announce
        self.allow_hosts = allow_hosts
        self.source: FleetSource | None = None
        self.server: DashboardServer | None = None
        self.url: str | None = None

    async def attach(self, hub: FleetHub, coordinator: Coordinator) -> None:
        """Serve until the run ends (it cancels its attachments); the server itself stays up."""
        self.source = FleetSource(hub, coordinator, self.map)
        self.server = DashboardServer(self.source, self.host, self.port, allow_hosts=self.allow_hosts)
        self.url = await self.server.start()
        self.announce(self.url)
        self.source.start()
        try:
            await asyncio.Event().wait()
        finally:
            await self.source.stop()

    def end(self, headline: str, summary: Sequence[str]) -> None:
        """The run is over: every page shows ``headline`` and the summary, and its actions are disabled."""
        if self.source is not None:
            self.source.end(headline, summary)

    async def close(self) -> None:
        if self.source is not None:
            await self.source.close()
        if self.server is not None:
            server, self.server = self.server, None
            await server.close()


class FleetSource(Pages):
    """A fleet for the dashboard; ``start()`` the pump, ``close()`` it."""

    def __init__(self, hub: FleetHub, coordinator: Coordinator, warehouse: wm.WarehouseMap) -> None:
        self.hub = hub
        self.coordinator = coordinator
        self.map = warehouse
        # The scene names the run's boxes too, for the page's box picker (more appear in the snapshots).
        boxes = sorted({box.lower() for box, _place in coordinator.state.manifest})
        super().__init__({**scene_of(warehouse, list(coordinator.robots)), "boxes": boxes})
        self._pump: asyncio.Task[None] | None = None
        self._ids = itertools.count(1)
        self.ended: dict[str, Any] | None = None
        #: Each task's times (created, started, ended; simulated seconds) and when each one was delivered.
        self.history: dict[str, dict[str, float | None]] = {}
        self.deliveries: list[float] = []
        #: Each task's life so far: the states it went through, each with when it was first seen in it.
        self.changes: dict[str, list[dict[str, Any]]] = {}
        #: Each robot's waits for a route: [began, ended or None while it waits], simulated seconds.
        self.waits: dict[str, list[list[float | None]]] = {}
        #: Each task's spans of work, one per robot that began it (see :meth:`_attempt`).
        self.attempts: dict[str, list[dict[str, Any]]] = {}

    def start(self) -> None:
        self._pump = asyncio.get_running_loop().create_task(self._run(), name="dashboard-pump")

    async def stop(self) -> None:
        """Stop the pump (the run is over: nothing moves any more); the last picture stays."""
        if self._pump is not None:
            pump, self._pump = self._pump, None
            await cancel_and_wait([pump])  # the caller's own cancellation still comes through

    async def close(self) -> None:
        await self.stop()

    def end(self, headline: str, summary: Sequence[str]) -> None:
        """The run's result, on every page from now on; the operator's requests are refused."""
        self.ended = {"text": headline, "summary": list(summary)}
        self.publish(self.snapshot())

    async def _run(self) -> None:
        while True:
            await asyncio.sleep(FRAME_S)    # the pages' frame rate, not a wait for anything
            snap = self.snapshot()          # taken whether watched or not: the history keeps each task's times
            if self.watched:
                self.publish(snap)

    # --- what the page reads -------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        snap = fleet_snapshot(self.hub.snapshot(), self.map)
        self._track(snap)
        snap["figures"] = self._figures(snap)
        if self.ended is not None:
            snap["ended"] = self.ended
        return snap

    def _track(self, snap: Snapshot) -> None:
        """Each task's times, as first seen in each state (simulated seconds), onto the snapshot's tasks."""
        now = float(snap.get("time_s") or 0.0)
        for task in snap["tasks"]:
            seen = self.history.setdefault(task["id"], {"created_s": now, "started_s": None, "ended_s": None})
            state = task.get("state")
            changes = self.changes.setdefault(task["id"], [])
            if state is not None and (not changes or changes[-1]["state"] != state):
                changes.append({"state": state, "at_s": now})
            if state == "in progress" and seen["started_s"] is None:
                seen["started_s"] = now           # its robot began it (its STATUS names it)
            if state in _ENDED and seen["ended_s"] is None:
                seen["ended_s"] = now
                if seen["started_s"] is None:     # begun and ended between two frames: from its award
                    began = next((c["at_s"] for c in changes if c["state"] in ("awarded", "in progress")), None)
                    if began is None and not any(c["state"] == "queued" for c in changes):
                        began = seen["created_s"]
                    seen["started_s"] = began     # None: it never began (a queued job cancelled where it waited)
                if state in ("done", "delivered"):
                    self.deliveries.append(now)
            self._attempt(task, snap, now, seen)
            task.update(seen)
            task["states"] = list(changes)
        for rid, robot in snap["robots"].items():     # each robot's waits for a route, for the timeline
            spans = self.waits.setdefault(rid, [])
            if robot.get("waiting") and (not spans or spans[-1][1] is not None):
                spans.append([now, None])
            elif not robot.get("waiting") and spans and spans[-1][1] is None:
                spans[-1][1] = now

    def _attempt(self, task: dict[str, Any], snap: Snapshot, now: float, seen: dict[str, float | None]) -> None:
        """Who worked on the task when: a span per robot that began it, closed when it ended or was taken back.

        A task a robot lost or failed goes back to the contract net and may be begun again by another: its
        start is then the new robot's, and the first robot's span stays on that robot's row of the timeline.
        """
        attempts = self.attempts.setdefault(task["id"], [])
        state, robot = task.get("state"), task.get("robot")
        last = attempts[-1] if attempts and attempts[-1]["ended_s"] is None else None
        if last is not None and (state in ("pending", "held", "announced") or (robot and robot != last["robot"])):
            gone = (snap["robots"].get(last["robot"]) or {}).get("lost")
            last.update(ended_s=now, state="lost" if gone else "failed")     # taken back from it
            last = None
        if state == "in progress" and last is None and robot:
            attempts.append({"task": task["id"], "robot": robot, "state": state, "began_s": now, "ended_s": None})
            seen["started_s"] = now               # begun (again, maybe by another robot): its start is this one
        elif state in _ENDED and last is not None:
            last.update(ended_s=now, state=state)
        elif state in _ENDED and robot and not any(a["robot"] == robot for a in attempts) \
                and seen["started_s"] is not None and seen["ended_s"] == now:
            attempts.append({"task": task["id"], "robot": robot, "state": state, "began_s": seen["started_s"],
                             "ended_s": now})     # begun and ended between two frames

    def _figures(self, snap: Snapshot) -> dict[str, Any]:
        boxes = len(self.coordinator.state.manifest)
        delivered = sum(1 for t in snap["tasks"] if t.get("state") == "delivered")
        return {"boxes": boxes, "delivered": delivered, "deliveries": list(self.deliveries),
                "contacts": snap.get("contacts", 0), "deadlocks": self.coordinator.state.table.deadlocks,
                "waits": {rid: [list(span) for span in spans] for rid, spans in self.waits.items()},
                "spans": [dict(a) for attempts in self.attempts.values() for a in attempts]}

    def _refuse_after_end(self) -> None:
        if self.ended is not None:
            raise DashboardError(f"expected a fleet at work, found the run over ({self.ended['text']})")


    # --- what the operator asks ----------------------------------------------------------
    def _id(self) -> str:
        return f"op-{next(self._ids)}"

    async def dispatch(self, ask: dict[str, Any]) -> dict[str, Any]:
        """``{"robot": "robot1", "tasks": "(goto robot1 n03)\\n(goto robot1 n00)"}``: one job, via the coordinator.

        Answered in words: sent at once, or, to a busy robot, queued with its place (``queued``: 1 is next).
        """
        self._refuse_after_end()
        robot = _robot(ask)
        text = ask.get("tasks")
        if not isinstance(text, str) or not text.strip():
            raise DashboardError("expected tasks, one per line, such as (goto robot1 n03), found none")
        try:
            tasks = [parse_atom(line) for line in text.splitlines() if line.strip()]
            self._check(robot, tasks)
            sent = await self.coordinator.dispatch(robot, tasks)
        except (BadTaskError, FleetError, DashboardError) as exc:
            self.coordinator.state.alert("refused", robot, f"dispatch to {robot} refused: {exc}")
            raise DashboardError(str(exc)) from exc
        if sent.place:
            return {"task": sent.task.id, "robot": robot, "queued": sent.place,
                    "words": f"{sent.task.id} queued for {robot}, place {sent.place}: it runs when {robot} is free"}
        return {"task": sent.task.id, "robot": robot, "words": f"{sent.task.id} sent to {robot}"}

    def _check(self, robot: str, tasks: list[Atom]) -> None:
        """Refuse on the page what the robot would refuse: a task the domain lacks, another robot's task."""
        names = domain_task_names(FLEET_DOMAIN) or frozenset()
        known = sorted(n.lower() for n in names if n[0].isalpha())
        for task in tasks:
            what = format_atom(task).lower()
            if names and task[0] not in names:
                raise DashboardError(f"expected a task of the {FLEET_DOMAIN} domain ({', '.join(known)}), "
                                     f"found {what}")
            if len(task) < 2 or task[1] != robot.upper():
                raise DashboardError(f"expected a task for {robot} (its first argument), found {what}")
            for argument in task[2:]:
                self._check_argument(argument.lower(), what)

    def _check_argument(self, name: str, what: str) -> None:
        """A task's argument must be something of this fleet: a node of the map, a box, a robot."""
        nodes = {n.lower(): n for n in self.map.nodes}
        boxes = {b.lower() for b in self.hub.boxes} | {b.lower() for b, _place in self.coordinator.state.manifest}
        robots = {r.lower() for r in self.coordinator.robots}
        if name in nodes or name in boxes or name in robots:
            return
        looks_like = "box" if name.startswith(("box", "block")) else "node"
        if looks_like == "box":
            known = ", ".join(sorted(boxes)) or "none on the floor now"
            raise DashboardError(f"expected a box of the fleet ({known}), found {name} in {what}")
        ids = sorted(nodes)
        raise DashboardError(f"expected a node of the map {self.map.name} ({ids[0]} ... {ids[-1]}, "
                             f"{len(ids)} nodes), found {name} in {what}")

    async def cancel(self, ask: dict[str, Any]) -> dict[str, Any]:
        """``{"robot": "robot1", "id": "t3"}`` (or no id: the running job): ``REQUEST :action CANCEL``."""
        self._refuse_after_end()
        robot = _robot(ask)
        ident = ask.get("id")
        params: dict[str, Any] = {}
        if ident not in (None, ""):
            if not isinstance(ident, str) or not ident.replace("-", "").isalnum():
                raise DashboardError(f"expected a job or task id such as t3, found {ident!r:.40}")
            tasks = self.coordinator.state.dispatcher.tasks
            if ident.lower() not in tasks and ident[:1].lower() == "t" and ident[1:].isdigit():
                known = ", ".join(tasks) or "none yet"
                raise DashboardError(f"expected a task of the fleet ({known}), found {ident}")
            if self.coordinator.queued_for(ident) is not None:     # not begun: the coordinator still has it
                return await self._withdraw(robot, ident)
            params["id"] = Symbol(ident)
        out = await self._ask(robot, request("CANCEL", params or None, id=self._id(), sender=_OPERATOR))
        out["words"] = _cancel_in_words(robot, ident or "the running job", out.pop("final"))
        return out

    async def _withdraw(self, robot: str, ident: str) -> dict[str, Any]:
        """A queued job is cancelled where it waits, at the coordinator: its robot never hears of it."""
        try:
            task = await self.coordinator.withdraw(robot, ident)
        except FleetError as exc:
            raise DashboardError(str(exc)) from exc
        return {"robot": robot, "task": task.id, "replies": [],
                "words": f"{task.id} taken off {robot}'s queue: cancelled before it began"}

    async def beliefs(self, ask: dict[str, Any]) -> dict[str, Any]:
        """``{"robot": "robot1"}``: ``QUERY :action BELIEFS``, its facts as text."""
        self._refuse_after_end()
        robot = _robot(ask)
        out = await self._ask(robot, Message(Performative.QUERY, action="BELIEFS", id=self._id(), sender=_OPERATOR))
        facts = out.pop("final").param("facts")
        out["facts"] = [encode_value(f) for f in facts] if isinstance(facts, tuple) else []
        return out

    async def _ask(self, robot: str, message: Message) -> dict[str, Any]:
        try:
            replies = await self.coordinator.ask(robot, message)
        except (FleetError, CommsError) as exc:
            raise DashboardError(str(exc)) from exc
        final = replies[-1]
        if final.is_failure:
            raise DashboardError(f"{robot}: {to_plain(final.param('reason') or 'refused')}")
        return {"robot": robot, "sent": encode_text(message), "replies": [encode_text(r) for r in replies],
                "final": final}


def _cancel_in_words(robot: str, what: str, final: Message) -> str:
    """The CANCEL's answer for a person: ``robot2 cancelled t2``."""
    status = str(to_plain(final.param("status") or "done")).lower()
    if status == "done":
        return f"{robot} cancelled {what}"
    return f"{robot} answered the cancel of {what}: {status}"


def _robot(ask: Mapping[str, Any]) -> str:
    robot = ask.get("robot")
    if not isinstance(robot, str) or not robot.isalnum():
        raise DashboardError(f"expected a robot such as robot1, found {robot!r:.40}")
    return robot.lower()


def fleet_snapshot(hub: Mapping[str, Any], warehouse: wm.WarehouseMap) -> Snapshot:
    """The hub's snapshot in the dashboard's shape (:mod:`robot.dashboard.source`)."""
    co = hub.get("coordinator", {})
    poses = hub.get("poses", {})
    robots: dict[str, Any] = {}
    for rid, record in co.get("robots", {}).items():
        status = record.get("status", {})
        pose = poses.get(rid, {})
        doing = status.get("doing")
        if record.get("lost_at_s") is not None:
            robots[rid] = _lost(rid, record, pose)
            continue
        robots[rid] = {
            "x": pose.get("x"), "y": pose.get("y"), "heading_deg": pose.get("heading_deg"),
            "holding": pose.get("load") or (status.get("holding") if status.get("holding") != "nothing" else None),
            "at": status.get("at"), "task": record.get("task"), "plan": status.get("plan") or [],
            "step": status.get("step", 0), "steps": status.get("steps", 0),
            "doing": f"({' '.join(doing)})" if doing else None, "pob": status.get("pob"),
            "heading_to": _heading_to(doing),
            "queue": [*record.get("queued", []), *(status.get("queue") or [])], "waiting": status.get("waiting"),
            "done": record.get("tasks_done", 0), "failed": status.get("failed", 0),
            "cancelled": status.get("cancelled", 0), "lost": record.get("lost_at_s") is not None,
        }
    boxes: dict[str, Any] = {}
    carried = {pose.get("load"): rid for rid, pose in poses.items() if pose.get("load")}
    for box, place in hub.get("boxes", {}).items():
        if place is not None and place in warehouse.nodes:
            node = warehouse.nodes[place]
            boxes[box] = {"x": node.x_m, "y": node.y_m, "place": place}
        elif box in carried:
            pose = poses[carried[box]]
            boxes[box] = {"x": pose["x"], "y": pose["y"], "place": None, "carried_by": carried[box]}
    running = {rid: (r.get("status") or {}).get("task") for rid, r in co.get("robots", {}).items()
               if r.get("lost_at_s") is None}
    tasks = [{"id": tid, "robot": t.get("robot"), "state": _task_state(tid, t, hub.get("boxes", {}), running),
              "what": _what(t), **({"place": t["place"]} if "place" in t else {})}
             for tid, t in co.get("tasks", {}).items()]
    reservations = co.get("reservations", {})
    waits = {rid: {**wait, **co.get("wanted", {}).get(rid, {})}
             for rid, wait in reservations.get("waiting", {}).items()}
    return {
        "time_s": hub.get("time_s", 0.0), "robots": robots, "boxes": boxes,
        "reserved": reservations.get("held", {}), "waits": waits,
        "tasks": tasks, "messages": hub.get("messages", []), "events": hub.get("events", []),
        "failures": co.get("failures", []), "contacts": hub.get("contacts", 0),
    }


def _heading_to(doing: Sequence[str] | None) -> str | None:
    """The node a robot's current move goes to: ``(!move robot1 n00 n01)`` -> ``n01``; None when not moving."""
    if doing and len(doing) == 4 and str(doing[0]).lower() == "!move":
        return str(doing[3]).lower()
    return None


def _lost(rid: str, record: Mapping[str, Any], pose: Mapping[str, Any]) -> dict[str, Any]:
    """A robot whose lease lapsed: where it stopped, why it counts as lost; no task, plan or step of its own."""
    status = record.get("status", {})
    return {
        "x": pose.get("x"), "y": pose.get("y"), "heading_deg": pose.get("heading_deg"), "holding": None,
        "at": status.get("at"), "task": None, "plan": [], "step": 0, "steps": 0, "doing": None, "pob": None,
        "queue": [], "waiting": None, "done": record.get("tasks_done", 0), "failed": status.get("failed", 0),
        "cancelled": status.get("cancelled", 0), "lost": True,
        "lost_note": record.get("lost_note") or f"{rid} lost at {record['lost_at_s']:.1f} s",
    }


def _task_state(tid: str, task: Mapping[str, Any], boxes: Mapping[str, Any],
                running: Mapping[str, Any]) -> str | None:
    """The coordinator's state, truer: a box task whose box lies on its target is delivered, whatever its
    robot said; an awarded task its robot reports running (its STATUS's ``task``) is in progress."""
    state = task.get("state")
    if task.get("box") and not task.get("given") and boxes.get(task["box"]) == task.get("to"):
        return "delivered"
    if state == "awarded" and task.get("robot") and running.get(task["robot"]) == tid:
        return "in progress"
    return state


def _what(task: Mapping[str, Any]) -> str:
    if task.get("given"):
        return " ".join(task["given"])
    return f"{task.get('box')} from {task.get('from')} to {task.get('to')}"
