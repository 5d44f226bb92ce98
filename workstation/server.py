"""The asyncio CLAMR server: one :class:`RobotConnection` per TCP connection.

Shaped after hypercorn: :func:`clamr.aio.serve` accepts and gives each
connection a :class:`clamr.aio.ClamrStream` (sans-I/O
:class:`clamr.Connection` underneath, idle read timeout, serialised writes
with a write timeout, ``finally: close``); a :class:`RobotConnection` turns
its events into answers. Planning runs in tasks so a robot can ask for
several plans, or for the status, while one is being made.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import itertools
import logging
import re
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import clamr
from clamr import Keyword, Message, Performative, ProtocolViolation, Symbol
from clamr.aio import ClamrServer, ClamrStream, serve
from shop import LispString
from workstation.answers import KEPT_FAILURES, Claim, RecentAnswers, fingerprint
from workstation.backends import Backend, PlanJob, PlanOutcome, make_backend
from workstation.config import WorkstationConfig
from workstation.errors import RequestError, WorkdirError, WorkstationError
from workstation.limits import Dispatcher, TokenBucket
from workstation.problem import PlanRequest, make_plan_request, render_problem, write_problem
from workstation.registry import DomainRegistry
from workstation.reqlog import RequestLog
from workstation.stats import Stats

log = logging.getLogger(__name__)

__all__ = ["WorkstationServer", "RobotConnection", "to_request_value", "plan_to_wire"]


def to_request_value(value: object) -> object:
    """A CLAMR value as the problem writer's plain data; strings are refused.

    Symbols become their names, keywords ``:name``; a CLAMR string has no
    place in a planning problem, so it is reported instead of passed on.
    """
    if isinstance(value, Symbol):
        return value.name
    if isinstance(value, Keyword):
        return ":" + value.name
    if isinstance(value, tuple):
        return tuple(to_request_value(v) for v in value)
    if isinstance(value, str):
        raise RequestError(f"expected symbols, numbers and lists in a PLAN request, found the string {value[:40]!r}")
    return value


#: Plan symbols already made wire symbols (immutable, so shared): plans repeat the same few names.
_WIRE_SYMBOLS: dict[str, Symbol] = {}
_WIRE_SYMBOLS_MAX = 4096


def _wire_symbol(name: str) -> Symbol:
    symbol = _WIRE_SYMBOLS.get(name)
    if symbol is None:
        symbol = Symbol(name.lower())  # validates; a name CLAMR cannot carry raises here, uncached
        if len(_WIRE_SYMBOLS) >= _WIRE_SYMBOLS_MAX:
            _WIRE_SYMBOLS.clear()
        _WIRE_SYMBOLS[name] = symbol
    return symbol


def plan_to_wire(steps: tuple[tuple[Any, ...], ...]) -> list[tuple[Any, ...]]:
    """Plan steps as CLAMR values: symbols lower case (as in the paper's exchange)."""
    def convert(item: Any) -> Any:
        if isinstance(item, tuple):
            return tuple(convert(i) for i in item)
        if isinstance(item, LispString):
            return clamr.Text(item)  # sent as a CLAMR string, not taken for a symbol's name
        if isinstance(item, str):
            return _wire_symbol(item)
        return item

    return [convert(step) for step in steps]


class RobotConnection:
    """One robot's connection: dispatch its messages, run plan requests as tasks.

    The stream (read timeout, serialised writes, close) is a
    :class:`clamr.aio.ClamrStream` handed over by :func:`clamr.aio.serve`.
    """

    def __init__(self, server: WorkstationServer, stream: ClamrStream) -> None:
        self.server = server
        self.config = server.config
        self.stream = stream
        self.bucket = TokenBucket(self.config.rate_per_s, self.config.rate_burst)
        self.tasks: set[asyncio.Task[None]] = set()
        peer = stream.peername
        self.peer = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else str(peer)

    def next_id(self) -> str:
        return f"ws-{next(self.server.message_ids)}"

    async def send(self, message: clamr.AnyMessage) -> None:
        """Encode and write one message; a connection that is gone or stalled is dropped quietly."""
        try:
            try:
                await self.stream.send(message)
            except clamr.LocalProtocolError as exc:
                # Our own answer is illegal now (e.g. too long): say so instead.
                await self.stream.send(clamr.inform_failure(
                    getattr(message, "in_reply_to", None),
                    reason=f"planner-output: the answer could not be sent: {exc}",
                    id=self.next_id(), sender=self.config.name, code="planner-output",
                ))
        except clamr.ClamrConnectionClosed:
            pass

    async def fail(self, to: clamr.AnyMessage | None, code: str, detail: str) -> None:
        await self.send(clamr.inform_failure(to, reason=f"{code}: {detail}", id=self.next_id(),
                                             sender=self.config.name, code=code))

    async def run(self) -> None:
        """Serve until the robot closes, idles out, or the server shuts down."""
        self.server.stats.connections += 1
        try:
            while True:
                try:
                    event = await self.stream.next_event()
                except clamr.ClamrTimeout:
                    break
                if isinstance(event, clamr.ConnectionClosed):
                    break
                await self.handle(event)
        finally:
            for task in list(self.tasks):
                with contextlib.suppress(BaseException):
                    await task
            self.server.stats.connections -= 1

    async def handle(self, event: object) -> None:
        if isinstance(event, ProtocolViolation):
            to = event.message if isinstance(event.message, Message) and event.message.id is not None else None
            code = "limit" if event.kind.name in ("LINE_TOO_LONG", "TOO_DEEP") else "bad-request"
            with contextlib.suppress(clamr.LocalProtocolError):
                await self.fail(to if to is not None and self._owes(to) else None, code,
                                f"line {event.line_number}: {event.reason}")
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
        if not self.bucket.allow():
            await self._refuse(event, "limit", f"expected at most {self.config.rate_per_s:g} messages a second "
                               f"(burst {self.config.rate_burst}), found more; slow down")
            return
        if event.performative is Performative.REQUEST and event.action is not None and event.action.is_("plan"):
            if len(self.tasks) >= self.config.max_in_flight_per_connection:
                await self._refuse(event, "busy", f"expected at most {self.config.max_in_flight_per_connection} "
                                   "requests in flight on one connection, found more; wait for answers")
                return
            await self.send(clamr.acknowledge(event, id=self.next_id(), sender=self.config.name))
            task = asyncio.ensure_future(self.server.answer_plan(self, event))
            self.tasks.add(task)
            task.add_done_callback(self.tasks.discard)
            self.server._plan_tasks.add(task)
            task.add_done_callback(self.server._plan_tasks.discard)
            return
        if event.performative is Performative.QUERY and event.action is not None and event.action.is_("status"):
            await self.send(clamr.inform_status(event, self.server.status(), id=self.next_id(),
                                                sender=self.config.name))
            return
        if event.performative is Performative.INFORM or event.performative is Performative.ACK_LEDGE:
            return  # nothing is owed for these
        await self._refuse(event, "unsupported", f"expected REQUEST PLAN or QUERY STATUS, found "
                           f"{event.performative.value} {event.action.name if event.action else ''}".rstrip())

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
        self.dispatcher = Dispatcher(concurrency, config.queue_limit)
        self.stats = Stats()
        self.answers = RecentAnswers(config.answer_cache_count, config.answer_cache_bytes, config.answer_cache_age_s)
        self.log = RequestLog()
        self.message_ids = itertools.count(1)
        self.problem_seq = itertools.count(1)
        self._own_workdir = config.workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="workstation-")) if config.workdir is None else Path(config.workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._server: ClamrServer | None = None
        self._plan_tasks: set[asyncio.Task[None]] = set()
        self.shutting_down = False
        self.host = config.host
        self.port = config.port

    def _domain_files(self) -> list[Any]:
        seen: dict[Path, Any] = {}
        for name in self.registry.names():
            entry = self.registry.lookup(name)
            seen.setdefault(entry.path, entry)
        return list(seen.values())

    async def start(self) -> tuple[str, int]:
        """Start the backend, then listen. Returns the bound host and port."""
        try:
            await self.backend.start()
            self._server = await serve(self._accept, self.config.host, self.config.port,
                                       read_timeout_s=self.config.idle_timeout_s,
                                       write_timeout_s=self.config.write_timeout_s,
                                       max_line_bytes=self.config.max_line_bytes)
        except BaseException:
            await self.backend.close()
            self._remove_workdir()
            raise
        self.host, self.port = self._server.host, self._server.port
        return self.host, self.port

    async def _accept(self, stream: ClamrStream) -> None:
        if self.shutting_down:
            return  # serve() closes the stream
        await RobotConnection(self, stream).run()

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
        }

    def _stem(self, message: Message, seq: int) -> str:
        parts = [f"{seq:06d}"]
        for value in (message.sender, message.id):
            text = str(value) if value is not None else ""
            if re.fullmatch(r"[A-Za-z0-9_-]{1,40}", text):
                parts.append(text.lower())
        return "-".join(parts)

    async def answer_plan(self, conn: RobotConnection, message: Message) -> None:
        """Validate, look up recent answers, write the problem file, plan, answer. Every path answers once."""
        started = time.perf_counter()
        answer = _Answer(message)
        claim: Claim | None = None
        self.stats.in_flight += 1
        try:
            try:
                if self.shutting_down:
                    raise _ShuttingDown()
                answer.request = self._plan_request(message)
                entry = self.registry.lookup(answer.request.domain)
                entry.check_tasks(answer.request.tasks)  # the same answer from every backend, before any planner runs
                text = render_problem(answer.request)
                key = RecentAnswers.key(message) if self.answers.enabled else None
                if key is not None:
                    claim = self.answers.claim(key, fingerprint(text))
                    if claim.kind != "new":
                        await self._answer_again(conn, answer, claim, started)
                        return
                path = self._write_problem(answer.request, self._stem(message, next(self.problem_seq)), text)
                answer.problem_file = path
                job = PlanJob(request=answer.request, domain=entry, problem_file=path, problem_text=text,
                              timeout_s=self.config.timeout_s, label=path.stem)
                answer.outcome = await self.dispatcher.run(lambda: self._plan_with_deadline(job))
                if not answer.outcome.found:
                    answer.fail("no-plan", f"the planner found no plan for {answer.request.task_summary} from "
                                           "the given state; check the state facts and the task")
            except _ShuttingDown:
                answer.fail("shutting-down", "the workstation is shutting down; ask another or retry after it restarts")
            except asyncio.CancelledError:
                answer.fail("shutting-down", "the workstation shut down before the plan was ready; "
                                             "retry after it restarts")
                await self._deliver(conn, answer, started, claim)
                claim = None
                raise
            except clamr.ClamrError as exc:
                answer.fail("bad-request", str(exc))
            except WorkstationError as exc:
                answer.fail(exc.reason, str(exc))
            except Exception as exc:  # an acknowledged request is always answered
                log.exception("request %s failed inside the workstation", message.id)
                answer.fail("internal-error", f"expected to plan, found a fault inside the workstation "
                                              f"({type(exc).__name__}: {exc}); it has been logged")
            await self._deliver(conn, answer, started, claim)
            claim = None
        finally:
            self.stats.in_flight -= 1
            if claim is not None and claim.kind == "new":
                self.answers.abandon(claim)
            if answer.problem_file is not None and not self.config.keep_files:
                with contextlib.suppress(OSError):
                    answer.problem_file.unlink()

    def _write_problem(self, request: PlanRequest, stem: str, text: str) -> Path:
        try:
            return write_problem(request, self.workdir, stem, text)
        except OSError as exc:  # the work directory is gone, read-only, full ...
            raise WorkdirError(f"expected to write the problem file under {self.workdir}, found: {exc}; the "
                               "workstation's operator must fix its work directory; retry later",
                               full=exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)) from exc

    def _plan_request(self, message: Message) -> PlanRequest:
        params = message.params
        return make_plan_request(
            to_request_value(params.get("domain")) if params.get("domain") is not None else None,
            to_request_value(params.get("problem")) if params.get("problem") is not None else None,
            to_request_value(params.get("state", ())),
            to_request_value(params.get("tasks", ())),
        )

    async def _answer_again(self, conn: RobotConnection, answer: _Answer, claim: Claim, started: float) -> None:
        """A request seen before: its reply again, the reply of the run in progress, or a duplicate-id failure."""
        message = answer.message
        if claim.kind == "conflict":
            answer.fail("duplicate-id", f"expected a new :id for a different request, found {message.id}, which "
                                        f"{message.sender} used {claim.age_s:.0f} s ago for another request; "
                                        "give every request its own id")
            await self._deliver(conn, answer, started, None)
            return
        if claim.kind == "joined":
            try:
                reply = await asyncio.shield(claim.pending)
            except asyncio.CancelledError:
                if not claim.pending.cancelled():
                    raise  # this task itself is being cancelled
                answer.fail("shutting-down", "the workstation shut down before the plan was ready; "
                                             "retry after it restarts")
                await self._deliver(conn, answer, started, None)
                return
        else:
            reply = claim.reply
        answer.note = "answer sent again" if claim.kind == "answered" else "joined the same request in progress"
        await self._deliver(conn, answer, started, None, reply)

    async def _plan_with_deadline(self, job: PlanJob) -> PlanOutcome:
        # Backends enforce the time limit themselves; this outer bound is a safety net.
        from workstation.errors import PlannerTimeout

        try:
            async with asyncio.timeout(job.timeout_s + 10.0):  # no extra task per request, unlike wait_for
                return await self.backend.plan(job)
        except TimeoutError:
            raise PlannerTimeout(f"expected a plan within {job.timeout_s:g} s, found none (abandoned)") from None

    def _reply(self, conn: RobotConnection, answer: _Answer, elapsed_ms: float) -> clamr.AnyMessage:
        """The INFORM for ``answer``: its plan, or its failure (also when CLAMR cannot carry the plan)."""
        message, outcome = answer.message, answer.outcome
        if answer.code is None and outcome is not None:
            try:
                return clamr.inform_plan(
                    message, plan_to_wire(outcome.steps), id=conn.next_id(), sender=self.config.name,
                    cost=float(outcome.cost) if outcome.cost is not None else float(len(outcome.steps)),
                    backend=self.backend.name, elapsed_ms=round(elapsed_ms, 3),
                )
            except clamr.ClamrError as exc:
                answer.fail("planner-output", f"the plan holds something CLAMR cannot carry: {exc}")
        assert answer.code is not None
        return clamr.inform_failure(message, reason=f"{answer.code}: {answer.detail}", id=conn.next_id(),
                                    sender=self.config.name, code=answer.code, backend=self.backend.name)

    async def _deliver(self, conn: RobotConnection, answer: _Answer, started: float, claim: Claim | None,
                       reply: clamr.AnyMessage | None = None) -> None:
        """Send the reply (made now unless given), settle the claim, count it and log it."""
        elapsed_ms = (time.perf_counter() - started) * 1000.0
        if reply is None:
            reply = self._reply(conn, answer, elapsed_ms)
        if claim is not None:
            keep = answer.code is None or answer.code in KEPT_FAILURES
            self.answers.settle(claim, reply, keep)
        if answer.note:
            self.stats.record_repeat()
        else:
            self.stats.record(elapsed_ms, answer.code)
        await conn.send(reply)  # the robot first, the log line after
        if self.log.enabled:
            outcome = answer.outcome
            self.log.request(robot=str(answer.message.sender or conn.peer), request_id=str(answer.message.id),
                             tasks=answer.request.task_summary if answer.request else "?", backend=self.backend.name,
                             steps=len(outcome.steps) if outcome is not None and answer.code is None else None,
                             elapsed_ms=elapsed_ms, failure=answer.code, detail=answer.detail, again=answer.note)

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
        # Wait for plans in progress, bounded by the grace period, then fail the rest.
        deadline = time.monotonic() + self.config.shutdown_grace_s
        while self._plan_tasks and time.monotonic() < deadline:
            await asyncio.wait(list(self._plan_tasks), timeout=max(0.0, deadline - time.monotonic()))
        pending = list(self._plan_tasks)
        for task in pending:
            task.cancel()
        for task in pending:
            with contextlib.suppress(BaseException):
                await asyncio.wait_for(task, 3.0)
        # Closing the backend kills and reaps its processes, so cancelled plans end too.
        await self.backend.close()
        # End each connection by dropping its socket, so its read loop finishes normally.
        if self._server is not None:
            for stream in self._server.streams:
                stream.abort()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.aclose(grace_s=3.0), 6.0)
        self._remove_workdir()


class _ShuttingDown(Exception):
    pass


class _Answer:
    """What one PLAN request has come to so far: its request, outcome or failure."""

    __slots__ = ("message", "request", "problem_file", "outcome", "code", "detail", "note")

    def __init__(self, message: Message) -> None:
        self.message = message
        self.request: PlanRequest | None = None
        self.problem_file: Path | None = None
        self.outcome: PlanOutcome | None = None
        self.code: str | None = None
        self.detail = ""
        #: Set when the reply is one made for an earlier copy of this request.
        self.note = ""

    def fail(self, code: str, detail: str) -> None:
        self.code, self.detail = code, detail
