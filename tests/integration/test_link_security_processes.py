"""Robot, workstation and ``python -m clamr send`` as real processes over TLS with tokens, on loopback.

The robot with its token over TLS does the paper's Fig. 9 job; a robot
that does not trust the workstation, or whose token or certificate is
refused, stops with one line and exit 2 (no traceback, no retrying); the
robot's own ``--listen`` port takes the same options; the workstation warns
about what it leaves open.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_robot_cli_process import FIG9, TASK, pobs_of
from tls_certs import OPENSSL, OPENSSL_MISSING, Pki

from workstation import start_workstation_process
from workstation.testing import WorkstationProcess

TOKEN = "bay2-robot1-5e1d77a0"


def tokens_file(folder: Path, *lines: str, mode: int = 0o600) -> Path:
    path = folder / "tokens"
    path.write_text("# test robots\n" + "".join(f"{line}\n" for line in lines), encoding="utf-8")
    path.chmod(mode)
    return path


@pytest.fixture(scope="module")
def secure_ws(pki: Pki, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[WorkstationProcess, Path]]:
    folder = tmp_path_factory.mktemp("ws")
    workdir = folder / "problems"
    with start_workstation_process([
        "--tls-cert", str(pki.server_cert), "--tls-key", str(pki.server_key), "--tls-client-ca", str(pki.ca),
        "--tokens", str(tokens_file(folder, f"robot1 {TOKEN}", "robot2 other-token-2")),
        "--workdir", str(workdir), "--keep-files",
    ]) as ws:
        yield ws, workdir


def run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, check=False)


def robot(ws: WorkstationProcess, *args: str) -> subprocess.CompletedProcess[str]:
    return run("-m", "robot", "--view", "plain", "--workstation", f"localhost:{ws.port}", "--task", TASK,
               "--give-up-after", "10", *args)


def test_the_robot_with_its_token_over_mutual_tls_does_fig9(secure_ws: tuple[WorkstationProcess, Path], pki: Pki,
                                                             tmp_path: Path) -> None:
    ws, workdir = secure_ws
    done = robot(ws, "--tls-ca", str(pki.ca), "--tls-cert", str(pki.client_cert), "--tls-key", str(pki.client_key),
                 "--token-file", str(tokens_file(tmp_path, f"robot1 {TOKEN}")))
    assert done.returncode == 0, done.stderr
    assert pobs_of(done.stdout) == FIG9
    assert "AUTHENTICATE" in done.stderr and TOKEN not in done.stderr + done.stdout  # logged, token hidden
    assert "plan: 4 steps from the workstation" in done.stdout


@pytest.mark.parametrize("case", ["untrusted-server", "wrong-token", "no-client-certificate", "rogue-client-cert"])
def test_a_refused_robot_stops_in_one_line_without_retrying(secure_ws: tuple[WorkstationProcess, Path], pki: Pki,
                                                           tmp_path: Path, case: str) -> None:
    ws, workdir = secure_ws
    before = set(workdir.iterdir()) if workdir.exists() else set()
    good_token = str(tokens_file(tmp_path, f"robot1 {TOKEN}"))
    cert = ["--tls-cert", str(pki.client_cert), "--tls-key", str(pki.client_key)]
    args = {
        "untrusted-server": ["--tls-ca", str(pki.rogue_ca), "--token-file", good_token],
        "wrong-token": ["--tls-ca", str(pki.ca), *cert,
                        "--token-file", str(tokens_file(tmp_path, f"robot1 {TOKEN}-not"))],
        "no-client-certificate": ["--tls-ca", str(pki.ca), "--token-file", good_token],
        "rogue-client-cert": ["--tls-ca", str(pki.ca), "--tls-cert", str(pki.rogue_client_cert),
                              "--tls-key", str(pki.rogue_client_key), "--token-file", good_token],
    }[case]
    started = time.monotonic()
    done = robot(ws, *args)
    assert done.returncode == 2, (done.stdout, done.stderr)
    errors = [line for line in done.stderr.splitlines() if line.startswith("robot: error:")]
    assert len(errors) == 1, done.stderr
    assert "Traceback" not in done.stderr and "retrying" not in done.stderr
    expected = {"untrusted-server": "certificate is not trusted", "wrong-token": "expected a token",
                "no-client-certificate": "refused the connection", "rogue-client-cert": "refused the connection"}
    assert expected[case] in errors[0], errors[0]
    assert time.monotonic() - started < 60  # not the 10 s give-up patience spent retrying, plus start-up
    after = set(workdir.iterdir()) if workdir.exists() else set()
    assert after == before  # no problem file for a refused peer


def test_clamr_send_speaks_tls_and_authenticates(secure_ws: tuple[WorkstationProcess, Path], pki: Pki,
                                                 tmp_path: Path) -> None:
    ws, _ = secure_ws
    # The workstation asks for client certificates; clamr send has none, so it is refused after the handshake.
    refused = run("-m", "clamr", "send", f"localhost:{ws.port}", "(QUERY :sender robot1 :id q1 :action STATUS)",
                  "--tls-ca", str(pki.ca), "--token", TOKEN, "--timeout", "10")
    assert refused.returncode == 3 and "Traceback" not in refused.stderr, refused.stderr


def test_clamr_send_with_a_token_over_tls(pki: Pki, tmp_path: Path) -> None:
    with start_workstation_process(["--tls-cert", str(pki.server_cert), "--tls-key", str(pki.server_key),
                                    "--tokens", str(tokens_file(tmp_path, f"robot1 {TOKEN}"))]) as ws:
        query = "(QUERY :sender robot1 :id q1 :action STATUS)"
        ok = run("-m", "clamr", "send", f"localhost:{ws.port}", query, "--tls-ca", str(pki.ca), "--token", TOKEN)
        assert ok.returncode == 0, ok.stderr
        assert ":action STATUS" in ok.stdout and ":in-reply-to q1" in ok.stdout
        bad = run("-m", "clamr", "send", f"localhost:{ws.port}", query, "--tls-ca", str(pki.ca), "--token", "nope")
        assert bad.returncode == 3 and "unauthorized" in bad.stderr and "Traceback" not in bad.stderr
        plain = run("-m", "clamr", "send", f"127.0.0.1:{ws.port}", query, "--timeout", "10")
        assert plain.returncode == 3 and "Traceback" not in plain.stderr
        untrusted = run("-m", "clamr", "send", f"localhost:{ws.port}", query, "--tls-ca", str(pki.rogue_ca))
        assert untrusted.returncode == 3 and "certificate is not trusted" in untrusted.stderr


def test_the_workstation_warns_about_what_it_leaves_open(tmp_path: Path) -> None:
    loose = tokens_file(tmp_path, f"robot1 {TOKEN}", mode=0o644)
    with start_workstation_process(["--host", "0.0.0.0", "--tokens", str(loose)]) as ws:
        deadline = time.monotonic() + 30
        while "link: plain TCP" not in ws.stderr_text() and time.monotonic() < deadline:
            time.sleep(0.05)  # the notices follow the 'listening on' line at once
        text = ws.stderr_text()
    assert "link: plain TCP, 1 robot tokens" in text
    assert "warning: listening on 0.0.0.0 without TLS" in text
    assert "warning: robot tokens travel in clear without TLS" in text
    assert f"warning: the tokens file {loose} can be read by its group and every user (mode 644)" in text


def test_bad_credential_files_stop_the_workstation_in_one_line(pki: Pki, tmp_path: Path) -> None:
    cases = {
        "--tls-cert": (["--tls-cert", str(pki.server_cert)], "expected --tls-cert and --tls-key together"),
        "mismatch": (["--tls-cert", str(pki.server_cert), "--tls-key", str(pki.client_key)], "belong together"),
        "tokens": (["--tokens", str(tmp_path / "nowhere")], "expected a readable tokens file"),
        "empty": (["--tokens", str(tokens_file(tmp_path))], "expected at least one 'ROBOT-ID TOKEN' line"),
    }
    for args, message in cases.values():
        done = run("-m", "workstation", "--port", "0", *args, timeout=60)
        assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_the_robots_listen_port_takes_tls_and_tokens(pki: Pki, tmp_path: Path) -> None:
    tokens = tokens_file(tmp_path, f"robot1 {TOKEN}")       # the robot's own token only (issue 24)
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--view", "quiet", "--serve", "--idle-exit", "60", "--listen", "127.0.0.1:0",
         "--tls-ca", str(pki.ca), "--tls-cert", str(pki.client_cert), "--tls-key", str(pki.client_key),
         "--token-file", str(tokens)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("robot listening on "), line
        port = line.strip().rsplit(":", 1)[1]
        # Whoever holds the robot's own token (its dashboard, its operator) speaks to it as the robot.
        query = "(QUERY :sender robot1 :id q1 :action STATUS)"
        # The robot's listener wants a client certificate too: clamr send has none, so it is refused.
        refused = run("-m", "clamr", "send", f"localhost:{port}", query, "--tls-ca", str(pki.ca),
                      "--token", TOKEN, "--timeout", "10")
        assert refused.returncode == 3 and "Traceback" not in refused.stderr
        plain = run("-m", "clamr", "send", f"127.0.0.1:{port}", query, "--timeout", "5")
        assert plain.returncode == 3
        cert = ["--tls-ca", str(pki.ca), "--tls-cert", str(pki.client_cert), "--tls-key", str(pki.client_key)]
        wrong = run("-m", "clamr", "send", f"localhost:{port}", query, *cert, "--token", f"{TOKEN}-not")
        assert wrong.returncode == 3 and "unauthorized" in wrong.stderr
        ok = run("-m", "clamr", "send", f"localhost:{port}", query, *cert, "--token", TOKEN)
        assert ok.returncode == 0 and ":in-reply-to q1" in ok.stdout, (ok.stdout, ok.stderr)
        # robot2's certificate (from the same CA) cannot carry robot1's token to robot1's port (issue 24).
        crossed = run("-m", "clamr", "send", f"127.0.0.1:{port}", query, "--tls-ca", str(pki.ca),
                      "--tls-cert", str(pki.robot2_cert), "--tls-key", str(pki.robot2_key), "--token", TOKEN)
        assert crossed.returncode == 3 and "expected a client certificate naming robot1" in crossed.stderr, \
            crossed.stderr
    finally:
        proc.terminate()
        proc.wait(30)


def test_the_deploy_script_makes_certificates_and_tokens_that_work(tmp_path: Path) -> None:
    if OPENSSL is None:
        pytest.skip(OPENSSL_MISSING)
    out = tmp_path / "tls"
    script = Path(__file__).resolve().parents[2] / "deploy" / "tls" / "make-certs.sh"
    made = subprocess.run(["bash", str(script), str(out), "localhost", "robot1"], capture_output=True, text=True,
                          timeout=120, check=False)
    assert made.returncode == 0, made.stderr
    assert (out / "tokens").stat().st_mode & 0o077 == 0
    token = (out / "tokens").read_text(encoding="utf-8").split()[1]
    with start_workstation_process(["--tls-cert", str(out / "workstation.pem"), "--tls-key",
                                    str(out / "workstation.key"), "--tokens", str(out / "tokens")]) as ws:
        ok = run("-m", "clamr", "send", f"localhost:{ws.port}", "(QUERY :sender robot1 :id q1 :action STATUS)",
                 "--tls-ca", str(out / "ca.pem"), "--token", token)
        assert ok.returncode == 0, ok.stderr
        assert "warning" not in ws.stderr_text()
