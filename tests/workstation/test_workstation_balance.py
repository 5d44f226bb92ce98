"""``--processes 2``: every new connection goes to the server process serving the fewest, over real sockets.

Real supervisor, real server processes, real loopback TCP (and TLS). Each
connection asks its process for STATUS (``:process``, ``:connections``);
where a test must know that a process has seen its connections close, it
waits for that process's own count in the load file it writes
(:mod:`workstation.process_loads`), not for a fixed time.
"""

from __future__ import annotations

import select
import signal
import socket
import time
from collections.abc import Callable
from pathlib import Path

import psutil
from test_workstation_processes import Link, plan_request, server_children
from tls_certs import Pki

import clamr
from clamr.aio.server import handoff_channel
from clamr.aio.tls import client_context
from clamr.testing import fill_handoff_channel
from workstation import start_workstation_process
from workstation.process_loads import ProcessLoads
from workstation.supervisor import RESTART_AFTER_S

#: No per-address cap: every robot of these tests comes from 127.0.0.1.
ARGS = ["--planner", "embedded", "--processes", "2", "--quiet", "--max-connections-per-host", "0"]


def wait_until(condition: Callable[[], bool], what: str, timeout_s: float = 60.0) -> None:
    """Look again every 10 ms until ``condition()`` holds; fail saying ``what`` did not happen."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"expected {what} within {timeout_s:g} s"
        time.sleep(0.01)


def index_of(child: psutil.Process) -> int:
    command = child.cmdline()
    return int(command[command.index("--process-index") + 1])


def split(links: list[Link]) -> dict[int, list[Link]]:
    by: dict[int, list[Link]] = {0: [], 1: []}
    for link in links:
        by[link.process()].append(link)
    return by


def test_a_burst_is_split_evenly_and_the_connections_after_some_close_go_where_they_closed(tmp_path: Path) -> None:
    with start_workstation_process([*ARGS, "--workdir", str(tmp_path)]) as ws:
        links = [Link(ws.port) for _ in range(40)]  # all connected before any is asked anything
        by = split(links)
        assert (len(by[0]), len(by[1])) == (20, 20)
        assert by[0][0].status().param("connections") == by[1][0].status().param("connections") == 20
        loads = ProcessLoads(tmp_path / "process-loads")
        try:
            for link in by[0][:10]:
                link.close()
            wait_until(lambda: loads.ended(0) == 10, "process 0 to have seen 10 of its connections end")
            assert loads.handed(0) == 20 and (loads.handed(1), loads.ended(1)) == (20, 0)
            again = [Link(ws.port) for _ in range(10)]
            assert [link.process() for link in again] == [0] * 10
            assert by[0][10].status().param("connections") == by[1][0].status().param("connections") == 20
            # Now from the other process, and more than it lost: the first ones fill it up, then turn about.
            for link in by[1][:4]:
                link.close()
            wait_until(lambda: loads.ended(1) == 4, "process 1 to have seen 4 of its connections end")
            more = [Link(ws.port) for _ in range(6)]  # kept open: each placed while the others still count
            assert [link.process() for link in more] == [1, 1, 1, 1, 0, 1]
            reply = clamr.decode(by[1][-1].ask(plan_request("after-balance")))
            assert isinstance(reply, clamr.Message) and reply.param("steps") == 4
        finally:
            loads.close()


def test_tls_connections_are_balanced_and_their_handshake_happens_in_the_server_process(pki: Pki,
                                                                                        tmp_path: Path) -> None:
    args = [*ARGS, "--workdir", str(tmp_path), "--tls-cert", str(pki.server_cert), "--tls-key", str(pki.server_key)]
    with start_workstation_process(args) as ws:
        context = client_context(pki.ca)
        links = [Link(ws.port, context) for _ in range(4)]
        by = split(links)
        assert (len(by[0]), len(by[1])) == (2, 2)
        reply = clamr.decode(links[0].ask(plan_request("tls-1")))
        assert isinstance(reply, clamr.Message) and reply.param("steps") == 4
        loads = ProcessLoads(tmp_path / "process-loads")
        try:
            plain = Link(ws.port)  # no TLS: its handshake fails in the process it was handed to, which counts it
            plain.sock.sendall(clamr.encode(clamr.query_status(id="plain", sender="tester")))
            try:
                assert b"INFORM" not in plain.lines.read()  # at most a TLS alert, then the end
            except ConnectionError:
                pass
            plain.close()
            wait_until(lambda: loads.ended(0) + loads.ended(1) == 1, "the failed handshake to be counted ended")
            assert loads.handed(0) + loads.handed(1) == 5
            # The next two TLS connections still even the processes out (the failed one no longer counts).
            extra = split([Link(ws.port, context) for _ in range(2)])
            assert (len(extra[0]), len(extra[1])) == (1, 1)
        finally:
            loads.close()


def test_a_killed_process_loses_no_new_connection_and_its_restart_takes_the_next_ones(tmp_path: Path) -> None:
    with start_workstation_process([*ARGS, "--workdir", str(tmp_path)]) as ws:
        victim = next(child for child in server_children(ws.process.pid) if index_of(child) == 1)
        # One that dies sooner than RESTART_AFTER_S after its start stops the workstation: let it pass that age.
        time.sleep(max(0.0, victim.create_time() + RESTART_AFTER_S + 0.5 - time.time()))
        before = split([Link(ws.port) for _ in range(4)])
        assert (len(before[0]), len(before[1])) == (2, 2)
        victim.send_signal(signal.SIGKILL)
        victim.wait(30)  # until the supervisor has reaped it
        killed_at = time.monotonic()
        after = [Link(ws.port) for _ in range(10)]  # kept open, so that they count in the loads below
        answered: list[tuple[int, float]] = []
        for link in after:
            status = link.status()
            answered.append((int(status.param("process")), float(status.param("uptime-s"))))  # type: ignore[arg-type]
        # Every new connection was answered: by the live process, or by the one started again (younger than the kill).
        assert len(answered) == 10
        assert all(process == 0 or uptime < time.monotonic() - killed_at for process, uptime in answered)
        assert answered[0][0] == 0
        for link in before[1]:
            assert link.lines.read() == b""  # its connections went with it
        assert before[0][0].status().param("process") == 0  # the live one's go on
        # Once started again it takes the new connections until it serves as many as the other.

        def lands_on_the_new_one() -> bool:
            link = Link(ws.port)
            if link.process() == 1:
                kept.append(link)
                return True
            link.close()
            return False

        kept: list[Link] = []
        wait_until(lands_on_the_new_one, "the restarted process to take a connection", timeout_s=120)
        assert "server process 1 exited with status -9; starting it again" in ws.stderr_text()
        on_the_live_one = 2 + sum(1 for process, _ in answered if process == 0)
        on_the_new_one = 1 + sum(1 for process, _ in answered if process == 1)
        count = min(4, on_the_live_one - on_the_new_one)
        assert count > 0
        next_ones = [Link(ws.port) for _ in range(count)]
        assert [link.process() for link in next_ones] == [1] * count


def channel_capacity() -> int:
    """How many connections one process's channel holds while nobody reads it (this kernel's buffer)."""
    ours, theirs = handoff_channel()
    try:
        return fill_handoff_channel(ours)
    finally:
        ours.close()
        theirs.close()


def test_with_every_process_stopped_the_supervisor_goes_on_and_closes_what_none_can_take(tmp_path: Path) -> None:
    """Both processes stopped (SIGSTOP): their channels fill, the rest is closed at once; resumed, none is lost."""
    total = 2 * channel_capacity() + 60
    with start_workstation_process([*ARGS, "--max-connections", str(total), "--workdir", str(tmp_path)]) as ws:
        children = server_children(ws.process.pid)
        for child in children:
            child.suspend()
        try:
            socks = [socket.create_connection(("127.0.0.1", ws.port), timeout=60) for _ in range(total)]
            # Only the supervisor can close one while both are stopped: it never waited on their channels.
            poller = select.poll()  # not select(): the descriptors may pass 1024
            for sock in socks:
                poller.register(sock, select.POLLIN)
            by_fd = {sock.fileno(): sock for sock in socks}
            readable = [by_fd[fd] for fd, _ in poller.poll(60_000)]
            assert readable and all(sock.recv(1) == b"" for sock in readable)
        finally:
            for child in children:
                child.resume()
        served = closed = 0
        for sock in socks:
            try:
                sock.sendall(clamr.encode(clamr.query_status(id="st-1", sender="tester")))
                line = sock.makefile("rb").readline()
            except ConnectionError:
                line = b""
            if line:
                answer = clamr.decode(line)
                assert isinstance(answer, clamr.Message) and answer.param("processes") == 2
                served += 1
            else:
                closed += 1
            sock.close()
        loads = ProcessLoads(tmp_path / "process-loads")
        try:
            assert served == loads.handed(0) + loads.handed(1)  # every connection handed over was served
            assert served > 0 and closed >= len(readable) and served + closed == total
        finally:
            loads.close()
