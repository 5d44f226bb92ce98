"""``--processes N``: several server processes behind one port, started, watched and stopped as one.

One asyncio server plans on one core (its planner workers aside), and the
small requests most robots send are planned in the server itself, so a
workstation with many robots is bound by that one core. This supervisor
starts N ordinary server processes (``python -m workstation`` with the
same options) and is the only one listening on the port: it accepts each
new connection (plain TCP, never reading from it) and hands its socket to
the process serving the fewest connections, so every process serves as
many robots as the others, within one, whatever order they come and go
in. It plans nothing itself.

- The hand-over: a Unix socket pair per process
  (:func:`clamr.aio.server.handoff_channel`), its end given to the process
  at its start; the socket goes down it as a descriptor, without waiting
  (:func:`clamr.aio.server.hand_over`). The process sets it up as one it
  accepted (TLS handshake, caps, timeouts) and serves it.
- The load: the supervisor counts what it has sent to each process; each
  process writes how many of its connections have ended into its slot of
  a small shared file (:mod:`workstation.process_loads`); sent minus ended
  is its load. A process that is dead or not yet started gets none: a
  full or closed channel means "the next one", and a connection no process
  can take is closed, never left open.
- Its first stdout line is ``listening on HOST:PORT`` (the real port with
  ``--port 0``), printed once every process has started. Listening without
  ``SO_REUSEPORT``, no other program can take the port beside it.
- Each process has its own work directory (``p0``, ``p1``... under the
  workstation's), and all share one answer store there
  (:mod:`workstation.shared_answers`), so a resend answered by another
  process gets the same reply.
- A process that dies is started again (its connections are lost; their
  robots ask again, and the shared answers keep that idempotent); until it
  has started the others take every new connection. One that dies within
  :data:`RESTART_AFTER_S` of its start is not: something is wrong with it,
  and the supervisor stops the rest.
- SIGINT or SIGTERM stops every process (each finishes or fails its plans
  in progress as a single server does) and waits for them; a process still
  there after its grace is killed. Each process is also asked by the
  kernel to stop if the supervisor itself dies (``PR_SET_PDEATHSIG``), so
  none is left orphaned.
- The supervisor never waits on a process: one loop ``select``s the
  listening socket and the starting processes' first lines, and takes the
  signals (blocked, so none is lost) between two passes.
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
from dataclasses import dataclass
from pathlib import Path

from clamr.aio.server import hand_over, handoff_channel
from workstation.errors import SetupError
from workstation.process_loads import ProcessLoads
from workstation.shared_answers import create_store

__all__ = ["Supervisor", "run_supervised", "RESTART_AFTER_S"]

#: A process that dies sooner than this after its start is not started again.
RESTART_AFTER_S = 5.0
#: How long a process may take to print its ``listening on`` line (SBCL builds its core at first start).
STARTUP_TIMEOUT_S = 300.0
#: The longest the supervisor's loop waits before it looks at the signals and the processes again.
POLL_S = 0.1
#: Connections accepted in one pass at most, so that a flood does not keep the signals waiting.
ACCEPT_BATCH = 128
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


def _listen(host: str, port: int) -> socket.socket:
    """The listening socket on host:port (the real port when 0), non-blocking; OSError if it is taken.

    ``SO_REUSEADDR`` as asyncio's servers set it, no ``SO_REUSEPORT``: another
    program on the port, even another workstation of this user, is refused
    (EADDRINUSE) instead of splitting the robots with us.
    """
    family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                         flags=socket.AI_PASSIVE)[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(socket.SOMAXCONN)
        sock.setblocking(False)
    except BaseException:
        sock.close()
        raise
    return sock


@dataclass
class _Child:
    """One server process: its channel for connections, what was sent down it, and whether it has started."""

    process: subprocess.Popen[bytes]
    channel: socket.socket
    started_at: float
    sent: int = 0
    started: bool = False
    first_line: bytes = b""

    @property
    def stdout(self) -> int:
        assert self.process.stdout is not None
        return self.process.stdout.fileno()


class Supervisor:
    """N server processes behind one port (see the module)."""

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
        self.loads_path = self.workdir / "process-loads"
        self.children: list[_Child | None] = [None] * processes
        self.listener: socket.socket | None = None
        self.loads: ProcessLoads | None = None
        self.address = ""
        #: Connections closed because no process could take them (every channel full or closed).
        self.unplaced = 0
        self._accept_paused_until = 0.0

    def _command(self, index: int, channel_fd: int) -> list[str]:
        # Later options win in argparse: the user's options, then what this process must be.
        return [sys.executable, "-m", "workstation", *self.argv, "--processes", "1", "--host", self.host,
                "--port", str(self.port), "--workdir", str(self.workdir / f"p{index}"),
                "--process-index", str(index), "--process-count", str(self.count),
                "--shared-answers", str(self.store), "--handoff-fd", str(channel_fd),
                "--process-loads", str(self.loads_path)]

    def _spawn(self, index: int) -> _Child:
        assert self.loads is not None
        self.loads.write(index, 0, 0)  # the last process of this slot is gone: nothing else writes it now
        ours, theirs = handoff_channel()
        try:
            process = subprocess.Popen(self._command(index, theirs.fileno()), stdout=subprocess.PIPE,
                                       preexec_fn=_in_child, pass_fds=(theirs.fileno(),))
        except BaseException:
            ours.close()
            raise
        finally:
            theirs.close()
        child = self.children[index] = _Child(process, ours, time.monotonic())
        return child

    def start(self) -> str:
        """Listen, start every process; returns the ``listening on`` line once all have started.

        OSError if the port cannot be had, SetupError if a process cannot start.
        """
        self.workdir.mkdir(parents=True, exist_ok=True)
        create_store(self.store)
        self.loads = ProcessLoads.create(self.loads_path, self.count)
        self.listener = _listen(self.host, self.port)
        host, self.port = self.listener.getsockname()[:2]
        for index in range(self.count):
            self._spawn(index)
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not all(child is not None and child.started for child in self.children):
            waiting = [child for child in self.children if child is not None and not child.started]
            ready, _, _ = select.select([child.stdout for child in waiting], [], [],
                                        max(0.0, min(1.0, deadline - time.monotonic())))
            for child in waiting:
                if child.stdout in ready:
                    self._read_first_line(child)
            self._check_startups(deadline)
        self.address = f"listening on {host}:{self.port}"
        return self.address

    def _read_first_line(self, child: _Child) -> None:
        """What the starting process has printed; started once it said ``listening on``. SetupError otherwise."""
        chunk = os.read(child.stdout, 4096)
        child.first_line += chunk
        if b"\n" not in child.first_line and chunk:
            return
        line = child.first_line.split(b"\n", 1)[0].decode("utf-8", "replace").strip()
        if not line.startswith("listening on "):
            raise SetupError(f"expected server process {self.children.index(child)} to print 'listening on H:P', "
                             f"found {line!r} (exit status {child.process.poll()}); its reason is above")
        child.started = True

    def _check_startups(self, deadline: float | None = None) -> None:
        """SetupError for a process that has not started within its time."""
        now = time.monotonic()
        for index, child in enumerate(self.children):
            if child is None or child.started:
                continue
            if now > (deadline if deadline is not None else child.started_at + STARTUP_TIMEOUT_S):
                raise SetupError(f"expected server process {index} to print 'listening on H:P' within "
                                 f"{STARTUP_TIMEOUT_S:g} s, found nothing")

    def watch(self) -> int:
        """Until SIGINT or SIGTERM (returned): hand out connections, start again any process that dies."""
        assert self.listener is not None
        while True:
            waiting = [child for child in self.children if child is not None and not child.started]
            readable = [child.stdout for child in waiting]
            if len(waiting) < self.count and time.monotonic() >= self._accept_paused_until:
                readable.append(self.listener.fileno())
            ready, _, _ = select.select(readable, [], [], POLL_S)
            if self.listener.fileno() in ready:
                self._hand_out()
            for child in waiting:
                if child.stdout in ready:
                    self._read_first_line(child)
            while (info := signal.sigtimedwait(_SIGNALS, 0)) is not None:
                if info.si_signo in (signal.SIGINT, signal.SIGTERM):
                    return info.si_signo
            self._restart_the_dead()
            self._check_startups()

    def _restart_the_dead(self) -> None:
        for index, child in enumerate(self.children):
            if child is None or child.process.poll() is None:
                continue
            lived = time.monotonic() - child.started_at
            if lived < RESTART_AFTER_S:
                raise SetupError(f"server process {index} exited with status {child.process.returncode} "
                                 f"{lived:.1f} s after it started; stopping the others")
            print(f"workstation: server process {index} exited with status {child.process.returncode}; "
                  "starting it again", file=sys.stderr, flush=True)
            self._forget(child)
            self._spawn(index)

    def _hand_out(self) -> None:
        """Each connection waiting to be accepted, to the started process with the fewest; closed if none can."""
        assert self.listener is not None
        for _ in range(ACCEPT_BATCH):
            try:
                connection, _ = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionAbortedError:
                continue
            except OSError as exc:  # out of descriptors, say: wait a second rather than spin on it
                print(f"workstation: cannot accept a connection ({exc.strerror or exc}); pausing 1 s",
                      file=sys.stderr, flush=True)
                self._accept_paused_until = time.monotonic() + 1.0
                return
            with connection:
                if not self._place(connection):
                    self.unplaced += 1

    def _place(self, connection: socket.socket) -> bool:
        """Send ``connection`` to the least-loaded started process that takes it (full or closed: the next)."""
        assert self.loads is not None
        loads = self.loads
        candidates = [(index, child) for index, child in enumerate(self.children)
                      if child is not None and child.started]
        candidates.sort(key=lambda pair: (pair[1].sent - loads.ended(pair[0]), pair[0]))
        for _, child in candidates:
            if hand_over(child.channel, connection):
                child.sent += 1
                return True
        return False

    def _forget(self, child: _Child) -> None:
        child.channel.close()
        if child.process.stdout is not None:
            child.process.stdout.close()

    def stop(self) -> None:
        """Stop listening, SIGTERM to every process, wait for each (killed after the grace), remove what is ours."""
        if self.listener is not None:
            self.listener.close()
        live = [child for child in self.children if child is not None]
        for child in live:
            if child.process.poll() is None:
                child.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.grace_s + 15.0
        for child in live:
            try:
                child.process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.process.kill()
                child.process.wait()
            self._forget(child)
        if self.loads is not None:
            self.loads.close()
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)
        else:
            for suffix in ("", "-wal", "-shm"):
                with contextlib.suppress(OSError):
                    Path(f"{self.store}{suffix}").unlink()
            with contextlib.suppress(OSError):
                self.loads_path.unlink()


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
            print(f"workstation: {processes} server processes on port {supervisor.port} (each new connection "
                  f"to the one serving the fewest), answers shared in {supervisor.store}", file=sys.stderr,
                  flush=True)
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
