"""The hostile-input table of docs/security.md, one test per row, over real loopback sockets.

Request rows run against a real ``python -m workstation`` process for each
backend: ``embedded`` always, ``sbcl`` and ``sbcl-pool`` where SBCL and the
SHOP2 sources are installed.  Link rows (TLS garbage, a slow peer, a
flood, peers that do not authenticate) are about the socket, not the
planner, and run against the embedded backend with TLS and tokens on.
Every row is answered as the table says, never with a plan, and writes
no problem file; the connection is still usable afterwards wherever the
table says so.  The test at the end checks the table in the docs lists
exactly these rows.
"""

from __future__ import annotations

import re
import shutil
import socket
import ssl
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_security_data import DATA_ROWS
from test_security_injection import PLAN, request
from test_workstation_never_frozen import NAMED_TEST_ROWS
from tls_certs import Pki

import clamr
from clamr.auth import request_authenticate
from workstation.sbcl_image import sbcl_available
from workstation.testing import WorkstationProcess, start_workstation_process

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "bay2-robot1-0f3c9a7d"
_SBCL_OK, _SBCL_WHY = sbcl_available()
BACKENDS = [
    pytest.param("embedded"),
    pytest.param("sbcl", marks=pytest.mark.skipif(not _SBCL_OK, reason=f"SBCL backends unavailable: {_SBCL_WHY}")),
    pytest.param("sbcl-pool", marks=pytest.mark.skipif(not _SBCL_OK,
                                                       reason=f"SBCL backends unavailable: {_SBCL_WHY}")),
]
LIMITS = ["--line-deadline", "2", "--max-connections-per-host", "4", "--rate", "1000", "--burst", "1000"]


class Link:
    """A peer on a blocking loopback socket (optionally TLS); every read has a timeout."""

    def __init__(self, host: str, port: int, context: ssl.SSLContext | None = None) -> None:
        raw = socket.create_connection((host, port), timeout=60)
        self.sock = context.wrap_socket(raw, server_hostname="localhost") if context is not None else raw
        self.buffer = b""

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def receive(self, timeout_s: float = 60.0) -> clamr.Message | None:
        """The next message, or None when the workstation has closed the connection.

        Raises TimeoutError when nothing complete came within ``timeout_s``; what did come is kept.
        """
        self.sock.settimeout(timeout_s)
        while b"\n" not in self.buffer:
            try:
                chunk = self.sock.recv(65536)
            except (ConnectionError, ssl.SSLError):
                return None
            if not chunk:
                return None
            self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        message = clamr.decode(line + b"\n")
        assert isinstance(message, clamr.Message)
        return message

    def answer(self) -> clamr.Message:
        message = self.receive()
        assert message is not None, "the workstation dropped the connection"
        if message.performative is clamr.Performative.ACK_LEDGE:
            message = self.receive()
            assert message is not None, "the workstation dropped the connection after its ACK-LEDGE"
        return message

    def still_plans(self, rid: str = "after") -> None:
        self.send(request(id=rid))
        answer = self.answer()
        assert [tuple(str(a).lower() for a in step) for step in clamr.plan_steps(answer) or ()] == PLAN, \
            f"expected the paper's plan on the same connection, found {clamr.encode_text(answer)}"

    def close(self) -> None:
        self.sock.close()


def code_of(message: clamr.Message | None) -> str | None:
    if message is None or not message.is_failure:
        return None
    return str(message.param("code"))


# ------------------------------------------------------------------ request rows (every backend)

#: row id -> (the bytes sent, the :code of the INFORM FAILURE that answers them).
REQUEST_ROWS: dict[str, tuple[bytes, str]] = {
    "malformed-line": (b"(REQUEST :id h1 :sender robot1 :action PLAN :params (:domain forklift\n", "bad-request"),
    "unknown-speech-act": (b"(PROPOSE :id h2 :sender robot1 :action PLAN)\n", "bad-request"),
    "read-eval": (request(id="h3", tasks='(unload robot1 #.(run-program "touch") node11)'), "bad-request"),
    "read-conditional": (request(id="h4", state="#+sbcl (at robot1 node1)"), "bad-request"),
    "bar-quoted-symbol": (request(id="h5", tasks="(unload |robot1 block1| node11)"), "bad-request"),
    "backslash-escape": (request(id="h6", tasks="(unload robot\\1 block1 node11)"), "bad-request"),
    "package-marker": (request(id="h7", tasks="(unload cl-user::robot1 block1 node11)"), "bad-request"),
    "string-with-quotes-and-parentheses": (request(id="h8", state='(at robot1 "node1) (free \\"x\\")")'),
                                           "bad-request"),
    "enormous-fact-list": (request(id="h9", state=" ".join(["(item x)"] * 50_001)), "limit"),
    "deep-nesting": (request(id="h10", state="(at robot1 " + "(" * 40 + "x" + ")" * 40 + ")"), "limit"),
    "undefined-method": (request(id="h11", tasks="(fly-to-the-moon robot1)"), "bad-request"),
    "oversized-line": (request(id="h12", state="(at robot1 node1) " * 70_000), "limit"),
}


@pytest.fixture(scope="module", params=BACKENDS)
def planner_ws(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
               ) -> Iterator[tuple[WorkstationProcess, Path]]:
    workdir = tmp_path_factory.mktemp(f"problems-{request.param}")
    with start_workstation_process(["--planner", request.param, "--workdir", str(workdir), "--keep-files",
                                    "--quiet", *LIMITS]) as ws:
        yield ws, workdir


@pytest.mark.parametrize("row", sorted(REQUEST_ROWS))
def test_a_hostile_request_is_answered_and_written_nowhere(planner_ws: tuple[WorkstationProcess, Path],
                                                           row: str) -> None:
    ws, workdir = planner_ws
    data, code = REQUEST_ROWS[row]
    before = set(workdir.iterdir())
    link = Link(ws.host, ws.port)
    try:
        link.send(data)
        answer = link.answer()
        assert code_of(answer) == code, f"{row}: expected INFORM FAILURE :code {code}, found {answer}"
        assert set(workdir.iterdir()) == before, f"{row}: a problem file was written for a refused request"
        link.still_plans()
    finally:
        link.close()


def test_an_endless_line_is_refused_then_cut(planner_ws: tuple[WorkstationProcess, Path]) -> None:
    ws, _ = planner_ws
    link = Link(ws.host, ws.port)
    try:
        link.send(b"(REQUEST :id h13 :state (" + b"(x)" * 400_000)  # past the 1 MiB line cap, no line feed
        first = link.receive()
        assert code_of(first) == "limit", first
        reason = str(first.param("reason"))  # type: ignore[union-attr]
        if "expected a started line to end" in reason:
            # On a busy machine the 2 s deadline can come before the 1 MiB are read: cut at once, as the table says.
            assert link.receive() is None
            return
        assert "expected a line of at most" in reason
        cut = None
        deadline = time.monotonic() + 30
        while cut is None and time.monotonic() < deadline:  # keep the line going: the deadline cuts it
            try:
                link.send(b"(x)" * 1000)
            except (ConnectionError, ssl.SSLError):
                break
            try:
                cut = link.receive(0.2) or clamr.inform_failure(None, reason="closed", code="closed")
            except TimeoutError:
                continue
        assert cut is not None and code_of(cut) in ("limit", "closed")
        if code_of(cut) == "limit":
            assert "expected a started line to end within 2 s" in str(cut.param("reason"))
    finally:
        link.close()


def test_sbcl_never_evaluates_what_a_robot_sends(planner_ws: tuple[WorkstationProcess, Path],
                                                 tmp_path: Path) -> None:
    """A request that would create a file if any part of it were evaluated, in every place a value can go."""
    ws, workdir = planner_ws
    marker = tmp_path / "evaluated"
    form = eval_form(marker)
    attempts = [
        request(id="e1", tasks=f"(unload robot1 #.{form} node11)"),
        request(id="e2", state=f"(at robot1 #.{form})"),
        request(id="e3", domain=f"#.{form}"),
        request(id="e4", problem=f"#.{form}"),
        request(id="e5", state=f'(at robot1 "{form}")'),
        request(id="e6", tasks=f"(unload robot1 {form} node11)"),
        f"(REQUEST :sender #.{form} :id e7 :action PLAN)\n".encode(),
    ]
    link = Link(ws.host, ws.port)
    try:
        for data in attempts:
            link.send(data)
            answer = link.answer()
            assert answer.is_failure, f"expected a refusal, found {answer}"
        link.still_plans()
    finally:
        link.close()
    assert not marker.exists()
    assert not any(str(marker) in p.read_text() for p in workdir.iterdir())


def eval_form(marker: Path) -> str:
    return f'(with-open-file (s "{marker}" :direction :output :if-does-not-exist :create))'


@pytest.mark.skipif(shutil.which("sbcl") is None, reason="SBCL is not on PATH: the payload's control needs it")
def test_the_payload_is_live_sbcl_reading_it_does_create_the_file(tmp_path: Path) -> None:
    """The control for the test above: handed to SBCL's reader directly, the same text creates the file."""
    marker = tmp_path / "evaluated"
    text = "#." + eval_form(marker)
    lisp = text.replace("\\", "\\\\").replace('"', '\\"')
    subprocess.run([str(shutil.which("sbcl")), "--non-interactive", "--no-sysinit", "--no-userinit",
                    "--eval", f'(read-from-string "{lisp}")'], capture_output=True, timeout=120, check=True)
    assert marker.exists()


# ------------------------------------------------------------------ link rows (TLS, tokens, limits)


@pytest.fixture(scope="module")
def secure_ws(pki: Pki, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[WorkstationProcess, Path]]:
    folder = tmp_path_factory.mktemp("secure")
    tokens = folder / "tokens"
    tokens.write_text(f"# robots of bay 2\nrobot1 {TOKEN}\n", encoding="utf-8")
    tokens.chmod(0o600)
    workdir = folder / "problems"
    with start_workstation_process(["--workdir", str(workdir), "--keep-files", "--quiet", *LIMITS,
                                    "--tls-cert", str(pki.server_cert), "--tls-key", str(pki.server_key),
                                    "--tokens", str(tokens)]) as ws:
        yield ws, workdir


def tls(pki: Pki) -> ssl.SSLContext:
    context = ssl.create_default_context(cafile=str(pki.ca))
    return context


def authenticated(ws: WorkstationProcess, pki: Pki, patience_s: float = 0.0) -> Link:
    """An authenticated connection; with ``patience_s``, asked again while the per-address cap still refuses.

    (Connections just closed by the client are counted until the server has read their end.)
    """
    deadline = time.monotonic() + patience_s
    while True:
        link = Link(ws.host, ws.port, tls(pki))
        link.send(clamr.encode(request_authenticate("robot1", TOKEN, id="a1", sender="robot1")))
        answer = link.answer()
        if code_of(answer) == "limit" and time.monotonic() < deadline:
            link.close()
            continue
        assert answer.action == clamr.Symbol("AUTHENTICATE"), answer
        return link


def no_clamr_word_for(ws: WorkstationProcess, data: bytes) -> None:
    """Send ``data`` on a plain socket to the TLS port: it is closed with at most a TLS alert, never a reply."""
    raw = socket.create_connection((ws.host, ws.port), timeout=30)
    raw.sendall(data)
    reply = b""
    try:
        while chunk := raw.recv(4096):  # until the workstation closes
            reply += chunk
    except ConnectionError:
        pass
    raw.close()
    assert b"INFORM" not in reply and b"ACK-LEDGE" not in reply


def row_tls_handshake_garbage(ws: WorkstationProcess, pki: Pki) -> None:
    no_clamr_word_for(ws, b"\x16\x03\x01\x00\x05hello" + bytes(range(256)) * 4)


def row_plain_tcp_to_tls(ws: WorkstationProcess, pki: Pki) -> None:
    no_clamr_word_for(ws, request(id="p1"))


def row_no_authenticate(ws: WorkstationProcess, pki: Pki) -> None:
    link = Link(ws.host, ws.port, tls(pki))
    try:
        link.send(request(id="u1"))
        answer = link.receive()
        assert code_of(answer) == "unauthorized" and answer is not None and answer.in_reply_to == clamr.Symbol("u1")
        assert link.receive() is None  # disconnected
    finally:
        link.close()


def row_wrong_token(ws: WorkstationProcess, pki: Pki) -> None:
    link = Link(ws.host, ws.port, tls(pki))
    try:
        link.send(clamr.encode(request_authenticate("robot1", TOKEN[:-1] + "x", id="a1", sender="robot1"))
                  + request(id="u2"))  # pipelined behind the wrong token: never read
        assert code_of(link.receive()) == "unauthorized"
        assert link.receive() is None
    finally:
        link.close()


def row_untrusting_peer(ws: WorkstationProcess, pki: Pki) -> None:
    context = ssl.create_default_context(cafile=str(pki.rogue_ca))
    with pytest.raises(ssl.SSLCertVerificationError):
        Link(ws.host, ws.port, context)


def row_slowloris(ws: WorkstationProcess, pki: Pki) -> None:
    link = authenticated(ws, pki)
    try:
        answer = None
        started = time.monotonic()
        for byte in request(id="s1"):
            link.send(bytes([byte]))  # one byte each 0.3 s: never idle, never done
            try:
                answer = link.receive(0.3)
                break
            except TimeoutError:
                continue
        assert code_of(answer) == "limit" and answer is not None
        assert "expected a started line to end within 2 s" in str(answer.param("reason"))
        assert time.monotonic() - started < 20
    finally:
        link.close()


def row_connection_flood(ws: WorkstationProcess, pki: Pki) -> None:
    kept = [authenticated(ws, pki) for _ in range(4)]
    try:
        extra = Link(ws.host, ws.port, tls(pki))
        refusal = extra.receive()
        assert code_of(refusal) == "limit" and refusal is not None
        assert "expected at most 4 connections from 127.0.0.1 at once" in str(refusal.param("reason"))
        assert extra.receive() is None
        extra.close()
        kept[0].still_plans()  # the kept connections are served as before
    finally:
        for link in kept:
            link.close()


LINK_ROWS: dict[str, Callable[[WorkstationProcess, Pki], None]] = {
    "tls-handshake-garbage": row_tls_handshake_garbage,
    "plain-tcp-to-a-tls-port": row_plain_tcp_to_tls,
    "no-authenticate": row_no_authenticate,
    "wrong-token": row_wrong_token,
    "untrusting-peer": row_untrusting_peer,
    "slowloris": row_slowloris,
    "connection-flood": row_connection_flood,
}


@pytest.mark.parametrize("row", list(LINK_ROWS))
def test_a_hostile_peer_is_refused_and_the_workstation_serves_on(secure_ws: tuple[WorkstationProcess, Path],
                                                                 pki: Pki, row: str) -> None:
    ws, workdir = secure_ws
    before = set(workdir.iterdir()) if workdir.exists() else set()
    LINK_ROWS[row](ws, pki)
    after = set(workdir.iterdir()) if workdir.exists() else set()
    assert after - before == set() or row == "connection-flood", "a refused peer's request reached the disk"
    link = authenticated(ws, pki, patience_s=20.0)
    try:
        link.still_plans()
    finally:
        link.close()


# ------------------------------------------------------------------ the table in the docs


@dataclass(frozen=True)
class TableRow:
    id: str
    backends: str


def table_rows() -> list[TableRow]:
    text = (ROOT / "docs" / "security.md").read_text(encoding="utf-8")
    rows = []
    for line in text.splitlines():
        match = re.match(r"\|\s*`([a-z0-9-]+)`\s*\|.*\|\s*([a-z, -]+)\s*\|\s*$", line)
        if match:
            rows.append(TableRow(match.group(1), match.group(2).strip()))
    return rows


def test_the_table_in_the_docs_lists_exactly_the_rows_tested() -> None:
    from test_security_identity import IDENTITY_ROWS  # here, not at the top: that module imports this one

    documented = {row.id: row.backends for row in table_rows()}
    tested = {**{r: "all backends" for r in REQUEST_ROWS}, "endless-line": "all backends",
              "payload-is-live": "sbcl",
              "sbcl-never-evaluates": "all backends", **{r: "link" for r in LINK_ROWS},
              **IDENTITY_ROWS, **DATA_ROWS, **NAMED_TEST_ROWS}
    assert documented == tested
