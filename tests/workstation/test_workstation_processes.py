"""``--processes 2``: two real server processes on one port, over real sockets.

The supervisor hands each new connection to the process serving the
fewest (tests/workstation/test_workstation_balance.py tests that); these
tests open connections until each process has been seen, bounded by a
number of attempts, and ask every connection's process for its STATUS.
"""

from __future__ import annotations

import itertools
import os
import signal
import socket
import ssl
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

import clamr
from workstation import start_workstation_process
from workstation.shared_answers import SharedAnswers, create_store
from workstation.testing import REPO_ROOT

FORKLIFT = dict(domain="forklift", problem="example",
                state=[("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
                       ("at", "robot1", "node1")],
                tasks=[("unload", "robot1", "block1", "node11")])
ATTEMPTS = 200
STATUS_IDS = itertools.count(1)  # a connection may ask more than once: each time its own id


class Link:
    """One blocking connection (over TLS with ``context``): send a message, read until the answer that is not an
    ACK-LEDGE."""

    def __init__(self, port: int, context: ssl.SSLContext | None = None) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=60)
        if context is not None:
            self.sock = context.wrap_socket(self.sock, server_hostname="localhost")
        self.lines = self.sock.makefile("rb")

    def ask(self, message: clamr.AnyMessage) -> bytes:
        self.sock.sendall(clamr.encode(message))
        while True:
            line = self.lines.readline()
            assert line, "the workstation closed the connection"
            answer = clamr.decode(line)
            if isinstance(answer, clamr.Message) and answer.performative is not clamr.Performative.ACK_LEDGE:
                return line

    def status(self) -> clamr.Message:
        status = clamr.decode(self.ask(clamr.query_status(id=f"st-{next(STATUS_IDS)}", sender="tester")))
        assert isinstance(status, clamr.Message)
        return status

    def process(self) -> int:
        status = self.status()
        assert status.param("processes") == 2
        value = status.param("process")
        assert isinstance(value, int)
        return value

    def close(self) -> None:
        self.lines.close()
        self.sock.close()


def plan_request(request_id: str) -> clamr.Message:
    return clamr.request_plan(id=request_id, sender="robot1", receiver="workstation", **FORKLIFT)  # type: ignore[arg-type]


def server_children(pid: int) -> list[psutil.Process]:
    return [c for c in psutil.Process(pid).children() if "--process-index" in " ".join(c.cmdline())]


def test_both_processes_answer_and_a_resend_gets_the_same_reply_from_either() -> None:
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet"]) as ws:
        assert ws.port > 0
        first = Link(ws.port)
        original = first.ask(plan_request("r-1"))
        planned_by = first.process()
        first.close()
        reply = clamr.decode(original)
        assert isinstance(reply, clamr.Message) and not reply.is_failure
        assert reply.param("steps") == 4
        # Ask again on new connections until the resend has been answered by both processes.
        answered_by: set[int] = set()
        for _ in range(ATTEMPTS):
            link = Link(ws.port)
            again = link.ask(plan_request("r-1"))
            answered_by.add(link.process())
            link.close()
            assert again == original  # byte for byte, its :id included
            if answered_by == {0, 1}:
                break
        assert answered_by == {0, 1}
        # The process that did not plan it found it in the shared store, and planned nothing itself.
        assert ws.stderr_text().count("answers shared in") == 1
        assert planned_by in (0, 1)


def test_each_process_plans_its_own_requests_with_its_own_ids() -> None:
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet"]) as ws:
        ids: dict[int, set[str]] = {0: set(), 1: set()}
        for n in range(ATTEMPTS):
            link = Link(ws.port)
            reply = clamr.decode(link.ask(plan_request(f"own-{n}")))
            process = link.process()
            link.close()
            assert isinstance(reply, clamr.Message) and reply.param("steps") == 4
            ids[process].add(str(reply.id))
            if ids[0] and ids[1]:
                break
        assert ids[0] and ids[1]
        assert all(i.startswith("ws-p0-") for i in ids[0]) and all(i.startswith("ws-p1-") for i in ids[1])


def test_sigterm_stops_every_process() -> None:
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet"]) as ws:
        children = server_children(ws.process.pid)
        assert len(children) == 2
        workers = [w for c in children for w in c.children(recursive=True)]
        assert ws.stop(signal.SIGTERM) == 128 + signal.SIGTERM  # 'interrupted', as every command of ours
        gone, alive = psutil.wait_procs(children + workers, timeout=30)
        assert not alive, f"left running: {alive}"
        with pytest.raises(OSError):
            socket.create_connection(("127.0.0.1", ws.port), timeout=5).close()


def test_a_killed_supervisor_leaves_no_process_behind() -> None:
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet"]) as ws:
        children = server_children(ws.process.pid)
        assert len(children) == 2
        ws.process.kill()
        ws.process.wait()
        gone, alive = psutil.wait_procs(children, timeout=30)
        assert not alive, f"orphaned: {alive}"


def test_a_negative_process_count_is_refused_before_anything_starts(capsys: pytest.CaptureFixture[str]) -> None:
    from workstation.cli import main

    assert main(["--processes", "-1"]) == 2
    assert "expected --processes to be 0 (one per CPU) or more, found -1" in capsys.readouterr().err


def test_the_first_answer_stored_wins_for_every_process(tmp_path: Path) -> None:
    """Two processes' handles on one real store file: the second to settle sends the first one's line."""
    path = tmp_path / "answers.sqlite"
    create_store(path)
    one, two = SharedAnswers(path, 100, 600.0), SharedAnswers(path, 100, 600.0)
    try:
        key = ("robot1", "r-9")
        assert one.put_first(key, b"fp", b"line from one\n") == b"line from one\n"
        assert two.put_first(key, b"fp", b"line from two\n") == b"line from one\n"
        found = two.get(key)
        assert found is not None and found[:2] == (b"fp", b"line from one\n")
        # The same id for another request later (another fingerprint): the new answer is stored.
        assert two.put_first(key, b"other", b"line two\n") == b"line two\n"
        for n in range(150):
            one.put_first(("robot1", f"k{n}"), b"fp", b"x\n")
        one.trim()
        assert len(one) <= 100
    finally:
        one.close()
        two.close()


def test_a_second_workstation_cannot_share_the_port_of_a_running_one() -> None:
    """SO_REUSEPORT would let a second workstation of the same user split the robots: it is refused."""
    with start_workstation_process(["--planner", "embedded", "--processes", "2", "--quiet"]) as ws:
        second = subprocess.run([sys.executable, "-m", "workstation", "--host", "127.0.0.1", "--port", str(ws.port),
                                 "--processes", "2", "--quiet"], capture_output=True, text=True, timeout=120,
                                env=dict(os.environ, PYTHONPATH=str(REPO_ROOT)))
        assert second.returncode == 2
        assert f"cannot listen on 127.0.0.1:{ws.port}: the port is already in use" in second.stderr
        assert "Traceback" not in second.stderr
        link = Link(ws.port)  # the first one still serves
        assert clamr.decode(link.ask(plan_request("still-1"))).param("steps") == 4  # type: ignore[union-attr]
        link.close()


def test_a_failing_store_is_bypassed_so_every_request_is_still_answered(tmp_path: Path) -> None:
    """The table gone under a process (a real SQLite error): it looks up nothing and sends its own answer."""
    import sqlite3

    path = tmp_path / "answers.sqlite"
    create_store(path)
    store = SharedAnswers(path, 100, 600.0)
    try:
        assert store.put_first(("robot1", "a"), b"fp", b"first\n") == b"first\n"
        with sqlite3.connect(path) as other:
            other.execute("DROP TABLE answers")
        assert store.get(("robot1", "a")) is None
        assert store.put_first(("robot1", "b"), b"fp", b"mine\n") == b"mine\n"
        assert len(store) == 0
    finally:
        store.close()


def test_a_writer_waits_for_its_turn_on_the_lock_file_not_in_sqlites_sleeps(tmp_path: Path) -> None:
    """While another holder has the store's lock file, an answer is not written; it is once the lock is let go."""
    import fcntl
    import threading

    path = tmp_path / "answers.sqlite"
    create_store(path)
    store = SharedAnswers(path, 100, 600.0)
    holder = os.open(f"{path}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    done = threading.Event()
    winner: list[bytes] = []

    def write() -> None:
        winner.append(store.put_first(("robot1", "t-1"), b"fp", b"mine\n"))
        done.set()

    try:
        fcntl.flock(holder, fcntl.LOCK_EX)
        writer = threading.Thread(target=write)
        writer.start()
        assert not done.wait(0.3)  # held up by the lock (SQLite itself is free: nothing else writes)
        fcntl.flock(holder, fcntl.LOCK_UN)
        assert done.wait(30)
        writer.join()
        assert winner == [b"mine\n"]
        found = store.get(("robot1", "t-1"))
        assert found is not None and found[1] == b"mine\n"
    finally:
        os.close(holder)
        store.close()
