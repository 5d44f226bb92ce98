"""One connection, one robot (issue 24): the identity rows of docs/security.md's hostile-input table.

Real ``python -m workstation`` processes on loopback with real TLS (the
throwaway certificates of :mod:`tls_certs`) and real tokens: a connection
that authenticated as robot1 cannot speak as robot2, robot2's certificate
cannot carry robot1's token, the robot's own certificate and token are
accepted, with client certificates but no tokens the certificate's name is
the robot's identity, and a robot handed the fleet's tokens file refuses to
start.  The robot's own ``--listen`` port binds its peers the same way: a
real ``python -m robot`` process refuses, and does nothing of, what a peer
sends as another robot.  Each row is a test here; :data:`IDENTITY_ROWS` is what the table
lists for them.
"""

from __future__ import annotations

import re
import ssl
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from test_robot_cli_process import FIG9, TASK, pobs_of
from test_security_injection import PLAN, request
from test_security_table import Link, code_of, table_rows
from tls_certs import OPENSSL, OPENSSL_MISSING, Pki

import clamr
from clamr.auth import request_authenticate
from workstation.testing import WorkstationProcess, start_workstation_process

TOKENS = {"robot1": "bay2-robot1-51c0ffee", "robot2": "bay2-robot2-8badf00d"}
#: Row id -> what the table's "Runs on" column says (every row here runs on the link, TLS on).
IDENTITY_ROWS = {
    "sender-impersonation": "link",
    "cross-certificate": "link",
    "own-certificate-accepted": "link",
    "certificate-names-the-sender": "link",
    "fleet-tokens-file-to-a-robot": "link",
    "peer-sender-impersonation": "link",
}
#: A task robot2 really asks for, with the same id robot1 tried to use as robot2.
TASK2 = "(unload robot1 block1 node6)"
STATE2 = "(free node6) (blockloc block1 node11) (holding robot1 nothing) (at robot1 node1)"


def private_file(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    path.chmod(0o600)
    return path


def fleet_tokens(folder: Path) -> Path:
    return private_file(folder / "tokens", "# the fleet's, the workstation's only\n"
                        + "".join(f"{robot} {token}\n" for robot, token in TOKENS.items()))


@pytest.fixture(scope="module")
def mutual_ws(pki: Pki, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[WorkstationProcess, Path]]:
    """TLS, client certificates from the test CA, and the fleet's tokens; problem files kept to be counted."""
    folder = tmp_path_factory.mktemp("identity")
    workdir = folder / "problems"
    with start_workstation_process(["--tls-cert", str(pki.server_cert), "--tls-key", str(pki.server_key),
                                    "--tls-client-ca", str(pki.ca), "--tokens", str(fleet_tokens(folder)),
                                    "--workdir", str(workdir), "--keep-files", "--rate", "1000",
                                    "--burst", "1000"]) as ws:
        yield ws, workdir


def context(pki: Pki, cert: Path, key: Path) -> ssl.SSLContext:
    made = ssl.create_default_context(cafile=str(pki.ca))
    made.load_cert_chain(str(cert), str(key))
    return made


def robot1_tls(pki: Pki) -> ssl.SSLContext:
    return context(pki, pki.client_cert, pki.client_key)


def robot2_tls(pki: Pki) -> ssl.SSLContext:
    return context(pki, pki.robot2_cert, pki.robot2_key)


def authenticated_as(ws: WorkstationProcess, tls: ssl.SSLContext, robot: str) -> Link:
    link = Link(ws.host, ws.port, tls)
    link.send(clamr.encode(request_authenticate(robot, TOKENS[robot], id=f"{robot}-auth", sender=robot)))
    answer = link.answer()
    assert answer.action == clamr.Symbol("AUTHENTICATE") and not answer.is_failure, clamr.encode_text(answer)
    return link


def files(folder: Path) -> set[Path]:
    return set(folder.iterdir()) if folder.exists() else set()


def status(link: Link, rid: str) -> dict[str, object]:
    link.send(f"(QUERY :sender robot1 :id {rid} :action STATUS)\n".encode())
    answer = link.answer()
    assert answer.action == clamr.Symbol("STATUS"), clamr.encode_text(answer)
    return {str(k): v for k, v in answer.params.items()}


def steps_of(answer: clamr.Message) -> list[tuple[str, ...]]:
    return [tuple(str(a).lower() for a in step) for step in clamr.plan_steps(answer) or ()]


def test_sender_impersonation_is_refused_and_robot2s_ids_stay_its_own(
        mutual_ws: tuple[WorkstationProcess, Path], pki: Pki) -> None:
    """Row ``sender-impersonation``: robot1's connection sends ``:sender robot2``; nothing is planned or kept."""
    ws, workdir = mutual_ws
    before = files(workdir)
    robot1 = authenticated_as(ws, robot1_tls(pki), "robot1")
    try:
        served = status(robot1, "s0")["served"]
        robot1.send(request(id="imp-1", sender="robot2"))
        refusal = robot1.receive()
        assert code_of(refusal) == "unauthorized" and refusal is not None, refusal
        assert refusal.in_reply_to == clamr.Symbol("imp-1")
        reason = str(refusal.param("reason"))
        assert "expected :sender robot1" in reason and "found :sender robot2" in reason, reason
        # A request with no :sender at all is not robot1's word either.
        robot1.send(request(id="imp-2").replace(b":sender robot1 ", b""))
        anonymous = robot1.receive()
        assert code_of(anonymous) == "unauthorized" and anonymous is not None and "no :sender" in str(
            anonymous.param("reason"))
        assert files(workdir) == before, "a refused request wrote a problem file"
        assert status(robot1, "s1")["served"] == served, "a refused request was planned"
        robot1.still_plans("own-1")  # the connection serves robot1's own requests as before
    finally:
        robot1.close()
    # The real robot2 asks with the id robot1 tried: a plan of its own, never duplicate-id.
    robot2 = authenticated_as(ws, robot2_tls(pki), "robot2")
    try:
        robot2.send(request(id="imp-1", sender="robot2", state=STATE2, tasks=TASK2))
        answer = robot2.answer()
        assert not answer.is_failure, clamr.encode_text(answer)
        assert steps_of(answer)[-1] == ("!putdown", "robot1", "block1", "node6")
    finally:
        robot2.close()
    # The request log is written just after the answer: wait for robot2's line, then count every imp-1 line.
    deadline = time.monotonic() + 30
    while "robot2 imp-1 (unload robot1 block1 node6)" not in ws.stderr_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    logged = [line for line in ws.stderr_text().splitlines() if re.search(r"\bimp-[12]\b", line)]
    assert len(logged) == 1 and "robot2 imp-1 (unload robot1 block1 node6)" in logged[0], logged


def test_cross_certificate_robot2s_certificate_cannot_carry_robot1s_token(
        mutual_ws: tuple[WorkstationProcess, Path], pki: Pki) -> None:
    """Row ``cross-certificate``: robot2's certificate with robot1's (right) token is refused, then closed."""
    ws, workdir = mutual_ws
    before = files(workdir)
    link = Link(ws.host, ws.port, robot2_tls(pki))
    try:
        link.send(clamr.encode(request_authenticate("robot1", TOKENS["robot1"], id="x-auth", sender="robot1"))
                  + request(id="x-1"))  # pipelined behind: never read
        refusal = link.receive()
        assert code_of(refusal) == "unauthorized" and refusal is not None, refusal
        assert refusal.in_reply_to == clamr.Symbol("x-auth")
        reason = str(refusal.param("reason"))
        assert "expected a client certificate naming robot1" in reason and "found one naming robot2" in reason
        assert link.receive() is None  # closed
    finally:
        link.close()
    assert files(workdir) == before


def test_own_certificate_accepted_each_robot_with_its_certificate_and_token(
        mutual_ws: tuple[WorkstationProcess, Path], pki: Pki) -> None:
    """Row ``own-certificate-accepted``: robot1 (named by its CN) and robot2 (CN and DNS SAN) are served."""
    ws, _ = mutual_ws
    for robot, tls in (("robot1", robot1_tls(pki)), ("robot2", robot2_tls(pki))):
        link = authenticated_as(ws, tls, robot)
        try:
            link.send(request(id=f"own-{robot}", sender=robot))
            answer = link.answer()
            assert steps_of(answer) == PLAN, clamr.encode_text(answer)
        finally:
            link.close()


def test_certificate_names_the_sender_when_there_are_no_tokens(pki: Pki, tmp_path: Path) -> None:
    """Row ``certificate-names-the-sender``: client certificates, no tokens: the certificate is the identity."""
    workdir = tmp_path / "problems"
    with start_workstation_process(["--tls-cert", str(pki.server_cert), "--tls-key", str(pki.server_key),
                                    "--tls-client-ca", str(pki.ca), "--workdir", str(workdir), "--keep-files",
                                    "--quiet"]) as ws:
        link = Link(ws.host, ws.port, robot2_tls(pki))
        try:
            link.send(request(id="c-1", sender="robot1"))
            refusal = link.receive()
            assert code_of(refusal) == "unauthorized" and refusal is not None, refusal
            assert refusal.in_reply_to == clamr.Symbol("c-1")
            assert "client certificate names robot2" in str(refusal.param("reason"))
            assert files(workdir) == set()
            link.send(request(id="c-2", sender="robot2"))  # the same connection, as the robot it is
            assert steps_of(link.answer()) == PLAN
        finally:
            link.close()


def run_robot(ws: WorkstationProcess, pki: Pki, token_file: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robot", "--view", "plain", "--workstation", f"localhost:{ws.port}", "--task", TASK,
         "--give-up-after", "10", "--tls-ca", str(pki.ca), "--tls-cert", str(pki.client_cert),
         "--tls-key", str(pki.client_key), "--token-file", str(token_file)],
        capture_output=True, text=True, timeout=120, check=False)


def test_fleet_tokens_file_to_a_robot_is_refused_in_one_line(mutual_ws: tuple[WorkstationProcess, Path], pki: Pki,
                                                             tmp_path: Path) -> None:
    """Row ``fleet-tokens-file-to-a-robot``: the fleet's file stops the robot (exit 2) before it connects."""
    ws, workdir = mutual_ws
    before = files(workdir)
    done = run_robot(ws, pki, fleet_tokens(tmp_path))
    assert done.returncode == 2, (done.stdout, done.stderr)
    errors = [line for line in done.stderr.splitlines() if line.startswith("robot: error:")]
    assert len(errors) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "expected robot1's own token" in errors[0] and "found the tokens of robot2 too" in errors[0], errors[0]
    assert "fleet's tokens file" in errors[0]
    assert "AUTHENTICATE" not in done.stderr  # it never spoke to the workstation
    assert files(workdir) == before
    # robot2's file given to robot1 is refused too, naming whose it is.
    other = run_robot(ws, pki, private_file(tmp_path / "robot2.token", f"robot2 {TOKENS['robot2']}\n"))
    assert other.returncode == 2 and "found only the tokens of robot2" in other.stderr, other.stderr


def test_a_bare_token_file_is_the_robots_own(mutual_ws: tuple[WorkstationProcess, Path], pki: Pki,
                                             tmp_path: Path) -> None:
    """A robot's token file may hold just the token; the robot then does the paper's Fig. 9 job over mutual TLS."""
    ws, _ = mutual_ws
    done = run_robot(ws, pki, private_file(tmp_path / "robot1.token", f"{TOKENS['robot1']}\n"))
    assert done.returncode == 0, done.stderr
    assert pobs_of(done.stdout) == FIG9
    assert TOKENS["robot1"] not in done.stderr + done.stdout


def test_the_table_in_the_docs_lists_the_identity_rows_at_its_end() -> None:
    documented = {row.id: row.backends for row in table_rows()}
    assert {row: documented.get(row) for row in IDENTITY_ROWS} == IDENTITY_ROWS
    text = (Path(__file__).resolve().parents[2] / "docs" / "security.md").read_text(encoding="utf-8")
    for row in IDENTITY_ROWS:  # each row names its test
        line = next(line for line in text.splitlines() if line.startswith(f"| `{row}` |"))
        assert "test_security_identity.py" in line, line


def test_the_deploy_script_gives_each_robot_a_certificate_naming_it_and_its_own_token(tmp_path: Path) -> None:
    if OPENSSL is None:
        pytest.skip(OPENSSL_MISSING)
    out = tmp_path / "tls"
    script = Path(__file__).resolve().parents[2] / "deploy" / "tls" / "make-certs.sh"
    made = subprocess.run(["bash", str(script), str(out), "localhost", "robot1", "robot2"], capture_output=True,
                          text=True, timeout=120, check=False)
    assert made.returncode == 0, made.stderr
    own = {robot: (out / f"{robot}.token").read_text(encoding="utf-8").split() for robot in ("robot1", "robot2")}
    assert own["robot1"][0] == "robot1" and own["robot2"][0] == "robot2"       # each file: its robot's line only
    assert all((out / f"{robot}.token").stat().st_mode & 0o077 == 0 for robot in own)
    fleet = (out / "tokens").read_text(encoding="utf-8").split()
    assert fleet == [*own["robot1"], *own["robot2"]]
    with start_workstation_process(["--tls-cert", str(out / "workstation.pem"), "--tls-key",
                                    str(out / "workstation.key"), "--tls-client-ca", str(out / "ca.pem"),
                                    "--tokens", str(out / "tokens"), "--quiet"]) as ws:
        def send(robot: str, cert: str) -> subprocess.CompletedProcess[str]:
            return subprocess.run(
                [sys.executable, "-m", "clamr", "send", f"localhost:{ws.port}",
                 f"(QUERY :sender {robot} :id q1 :action STATUS)", "--tls-ca", str(out / "ca.pem"),
                 "--tls-cert", str(out / f"{cert}.pem"), "--tls-key", str(out / f"{cert}.key"),
                 "--token", own[robot][1], "--timeout", "30"],
                capture_output=True, text=True, timeout=120, check=False)
        ok = send("robot1", "robot1")
        assert ok.returncode == 0 and ":in-reply-to q1" in ok.stdout, ok.stderr
        crossed = send("robot1", "robot2")
        assert crossed.returncode == 3 and "expected a client certificate naming robot1" in crossed.stderr, \
            crossed.stderr


@contextmanager
def listening_robot(pki: Pki, *args: str) -> Iterator[int]:
    """A serving ``python -m robot`` (no workstation: action requests need no planner) on a TLS --listen port."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--listen", "127.0.0.1:0", "--serve", "--idle-exit", "120", "--view",
         "plain", "--tls-ca", str(pki.ca), "--tls-cert", str(pki.client_cert), "--tls-key", str(pki.client_key),
         *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith("robot listening on "), (first, proc.stderr.read() if proc.stderr else "")
        yield int(first.rsplit(":", 1)[1])
    finally:
        proc.terminate()
        proc.communicate(timeout=60)


def robot_status(link: Link, sender: str, rid: str) -> dict[str, object]:
    link.send(f"(QUERY :sender {sender} :id {rid} :action STATUS)\n".encode())
    answer = link.answer()
    assert answer.action == clamr.Symbol("STATUS"), clamr.encode_text(answer)
    return {str(k): v for k, v in answer.params.items()}


def beliefs(link: Link, rid: str) -> object:
    link.send(f"(QUERY :sender robot1 :id {rid} :action BELIEFS)\n".encode())
    answer = link.answer()
    assert answer.action == clamr.Symbol("BELIEFS"), clamr.encode_text(answer)
    return answer.param("facts")


def refused_as_another(link: Link, text: str, rid: str | None, found: str) -> str:
    """Send ``text``; its answer is ``unauthorized`` (in reply to ``rid``, or unsolicited), naming both senders."""
    link.send(text.encode() + b"\n")
    refusal = link.receive()
    assert code_of(refusal) == "unauthorized" and refusal is not None, (text, refusal)
    assert refusal.in_reply_to == (clamr.Symbol(rid) if rid is not None else None), clamr.encode_text(refusal)
    reason = str(refusal.param("reason"))
    assert found in reason and "nothing was done" in reason, reason
    return reason


def test_peer_sender_impersonation_on_the_robots_port_is_refused_and_nothing_moves(pki: Pki,
                                                                                  tmp_path: Path) -> None:
    """Row ``peer-sender-impersonation``: authenticated as robot1 on its --listen port, a peer speaks as robot2.

    An action request, a SEQUENCE, a member naming robot2 inside robot1's
    SEQUENCE, a TASK, a BLOCKLOC news item and a request with no ``:sender``
    are each refused ``unauthorized``; the robot has not moved one encoder
    count and believes what it did.  The same connection, as robot1, then
    moves the robot and changes its beliefs.
    """
    token = private_file(tmp_path / "robot1.token", f"robot1 {TOKENS['robot1']}\n")
    with listening_robot(pki, "--token-file", str(token)) as port:
        link = authenticated_as_on(port, robot1_tls(pki))
        try:
            before, known = robot_status(link, "robot1", "s0"), beliefs(link, "b0")
            assert before["at"] == clamr.Symbol("node1"), before
            both = "expected :sender robot1 (the robot this connection authenticated as is robot1), found "
            reason = refused_as_another(link, "(REQUEST :sender robot2 :id p1 :action GOTO :params (:node node14))",
                                        "p1", both + ":sender robot2")
            assert "a connection speaks for one robot" in reason
            refused_as_another(link, "(SEQUENCE :sender robot2 :id p2 :messages ((REQUEST :action FOLLOW-LINE)))",
                               "p2", both + ":sender robot2")
            refused_as_another(link, "(SEQUENCE :sender robot1 :id p3 :messages ((REQUEST :action TURN :params "
                               "(:direction right)) (REQUEST :sender robot2 :action FOLLOW-LINE)))", "p3",
                               both + ":sender robot2 on a member")
            refused_as_another(link, "(REQUEST :sender robot2 :id p4 :action TASK :params (:task (unload robot1 "
                               "block1 node11)))", "p4", both + ":sender robot2")
            refused_as_another(link, "(INFORM :sender robot2 :action BLOCKLOC :params (:block block1 :node node14))",
                               None, both + ":sender robot2")
            refused_as_another(link, "(REQUEST :id p5 :action FOLLOW-LINE)", "p5", both + "no :sender")
            after = robot_status(link, "robot1", "s1")
            # Not one control tick, not one encoder count, nothing queued, and the same beliefs.
            assert {k: after[k] for k in ("at", "heading", "clock", "encoders", "queued", "running")} == \
                {k: before[k] for k in ("at", "heading", "clock", "encoders", "queued", "running")}, (before, after)
            assert beliefs(link, "b1") == known
            # The connection serves robot1's own word: the robot moves, and believes the news.
            link.send(b"(REQUEST :sender robot1 :id own-1 :action FOLLOW-LINE)\n")
            done = link.answer()
            assert not done.is_failure and done.in_reply_to == clamr.Symbol("own-1"), clamr.encode_text(done)
            moved = robot_status(link, "robot1", "s2")
            assert moved["at"] != clamr.Symbol("node1") and moved["encoders"] != before["encoders"], moved
            link.send(b"(INFORM :sender robot1 :action BLOCKLOC :params (:block block1 :node node14))\n")
            assert beliefs(link, "b2") != known
        finally:
            link.close()


def test_peer_certificate_names_the_sender_on_the_robots_port_without_tokens(pki: Pki) -> None:
    """Client certificates, no tokens, on the robot's port: robot2's certificate may speak as robot2 only."""
    with listening_robot(pki) as port:
        link = Link("127.0.0.1", port, robot2_tls(pki))
        try:
            before = robot_status(link, "robot2", "s0")
            refused_as_another(link, "(REQUEST :sender robot1 :id c1 :action FOLLOW-LINE)", "c1",
                               "expected :sender robot2 (this connection's client certificate names robot2), "
                               "found :sender robot1")
            after = robot_status(link, "robot2", "s1")
            assert after["encoders"] == before["encoders"] and after["at"] == clamr.Symbol("node1"), after
        finally:
            link.close()


def authenticated_as_on(port: int, tls: ssl.SSLContext) -> Link:
    """A peer on the robot's port, authenticated as robot1 with the robot's own token."""
    link = Link("127.0.0.1", port, tls)
    link.send(clamr.encode(request_authenticate("robot1", TOKENS["robot1"], id="p-auth", sender="robot1")))
    answer = link.answer()
    assert answer.action == clamr.Symbol("AUTHENTICATE") and not answer.is_failure, clamr.encode_text(answer)
    return link
