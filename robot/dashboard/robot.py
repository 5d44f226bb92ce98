"""The dashboard of one robot, as a process beside it: ``python -m robot.dashboard.robot``.

``python -m robot --dashboard HOST:PORT`` starts this before its memory cap
is set and writes its state down this process's stdin
(:mod:`robot.dashboard.feed`: a ``hello`` line with the robot's CLAMR
address, then a ``state`` line per frame).  This process serves the page
(:mod:`robot.dashboard.web`), prints ``dashboard on http://HOST:PORT/``
on stdout, and sends the operator's requests to the robot over CLAMR, as
any peer would.  It ends when the robot closes the pipe.

When the robot requires tokens on its CLAMR port (``--token-file``), this
process authenticates to it as the robot itself (its own token, the
AUTHENTICATE exchange of docs/clamr.md) and the page's actions need an
operator token: one of ``--dashboard-token-file``'s, or else the robot's
own token, since that would let a peer in by ``clamr send`` anyway.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import warehouse_maps as wm
from clamr import Message, Performative, Symbol, encode_text, encode_value, from_plain, to_plain
from clamr.aio import ClamrClient
from clamr.aio.auth import authenticate
from clamr.errors import ClamrError

from ..comms.security import RobotSecurity, add_security_options, robot_security
from ..errors import AuthenticationError, BadTaskError, DashboardError
from ..lpl.terms import parse_atom
from .source import Pages, Snapshot, scene_of
from .tokens import OperatorTokens
from .web import DEFAULT_ADDRESS, DashboardServer, parse_dashboard_address

__all__ = ["RobotSource", "main"]

_OPERATOR = "operator"
#: The states a job ends in (a job's life: sent, queued at the robot, in progress, then one of these).
_ENDED = ("done", "failed", "cancelled", "lost")
_ANSWER_TIMEOUT_S = 30.0
_TASK_TIMEOUT_S = 3600.0


class RobotSource(Pages):
    """One robot for the dashboard: its frames from the pipe, its answers over CLAMR."""

    def __init__(self, warehouse: wm.WarehouseMap, robot: str, security: RobotSecurity | None = None) -> None:
        self.map = warehouse
        self.robot = robot.lower()
        self.security = security or RobotSecurity()
        #: A secured port binds the connection to the robot it authenticates as (issue 24): speak as that robot.
        self.sender = self.robot if self.security.listen_tokens or self.security.listen_tls else _OPERATOR
        super().__init__(scene_of(warehouse, [self.robot]))
        self.latest: Snapshot = {"time_s": 0.0, "robots": {}, "boxes": {}, "reserved": {}, "messages": [],
                                 "failures": []}
        self.clamr: tuple[str, int] | None = None
        self.hello = asyncio.Event()
        self.tasks: dict[str, dict[str, Any]] = {}
        self._events: list[str] = []
        #: What the operator must see, beside the robot's own failures: the page's jobs that failed, refusals.
        self._alerts: list[dict[str, Any]] = []
        self.ended: dict[str, Any] | None = None
        self._ids = itertools.count(1)
        self._client: ClamrClient | None = None
        self._running: set[asyncio.Task[None]] = set()

    # --- frames from the robot ---------------------------------------------------------
    def on_line(self, line: bytes) -> None:
        try:
            frame = json.loads(line)
        except ValueError:
            return
        if not isinstance(frame, dict):
            return
        if frame.get("type") == "hello":
            host, _, port = str(frame.get("clamr", "")).rpartition(":")
            if port.isdigit():
                self.clamr = (host.strip("[]"), int(port))
            self.hello.set()
        elif frame.get("type") == "state":
            self.latest = frame
            self._track(frame)
            self.publish(self.snapshot())

    def _track(self, frame: dict[str, Any]) -> None:
        """Each job's life from the robot's own frames: queued at the robot (its place), in progress (running)."""
        robot = (frame.get("robots") or {}).get(self.robot) or {}
        running = robot.get("task")
        queue = [str(q) for q in robot.get("queue") or []]
        for ident, task in self.tasks.items():
            if task["state"] in _ENDED:
                continue
            if running == ident:
                self._move(ident, "in progress")
                task.pop("place", None)
            elif ident in queue:
                task["place"] = queue.index(ident) + 1
                self._move(ident, "queued")

    def _now(self) -> float:
        return float(self.latest.get("time_s") or 0.0)

    def _move(self, ident: str, state: str) -> None:
        """``ident``'s job is now in ``state``: its life gets the step, with the robot's simulated time."""
        task, now = self.tasks[ident], self._now()
        if task["state"] == state:
            return
        task["state"] = state
        # The life's step names a queued job's place when it joined the queue: "queued (place 2)".
        step = f"queued (place {task['place']})" if state == "queued" and "place" in task else state
        task["states"].append({"state": step, "at_s": now})
        if state == "in progress" and task["started_s"] is None:
            task["started_s"] = now
        if state in _ENDED:
            task["ended_s"] = now
            task.pop("place", None)
            if task["started_s"] is None and state in ("done", "failed"):
                task["started_s"] = task["states"][-2]["at_s"]     # begun and ended between two frames

    # --- what the page reads -------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        out = {k: v for k, v in self.latest.items() if k not in ("type", "jobs")}
        out["tasks"] = [{"id": tid, **t} for tid, t in self.tasks.items()]
        out["events"] = list(self._events[-20:])
        out.setdefault("waits", {})
        if self.ended is not None:
            out["ended"] = self.ended
        own = list(out.get("failures") or [])
        reasons = {f.get("reason") for f in own}
        out["failures"] = own + [a for a in self._alerts[-20:] if not a.get("reason") or a["reason"] not in reasons]
        return out

    def end(self) -> None:
        """The robot has ended: the page says what it did, and its actions are refused from now on."""
        counts = self.latest.get("jobs") or {}
        done, failed, cancelled = (int(counts.get(k) or 0) for k in ("done", "failed", "cancelled"))
        jobs = done + failed + cancelled
        self.ended = {"text": f"run ended: {self.robot} did {jobs} job{'s' * (jobs != 1)} ({done} done, {failed} "
                              f"failed, {cancelled} cancelled) in {float(self.latest.get('time_s', 0.0)):.1f} s "
                              f"simulated", "summary": list(self._events[-20:])}
        self.publish(self.snapshot())

    def _refuse_after_end(self) -> None:
        if self.ended is not None:
            raise DashboardError(f"expected {self.robot} at work, found its run over ({self.ended['text']})")

    def _alert(self, kind: str, text: str, **more: Any) -> None:
        time_s = self.latest.get("time_s", 0.0)
        self._alerts.append({"id": f"page-{len(self._alerts) + 1}", "kind": kind, "robot": self.robot,
                             "time_s": time_s, "text": text, **more})


    # --- what the operator asks ----------------------------------------------------------
    async def _connection(self) -> ClamrClient:
        if self._client is not None and not self._client.closed:
            return self._client
        if self.clamr is None:
            raise DashboardError(f"expected {self.robot} to say where it listens, found no word yet")
        tls = self.security.client_tls if self.security.listen_tls is not None else None
        try:
            client = await ClamrClient.connect(*self.clamr, keepalive_s=None, ssl=tls)
        except (OSError, ClamrError) as exc:
            raise DashboardError(f"expected {self.robot} at {self.clamr[0]}:{self.clamr[1]}, found {exc}") from exc
        if self.security.listen_tokens is not None and self.security.token is not None:
            try:
                await authenticate(client, self.robot, self.security.token, timeout_s=_ANSWER_TIMEOUT_S)
            except ClamrError as exc:
                await client.aclose()
                raise DashboardError(f"{self.robot}: {exc}") from exc
        self._client = client
        return client

    def _check_robot(self, ask: dict[str, Any]) -> None:
        robot = ask.get("robot", self.robot)
        if robot != self.robot:
            raise DashboardError(f"expected the robot {self.robot}, found {robot!r:.40}")

    async def dispatch(self, ask: dict[str, Any]) -> dict[str, Any]:
        """``REQUEST :action TASK`` with the page's tasks as one job; answered in the task list when it ends."""
        self._refuse_after_end()
        self._check_robot(ask)
        text = ask.get("tasks")
        if not isinstance(text, str) or not text.strip():
            raise DashboardError("expected tasks, one per line, such as (unload robot1 block1 node11), found none")
        try:
            tasks = [parse_atom(line) for line in text.splitlines() if line.strip()]
        except BadTaskError as exc:
            self._alert("refused", f"dispatch to {self.robot} refused: {exc}")
            raise DashboardError(str(exc)) from exc
        ident = f"op-{next(self._ids)}"
        message = Message(Performative.REQUEST, action="TASK", id=ident, sender=self.sender,
                          params={"tasks": from_plain([tuple(p.lower() for p in t) for t in tasks])})
        client = await self._connection()
        now = self._now()
        self.tasks[ident] = {"robot": self.robot, "state": "sent", "what": " ".join(
            f"({' '.join(t).lower()})" for t in tasks), "created_s": now, "started_s": None, "ended_s": None,
            "states": [{"state": "sent", "at_s": now}]}
        task = asyncio.get_running_loop().create_task(self._follow(client, ident, message))
        self._running.add(task)
        task.add_done_callback(self._running.discard)
        return {"task": ident, "robot": self.robot}

    async def _follow(self, client: ClamrClient, ident: str, message: Message) -> None:
        try:
            replies = await client.exchange(message, timeout=_TASK_TIMEOUT_S)
        except (ClamrError, OSError) as exc:
            self._move(ident, "lost")
            self._alert("failed", f"{ident}: no answer from {self.robot} ({exc})", task=ident, reason=str(exc))
            self._events.append(f"{ident}: no answer ({exc})")
            return
        final = replies[-1]
        status = final.param("status")
        if final.is_failure:
            state = "failed"
        else:
            state = str(to_plain(status)).lower() if status is not None else "done"
        self._move(ident, state)
        reason = final.param("reason")
        if state == "failed":
            why = str(to_plain(reason)) if reason is not None else "no reason given"
            self._alert("failed", f"{ident} failed at {self.robot}: {why}", task=ident, reason=why)
        self._events.append(f"{ident} {state}" + (f": {to_plain(reason)}" if reason is not None else ""))

    async def cancel(self, ask: dict[str, Any]) -> dict[str, Any]:
        self._refuse_after_end()
        self._check_robot(ask)
        ident = ask.get("id")
        params: dict[str, Any] | None = None
        if ident not in (None, ""):
            if not isinstance(ident, str) or not ident.replace("-", "").isalnum():
                raise DashboardError(f"expected a job id such as op-1, found {ident!r:.40}")
            params = {"id": Symbol(ident)}
        message = Message(Performative.REQUEST, action="CANCEL", id=f"op-{next(self._ids)}", sender=self.sender,
                          params=params or {})
        return await self._ask(message)

    async def beliefs(self, ask: dict[str, Any]) -> dict[str, Any]:
        self._refuse_after_end()
        self._check_robot(ask)
        out = await self._ask(Message(Performative.QUERY, action="BELIEFS", id=f"op-{next(self._ids)}",
                                      sender=self.sender))
        facts = out["final"].param("facts")
        out["facts"] = [encode_value(f) for f in facts] if isinstance(facts, tuple) else []
        del out["final"]
        return out

    async def _ask(self, message: Message) -> dict[str, Any]:
        client = await self._connection()
        try:
            replies = await client.exchange(message, timeout=_ANSWER_TIMEOUT_S)
        except (ClamrError, OSError) as exc:
            raise DashboardError(f"{self.robot}: {exc}") from exc
        final = replies[-1]
        if final.is_failure:
            raise DashboardError(f"{self.robot}: {to_plain(final.param('reason') or 'refused')}")
        out: dict[str, Any] = {"robot": self.robot, "sent": encode_text(message),
                               "replies": [encode_text(r) for r in replies], "final": final}
        if message.action_name == "CANCEL":
            del out["final"]
        return out

    async def close(self) -> None:
        for task in list(self._running):
            task.cancel()
        if self._client is not None:
            with contextlib.suppress(Exception):
                await self._client.aclose()


def operator_tokens(args: argparse.Namespace, security: RobotSecurity) -> OperatorTokens | None:
    """Whose actions the page accepts: ``--dashboard-token-file``'s, else the robot's own token, else anyone's."""
    if args.dashboard_token_file is not None:
        return OperatorTokens.load(args.dashboard_token_file)
    if security.token is not None:
        return OperatorTokens.robots_own(args.robot_id, security.token, str(args.token_file))
    return None


async def serve(args: argparse.Namespace) -> int:
    host, port = parse_dashboard_address(args.address)
    try:
        security = robot_security(args, args.robot_id)
    except AuthenticationError as exc:
        raise DashboardError(str(exc)) from exc
    source = RobotSource(wm.load_map(args.map), args.robot_id, security)
    server = DashboardServer(source, host, port, operators=operator_tokens(args, security),
                             allow_hosts=args.allow_host)
    url = await server.start()
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader(limit=1 << 22)
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin.buffer)
    print(f"dashboard on {url}", flush=True)
    try:
        while line := await reader.readline():      # until the robot closes the pipe
            source.on_line(line)
        if args.keep_serving:
            await serve_after_run(source)
    finally:
        await source.close()
        await server.close()
    return 0


async def serve_after_run(source: RobotSource) -> None:
    """The robot's run is over: the page shows so and stays up until SIGINT or SIGTERM."""
    source.end()
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        await stop.wait()
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)


def _die_with_parent() -> None:
    """Ask Linux for SIGTERM when the robot that started this process dies (PR_SET_PDEATHSIG); elsewhere, nothing."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m robot.dashboard.robot",
                                description="Serve one robot's dashboard; the robot writes its state to stdin.")
    p.add_argument("--address", default=DEFAULT_ADDRESS, metavar="HOST:PORT")
    p.add_argument("--map", default="forklift")
    p.add_argument("--robot-id", default="robot1")
    add_security_options(p)
    p.add_argument("--dashboard-token-file", type=Path, default=None, metavar="FILE",
                   help="the operators' tokens ('NAME TOKEN' lines); default: the robot's own, --token-file's")
    p.add_argument("--keep-serving", action="store_true",
                   help="when the robot closes the pipe, keep serving the page (its result) until SIGINT or SIGTERM")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="a name besides the address's that the Host header may give (repeatable)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _die_with_parent()
    try:
        return asyncio.run(serve(args))
    except (DashboardError, wm.MapError) as exc:
        print(f"dashboard: error: {exc}", file=sys.stderr, flush=True)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
