"""The asyncio CLAMR server: one :class:`RobotConnection` per TCP connection.

Shaped after hypercorn: :func:`clamr.aio.serve` accepts and gives each
connection a :class:`clamr.aio.ClamrStream` (sans-I/O
:class:`clamr.Connection` underneath, idle read timeout, serialised writes
with a write timeout, ``finally: close``); a :class:`RobotConnection` turns
its events into answers.  A PLAN request, once acknowledged, is handed to
the server's :class:`~workstation.pipeline.PlanPipeline`, which owns every
plan in progress, so a robot can ask for several plans, or for the status,
while one is being made, and a shutdown sees them all.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import shutil
import socket
import tempfile
from pathlib import Path
from typing import Any

import clamr
from clamr import Message, Performative, ProtocolViolation
from clamr.aio import ClamrServer, ClamrStream, serve
from clamr.aio.auth import admit
from workstation.answers import RecentAnswers
from workstation.backends import Backend, make_backend
from workstation.cert_expiry import expiry_warning
from workstation.config import WorkstationConfig
from workstation.limits import Dispatcher, TokenBucket
from workstation.pipeline import PlanPipeline
from workstation.process_loads import ProcessLoads
from workstation.registry import DomainRegistry
from workstation.reqlog import RequestLog
from workstation.security import LinkSecurity, connection_identity, link_security, sender_refusal
from workstation.shared_answers import SharedAnswers
from workstation.stats import Stats
from workstation.wire import plan_to_wire, to_request_value

log = logging.getLogger(__name__)

__all__ = ["WorkstationServer", "RobotConnection", "to_request_value", "plan_to_wire"]


class RobotConnection:
    """One robot's connection: dispatch its messages, run plan requests as tasks.

    The stream (read timeout, serialised writes, close) is a
    :class:`clamr.aio.ClamrStream` handed over by :func:`clamr.aio.serve`.
    """

    def __init__(self, server: WorkstationServer, stream: ClamrStream, robot: str | None = None) -> None:
        self.server = server
        #: The robot this connection authenticated as (None: authentication is off). The check that a
        #: request's ``:sender`` names this robot belongs in :meth:`handle`, before a request is planned.
        self.robot = robot
        #: The robots this connection may speak for (None: unbound, any :sender is taken at its word).
        self.identity = connection_identity(stream, robot)
        self.config = server.config
        self.stream = stream
        self.bucket = TokenBucket(self.config.rate_per_s, self.config.rate_burst)
        self.tasks: set[asyncio.Task[None]] = set()
        peer = stream.peername
        self.peer = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else str(peer)

    def next_id(self) -> str:
        return self.server.next_id()

    def sender_of(self, message: Message) -> str:
        """Who asks, for sharing the planner slots: the authenticated robot, else the request's ``:sender``.

        With authentication off a lab's robots often share one address (NAT,
        one host), so the address cannot tell them apart; a peer that lies
        about its ``:sender`` is what authentication is for. A request
        without one counts as its connection's.
        """
        if self.robot is not None:
            return f"robot {self.robot.lower()}"
        if message.sender is not None:
            return f"robot {str(message.sender).lower()}"
        return f"peer {self.peer}"

    async def send(self, message: clamr.AnyMessage, encoded: bytes | None = None) -> None:
        """Encode (unless ``encoded`` is its line) and write one message; a connection gone or stalled is dropped
        quietly."""
        try:
            try:
                await self.stream.send(message, encoded)
            except clamr.LocalProtocolError as exc:
                # Our own answer is illegal now (e.g. too long): say so instead.
                await self.stream.send(clamr.inform_failure(
                    getattr(message, "in_reply_to", None),
                    reason=f"planner-output: the answer could not be sent: {exc}",
                    id=self.next_id(), sender=self.config.name, code="planner-output",
                ))
        except clamr.ClamrConnectionClosed:
            pass

    async def fail(self, to: clamr.AnyMessage | clamr.Id | None, code: str, detail: str) -> None:
        await self.send(clamr.inform_failure(to, reason=f"{code}: {detail}", id=self.next_id(),
                                             sender=self.config.name, code=code))

    async def run(self) -> None:
        """Serve until the robot closes, idles out, or the server shuts down.

        When the robot's side ends, the connection still waits for the plans
        it asked for, since a robot that half-closed is owed their answers.
        A cancellation is never held up by them: the plans belong to the
        server's pipeline, which answers or cancels them itself.
        """
        self.server.stats.connections += 1
        try:
            while True:
                try:
                    event = await self.stream.next_event()
                except clamr.SlowPeer as exc:
                    await self.fail(None, "limit", str(exc))
                    break
                except clamr.ClamrTimeout:
                    break
                if isinstance(event, clamr.ConnectionClosed):
                    break
                await self.handle(event)
            # Gone: its queued requests are dropped, its running ones cancelled unless a copy asked on
            # another connection waits for them (see PlanPipeline.drop).
            self.server.pipeline.drop(self)
            while self.tasks:
                await asyncio.wait(list(self.tasks))  # never raises a plan's outcome; a cancellation gets through
        finally:
            self.server.stats.connections -= 1

    async def handle(self, event: object) -> None:
        if isinstance(event, ProtocolViolation):
            to = event.message if isinstance(event.message, Message) and event.message.id is not None else None
            code = "limit" if event.kind.name in ("LINE_TOO_LONG", "TOO_DEEP") else "bad-request"
            # A line refused unread is answered in reply to the id its first bytes show, so its robot is told.
            target: clamr.AnyMessage | clamr.Id | None = to if to is not None and self._owes(to) else event.request_id
            with contextlib.suppress(clamr.LocalProtocolError):
                await self.fail(target, code, f"line {event.line_number}: {event.reason}")
            return
        if isinstance(event, (clamr.Sequence, clamr.Conditional)):
            # Answered in reply to the complex message's id when it has one, so the peer is not left waiting.
            owed = event.id is not None and event.id in self.stream.connection.owed
            await self.fail(event if owed else None, "unsupported", f"expected REQUEST PLAN or QUERY STATUS, found a "
                            f"{type(event).__name__.upper()}: the workstation runs no actions and holds no beliefs "
                            "to test a CONDITIONAL against; send complex messages to a robot, or the messages one "
                            "by one")
            return
        if not isinstance(event, Message):
            await self.fail(None, "unsupported", f"expected a simple speech act, found a {type(event).__name__}; "
                            "send the messages one by one")
            return
        if (wrong_sender := sender_refusal(self.identity, event)) is not None:
            await self._refuse(event, "unauthorized", wrong_sender)
            return
        if not self.bucket.allow():
            await self._refuse(event, "limit", f"expected at most {self.config.rate_per_s:g} messages a second "
                               f"(burst {self.config.rate_burst}), found more; slow down")
            return
        if event.performative is Performative.REQUEST and event.action is not None and event.action.is_("plan"):
            if len(self.tasks) >= self.config.max_in_flight_per_connection:
                await self._refuse(event, "busy", f"expected at most {self.config.max_in_flight_per_connection} "
                                   "requests in flight on one connection, found more; wait for answers")
                return
            await self._acknowledge(event)
            task = self.server.pipeline.submit(self, event, self.sender_of(event))
            self.tasks.add(task)
            task.add_done_callback(self.tasks.discard)
            return
        if event.performative is Performative.QUERY and event.action is not None and event.action.is_("status"):
            await self.send(clamr.inform_status(event, self.server.status(), id=self.next_id(),
                                                sender=self.config.name))
            return
        if event.performative is Performative.INFORM or event.performative is Performative.ACK_LEDGE:
            return  # nothing is owed for these
        await self._refuse(event, "unsupported", f"expected REQUEST PLAN or QUERY STATUS, found "
                           f"{event.performative.value} {event.action.name if event.action else ''}".rstrip())

    async def _acknowledge(self, request: Message) -> None:
        """The ACK-LEDGE, held for the plan's first step: a plan made in it leaves in the same write.

        It goes out at the latest when that step ends (see
        :meth:`clamr.aio.ClamrStream.send_soon`), so a robot whose plan goes
        to a worker or waits for a slot has its ACK-LEDGE as soon as before,
        but for the checks of its request.
        """
        ack = clamr.acknowledge(request, id=self.next_id(), sender=self.config.name)
        try:
            self.stream.send_soon(ack)
        except clamr.LocalProtocolError:
            await self.send(ack)  # says why, as for any message of ours that cannot go
        except clamr.ClamrConnectionClosed:
            pass

    def _owes(self, message: Message) -> bool:
        return message.id is not None and message.id in self.stream.connection.owed

    async def _refuse(self, message: Message, code: str, detail: str) -> None:
        await self.fail(message if self._owes(message) else None, code, detail)


class WorkstationServer:
    """Listens, hands each connection to a :class:`RobotConnection`, plans through a backend."""

    def __init__(self, config: WorkstationConfig | None = None, backend: Backend | None = None) -> None:
        config = config or WorkstationConfig()
        self.config = config
        self.registry = DomainRegistry(config.domains_dir)
        self.backend = backend or make_backend(config, preload=[e.path for e in self._domain_files()])
        concurrency = self.backend.concurrency
        self.dispatcher = Dispatcher(concurrency, config.queue_limit, config.sender_slots)
        self.stats = Stats()
        self.answers = RecentAnswers(config.answer_cache_count, config.answer_cache_bytes, config.answer_cache_age_s)
        if config.shared_answers is not None and self.answers.enabled:
            self.answers.shared = SharedAnswers(config.shared_answers, config.answer_cache_count,
                                                config.answer_cache_age_s, self.answers.clock)
        #: Our message ids: ``ws-N``, or ``ws-pK-N`` in process K of several, so that no two processes
        #: on the port give out the same id.
        self._id_prefix = "ws-" if config.process_index is None else f"ws-p{config.process_index}-"
        self.log = RequestLog()
        self.message_ids = itertools.count(1)
        self._own_workdir = config.workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="workstation-")) if config.workdir is None else Path(config.workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.pipeline = PlanPipeline(config, registry=self.registry, backend=self.backend, dispatcher=self.dispatcher,
                                     stats=self.stats, answers=self.answers, request_log=self.log,
                                     workdir=self.workdir)
        self._server: ClamrServer | None = None
        self._loads: ProcessLoads | None = None
        self.security = LinkSecurity()
        #: Connections refused because they did not authenticate, or presented a wrong token.
        self.unauthorized = 0
        #: Connections being served (across all addresses), and those refused for being over the cap.
        self.open_connections = 0
        self.over_cap = 0
        self.shutting_down = False
        self.host = config.host
        self.port = config.port

    def next_id(self) -> str:
        return f"{self._id_prefix}{next(self.message_ids)}"

    def _domain_files(self) -> list[Any]:
        seen: dict[Path, Any] = {}
        for name in self.registry.names():
            entry = self.registry.lookup(name)
            seen.setdefault(entry.path, entry)
        return list(seen.values())

    async def start(self) -> tuple[str, int]:
        """Start the backend, then listen. Returns the bound host and port."""
        try:
            self.security = link_security(self.config)  # its warnings are the caller's to show
            self.security.warnings.extend(self._certificate_warnings())
            await self.backend.start()
            self._server = await serve(self._accept, self.config.host, self.config.port,
                                       read_timeout_s=self.config.idle_timeout_s,
                                       write_timeout_s=self.config.write_timeout_s,
                                       max_line_bytes=self.config.max_line_bytes,
                                       ssl=self.security.ssl,
                                       max_per_host=self.config.max_connections_per_host,
                                       line_deadline_s=self.config.line_deadline_s,
                                       name=self.config.name, **self._handoff())
        except BaseException:
            await self.backend.close()
            self._close_loads()
            self._remove_workdir()
            raise
        self.host, self.port = self._server.host, self._server.port
        return self.host, self.port

    def _handoff(self) -> dict[str, Any]:
        """With ``--processes``: take the supervisor's connections, and count them in this process's slot.

        The process does not listen; the supervisor accepts and hands each
        connection over (see :mod:`workstation.supervisor`), and from then on
        it is served as one accepted here.
        """
        config = self.config
        if config.handoff_fd is None:
            return {}
        assert config.process_loads is not None and config.process_index is not None
        index = config.process_index
        loads = self._loads = ProcessLoads(config.process_loads)
        loads.check(index)
        loads.write(index, 0, 0)
        return {"handed_from": socket.socket(fileno=config.handoff_fd),
                "on_tally": lambda handed, ended: loads.write(index, handed, ended)}

    def _close_loads(self) -> None:
        if self._server is not None:
            self._server.on_tally = None  # a connection that ends later writes no more
        if self._loads is not None:
            self._loads.close()
            self._loads = None

    def _certificate_warnings(self) -> list[str]:
        """A line if the TLS certificate has expired or expires within a week (shown on the log at start-up)."""
        if self.config.tls_cert is None:
            return []
        warning = expiry_warning(self.config.tls_cert)
        return [warning] if warning is not None else []

    async def _accept(self, stream: ClamrStream) -> None:
        if self.shutting_down:
            return  # serve() closes the stream
        if self.open_connections >= self.config.max_connections:
            await self._refuse_over_cap(stream)
            return
        self.open_connections += 1
        try:
            await self._serve_connection(stream)
        finally:
            self.open_connections -= 1

    async def _refuse_over_cap(self, stream: ClamrStream) -> None:
        """Say why, once, and let serve() close it: the peer learns it met the cap, not a bare close."""
        self.over_cap += 1
        with contextlib.suppress(clamr.ClamrConnectionClosed, TimeoutError):
            async with asyncio.timeout(2.0):
                await stream.send(clamr.inform_failure(
                    None, sender=self.config.name, code="limit", id=self.next_id(),
                    reason=f"limit: expected at most {self.config.max_connections} connections to the workstation "
                           "at once, found more; retry later"))

    async def _serve_connection(self, stream: ClamrStream) -> None:
        robot = None
        if self.security.tokens is not None:
            # Nothing the peer sends is read, planned or written before it has authenticated.
            robot = await admit(stream, self.security.tokens, next_id=self.next_id,
                                sender=self.config.name, timeout_s=self.config.auth_timeout_s)
            if robot is None:
                self.unauthorized += 1
                return
        await RobotConnection(self, stream, robot).run()

    async def serve_forever(self) -> None:
        assert self._server is not None, "start() first"
        await self._server.serve_forever()

    def status(self) -> dict[str, object]:
        """The QUERY STATUS answer."""
        p = self.stats.latency_percentiles()
        return {
            "uptime-s": round(self.stats.uptime_s, 3),
            "backend": self.backend.name,
            "served": self.stats.served,
            "failures": self.stats.failures,
            "in-flight": self.dispatcher.running,
            "queued": self.dispatcher.queued,
            "connections": self.stats.connections,
            "senders": self.dispatcher.senders(),
            "dropped": self.pipeline.dropped,
            "displaced": self.dispatcher.displaced,
            "latency-p50-ms": p["p50"],
            "latency-p90-ms": p["p90"],
            "latency-p99-ms": p["p99"],
            "domains": tuple(self.registry.names()),
            "answers-kept": len(self.answers),
            "answers-kept-bytes": self.answers.bytes,
            "answers-repeated": self.answers.repeated,
            "answers-joined": self.answers.joined,
            "duplicate-ids": self.answers.conflicts,
            **self.backend.status(),
            **self._process_status(),
        }

    def _process_status(self) -> dict[str, object]:
        """With ``--processes``: which process answers; every other figure of STATUS is that process's own."""
        if self.config.process_index is None:
            return {}
        shared = self.answers.shared
        return {"process": self.config.process_index, "processes": self.config.process_count,
                "answers-shared": len(shared) if shared is not None else 0,
                "answers-from-others": shared.found if shared is not None else 0}

    def _remove_workdir(self) -> None:
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    async def close(self) -> None:
        """Stop listening, let in-flight requests finish (up to the grace), fail the rest, reap."""
        if self.shutting_down:
            return
        self.shutting_down = True
        if self._server is not None:
            self._server.close()
        # Plans in progress finish within the grace period; the rest are answered shutting-down.
        await self.pipeline.close(self.config.shutdown_grace_s)
        # Closing the backend kills and reaps its processes, so cancelled plans end too.
        await self.backend.close()
        # End each connection by dropping its socket, so its read loop finishes normally.
        if self._server is not None:
            for stream in self._server.streams:
                stream.abort()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.aclose(grace_s=3.0), 6.0)
        if self.answers.shared is not None:
            self.answers.shared.close()
        self._close_loads()
        self._remove_workdir()
