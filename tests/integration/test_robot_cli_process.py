"""The robot process through its command line, against a real workstation process."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from clamr import Message, Performative, decode, encode, request_when, signal
from workstation import start_workstation_process

FIG9 = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]
TASK = "(unload robot1 block1 node11)"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ws_address() -> Iterator[str]:
    with start_workstation_process(["--planner", "embedded"]) as proc:
        yield proc.address


def run_robot(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robot", "--view", "plain", *args],
        capture_output=True, text=True, timeout=timeout, check=False,
    )


def pobs_of(stdout: str) -> list[str]:
    lines = stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("POBs executed: "))
    count = int(lines[head].split(": ")[1])
    return lines[head + 1 : head + 1 + count]


@pytest.mark.parametrize("cap", ["64M", "40M"])
def test_forklift_job_under_a_tight_cap(ws_address: str, cap: str) -> None:
    done = run_robot("--map", "forklift", "--workstation", ws_address, "--task", TASK, "--mem-limit", cap)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert pobs_of(out) == FIG9
    assert "plan: 4 steps from the workstation" in out
    assert ("(!MOVE ROBOT1 NODE1 NODE6)\n(!PICKUP ROBOT1 BLOCK1)\n(!MOVE ROBOT1 NODE6 NODE11)\n"
            "(!PUTDOWN ROBOT1 BLOCK1 NODE11)") in out
    assert "final pose: node11 facing south" in out
    assert "block1: on the place at node11 (shelf1)" in out
    assert f"address-space cap {cap[:-1]}.0 MiB" in out
    assert out.rstrip().splitlines()[-1].startswith("robot: 1 job, 0 failed; peak RSS")
    # Progress went to stderr as plain lines (not a TTY): messages in and out, each POB.
    assert "-> workstation" in done.stderr and "(REQUEST :sender robot1" in done.stderr
    assert done.stderr.count("] POB ") == 19


def test_second_process_reuses_the_persisted_library(ws_address: str, tmp_path: Path) -> None:
    lib = tmp_path / "lib.json"
    first = run_robot("--workstation", ws_address, "--task", TASK, "--library", str(lib), "--view", "quiet")
    assert first.returncode == 0, first.stderr
    assert "plan requests sent: 1" in first.stdout
    second = run_robot("--workstation", ws_address, "--task", TASK, "--library", str(lib), "--view", "quiet")
    assert second.returncode == 0, second.stderr
    assert "plan: 4 steps from the plan library" in second.stdout
    assert "plan requests sent: 0" in second.stdout and "messages so far: 0 sent" in second.stdout
    assert pobs_of(second.stdout) == FIG9


def test_library_serves_even_when_the_workstation_is_gone(ws_address: str, dead: str, tmp_path: Path) -> None:
    lib = tmp_path / "lib.json"
    assert run_robot("--workstation", ws_address, "--task", TASK, "--library", str(lib)).returncode == 0
    offline = run_robot("--workstation", dead, "--task", TASK, "--library", str(lib), "--give-up-after", "0.5")
    assert offline.returncode == 0, offline.stderr
    assert "from the plan library" in offline.stdout


def test_onboard_fallback_when_the_workstation_is_unreachable(dead: str) -> None:
    without = run_robot("--workstation", dead, "--task", TASK, "--give-up-after", "0.3")
    assert without.returncode == 1
    assert "failure: no plan for (UNLOAD ROBOT1 BLOCK1 NODE11)" in without.stdout
    assert "unreachable" in without.stdout
    with_fallback = run_robot("--workstation", dead, "--task", TASK, "--give-up-after", "0.3", "--onboard-fallback")
    assert with_fallback.returncode == 0, with_fallback.stderr
    assert "plan: 4 steps from the onboard planner" in with_fallback.stdout
    assert pobs_of(with_fallback.stdout) == FIG9


def test_several_tasks_are_several_jobs_each_with_a_summary(ws_address: str) -> None:
    done = run_robot("--workstation", ws_address, "--task", TASK, "--task", "(unload robot1 block1 node12)",
                     "--view", "quiet")
    assert done.returncode == 0, done.stderr
    assert "=== job 1 done" in done.stdout and "=== job 2 done" in done.stdout
    assert "block1: on the place at node12 (shelf2)" in done.stdout
    assert done.stdout.rstrip().splitlines()[-1].startswith("robot: 2 jobs, 0 failed; peak RSS")


def test_render_draws_the_trajectory_after_the_plain_install(ws_address: str, tmp_path: Path) -> None:
    """`pip install -e .` has no imaging library: the robot renders with the standard library alone."""
    blocked = tmp_path / "no-pillow"
    (blocked / "PIL").mkdir(parents=True)
    (blocked / "PIL" / "__init__.py").write_text("raise ImportError('Pillow is not part of the plain install')\n")
    png = tmp_path / "run.png"
    done = subprocess.run(
        [sys.executable, "-m", "robot", "--workstation", ws_address, "--task", TASK, "--render", str(png),
         "--view", "quiet"],
        capture_output=True, text=True, timeout=120, check=False,
        env=dict(os.environ, PYTHONPATH=os.pathsep.join([str(blocked), str(ROOT)])),
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip() == f"rendered {png}"
    from PIL import Image  # the test's own decoder, independent of the renderer

    with Image.open(png) as image:
        assert image.format == "PNG" and image.width > 300
        colours = image.convert("RGB").getcolors(maxcolors=1 << 24) or []
        green = sum(n for n, px in colours if px == (20, 160, 60))
    assert green > 500  # the driven path is drawn


def test_an_unwritable_render_target_is_refused_before_the_job(ws_address: str, tmp_path: Path) -> None:
    done = run_robot("--workstation", ws_address, "--task", TASK, "--render", str(tmp_path), "--view", "quiet")
    assert done.returncode == 2
    assert done.stdout == ""  # no job was run
    assert done.stderr.strip() == f"robot: error: cannot write the picture --render {tmp_path}: that is a folder; " \
                                  f"name a file such as run.png"


def test_request_quest_when_waits_for_the_signal(ws_address: str) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--workstation", ws_address, "--listen", "127.0.0.1:0", "--serve",
         "--idle-exit", "60", "--view", "plain"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith("robot listening on "), first
        host, port = first.rsplit(" ", 1)[1].rsplit(":", 1)
        with socket.create_connection((host, int(port)), timeout=60) as sock:
            lines = sock.makefile("rb")

            def send(message: Message) -> None:
                sock.sendall(encode(message))

            def receive() -> Message:
                got = decode(lines.readline())
                assert isinstance(got, Message)
                return got

            send(request_when("truck-arrived", "TASK", {"task": ("unload", "robot1", "block1", "node11")},
                              id="t-1", sender="truck1"))
            ack = receive()
            assert ack.performative is Performative.ACK_LEDGE and ack.in_reply_to is not None
            status_query = Message(Performative.QUERY, action="STATUS", id="q-1", sender="truck1")
            send(status_query)
            status = receive()
            assert status.action_name == "STATUS" and str(status.param("at")) == "node1"
            assert int(status.param("waiting")) == 1  # type: ignore[arg-type]
            send(Message(Performative.OFFER, action="TASK", id="o-1", sender="truck1",
                         params={"task": _atom("unload", "robot2", "block1", "node12")}))
            declined = receive()
            assert declined.is_failure and "not for robot1" in str(declined.param("reason"))
            send(signal("truck-arrived", sender="truck1"))
            done = receive()
            assert done.performative is Performative.INFORM and done.action_name == "TASK", done
            assert str(done.param("status")) == "done" and done.param("pobs") == 19
            send(Message(Performative.REQUEST, action="SHUTDOWN", id="s-1", sender="truck1"))
            assert receive().performative is Performative.ACK_LEDGE
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert pobs_of(out) == FIG9
    assert "waiting for signal truck-arrived" in err


def _atom(*parts: str) -> tuple[object, ...]:
    from clamr import from_plain

    return from_plain(parts)  # type: ignore[return-value]


@pytest.fixture
def dead() -> Iterator[str]:
    """A loopback address that refuses connections for the whole test.

    A port probed free and released could be taken by another test's server
    before the robot dials it; this socket binds port 0, reads the real port
    back and holds it without listening, so every connect is refused and no
    one else can bind it until the test ends.
    """
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        yield f"127.0.0.1:{held.getsockname()[1]}"
