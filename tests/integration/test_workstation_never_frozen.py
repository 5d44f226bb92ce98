"""The workstation as a real process: hostile Lisp never holds its event loop, and its certificate is watched.

- A domain whose Lisp runs for seconds inside one builtin (``equal`` on two
  lists that double with every level, 2^24 comparisons) is planned in a
  worker, never in the server's loop: a STATUS asked on another connection
  is answered while that plan is still running, which the test shows by
  order (the STATUS answer says one plan in flight, and the plan's answer
  has not arrived), not by timing.
- At start-up the workstation warns on its log when its TLS certificate has
  expired or expires within 7 days (throwaway certificates made with openssl).
"""

from __future__ import annotations

import re
import select
import shutil
import socket
import ssl
import subprocess
import time
from pathlib import Path

import pytest
from tls_certs import OPENSSL, OPENSSL_MISSING

import clamr
from workstation.testing import WorkstationProcess, start_workstation_process

ROOT = Path(__file__).resolve().parents[2]

#: Rows of docs/security.md's hostile-input table run by tests named in the row (here and in
#: tests/workstation/test_workstation_fairness.py), with their "Runs on" column.
NAMED_TEST_ROWS = {
    "hostile-domain-lisp": "embedded",
    "one-sender-many-connections": "embedded",
    "flooders-backlog": "embedded",
    "queue-full-of-one-sender": "embedded",
    "closed-connection-backlog": "embedded",
    "connections-across-addresses": "embedded",
    "certificate-near-its-end": "link",
}

#: ``(spin N)`` makes ``equal`` walk 2^N paths inside one builtin call (the benchmark
#: benchmarks/workstation_fairness.py plans the same file).
HOSTILE_DOMAIN = ROOT / "tests" / "workstation" / "data" / "hostile.lisp"


def hostile_domains(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "shop" / "domains" / "forklift.lisp", folder / "forklift.lisp")
    shutil.copy(HOSTILE_DOMAIN, folder / "hostile.lisp")
    return folder


class Line:
    """A CLAMR peer on a blocking loopback socket; every read has a timeout."""

    def __init__(self, host: str, port: int, context: ssl.SSLContext | None = None) -> None:
        raw = socket.create_connection((host, port), timeout=60)
        self.sock = context.wrap_socket(raw, server_hostname="localhost") if context is not None else raw
        self.buffer = b""

    def send(self, message: clamr.AnyMessage) -> None:
        self.sock.sendall(clamr.encode(message))

    def pending(self) -> bool:
        """Whether anything has arrived that was not read yet (without waiting)."""
        return b"\n" in self.buffer or bool(select.select([self.sock], [], [], 0)[0])

    def receive(self, timeout_s: float = 60.0) -> clamr.Message:
        self.sock.settimeout(timeout_s)
        while b"\n" not in self.buffer:
            chunk = self.sock.recv(65536)
            assert chunk, "the workstation closed the connection"
            self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        message = clamr.decode(line + b"\n")
        assert isinstance(message, clamr.Message)
        return message

    def status(self, request_id: str) -> clamr.Message:
        self.send(clamr.query_status(id=request_id, sender="observer"))
        reply = self.receive()
        assert reply.action == clamr.STATUS and reply.in_reply_to == clamr.Symbol(request_id)
        return reply

    def close(self) -> None:
        self.sock.close()


def test_status_is_answered_while_a_domains_hostile_lisp_runs(tmp_path: Path) -> None:
    args = ["--domains", str(hostile_domains(tmp_path / "domains")), "--timeout", "3", "--concurrency", "1",
            "--inline-ms", "1000"]  # a budget the form would overrun many times were it tried in the loop
    with start_workstation_process(args) as ws:
        robot, observer = Line(ws.host, ws.port), Line(ws.host, ws.port)
        try:
            asked = clamr.request_plan(domain="hostile", problem="p", state=[], tasks=[("spin", 24)], id="h1",
                                       sender="robot1", receiver="workstation")
            robot.send(asked)
            assert robot.receive().performative is clamr.Performative.ACK_LEDGE
            seen_running = None
            for i in range(10_000):
                reply = observer.status(f"q{i}")
                if reply.param("in-flight") == 1:
                    seen_running = reply
                    break
            assert seen_running is not None, "expected a STATUS answered while the hostile plan is in flight"
            # The plan is still being made when that STATUS was answered: its answer has not come.
            assert not robot.pending()
            # Never tried in the loop at all: the in-server planner has held the loop for no request yet.
            assert seen_running.param("in-server-plans") == 0 and seen_running.param("in-server-longest-ms") == 0
            answer = robot.receive(timeout_s=60)
            assert answer.in_reply_to == asked.id and answer.is_failure
            assert answer.param("code") == clamr.Symbol("timeout")
            # And the paper's request is still planned in the server itself.
            robot.send(clamr.request_plan(domain="forklift", problem="example", id="f1", sender="robot1",
                                          receiver="workstation",
                                          state=[("at", "robot1", "node1"), ("holding", "robot1", "nothing"),
                                                 ("blockloc", "block1", "node6"), ("free", "node11")],
                                          tasks=[("unload", "robot1", "block1", "node11")]))
            assert robot.receive().performative is clamr.Performative.ACK_LEDGE
            assert clamr.plan_steps(robot.receive()) is not None
            assert observer.status("last").param("in-server-plans") == 1
        finally:
            robot.close()
            observer.close()


# ------------------------------------------------------------------ certificate expiry


def _openssl(*args: str) -> None:
    assert OPENSSL is not None
    subprocess.run([OPENSSL, *args], check=True, capture_output=True, timeout=60)


def self_signed(folder: Path, days: int) -> tuple[Path, Path]:
    """A certificate for localhost valid ``days`` from now (negative: it expired that many days ago)."""
    folder.mkdir(parents=True, exist_ok=True)
    key, csr, cert, ext = (folder / "key.pem", folder / "req.csr", folder / "cert.pem", folder / "ext.cnf")
    ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n", encoding="utf-8")
    _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout", str(key),
             "-out", str(csr), "-subj", "/CN=localhost")
    _openssl("x509", "-req", "-in", str(csr), "-signkey", str(key), "-out", str(cert), "-days", str(days),
             "-extfile", str(ext))
    return cert, key


def served_once(ws: WorkstationProcess, cert: Path, verify: bool) -> None:
    """One STATUS over TLS: once answered, every start-up notice has been written (they come before serving)."""
    context = ssl.create_default_context(cafile=str(cert))
    if not verify:  # an expired certificate fails verification, as the warning says robots will find
        context.check_hostname = False
        context.verify_mode = ssl.CERT_NONE
    link = Line(ws.host, ws.port, context)
    try:
        assert link.status("q1").action == clamr.STATUS
    finally:
        link.close()


@pytest.mark.skipif(OPENSSL is None, reason=OPENSSL_MISSING)
@pytest.mark.parametrize(("days", "warned"), [(-1, "expired on"), (2, "expires on"), (30, None)])
def test_the_workstation_warns_at_start_up_about_a_certificate_near_its_end(tmp_path: Path, days: int,
                                                                           warned: str | None) -> None:
    cert, key = self_signed(tmp_path / "tls", days)
    with start_workstation_process(["--tls-cert", str(cert), "--tls-key", str(key)]) as ws:
        served_once(ws, cert, verify=days > 0)
        deadline = time.monotonic() + 30
        while "link: TLS" not in ws.stderr_text():
            assert time.monotonic() < deadline, f"expected the link notice, found: {ws.stderr_text()[-800:]}"
            time.sleep(0.05)
        lines = [line for line in ws.stderr_text().splitlines() if "warning: the TLS certificate" in line]
        if warned is None:
            assert lines == []
        else:
            assert len(lines) == 1 and warned in lines[0] and str(cert) in lines[0]
            assert "make-certs.sh" in lines[0]


def test_every_named_row_of_the_security_table_names_a_test_that_exists() -> None:
    """Each row above names its test in the table, and that test is defined where the row says."""
    table = (ROOT / "docs" / "security.md").read_text(encoding="utf-8")
    for row in NAMED_TEST_ROWS:
        line = next((line for line in table.splitlines() if line.startswith(f"| `{row}` |")), None)
        assert line is not None, f"expected a row {row} in docs/security.md"
        named = re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", line)
        assert named, f"expected row {row} to name its test as `FILE::TEST`"
        for path, test in named:
            assert f"def {test}(" in (ROOT / path).read_text(encoding="utf-8"), f"{path} has no {test}"
