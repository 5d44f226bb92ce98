"""Workstation replicas behind a real HAProxy: one is SIGKILLed under load and nothing is lost.

Real processes throughout: two ``python -m workstation`` replicas, the
Debian ``haproxy`` in TCP mode with CLAMR health checks (its configuration
generated here with loopback ports, shaped like ``deploy/haproxy/haproxy.cfg``),
and robots' real :class:`~robot.comms.WorkstationLink` clients. A robot
whose replica dies loses its connection, reconnects through HAProxy and
sends its outstanding request again with the same id; the live replica
answers it with the same plan.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

import clamr
from robot.comms import Backoff, LinkConfig, MessageLog, WorkstationLink
from workstation import start_workstation_process

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
DATA = REPO / "tests" / "workstation" / "data"
SHIPPED_CONFIG = REPO / "deploy" / "haproxy" / "haproxy.cfg"
HAPROXY = shutil.which("haproxy", path=os.pathsep.join([os.environ.get("PATH", ""), "/usr/sbin", "/usr/local/sbin"]))
needs_haproxy = pytest.mark.skipif(HAPROXY is None, reason="haproxy is not installed (Debian package haproxy; "
                                                           ".ci/run installs it)")

#: A proof of 7^6 combinations: a few hundred milliseconds in a worker, so requests are in flight at the kill.
ITEMS7 = [("item", x) for x in "abcdefg"]
ROBOTS = 8
REQUESTS_EACH = 4

_CONFIG = """\
global
    maxconn 256
    stats socket {socket} level admin

defaults
    mode tcp
    timeout connect 1s
    timeout client 60s
    timeout server 60s
    timeout check 1s
    retries 3
    option redispatch

frontend clamr
    bind 127.0.0.1:{port}
    default_backend workstations

backend workstations
    balance leastconn
    option tcp-check
    tcp-check connect
    tcp-check send "(QUERY :sender haproxy :id health :action STATUS)\\n"
    tcp-check expect string ":action STATUS"
    default-server inter 200ms fall 2 rise 1 on-marked-down shutdown-sessions
{servers}
"""


@contextlib.contextmanager
def held_port() -> Iterator[int]:
    """A loopback port bound (SO_REUSEADDR, never listening) for the whole block, so no one else
    takes it; HAProxy, which sets SO_REUSEADDR too, can still listen on it."""
    with socket.socket() as held:
        held.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        held.bind(("127.0.0.1", 0))
        yield int(held.getsockname()[1])


def server_states(admin: Path) -> dict[str, str]:
    """Each backend server's status (UP, DOWN, ...) from HAProxy's stats socket."""
    with socket.socket(socket.AF_UNIX) as sock:
        sock.settimeout(5)
        sock.connect(str(admin))
        sock.sendall(b"show stat\n")
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
    lines = data.decode().splitlines()
    header = lines[0].lstrip("# ").split(",")
    rows = [dict(zip(header, line.split(","))) for line in lines[1:] if line]
    return {r["svname"]: r["status"] for r in rows if r["pxname"] == "workstations" and r["svname"] != "BACKEND"}


def wait_for(condition: object, what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise AssertionError(f"expected {what} within {timeout_s:g} s")
        time.sleep(0.05)


@contextlib.contextmanager
def running_haproxy(backends: list[str], directory: Path) -> Iterator[tuple[str, Path]]:
    """HAProxy on a loopback port in front of ``backends``; yields its address and stats socket."""
    assert HAPROXY is not None
    admin = directory / "haproxy.sock"
    servers = "\n".join(f"    server ws{i} {address} check" for i, address in enumerate(backends, 1))
    with held_port() as port:
        config = directory / "haproxy.cfg"
        config.write_text(_CONFIG.format(socket=admin, port=port, servers=servers))
        log = open(directory / "haproxy.log", "wb")  # noqa: SIM115  (closed below, after the process)
        process = subprocess.Popen([HAPROXY, "-db", "-f", str(config)], stdout=log, stderr=subprocess.STDOUT)
        try:
            wait_for(lambda: admin.exists() or process.poll() is not None, "HAProxy's stats socket")
            assert process.poll() is None, (directory / "haproxy.log").read_text()
            wait_for(lambda: set(server_states(admin).values()) == {"UP"}, "every replica UP")
            yield f"127.0.0.1:{port}", admin
        finally:
            process.terminate()
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()


def replica_args(workdir: Path, domains: Path) -> list[str]:
    return ["--planner", "embedded", "--concurrency", "2", "--domains", str(domains), "--workdir", str(workdir),
            "--keep-files", "--timeout", "60"]


def answered_ids(stderr: str) -> set[str]:
    """Request ids a replica's request log says it answered with a plan."""
    return set(re.findall(r"^\S+ \S+ (\S+) \(ponder\) embedded 1 steps", stderr, re.MULTILINE))


async def robot_jobs(address: str, index: int, done: list[int]) -> tuple[WorkstationLink, dict[str, object]]:
    log = MessageLog()
    link = WorkstationLink(address, f"robot{index}", LinkConfig(
        give_up_after_s=30, reply_timeout_s=60, backoff=Backoff(initial_s=0.05, max_s=0.5, seed=index)), log)
    plans: dict[str, object] = {}
    try:
        for _ in range(REQUESTS_EACH):
            request = clamr.request_plan(domain="inline", problem="p", state=ITEMS7, tasks=[("ponder",)],
                                         id=link.next_id(), sender=link.robot_id, receiver="workstation")
            reply = await link.request(request)
            plans[str(request.id)] = clamr.plan_steps(reply) if not reply.is_failure else reply.param("code")
            done[0] += 1
    finally:
        await link.close()
    return link, plans


@needs_haproxy
def test_a_replica_killed_under_load_loses_nothing(tmp_path: Path) -> None:
    domains = tmp_path / "domains"
    domains.mkdir()
    shutil.copy(DATA / "inline.lisp", domains / "inline.lisp")
    (tmp_path / "w1").mkdir()
    (tmp_path / "w2").mkdir()
    with start_workstation_process(replica_args(tmp_path / "w1", domains)) as first, \
            start_workstation_process(replica_args(tmp_path / "w2", domains)) as second, \
            running_haproxy([first.address, second.address], tmp_path) as (front, admin):
        workers = psutil.Process(first.process.pid).children(recursive=True)
        done = [0]

        async def load() -> list[tuple[WorkstationLink, dict[str, object]]]:
            jobs = [asyncio.ensure_future(robot_jobs(front, i, done)) for i in range(1, ROBOTS + 1)]
            loop = asyncio.get_running_loop()
            # Both replicas are planning (each has answered a request), then the first dies.
            deadline = loop.time() + 60
            while not (answered_ids(first.stderr_text()) and answered_ids(second.stderr_text())):
                assert loop.time() < deadline, "expected both replicas to answer requests"
                await asyncio.sleep(0.02)
            first.process.send_signal(signal.SIGKILL)
            return await asyncio.wait_for(asyncio.gather(*jobs), 180)

        results = asyncio.run(load())
        # Every request of every robot got the plan: nothing was lost.
        plans = {(link.robot_id, rid): plan for link, got in results for rid, plan in got.items()}
        assert len(plans) == ROBOTS * REQUESTS_EACH
        assert set(map(str, plans.values())) == {str([("!NOOP",)])}, plans
        # Robots whose replica died sent their outstanding request again, same id; the live replica answered it.
        resent = sum(link.resends for link, _ in results)
        assert resent >= 1
        killed_mid_plan = {rid for link, _ in results for rid in _ids_sent_twice(link)}
        assert killed_mid_plan and killed_mid_plan <= answered_ids(second.stderr_text())
        assert server_states(admin)["ws1"] != "UP"
        # The dead replica's workers saw their pipes close and ended; none is left behind.
        _, alive = psutil.wait_procs(workers, timeout=30)
        for process in alive:
            process.kill()
        assert alive == []


def _ids_sent_twice(link: WorkstationLink) -> set[str]:
    sent = [clamr.decode(r.text).id for r in link.log.records if r.direction == "out" and "(REQUEST" in r.text]
    return {str(i) for i in sent if sent.count(i) > 1}


@needs_haproxy
def test_the_shipped_haproxy_configuration_is_valid() -> None:
    assert HAPROXY is not None
    done = subprocess.run([HAPROXY, "-c", "-f", str(SHIPPED_CONFIG)], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stdout + done.stderr
    text = SHIPPED_CONFIG.read_text()
    assert "mode tcp" in text and "option tcp-check" in text and text.count(" check") >= 2
