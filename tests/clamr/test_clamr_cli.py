"""``python -m clamr``: send, watch, listen — against real loopback sockets and real files."""

from __future__ import annotations

import asyncio
import os
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

import clamr
from clamr import Message
from clamr.aio import ClamrStream, serve
from clamr.cli import main

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
REQUEST = (
    "(REQUEST :sender robot1 :receiver workstation :id r1-7 :action PLAN\n"
    "  :params (:domain forklift :problem example :state ((at robot1 node1))\n"
    "           :tasks ((unload robot1 block1 node11))))"
)


async def planner(stream: ClamrStream) -> None:
    async for event in stream:
        if not isinstance(event, Message):
            continue
        if event.action_name == "PLAN":
            await stream.send(clamr.acknowledge(event, id="ws-31"))
            await stream.send(clamr.inform_plan(event, [("!move", "robot1", "node1", "node6")], id="ws-32"))
        elif event.id is not None and event.performative is not clamr.Performative.INFORM:
            await stream.send(clamr.inform_failure(event, reason="no such action", id="ws-33"))
        else:
            await stream.send(clamr.signal("seen", sender="workstation"))


@pytest.fixture
def server_port() -> Iterator[int]:
    loop = asyncio.new_event_loop()
    ready = threading.Event()
    holder: dict[str, object] = {}

    def run() -> None:
        asyncio.set_event_loop(loop)
        srv = loop.run_until_complete(serve(planner, "127.0.0.1", 0))
        holder["server"] = srv
        holder["port"] = srv.port
        ready.set()
        loop.run_forever()
        loop.run_until_complete(srv.aclose())
        loop.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(10)
    yield int(holder["port"])  # type: ignore[call-overload]
    loop.call_soon_threadsafe(loop.stop)
    thread.join(10)


def test_send_prints_every_reply(server_port: int, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["send", f"127.0.0.1:{server_port}", REQUEST]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [
        "(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)",
        "(INFORM :sender workstation :receiver robot1 :id ws-32 :in-reply-to r1-7 :action PLAN "
        ":params (:steps 1 :plan ((!move robot1 node1 node6))))",
    ]


def test_send_pretty_and_failure_exit_code(server_port: int, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["send", f"127.0.0.1:{server_port}", "(REQUEST :id q1 :action DANCE)", "--pretty"]) == 1
    assert 'no such action' in capsys.readouterr().out


def test_send_a_non_request_and_wait_for_whatever_comes(server_port: int, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["send", f"127.0.0.1:{server_port}", "(INFORM :action HELLO)", "--wait", "0.5"]) == 0
    assert capsys.readouterr().out == "(INFORM :sender workstation :action SIGNAL :params (:name seen))\n"


def test_send_refuses_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["send", "127.0.0.1:1", "(REQUEST :action #.(evil))"]) == 2
    assert "reader macros" in capsys.readouterr().err
    assert main(["send", "nohostport", "(INFORM)"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err
    assert main(["bogus"]) == 2
    assert main([]) == 2


def test_send_reports_an_unreachable_peer(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound but not listening: the connection is refused
        assert main(["send", f"127.0.0.1:{port}", "(INFORM)"]) == 3
    assert "cannot connect" in capsys.readouterr().err


def test_send_without_id_is_refused_locally(server_port: int, capsys: pytest.CaptureFixture[str]) -> None:
    # The client gives requests an id when they lack one, so this one is answered.
    assert main(["send", f"127.0.0.1:{server_port}", "(REQUEST :action DANCE)"]) == 1
    assert ":in-reply-to c-1" in capsys.readouterr().out


def test_watch_pretty_prints_a_capture(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capture = tmp_path / "capture.log"
    req = clamr.request_plan(domain="forklift", problem="example",
                             state=[("free", "node11"), ("blockloc", "block1", "node6"),
                                    ("holding", "robot1", "nothing"), ("at", "robot1", "node1")],
                             tasks=[("unload", "robot1", "block1", "node11")],
                             id="r1-7", sender="robot1", receiver="workstation")
    capture.write_bytes(clamr.encode(req) + b"\n" + clamr.encode(clamr.acknowledge(req, id="ws-31")))
    assert main(["watch", str(capture)]) == 0
    assert capsys.readouterr().out == (
        "(REQUEST :sender robot1 :receiver workstation :id r1-7 :action PLAN\n"
        "  :params (:domain forklift :problem example\n"
        "           :state ((free node11) (blockloc block1 node6)\n"
        "                   (holding robot1 nothing) (at robot1 node1))\n"
        "           :tasks ((unload robot1 block1 node11))))\n"
        "(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)\n"
    )
    capture.write_bytes(b"(INFORM)\n#.(evil)\n" + b"x" * 300 + b"\n(INFORM :action")
    assert main(["watch", str(capture), "--max-line-bytes", "100"]) == 1
    assert capsys.readouterr().out.splitlines() == [
        "(INFORM)",
        ";; line 2: MALFORMED: expected '(' to start a message, found '#.'"
        " ('#' reader macros are not allowed) (column 1)",
        ";; line 3: LINE_TOO_LONG: over 100 bytes, skipped",
        ";; line 4: TRUNCATED: 15 bytes without a line feed",
    ]


def test_watch_reads_stdin_through_python_m() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "clamr", "watch", "--width", "40"],
        input=b"(ACK-LEDGE :sender workstation :receiver robot1 :id ws-31 :in-reply-to r1-7)\n",
        capture_output=True, env=ENV, timeout=60, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.decode().splitlines() == [
        "(ACK-LEDGE :sender workstation",
        "  :receiver robot1 :id ws-31",
        "  :in-reply-to r1-7)",
    ]


def test_listen_prints_what_arrives_and_acks_requests() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "clamr", "listen", "--port", "0", "--ack", "--max-messages", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV,
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().decode()
        assert first.startswith("listening on 127.0.0.1:")
        port = int(first.rsplit(":", 1)[1])
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            sock.sendall(b"(REQUEST :sender robot1 :id r1-1 :action FOLLOW_LINE)\n")
            reply = sock.makefile("rb").readline()
            assert clamr.decode(reply) == clamr.acknowledge(clamr.request("FOLLOW_LINE", id="r1-1", sender="robot1"))
            sock.sendall(b"(INFORM :sender robot1 :action DONE)\n")
            out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        text = out.decode()
        assert "(REQUEST :sender robot1 :id r1-1 :action FOLLOW_LINE)" in text
        assert "(INFORM :sender robot1 :action DONE)" in text
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
