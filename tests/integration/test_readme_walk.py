"""The README walked as a new user would: the two-terminal drive-by-hand section and the TLS section, as written.

The commands are read from README.md (the blocks after their ``<!-- name -->``
markers) and run as they stand, ports and all, with ``python`` meaning this
interpreter.  Only what a test may not do is changed: the TLS workstation's
``--host 0.0.0.0`` becomes 127.0.0.1 (tests stay on loopback), and the
README's placeholders (``OUT``, ``WORKSTATION-HOST``, ``TOKEN``) get the
values a user would give.  Each walk ends the way the README says to end a
server, Ctrl-C, which must leave one line and status 130.
"""

from __future__ import annotations

import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
STARTUP_S = 120.0


def block(marker: str) -> list[str]:
    """The commands of the shell block after ``<!-- marker -->``, continuation lines joined."""
    match = re.search(rf"<!-- {marker} -->\s*```sh\n(.+?)\n\s*```", README, re.S)
    assert match, f"README.md has no command block after <!-- {marker} -->"
    return [line.strip() for line in match.group(1).replace("\\\n", " ").splitlines() if line.strip()]


def argv_of(command: str, replace: dict[str, str] | None = None) -> list[str]:
    for old, new in (replace or {}).items():
        command = command.replace(old, new)
    argv = shlex.split(command)
    if argv[0] == "python":
        return [sys.executable, *argv[1:]]
    return [sys.executable, "-m", argv[0], *argv[1:]]   # a console script: the same module


def port_free(port: int) -> bool:
    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


@contextmanager
def server(argv: Sequence[str], ready: str, cwd: Path = ROOT) -> Iterator[subprocess.Popen[str]]:
    """Run a README server until its first line holds ``ready``; Ctrl-C it at the end (130, one line)."""
    # Ctrl-C as a terminal gives it: SIGINT at its default even where pytest runs as a background job (which
    # ignores SIGINT, and a child would inherit that).
    proc = subprocess.Popen(list(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                            stdin=subprocess.DEVNULL,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    first: list[str] = []
    reader = threading.Thread(target=lambda: first.append(proc.stdout.readline() if proc.stdout else ""),
                              daemon=True)
    reader.start()
    reader.join(STARTUP_S)
    try:
        assert first and ready in first[0], (first, proc.poll())
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            _out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()              # never left behind holding the README's port
            _out, err = proc.communicate()
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    assert err.splitlines()[-1] in ("workstation: interrupted; shutting down", "robot: interrupted"), err[-3000:]


def test_the_two_terminal_drive_by_hand_section_as_written() -> None:
    (workstation,) = block("two-terminal-workstation")
    (robot,) = block("drive-by-hand-robot")
    for port in (7777, 7801):
        if not port_free(port):
            pytest.skip(f"the README's port {port} is taken on this machine")
    with server(argv_of(workstation), "listening on 127.0.0.1:7777"), \
            server(argv_of(robot), "robot listening on 127.0.0.1:7801"):
        for command in block("drive-by-hand"):
            done = subprocess.run(argv_of(command), capture_output=True, text=True, timeout=120, check=False,
                                  cwd=ROOT)
            assert done.returncode == 0, (command, done.stdout, done.stderr)
        last = done.stdout.splitlines()[-1]
        assert ":at node11" in last and ":holding block1" in last, last


def test_the_running_on_a_real_network_section_as_written(tmp_path: Path) -> None:
    if shutil.which("openssl") is None:
        pytest.skip("the README's certificates are made with openssl, which is not on PATH")
    make = re.search(r"`(deploy/tls/make-certs\.sh OUT WORKSTATION-HOST [^`]+)`", README)
    assert make, "README.md no longer says how to make the certificates"
    out = tmp_path / "out"
    names = {"OUT": str(out), "WORKSTATION-HOST": "localhost"}
    certs = argv_of(make.group(1), names)[2:]       # a shell script: run it, not python
    subprocess.run(["bash", *certs], check=True, cwd=ROOT, timeout=120, capture_output=True)
    (workstation,) = block("tls-workstation")
    (robot,) = block("tls-robot")
    on_loopback = {**names, "--host 0.0.0.0": "--host 127.0.0.1"}
    port = 5150
    if not port_free(port):        # the README's default port, taken on a shared machine: the next free one
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        on_loopback["--host 127.0.0.1"] = f"--host 127.0.0.1 --port {port}"
        names[":5150"] = f":{port}"
    with server(argv_of(workstation, on_loopback), f"listening on 127.0.0.1:{port}"):
        done = subprocess.run(argv_of(robot, names) + ["--view", "quiet"], capture_output=True, text=True,
                              timeout=180, check=False, cwd=ROOT)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
        assert "=== job 1 done: (UNLOAD ROBOT1 BLOCK1 NODE11) ===" in done.stdout, done.stdout[-2000:]
        send = re.search(r"`(python -m clamr send --tls-ca OUT/ca\.pem [^`]*--token TOKEN) \.\.\.`", README)
        assert send, "README.md no longer shows clamr send over TLS"
        token = (out / "robot1.token").read_text().split()[-1]
        query = argv_of(send.group(1), {**names, "TOKEN": token}) + [
            f"localhost:{port}", "(QUERY :sender robot1 :id q1 :action STATUS)"]
        status = subprocess.run(query, capture_output=True, text=True, timeout=120, check=False, cwd=ROOT)
        assert status.returncode == 0, status.stderr
        assert status.stdout.splitlines()[-1].startswith("(INFORM "), status.stdout
