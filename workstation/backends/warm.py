"""Warm planner processes fed over stdin, and a pool that replaces the broken ones.

Both the ``sbcl-pool`` backend (SHOP2 loaded once per process) and the
``embedded`` backend (our ``shop`` planner in worker processes) talk to their
workers the same way. A request is one tab-separated header line followed by
the problem text::

    PLAN <token> <domain-file> <problem-name> <nbytes>[ <timeout-s>]\\n<problem text>

and the worker answers with what it prints for the plan (SHOP2's printout, or
the same ``Plans:`` section from our planner), closed by a sentinel line::

    ;;WS-END <token> PLAN|NOPLAN|ERROR|REJECTED|TIMEOUT

An ``ERROR`` answer is preceded by ``;;WS-ERROR <message>``. A worker that
does not answer in time, dies, or floods its output is killed, reaped and
replaced; the request gets a failure that says which of these happened.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass

from workstation.backends.processes import StderrTail, reap, spawn
from workstation.errors import PlannerCrashed, PlannerOutputError, PlannerTimeout, SetupError

__all__ = ["WorkerReply", "WarmWorker", "WorkerPool"]

log = logging.getLogger("workstation.warm")

READY_LINE = ";;WS-READY"
END_PREFIX = ";;WS-END "
ERROR_PREFIX = ";;WS-ERROR "
READ_CHUNK_BYTES = 65536


@dataclass(frozen=True)
class WorkerReply:
    """A worker's answer: its status word, the printout, and an error message if any."""

    status: str
    text: str
    error: str = ""


class WarmWorker:
    """One long-lived planner process speaking the protocol above."""

    def __init__(self, argv: Sequence[str], env: Mapping[str, str] | None = None,
                 startup_timeout_s: float = 30.0, max_output_bytes: int = 16 * 1024 * 1024) -> None:
        self.argv = list(argv)
        self.env = env
        self.startup_timeout_s = startup_timeout_s
        self.max_output_bytes = max_output_bytes
        self.process: asyncio.subprocess.Process | None = None
        self._stderr: StderrTail | None = None
        self._buffer = b""
        self.alive = False
        self.served = 0

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process else None

    async def start(self) -> None:
        self.process = await spawn(self.argv, env=self.env, stdin=asyncio.subprocess.PIPE)
        assert self.process.stderr is not None
        self._stderr = StderrTail(self.process.stderr)
        try:
            ready = self._read_until(lambda line: line.startswith(READY_LINE), None)
            await asyncio.wait_for(ready, self.startup_timeout_s)
        except BaseException as exc:
            detail = self._stderr.text().strip()[-500:] if self._stderr else ""
            await self.stop()
            if isinstance(exc, (PlannerCrashed, asyncio.TimeoutError)):
                state = "silent" if isinstance(exc, asyncio.TimeoutError) else "dead"
                raise SetupError(f"expected a planner worker to start ({' '.join(self.argv[:3])} ...), found it "
                                 f"{state}: {detail or 'no stderr'}") from exc
            raise
        self.alive = True

    async def _read_until(self, is_end: Callable[[str], bool], collected: list[str] | None) -> str:
        """Read lines until ``is_end`` matches one; return it. Lines before go to ``collected``."""
        assert self.process is not None and self.process.stdout is not None
        total = 0
        buffer, pos = self._buffer, 0
        while True:
            newline = buffer.find(b"\n", pos)
            while newline >= 0:
                line = buffer[pos:newline].decode("utf-8", "replace").rstrip("\r")
                pos = newline + 1
                if is_end(line):
                    self._buffer = buffer[pos:]
                    return line
                if collected is not None:
                    collected.append(line)
                newline = buffer.find(b"\n", pos)
            buffer, pos = buffer[pos:], 0  # one copy per chunk, not per line
            chunk = await self.process.stdout.read(READ_CHUNK_BYTES)
            if not chunk:
                if self.process.stdin is not None:
                    self.process.stdin.close()  # asyncio reports the exit only once every pipe is closed
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(self.process.wait(), 2.0)
                if self._stderr is not None:
                    with contextlib.suppress(asyncio.TimeoutError):
                        await asyncio.wait_for(asyncio.shield(self._stderr.task), 1.0)
                detail = self._stderr.text().strip()[-300:] if self._stderr else ""
                raise PlannerCrashed(f"expected the planner process {self.pid} to answer, found it dead"
                                     f" (exit {self.process.returncode}); stderr: {detail or 'empty'}")
            total += len(chunk)
            if total > self.max_output_bytes:
                raise PlannerOutputError(f"expected at most {self.max_output_bytes} bytes of planner output "
                                         "for one request, found more (it floods its output)")
            buffer += chunk

    async def request(self, header_fields: Sequence[str], body: str, timeout_s: float,
                      verb: str = "PLAN") -> WorkerReply:
        """Send one request and wait for its answer; any failure leaves the worker dead."""
        assert self.process is not None and self.process.stdin is not None
        if not self.alive:
            raise PlannerCrashed("expected a live planner process, found one already stopped")
        token = secrets.token_hex(8)
        payload = body.encode("ascii")
        fields = [verb, token, *header_fields[:2], str(len(payload)), *header_fields[2:]]
        if any(("\t" in f or "\n" in f) for f in fields):
            raise SetupError(f"expected request fields without tabs or newlines, found {fields!r}")
        self.alive = False  # until the answer proves otherwise
        try:
            lines: list[str] = []
            # asyncio.timeout, not wait_for: no extra task and loop pass per request.
            async with asyncio.timeout(timeout_s):
                self.process.stdin.write(("\t".join(fields) + "\n").encode("utf-8") + payload)
                await self.process.stdin.drain()
                end = await self._read_until(lambda line: line.startswith(END_PREFIX), lines)
        except TimeoutError:
            raise PlannerTimeout(f"expected a plan within {timeout_s:g} s, found the planner still running "
                                 f"(process {self.pid} killed and replaced)") from None
        except (BrokenPipeError, ConnectionResetError):
            raise PlannerCrashed(f"expected planner process {self.pid} to read the request,"
                                 " found its stdin closed") from None
        parts = end.split()
        if len(parts) != 3 or parts[1] != token:
            raise PlannerOutputError(f"expected the end line for request {token}, found {end!r}")
        status = parts[2]
        errors = [line[len(ERROR_PREFIX):] for line in lines if line.startswith(ERROR_PREFIX)]
        text = "\n".join(line for line in lines if not line.startswith(ERROR_PREFIX))
        self.alive = True
        self.served += 1
        return WorkerReply(status=status, text=text, error="; ".join(errors))

    async def stop(self) -> None:
        """Close stdin, kill the process group and reap it."""
        self.alive = False
        if self.process is not None:
            if self.process.stdin is not None:
                with contextlib.suppress(Exception):
                    self.process.stdin.close()
            await reap(self.process)
        if self._stderr is not None:
            await self._stderr.close()


class WorkerPool:
    """``size`` warm workers; a request takes an idle one and a broken one is replaced."""

    def __init__(self, factory: Callable[[], WarmWorker], size: int, name: str = "pool",
                 max_requests_per_worker: int | None = 2000) -> None:
        if size < 1:
            raise SetupError(f"expected a pool of at least 1 process, found {size}")
        self.factory = factory
        self.size = size
        #: A worker is retired and replaced after this many requests, bounding what a
        #: long-lived planner process can accumulate (interned symbols, heap growth).
        self.max_requests_per_worker = max_requests_per_worker
        self.name = name
        self._idle: asyncio.Queue[WarmWorker] = asyncio.Queue()
        self._all: set[WarmWorker] = set()
        self._replacing: set[asyncio.Task[None]] = set()
        self._closed = False
        self.replaced = 0

    async def start(self) -> None:
        workers = [self.factory() for _ in range(self.size)]
        results = await asyncio.gather(*(w.start() for w in workers), return_exceptions=True)
        for worker, result in zip(workers, results):
            if isinstance(result, BaseException):
                for w in workers:
                    await w.stop()
                raise result
            self._all.add(worker)
            self._idle.put_nowait(worker)

    def pids(self) -> list[int]:
        return [w.pid for w in self._all if w.pid is not None]

    async def _replace(self) -> None:
        delay = 0.1
        while not self._closed:
            worker = self.factory()
            try:
                await worker.start()
            except Exception as exc:  # keep trying: a transient failure must not shrink the pool
                log.warning("%s: could not start a replacement worker: %s", self.name, exc)
                await asyncio.sleep(delay)
                delay = min(delay * 2, 5.0)
                continue
            if self._closed:
                await worker.stop()
                return
            self._all.add(worker)
            self.replaced += 1
            self._idle.put_nowait(worker)
            return

    async def use(self, work: Callable[[WarmWorker], Awaitable[WorkerReply]]) -> WorkerReply:
        """Run ``work`` on an idle worker; replace the worker if it ends up dead."""
        worker = await self._idle.get()
        try:
            return await work(worker)
        finally:
            worn_out = self.max_requests_per_worker is not None and worker.served >= self.max_requests_per_worker
            if worker.alive and not self._closed and not worn_out:
                self._idle.put_nowait(worker)
            else:
                self._all.discard(worker)
                stopping = asyncio.ensure_future(worker.stop())
                if not self._closed:
                    task = asyncio.ensure_future(self._replace())
                    self._replacing.add(task)
                    task.add_done_callback(self._replacing.discard)
                await asyncio.shield(stopping)

    async def close(self) -> None:
        self._closed = True
        # What each replacement ended with is nobody's concern now; a cancellation of close() itself passes.
        replacing = list(self._replacing)
        for task in replacing:
            task.cancel()
        await asyncio.gather(*replacing, return_exceptions=True)
        await asyncio.gather(*(w.stop() for w in list(self._all)), return_exceptions=True)
        self._all.clear()
