"""A request over the workstation's ``--max-line-bytes`` is refused in reply to its id, at once.

A real workstation process and real clients over loopback: raw socket, ``python -m clamr send`` and
the robot command. Before the fix the ``limit`` failure had no ``:in-reply-to``, so ``clamr send``
waited out its timeout and the robot reported the workstation unreachable after its reply timeout.
"""

from __future__ import annotations

import socket
import subprocess
import sys

from robot_jobs import report_line, robot_job, wall_seconds

from workstation import start_workstation_process

JUNK = " ".join(f"(junk j{i})" for i in range(400))
BIG = (f"(REQUEST :id r1-big :sender robot1 :action PLAN :params (:domain forklift :problem p "
       f":state ({JUNK}) :tasks ((unload robot1 block1 node11))))")


def _host_port(address: str) -> tuple[str, int]:
    host, port = address.rsplit(":", 1)
    return host, int(port)


def _read_line(sock: socket.socket) -> bytes:
    data = b""
    while not data.endswith(b"\n"):
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
    return data


def test_an_over_long_request_gets_a_limit_failure_in_reply_to_its_id_over_a_socket() -> None:
    with (start_workstation_process(["--quiet", "--max-line-bytes", "2000"]) as ws,
          socket.create_connection(_host_port(ws.address), timeout=30) as sock):
        sock.sendall(BIG.encode() + b"\n")
        answer = _read_line(sock).decode()
        # The connection goes on: a small request after it is served.
        sock.sendall(b"(QUERY :id q1 :sender robot1 :action STATUS)\n")
        status = _read_line(sock).decode()
    assert answer.startswith("(INFORM "), answer
    assert ":in-reply-to r1-big " in answer and ":action FAILURE" in answer, answer
    assert ":code limit" in answer and "at most 2000 bytes" in answer, answer
    assert ":in-reply-to q1 " in status, status


def test_a_request_whose_id_is_inside_a_string_only_gets_no_in_reply_to() -> None:
    line = f'(REQUEST :sender robot1 :action PLAN :params (:note ":id r9" :state ({JUNK})))'
    with (start_workstation_process(["--quiet", "--max-line-bytes", "2000"]) as ws,
          socket.create_connection(_host_port(ws.address), timeout=30) as sock):
        sock.sendall(line.encode() + b"\n")
        answer = _read_line(sock).decode()
    assert ":code limit" in answer and ":in-reply-to" not in answer, answer


def test_clamr_send_prints_the_limit_failure_and_exits() -> None:
    with start_workstation_process(["--quiet", "--max-line-bytes", "2000"]) as ws:
        done = subprocess.run([sys.executable, "-m", "clamr", "send", ws.address, BIG, "--timeout", "60"],
                              capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 1, (done.stdout, done.stderr[-2000:])
    assert ":in-reply-to r1-big :action FAILURE" in done.stdout, done.stdout
    assert "limit: line 1: expected a line of at most 2000 bytes" in done.stdout, done.stdout
    assert "Traceback" not in done.stderr


def test_the_robot_shows_the_limit_refusal_at_once() -> None:
    # The forklift request is about 250 bytes; the refusal itself is longer than the cap and still sent.
    done = robot_job("--quiet", "--max-line-bytes", "120")
    assert done.returncode == 1, done.stderr[-3000:]
    failure = report_line(done, "failure: ")
    assert failure.startswith("failure: the workstation refused request r1-"), failure
    assert ": limit: line 1: expected a line of at most 120 bytes" in failure, failure
    wall = report_line(done, "time: ")
    assert wall_seconds(wall) < 30.0, wall    # answered, not waited out (--reply-timeout 60)
