"""What a newcomer meets first: a busy port, a request missing its :params, a stray byte.

Each answer is one sentence a person can act on, in the words of the
protocol, never a traceback or a word of Python (``None``, codec jargon).
"""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from ws_testkit import REPO, Robot, failure_code, make_registry

import clamr
from workstation import WorkstationConfig, running_workstation


def test_a_busy_port_is_one_line_that_suggests_port_0() -> None:
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "workstation", "--host", "127.0.0.1", "--port", str(port)],
                              capture_output=True, text=True, timeout=60, cwd=REPO, check=False)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.splitlines() == [
        f"workstation: cannot listen on 127.0.0.1:{port}: the port is already in use; stop what holds it, "
        f"choose another --port, or give --port 0 to take a free one"
    ]


def answer_to(domains: Path, line: bytes) -> clamr.Message:
    """The workstation's final answer to one raw line, over a real socket."""

    async def body() -> clamr.Message:
        async with running_workstation(WorkstationConfig(domains_dir=domains, concurrency=1)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.send_raw(line)
            answer = await robot.receive()
            if answer.performative is clamr.Performative.ACK_LEDGE:
                answer = await robot.receive()
            await robot.close()
            return answer

    return asyncio.run(asyncio.wait_for(body(), 120))


@pytest.fixture
def domains(tmp_path: Path) -> Path:
    return make_registry(tmp_path / "domains")


def test_a_request_without_params_is_told_what_is_missing_in_the_protocols_words(domains: Path) -> None:
    answer = answer_to(domains, b"(REQUEST :sender me :id q1 :action PLAN)\n")
    assert failure_code(answer) == "bad-request"
    reason = str(answer.param("reason"))
    assert reason.startswith("bad-request: expected :domain to be a symbol")
    assert reason.endswith("found nothing")
    assert "None" not in reason


def test_a_byte_that_is_not_utf8_is_answered_in_a_sentence(domains: Path) -> None:
    answer = answer_to(domains, b"\xff(QUERY :sender me :id q2 :action STATUS)\n")
    assert failure_code(answer) == "bad-request"
    assert answer.param("reason") == (
        "bad-request: line 1: expected UTF-8 text, found the byte 0xff, which cannot start a UTF-8 character"
    )
