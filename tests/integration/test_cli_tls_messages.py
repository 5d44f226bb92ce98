"""TLS mistakes are named for what they are, in one line, with no asyncio noise after it.

Real workstation processes (plain, TLS, mutual TLS) over loopback, and the
real ``robot`` and ``clamr`` commands as their clients: a plain client on a
TLS port is told the port speaks TLS, a TLS client on a plain port that it
does not, a client without a certificate that one is wanted; and
``clamr send`` shows what it received before it gives up on a timeout.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import pytest
from tls_certs import Pki

from workstation import start_workstation_process

TASK = "(unload robot1 block1 node11)"
REQUEST = ("(REQUEST :sender robot1 :id q1 :action PLAN :params (:domain forklift :problem p "
           ":state ((at robot1 node1)) :tasks ((unload robot1 block1 node11))))")
NOISE = ("Traceback", "exception was never retrieved", "Task was destroyed", "Exception ignored")


@pytest.fixture(scope="module")
def plain_ws() -> Iterator[str]:
    with start_workstation_process(["--quiet"]) as ws:
        yield ws.address


@pytest.fixture(scope="module")
def tls_ws(pki: Pki) -> Iterator[str]:
    with start_workstation_process(["--quiet", "--tls-cert", str(pki.server_cert), "--tls-key",
                                    str(pki.server_key)]) as ws:
        yield ws.address


@pytest.fixture(scope="module")
def mutual_ws(pki: Pki) -> Iterator[str]:
    with start_workstation_process(["--quiet", "--tls-cert", str(pki.server_cert), "--tls-key",
                                    str(pki.server_key), "--tls-client-ca", str(pki.ca)]) as ws:
        yield ws.address


def run(*command: str) -> subprocess.CompletedProcess[str]:
    done = subprocess.run([sys.executable, *command], capture_output=True, text=True, timeout=120, check=False,
                          stdin=subprocess.DEVNULL)
    for noise in NOISE:
        assert noise not in done.stderr, done.stderr[-3000:]
    return done


def robot(*args: str) -> subprocess.CompletedProcess[str]:
    return run("-m", "robot", "--task", TASK, "--view", "quiet", "--give-up-after", "1", *args)


def test_a_plain_robot_on_a_tls_port_is_told_to_give_tls_ca(tls_ws: str) -> None:
    done = robot("--workstation", tls_ws)
    assert done.returncode == 1
    assert (f"failure: no plan for (UNLOAD ROBOT1 BLOCK1 NODE11): the library has none and the workstation at "
            f"{tls_ws} speaks TLS: give --tls-ca") in done.stdout.splitlines()


def test_a_tls_robot_on_a_plain_port_is_told_it_does_not_speak_tls(pki: Pki, plain_ws: str) -> None:
    done = robot("--workstation", plain_ws, "--tls-ca", str(pki.ca))
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"robot: error: the workstation at {plain_ws} does not speak TLS (it answered in plain text): drop "
        f"--tls-ca, or give the workstation --tls-cert and --tls-key"]


def test_a_robot_without_a_client_certificate_is_pointed_at_it_and_nothing_follows(pki: Pki, mutual_ws: str) -> None:
    for _ in range(3):           # the refusal races the request: whichever way it goes, one clean account
        done = robot("--workstation", mutual_ws, "--tls-ca", str(pki.ca))
        assert done.returncode in (1, 2), done.stderr[-3000:]
        assert "--tls-cert and --tls-key" in done.stdout + done.stderr


def test_clamr_send_without_a_client_certificate_is_one_line_every_time(pki: Pki, mutual_ws: str) -> None:
    for _ in range(6):
        done = run("-m", "clamr", "send", "--tls-ca", str(pki.ca), mutual_ws, REQUEST)
        assert done.returncode == 3
        lines = done.stderr.splitlines()
        assert len(lines) == 1, done.stderr
        assert lines[0].startswith(f"clamr: the peer at {mutual_ws} ")
        assert lines[0].endswith("--tls-cert and --tls-key")


def test_clamr_send_plain_to_tls_and_tls_to_plain(pki: Pki, plain_ws: str, tls_ws: str) -> None:
    plain = run("-m", "clamr", "send", tls_ws, REQUEST)
    assert (plain.returncode, plain.stderr) == (3, f"clamr: the peer at {tls_ws} speaks TLS: give --tls-ca\n")
    tls = run("-m", "clamr", "send", "--tls-ca", str(pki.ca), plain_ws, REQUEST)
    assert (tls.returncode, tls.stderr) == (
        3, f"clamr: the peer at {plain_ws} does not speak TLS (it answered in plain text): drop --tls-ca\n")


def test_clamr_send_prints_what_it_received_before_giving_up_on_a_timeout() -> None:
    listener = subprocess.Popen([sys.executable, "-m", "clamr", "listen", "--ack"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)     # acknowledges, never answers
    try:
        assert listener.stdout is not None
        address = listener.stdout.readline().split()[-1]
        done = run("-m", "clamr", "send", "--timeout", "1", address, REQUEST)
    finally:
        listener.kill()
        listener.communicate()
    assert done.returncode == 3
    assert done.stdout.startswith("(ACK-LEDGE ") and ":in-reply-to q1" in done.stdout
    assert done.stderr == "clamr: expected the final reply to q1 within 1.0 s, found 1 replies so far\n"
