"""``--processes N``: several server processes on one port, started, watched and stopped as one.

One asyncio server plans on one core (its planner workers aside), and the
small requests most robots send are planned in the server itself, so a
workstation with many robots is bound by that one core. This supervisor
starts N ordinary server processes (``python -m workstation`` with the
same options) that all listen on the same port with ``SO_REUSEPORT``; the
kernel spreads new connections between them. It plans nothing itself.

- ``--port 0``: the supervisor binds the port first (with ``SO_REUSEPORT``,
  not listening, so it is never handed a connection) to learn the real
  port, gives it to every process, and lets it go once they all listen.
  Its first stdout line is still ``listening on HOST:PORT``, printed once
  every process listens.
- Each process has its own work directory (``p0``, ``p1``... under the
  workstation's), and all share one answer store there
  (:mod:`workstation.shared_answers`), so a resend answered by another
  process gets the same reply.
- A process that dies is started again on the same port (its connections
  are lost; their robots ask again, and the shared answers keep that
  idempotent). One that dies within :data:`RESTART_AFTER_S` of its start is
  not: something is wrong with it, and the supervisor stops the rest.
- SIGINT or SIGTERM stops every process (each finishes or fails its plans
  in progress as a single server does) and waits for them; a process still
  there after its grace is killed. Each process is also asked by the
  kernel to stop if the supervisor itself dies (``PR_SET_PDEATHSIG``), so
  none is left orphaned listening on the port.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from workstation.errors import SetupError
from workstation.shared_answers import create_store

__all__ = ["Supervisor", "run_supervised", "RESTART_AFTER_S"]

#: A process that dies sooner than this after its start is not started again.
RESTART_AFTER_S = 5.0
#: How long a process may take to print its ``listening on`` line (SBCL builds its core at first start).
STARTUP_TIMEOUT_S = 300.0
_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD)
_PR_SET_PDEATHSIG = 1
try:  # loaded before any fork: nothing but a call is left for the child to do
    _LIBC: ctypes.CDLL | None = ctypes.CDLL(None, use_errno=True)
except OSError:
    _LIBC = None


def _in_child() -> None:
    """Between fork and exec: the supervisor's blocked signals unblocked, and stop when it dies."""
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    if _LIBC is not None:
        with contextlib.suppress(AttributeError):
            _LIBC.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)


def _reserve_port(host: str, port: int) -> socket.socket:
    """A bound, not listening, ``SO_REUSEPORT`` socket on host:port (the real port when 0)."""
    family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                         flags=socket.AI_PASSIVE)[0]
    if port != 0:
        # First without SO_REUSEPORT: another program on the port, even another workstation of this user
        # that would share it with us, is refused here (EADDRINUSE) instead of splitting the robots with us.
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind(address)
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.bind(address)
    except BaseException:
        sock.close()
        raise
    return sock


def _read_line(process: subprocess.Popen[bytes], timeout_s: float) -> str:
    """The child's first stdout line, or "" when it ends (or stays silent) first."""
    assert process.stdout is not None
    fd = process.stdout.fileno()
    data = b""
    deadline = time.monotonic() + timeout_s
    while b"\n" not in data and (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([fd], [], [], min(left, 1.0))
        if ready:
            chunk = os.read(fd, 4096)
            if not chunk:
                break
            data += chunk
    return data.split(b"\n", 1)[0].decode("utf-8", "replace").strip()


class Supervisor:
    """N server processes on one port (see the module)."""

    def __init__(self, argv: Sequence[str], processes: int, host: str, port: int, workdir: Path | None,
                 grace_s: float) -> None:
        self.argv = list(argv)
        self.count = processes
        self.host = host
        self.port = port
        self.grace_s = grace_s
        self._own_workdir = workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="workstation-")) if workdir is None else workdir
        self.store = self.workdir / "answers.sqlite"
        self.children: list[subprocess.Popen[bytes] | None] = [None] * processes
        self.started_at = [0.0] * processes
        self.address = ""

    def _command(self, index: int) -> list[str]:
        # Later options win in argparse: the user's options, then what this process must be.
        return [sys.executable, "-m", "workstation", *self.argv, "--processes", "1", "--host", self.host,
                "--port", str(self.port), "--workdir", str(self.workdir / f"p{index}"),
                "--process-index", str(index), "--process-count", str(self.count),
                "--shared-answers", str(self.store)]

    def _spawn(self, index: int) -> subprocess.Popen[bytes]:
        process = subprocess.Popen(self._command(index), stdout=subprocess.PIPE, preexec_fn=_in_child)
        self.children[index] = process
        self.started_at[index] = time.monotonic()
        return process

    def start(self) -> str:
        """Start every process; returns the ``listening on`` line they agree on. SetupError if one cannot."""
        self.workdir.mkdir(parents=True, exist_ok=True)
        create_store(self.store)
        reserved = _reserve_port(self.host, self.port)
        try:
            self.port = int(reserved.getsockname()[1])
            for index in range(self.count):
                self._spawn(index)
            lines = {index: self._listening(index) for index in range(self.count)}
        finally:
            reserved.close()
        self.address = lines[0]
        return self.address

    def _listening(self, index: int) -> str:
        process = self.children[index]
        assert process is not None
        line = _read_line(process, STARTUP_TIMEOUT_S)
        if not line.startswith("listening on "):
            raise SetupError(f"expected server process {index} to print 'listening on H:P', found "
                             f"{line!r} (exit status {process.poll()}); its reason is above")
        return line

    def watch(self) -> int:
        """Until SIGINT or SIGTERM (returned): start again any process that dies (see the module)."""
        while True:
            info = signal.sigtimedwait(_SIGNALS, 1.0)
            if info is not None and info.si_signo in (signal.SIGINT, signal.SIGTERM):
                return info.si_signo
            for index, process in enumerate(self.children):
                if process is None or process.poll() is None:
                    continue
                lived = time.monotonic() - self.started_at[index]
                if lived < RESTART_AFTER_S:
                    raise SetupError(f"server process {index} exited with status {process.returncode} "
                                     f"{lived:.1f} s after it started; stopping the others")
                print(f"workstation: server process {index} exited with status {process.returncode}; "
                      "starting it again", file=sys.stderr, flush=True)
                self._spawn(index)
                self._listening(index)

    def stop(self) -> None:
        """SIGTERM to every process, wait for each (killed after the grace), remove what is ours."""
        for process in self.children:
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.grace_s + 15.0
        for process in self.children:
            if process is None:
                continue
            try:
                process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            if process.stdout is not None:
                process.stdout.close()
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)
        else:
            for suffix in ("", "-wal", "-shm"):
                with contextlib.suppress(OSError):
                    Path(f"{self.store}{suffix}").unlink()


def run_supervised(argv: Sequence[str], processes: int, host: str, port: int, workdir: Path | None,
                   grace_s: float) -> int:
    """Run ``processes`` servers on one port until SIGINT/SIGTERM; 2 if one cannot start.

    Stopped by a signal it says ``interrupted`` and returns 130 (SIGINT) or
    143 (SIGTERM), as every command of ours does (:mod:`clamr.interrupted`).

    The signals are blocked in the supervisor and taken with ``sigtimedwait``,
    so none is lost between the processes' start and the watch loop.
    """
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    supervisor = Supervisor(argv, processes, host, port, workdir, grace_s)
    try:
        try:
            print(supervisor.start(), flush=True)
            print(f"workstation: {processes} server processes on port {supervisor.port} (SO_REUSEPORT), "
                  f"answers shared in {supervisor.store}", file=sys.stderr, flush=True)
            signo = supervisor.watch()
            print("workstation: interrupted; shutting down", file=sys.stderr, flush=True)
        except SetupError as exc:
            print(f"workstation: {exc}", file=sys.stderr, flush=True)
            return 2
        finally:
            supervisor.stop()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
    return 128 + signo
