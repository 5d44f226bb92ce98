"""``python -m workstation`` as a real child process: first line, request log, signals."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import psutil
import pytest
from ws_testkit import FORKLIFT_STATE, FORKLIFT_TASKS, ITEMS, REPO, make_registry

import clamr
from workstation import start_workstation_process


class LineClient:
    """A blocking CLAMR client (as a script or `nc` user would be)."""

    def __init__(self, host: str, port: int) -> None:
        self.sock = socket.create_connection((host, port), timeout=60)
        self.file = self.sock.makefile("rb")

    def send(self, message: clamr.AnyMessage) -> None:
        self.sock.sendall(clamr.encode(message))

    def receive(self) -> clamr.Message:
        line = self.file.readline()
        assert line, "connection closed"
        message = clamr.decode(line)
        assert isinstance(message, clamr.Message)
        return message

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def eventually(condition: Callable[[], bool], timeout_s: float = 20.0) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` passes (no fixed sleeps that flake under load)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def _alive(process: psutil.Process) -> bool:
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def plan_request(id: str, **kw: object) -> clamr.Message:
    params = dict(domain="forklift", problem="example", state=FORKLIFT_STATE, tasks=FORKLIFT_TASKS)
    params.update(kw)  # type: ignore[arg-type]
    return clamr.request_plan(id=id, sender="robot1", receiver="workstation", **params)  # type: ignore[arg-type]


def test_listening_line_then_plans_and_a_readable_request_log(tmp_path: Path) -> None:
    domains = make_registry(tmp_path / "domains")
    with start_workstation_process(["--planner", "embedded", "--domains", str(domains), "--concurrency", "1"]) as ws:
        assert ws.port > 0
        client = LineClient(ws.host, ws.port)
        client.send(plan_request("r1-7"))
        assert client.receive().performative is clamr.Performative.ACK_LEDGE
        answer = client.receive()
        assert answer.param("steps") == 4
        client.close()
        logged = re.compile(r"robot1 r1-7 \(unload robot1 block1 node11\) embedded 4 steps \d+\.\d ms")
        eventually(lambda: logged.search(ws.stderr_text()) is not None)    # the line once the server wrote it
        log = ws.stderr_text()
    assert re.search(r"robot1 r1-7 \(unload robot1 block1 node11\) embedded 4 steps \d+\.\d ms", log), log


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_fails_in_flight_requests_reaps_children_and_removes_temp_files(tmp_path: Path, sig: int) -> None:
    domains = make_registry(tmp_path / "domains", "endless.lisp")
    with start_workstation_process(["--domains", str(domains), "--concurrency", "2", "--shutdown-grace", "0.5",
                                    "--timeout", "60"]) as ws:
        server = psutil.Process(ws.process.pid)
        children = server.children(recursive=True)
        assert len(children) == 2  # the embedded workers
        client = LineClient(ws.host, ws.port)
        client.send(plan_request("r1-1", domain="endless", state=ITEMS, tasks=[("search-forever",)]))
        assert client.receive().performative is clamr.Performative.ACK_LEDGE
        workdir = Path(re.search(r"problem files in (\S+)", ws.stderr_text()).group(1))  # type: ignore[union-attr]
        assert eventually(lambda: bool(list(workdir.glob("*.lisp"))))  # the in-flight problem file
        ws.process.send_signal(sig)
        answer = client.receive()
        assert answer.is_failure and answer.param("code") == clamr.Symbol("shutting-down")
        assert ws.process.wait(30) == 128 + sig   # as a shell reports a command a signal stopped (issue 27)
        client.close()
    assert not workdir.exists()
    assert eventually(lambda: not any(_alive(c) for c in children))


def test_a_bad_setup_exits_2_with_a_message_and_prints_no_listening_line(tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "workstation", "--port", "0", "--domains", str(tmp_path / "none")],
                            capture_output=True, text=True, timeout=60, cwd=REPO)
    assert result.returncode == 2
    assert result.stdout == ""
    assert "expected a directory of .lisp domain files" in result.stderr
