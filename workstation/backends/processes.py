"""Child processes that can be trusted to end: bounded output, hard timeouts, reaping.

A planner is untrusted in the sense that it may hang, crash or print without
end. Every child runs in its own process group (so its own children die with
it), its output is read with a byte cap, and every exit path waits for it so
no zombie is left behind.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import os
import signal
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from workstation.errors import PlannerOutputError, PlannerTimeout

__all__ = ["RunResult", "run_bounded", "kill_tree", "StderrTail", "LIVE_CHILDREN"]

#: Processes started by this module and not yet reaped (checked by tests and at shutdown).
LIVE_CHILDREN: set[asyncio.subprocess.Process] = set()

READ_CHUNK_BYTES = 65536


@dataclass(frozen=True)
class RunResult:
    """What a finished child printed and how it ended."""

    returncode: int
    stdout: str
    stderr: str


def kill_tree(process: asyncio.subprocess.Process) -> None:
    """SIGKILL the child's whole process group; ignore one that is already gone."""
    if process.returncode is not None:
        return
    # Signal with os.* only: Popen.kill() polls (waitpid) first and could reap the
    # child behind asyncio's child watcher, which then never reports the exit.
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(process.pid, signal.SIGKILL)


async def _discard_until_eof(stream: asyncio.StreamReader) -> None:
    while await stream.read(READ_CHUNK_BYTES):
        pass


async def reap(process: asyncio.subprocess.Process, drain_timeout_s: float = 5.0) -> None:
    """Kill (if needed) and wait for ``process``, so it never lingers as a zombie.

    asyncio (3.11) reports a child's exit only once its pipes are closed too,
    and a flooding child leaves unread output behind: so stdout is read to
    its end (the kill closed the writing side) before waiting. Stderr must be
    read by its own reader (see :class:`StderrTail`) meanwhile.
    """
    kill_tree(process)
    if process.stdout is not None:
        try:
            await asyncio.wait_for(_discard_until_eof(process.stdout), drain_timeout_s)
        except (TimeoutError, RuntimeError):
            # Someone outside the process group still holds the pipe: close our end.
            transport = getattr(process, "_transport", None)
            if transport is not None:
                transport.close()
    with contextlib.suppress(ProcessLookupError):
        await process.wait()
    LIVE_CHILDREN.discard(process)


async def spawn(argv: Sequence[str], env: Mapping[str, str] | None = None, cwd: str | None = None,
                stdin: int | None = asyncio.subprocess.DEVNULL) -> asyncio.subprocess.Process:
    """Start ``argv`` in a new session (its own process group) with piped output."""
    process = await asyncio.create_subprocess_exec(
        *argv,
        stdin=stdin,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        env=dict(env) if env is not None else None,
        cwd=cwd,
        start_new_session=True,
    )
    LIVE_CHILDREN.add(process)
    return process


async def _read_capped(stream: asyncio.StreamReader, cap: int, what: str) -> bytes:
    chunks: list[bytes] = []
    total = 0
    while True:
        chunk = await stream.read(READ_CHUNK_BYTES)
        if not chunk:
            return b"".join(chunks)
        total += len(chunk)
        if total > cap:
            raise PlannerOutputError(f"expected at most {cap} bytes on the planner's {what},"
                                     " found more (it floods its output)")
        chunks.append(chunk)


class StderrTail:
    """Keeps the last few KB a process writes to stderr, reading it all so the pipe never fills."""

    def __init__(self, stream: asyncio.StreamReader, keep_bytes: int = 4096) -> None:
        self._chunks: collections.deque[bytes] = collections.deque()
        self._kept = 0
        self._keep = keep_bytes
        self.task = asyncio.ensure_future(self._drain(stream))

    async def _drain(self, stream: asyncio.StreamReader) -> None:
        while True:
            chunk = await stream.read(READ_CHUNK_BYTES)
            if not chunk:
                return
            self._chunks.append(chunk)
            self._kept += len(chunk)
            while self._kept > self._keep and len(self._chunks) > 1:
                self._kept -= len(self._chunks.popleft())

    def text(self) -> str:
        return b"".join(self._chunks)[-self._keep :].decode("utf-8", "replace")

    async def close(self) -> None:
        """Stop draining; the drain's own end (cancelled, or a read error) is not ours to raise.

        ``gather(..., return_exceptions=True)`` collects it, while a cancellation
        of the caller itself still propagates (a ``suppress`` around ``await``
        would swallow that too).
        """
        self.task.cancel()
        await asyncio.gather(self.task, return_exceptions=True)


async def run_bounded(argv: Sequence[str], timeout_s: float, max_output_bytes: int,
                      env: Mapping[str, str] | None = None, cwd: str | None = None) -> RunResult:
    """Run ``argv`` to completion within ``timeout_s`` and ``max_output_bytes`` of stdout.

    Raises :class:`PlannerTimeout` or :class:`PlannerOutputError`; the child is
    killed and reaped on every path, including cancellation.
    """
    process = await spawn(argv, env=env, cwd=cwd)
    assert process.stdout is not None and process.stderr is not None
    stderr = StderrTail(process.stderr, keep_bytes=8192)
    try:
        try:
            out = await asyncio.wait_for(_read_capped(process.stdout, max_output_bytes, "stdout"), timeout_s)
            await asyncio.wait_for(process.wait(), max(0.5, timeout_s))
        except TimeoutError:
            raise PlannerTimeout(f"expected the planner to finish within {timeout_s:g} s,"
                                 " found it still running (killed)") from None
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(asyncio.shield(stderr.task), 1.0)
        assert process.returncode is not None
        return RunResult(process.returncode, out.decode("utf-8", "replace"), stderr.text())
    finally:
        await reap(process)
        await stderr.close()
