"""Start a real workstation from tests: in this event loop, or as a child process.

Both give a bound loopback address; both clean up fully (backend processes
reaped, temporary problem files removed) when the block ends.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import AsyncIterator, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from workstation.config import WorkstationConfig
from workstation.errors import SetupError
from workstation.server import WorkstationServer

__all__ = ["RunningWorkstation", "running_workstation", "WorkstationProcess", "start_workstation_process"]

REPO_ROOT = Path(__file__).resolve().parent.parent


@dataclass
class RunningWorkstation:
    """A started in-process server and where it listens."""

    server: WorkstationServer
    host: str
    port: int

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"


@contextlib.asynccontextmanager
async def running_workstation(config: WorkstationConfig | None = None, *, quiet: bool = True,
                              **overrides: object) -> AsyncIterator[RunningWorkstation]:
    """``async with running_workstation(planner="embedded") as ws:`` -> ``ws.host, ws.port``.

    Keyword arguments override fields of ``config`` (default: port 0 on 127.0.0.1).
    """
    config = dataclasses.replace(config or WorkstationConfig(), **overrides)  # type: ignore[arg-type]
    server = WorkstationServer(config)
    server.log.enabled = not quiet
    host, port = await server.start()
    try:
        yield RunningWorkstation(server, host, port)
    finally:
        await server.close()


@dataclass
class WorkstationProcess:
    """A ``python -m workstation`` child and its address; stderr is collected."""

    process: subprocess.Popen[bytes]
    host: str
    port: int
    _stderr_path: Path

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def stderr_text(self) -> str:
        return self._stderr_path.read_text(encoding="utf-8", errors="replace")

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 20.0) -> int:
        """Signal the server and wait for it; kill it if it does not stop in time."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


@contextlib.contextmanager
def start_workstation_process(args: Sequence[str] = (), *, startup_timeout_s: float = 120.0,
                              env: dict[str, str] | None = None) -> Iterator[WorkstationProcess]:
    """Run the CLI on 127.0.0.1 port 0 with ``args``; yields once it is listening."""
    child_env = dict(os.environ if env is None else env)
    child_env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), child_env.get("PYTHONPATH", "")) if p)
    with tempfile.TemporaryDirectory(prefix="workstation-log-") as logdir:
        stderr_path = Path(logdir) / "stderr.log"
        with open(stderr_path, "wb") as stderr:
            process = subprocess.Popen(
                [sys.executable, "-m", "workstation", "--host", "127.0.0.1", "--port", "0", *args],
                stdout=subprocess.PIPE, stderr=stderr, env=child_env,
            )
        assert process.stdout is not None
        line: list[bytes] = []
        reader = threading.Thread(target=lambda: line.append(process.stdout.readline()), daemon=True)  # type: ignore[union-attr]
        reader.start()
        reader.join(startup_timeout_s)
        first = line[0].decode().strip() if line else ""
        if not first.startswith("listening on "):
            process.kill()
            process.wait()
            raise SetupError(f"expected the workstation to print 'listening on H:P', found {first!r}; "
                             f"stderr: {stderr_path.read_text(errors='replace')[-1500:]}")
        host, _, port = first[len("listening on "):].rpartition(":")
        handle = WorkstationProcess(process, host, int(port), stderr_path)
        try:
            yield handle
        finally:
            handle.stop()
            process.stdout.close()
