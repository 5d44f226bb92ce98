"""The plan pipeline: from an acknowledged REQUEST PLAN to exactly one answer.

One object owns every plan being made, whichever connection asked: it
validates the request, looks up recent answers, writes the problem file,
runs the backend through the dispatcher and sends the reply.  A
connection hands a request over with :meth:`PlanPipeline.submit`; the
server ends the pipeline with :meth:`PlanPipeline.close`, which lets the
plans in progress finish within a grace period and answers the rest
``shutting-down``.  Keeping the tasks here, not on the connections or the
server, is what lets a shutdown see every plan at once.

A connection that closes hands its requests back with
:meth:`PlanPipeline.drop`: the ones waiting for a planner slot are dropped
at once, and the ones being planned are cancelled after
:data:`RESEND_WINDOW_S`, unless a copy of the request (same ``:sender`` and
``:id``, a robot asking again on a new connection) has joined it by then,
in which case it is planned to the end for that copy. Nothing is sent on
the closed connection, and nothing is kept: asking again later plans again.
A cancelled plan in a worker ends with the worker (killed and replaced),
so its slot is free at once.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import itertools
import logging
import re
import time
from pathlib import Path
from typing import Protocol

import clamr
from clamr import Message
from workstation.answers import KEPT_FAILURES, Claim, RecentAnswers, fingerprint
from workstation.backends import Backend, PlanJob, PlanOutcome
from workstation.config import WorkstationConfig
from workstation.errors import PlannerTimeout, ShuttingDown, WorkdirError, WorkstationError
from workstation.limits import Dispatcher
from workstation.problem import PlanRequest, render_problem, write_problem
from workstation.registry import DomainRegistry
from workstation.reqlog import RequestLog
from workstation.stats import Stats
from workstation.wire import plan_request_of, plan_to_wire

log = logging.getLogger("workstation.server")

__all__ = ["PlanPipeline", "ReplyChannel", "RESEND_WINDOW_S"]

#: How long a plan whose connection closed keeps running for a copy of its request to join it.
RESEND_WINDOW_S = 0.5
#: What of a request's :sender and :id may appear in its problem file's name.
_FILE_NAME_PART = re.compile(r"[A-Za-z0-9_-]{1,40}")


class ReplyChannel(Protocol):
    """Where a plan's answer goes: the connection that asked for it."""

    @property
    def peer(self) -> str: ...

    def next_id(self) -> str: ...

    async def send(self, message: clamr.AnyMessage, encoded: bytes | None = None) -> None: ...


class PlanPipeline:
    """Every plan in progress, and the one way a request becomes an answer."""

    def __init__(self, config: WorkstationConfig, *, registry: DomainRegistry, backend: Backend,
                 dispatcher: Dispatcher, stats: Stats, answers: RecentAnswers, request_log: RequestLog,
                 workdir: Path) -> None:
        self.config = config
        self.registry = registry
        self.backend = backend
        self.dispatcher = dispatcher
        self.stats = stats
        self.answers = answers
        self.log = request_log
        self.workdir = workdir
        self.problem_seq = itertools.count(1)
        self.closing = False
        self._tasks: set[asyncio.Task[None]] = set()
        #: Each task's request so far, and each channel's tasks (to drop them when it closes).
        self._answers: dict[asyncio.Task[None], _Answer] = {}
        self._by_channel: dict[ReplyChannel, set[asyncio.Task[None]]] = {}
        #: Tasks cancelled because their connection closed (not a shutdown: nothing is sent).
        self._dropped: set[asyncio.Task[None]] = set()
        #: Requests dropped or cancelled because their connection closed (for STATUS).
        self.dropped = 0

    @property
    def in_progress(self) -> int:
        """Plan requests handed over and not yet answered."""
        return len(self._tasks)

    def submit(self, channel: ReplyChannel, message: Message, sender: str = "") -> asyncio.Task[None]:
        """Start answering ``message`` (already acknowledged); the reply goes to ``channel``.

        ``sender`` is who asks, for sharing the planner slots fairly (the
        authenticated robot, else the request's ``:sender``). The returned
        task is the pipeline's: the caller may wait for it or count it, and
        need not cancel it (:meth:`drop` does, when the channel closes).
        """
        answer = _Answer(message)
        task = asyncio.ensure_future(self.answer(channel, message, sender, answer))
        self._tasks.add(task)
        self._answers[task] = answer
        self._by_channel.setdefault(channel, set()).add(task)
        task.add_done_callback(lambda done: self._finished(done, channel))
        return task

    def drop(self, channel: ReplyChannel) -> None:
        """``channel`` closed: drop its queued requests now, cancel its running ones soon (see the module)."""
        loop = asyncio.get_running_loop()
        for task in list(self._by_channel.get(channel, ())):
            answer = self._answers.get(task)
            if answer is None or task.done():
                continue
            if answer.phase == "running":
                loop.call_later(RESEND_WINDOW_S, self._cancel_unless_awaited, task)
            elif answer.phase in ("queued", "joined"):
                self._cancel_dropped(task)
            # "checking" and "sending" end by themselves without waiting for anything

    def _cancel_unless_awaited(self, task: asyncio.Task[None]) -> None:
        answer = self._answers.get(task)
        if answer is None or task.done() or answer.phase != "running":
            return
        if answer.claim is not None and RecentAnswers.awaited(answer.claim):
            return  # a copy asked on another connection waits for this plan: it is finished for that copy
        self._cancel_dropped(task)

    def _cancel_dropped(self, task: asyncio.Task[None]) -> None:
        if not self.closing:
            self._dropped.add(task)
            task.cancel()

    def _finished(self, task: asyncio.Task[None], channel: ReplyChannel) -> None:
        self._tasks.discard(task)
        self._answers.pop(task, None)
        self._dropped.discard(task)
        mine = self._by_channel.get(channel)
        if mine is not None:
            mine.discard(task)
            if not mine:
                del self._by_channel[channel]
        if not task.cancelled() and task.exception() is not None:
            # answer() answers every fault it can; one that escaped it is logged here, never lost.
            log.error("a plan task ended with %r", task.exception(), exc_info=task.exception())

    async def close(self, grace_s: float) -> None:
        """Refuse new requests, give the ones in progress ``grace_s`` to finish, cancel the rest."""
        self.closing = True
        loop = asyncio.get_running_loop()
        deadline = loop.time() + grace_s
        while self._tasks and (left := deadline - loop.time()) > 0:
            await asyncio.wait(list(self._tasks), timeout=left)
        pending = list(self._tasks)
        for task in pending:
            task.cancel()
        if pending:
            # Each cancelled plan still sends its shutting-down answer; a stuck one is not waited for long.
            await asyncio.wait(pending, timeout=3.0)

    def _stem(self, message: Message, seq: int) -> str:
        parts = [f"{seq:06d}"]
        for value in (message.sender, message.id):
            text = str(value) if value is not None else ""
            if _FILE_NAME_PART.fullmatch(text):
                parts.append(text.lower())
        return "-".join(parts)

    async def answer(self, channel: ReplyChannel, message: Message, sender: str = "",
                     answer: _Answer | None = None) -> None:
        """Validate, look up recent answers, write the problem file, plan, answer.

        Every path answers once, but for a request dropped with its
        connection (nobody is left to answer).
        """
        started = time.perf_counter()
        answer = answer if answer is not None else _Answer(message)
        claim: Claim | None = None
        self.stats.in_flight += 1
        try:
            try:
                if self.closing:
                    raise ShuttingDown("the workstation is shutting down; ask another or retry after it restarts")
                answer.request = self._plan_request(message)
                entry = self.registry.lookup(answer.request.domain)
                # The same answer from every backend, before any planner runs; lists become constants.
                answer.request = entry.admit(answer.request)
                text = render_problem(answer.request)
                key = RecentAnswers.key(message) if self.answers.enabled else None
                while key is not None:
                    claim = self.answers.claim(key, fingerprint(text))
                    if claim.kind == "new":
                        answer.claim = claim
                        break
                    if await self._answer_again(channel, answer, claim, started):
                        return
                    claim = None  # the copy it joined was dropped with its connection: plan it here
                path = self._write_problem(answer.request, self._stem(message, next(self.problem_seq)), text)
                answer.problem_file = path
                job = PlanJob(request=answer.request, domain=entry, problem_file=path, problem_text=text,
                              timeout_s=self.config.timeout_s, label=path.stem)
                answer.phase = "queued"
                answer.outcome = await self.dispatcher.run(lambda: self._plan_in_slot(answer, job), sender)
                answer.phase = "sending"
                if not answer.outcome.found:
                    why = answer.outcome.diagnosis
                    answer.fail("no-plan", f"the planner found no plan for {answer.request.task_summary} from "
                                           "the given state" + (f": {why}" if why else
                                                                "; check the state facts and the task"))
            except asyncio.CancelledError:
                task = asyncio.current_task()
                if task is not None and task in self._dropped:
                    self._dropped_line(channel, answer, started)
                    raise  # its connection is gone: nothing to send, nothing kept (the claim is abandoned below)
                answer.phase = "sending"
                answer.fail("shutting-down", "the workstation shut down before the plan was ready; "
                                             "retry after it restarts")
                await self._deliver(channel, answer, started, claim)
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
            answer.phase = "sending"
            await self._deliver(channel, answer, started, claim)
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
        return plan_request_of(message.params)

    async def _answer_again(self, channel: ReplyChannel, answer: _Answer, claim: Claim, started: float) -> bool:
        """A request seen before: its reply again, the reply of the run in progress, or a duplicate-id failure.

        False (nothing sent) when the run it joined was dropped with its own
        connection: the caller then plans this copy itself.
        """
        message = answer.message
        if claim.kind == "conflict":
            answer.fail("duplicate-id", f"expected a new :id for a different request, found {message.id}, which "
                                        f"{message.sender} used {claim.age_s:.0f} s ago for another request; "
                                        "give every request its own id")
            answer.phase = "sending"
            await self._deliver(channel, answer, started, None)
            return True
        if claim.kind == "joined":
            answer.phase = "joined"
            try:
                reply = await asyncio.shield(claim.pending)
            except asyncio.CancelledError:
                if not claim.pending.cancelled():
                    raise  # this task itself is being cancelled
                if not self.closing:
                    answer.phase = "checking"
                    return False
                answer.phase = "sending"
                answer.fail("shutting-down", "the workstation shut down before the plan was ready; "
                                             "retry after it restarts")
                await self._deliver(channel, answer, started, None)
                return True
            finally:
                RecentAnswers.leave(claim)
        else:
            reply = claim.reply
        answer.phase = "sending"
        answer.note = "answer sent again" if claim.kind == "answered" else "joined the same request in progress"
        await self._deliver(channel, answer, started, None, reply, claim.entry.line or None)
        return True

    async def _plan_in_slot(self, answer: _Answer, job: PlanJob) -> PlanOutcome:
        answer.phase = "running"
        return await self._plan_with_deadline(job)

    def _dropped_line(self, channel: ReplyChannel, answer: _Answer, started: float) -> None:
        """Count and log a request dropped with its connection (its robot is not there to be answered)."""
        self.dropped += 1
        if self.log.enabled:
            self.log.request(robot=str(answer.message.sender or channel.peer), request_id=str(answer.message.id),
                             tasks=answer.request.task_summary if answer.request else "?", backend=self.backend.name,
                             steps=None, elapsed_ms=(time.perf_counter() - started) * 1000.0, failure="dropped",
                             detail=f"its connection closed while it was {answer.phase}", again="")

    async def _plan_with_deadline(self, job: PlanJob) -> PlanOutcome:
        # Backends enforce the time limit themselves; this outer bound is a safety net.
        started = time.monotonic()
        try:
            async with asyncio.timeout(job.timeout_s + 10.0):  # no extra task per request, unlike wait_for
                outcome = await self.backend.plan(job)
        except TimeoutError:
            raise PlannerTimeout(f"expected a plan within {job.timeout_s:g} s, found none (abandoned)") from None
        # A planner looks at its clock only now and then (ours every 32 nodes), so a limit shorter than that
        # interval is met here: a plan that came back after the limit is a timeout, not an answer.
        took = time.monotonic() - started
        if took > job.timeout_s:
            raise PlannerTimeout(f"expected a plan within {job.timeout_s:g} s, found one only after {took:.3g} s "
                                 "(too late)")
        return outcome

    def _reply(self, channel: ReplyChannel, answer: _Answer, elapsed_ms: float) -> clamr.AnyMessage:
        """The INFORM for ``answer``: its plan, or its failure (also when CLAMR cannot carry the plan)."""
        message, outcome = answer.message, answer.outcome
        if answer.code is None and outcome is not None:
            try:
                return clamr.inform_plan(
                    message, plan_to_wire(outcome.steps), id=channel.next_id(), sender=self.config.name,
                    cost=float(outcome.cost) if outcome.cost is not None else float(len(outcome.steps)),
                    backend=self.backend.name, elapsed_ms=round(elapsed_ms, 3),
                )
            except clamr.ClamrError as exc:
                answer.fail("planner-output", f"the plan holds something CLAMR cannot carry: {exc}")
        assert answer.code is not None
        why = answer.outcome.diagnosis if answer.code == "no-plan" and answer.outcome is not None else None
        return clamr.inform_failure(message, reason=f"{answer.code}: {answer.detail}", id=channel.next_id(),
                                    sender=self.config.name, code=answer.code, backend=self.backend.name,
                                    **({"diagnosis": clamr.Text(why)} if why else {}))

    async def _deliver(self, channel: ReplyChannel, answer: _Answer, started: float, claim: Claim | None,
                       reply: clamr.AnyMessage | None = None, encoded: bytes | None = None) -> None:
        """Send the reply (made now unless given, with its line if known), settle the claim, count it and log it."""
        elapsed_ms = (time.perf_counter() - started) * 1000.0
        if reply is None:
            reply = self._reply(channel, answer, elapsed_ms)
        stopped = False
        if claim is not None:
            keep = answer.code is None or answer.code in KEPT_FAILURES
            try:
                reply, line = await self.answers.settle_soon(claim, reply, keep)
            except asyncio.CancelledError:
                # Stopped while the answer waited for the shared store's lock: settled at once, and still sent.
                reply, line = self.answers.settle_encoded(claim, reply, keep)
                stopped = True
            encoded = line or None
        if answer.note:
            self.stats.record_repeat()
        else:
            self.stats.record(elapsed_ms, answer.code)
        await channel.send(reply, encoded)  # the robot first, the log line after
        if self.log.enabled:
            outcome = answer.outcome
            self.log.request(robot=str(answer.message.sender or channel.peer), request_id=str(answer.message.id),
                             tasks=answer.request.task_summary if answer.request else "?", backend=self.backend.name,
                             steps=len(outcome.steps) if outcome is not None and answer.code is None else None,
                             elapsed_ms=elapsed_ms, failure=answer.code, detail=answer.detail, again=answer.note)
        if stopped:
            raise asyncio.CancelledError


class _Answer:
    """What one PLAN request has come to so far: its request, outcome or failure."""

    __slots__ = ("message", "request", "problem_file", "outcome", "code", "detail", "note", "phase", "claim")

    def __init__(self, message: Message) -> None:
        self.message = message
        self.request: PlanRequest | None = None
        self.problem_file: Path | None = None
        self.outcome: PlanOutcome | None = None
        self.code: str | None = None
        self.detail = ""
        #: Set when the reply is one made for an earlier copy of this request.
        self.note = ""
        #: Where it is: "checking", "joined" (waits for a copy's reply), "queued" (for a slot),
        #: "running" (in a slot) or "sending"; what closing its connection does depends on it.
        self.phase = "checking"
        #: Its claim on the recent answers, once it is the copy that plans.
        self.claim: Claim | None = None

    def fail(self, code: str, detail: str) -> None:
        self.code, self.detail = code, detail
