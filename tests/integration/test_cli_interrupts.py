"""Ctrl-C (SIGINT) and SIGTERM end every command in one line, with 130 or 143, and leave no child behind.

Each test starts the real command as a child process, waits for its own
word that it is at work (a line it prints), sends the signal to it alone
(as ``kill`` does; a terminal's Ctrl-C reaches the whole foreground group,
which the forklift demo's children are kept out of), and then checks the
exit status, that stderr ends with the one ``PROG: interrupted`` line and
holds no traceback and no asyncio complaint, and that every process the
command had started is gone.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

import psutil
import pytest

from workstation import start_workstation_process

TASK = "(unload robot1 block1 node11)"
SIGNALS = [pytest.param(signal.SIGINT, 130, id="SIGINT"), pytest.param(signal.SIGTERM, 143, id="SIGTERM")]
#: What must never reach a user's terminal, whichever way a command is stopped.
NOISE = ("Traceback", "KeyboardInterrupt", "exception was never retrieved", "Task was destroyed",
         "Exception ignored", "Error in atexit", "unhandled exception")
STARTUP_S = 120.0


class Child:
    """A command under test: its process, the lines read so far from the stream it is watched on."""

    def __init__(self, command: Sequence[str], cwd: Path | None = None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, *command], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, cwd=cwd, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        self.seen: dict[str, list[str]] = {"stdout": [], "stderr": []}

    def wait_for(self, stream: str, marker: str) -> None:
        """Read ``stream`` until a line holds ``marker`` (the command's own word that it is at work)."""
        pipe: IO[str] | None = getattr(self.proc, stream)
        assert pipe is not None
        found = threading.Event()

        def read() -> None:
            for line in pipe:
                self.seen[stream].append(line)
                if marker in line:
                    break
            found.set()

        threading.Thread(target=read, daemon=True).start()
        assert found.wait(STARTUP_S), f"no {marker!r} on {stream}: {self.seen}"
        assert any(marker in line for line in self.seen[stream]), self.finish_unsignalled()

    def finish_unsignalled(self) -> str:
        self.proc.kill()
        out, err = self.proc.communicate()
        return f"{self.seen} / {out[-2000:]} / {err[-3000:]}"

    def interrupt(self, sig: int) -> tuple[int, str, str]:
        """Signal the command; returns (exit status, rest of stdout, rest of stderr) once every child is gone."""
        children = psutil.Process(self.proc.pid).children(recursive=True)
        self.proc.send_signal(sig)
        out, err = self.proc.communicate(timeout=90)
        _gone, alive = psutil.wait_procs(children, timeout=20)
        assert alive == [], f"left running: {[p.cmdline() for p in alive]}; stderr: {err[-3000:]}"
        return self.proc.returncode, out, err


def assert_one_line_end(err: str, line: str, progress_allowed: bool = False) -> None:
    """stderr after the signal: the one ``line`` last, nothing noisy, and (unless allowed) nothing else."""
    for noise in NOISE:
        assert noise not in err, err[-4000:]
    lines = err.splitlines()
    assert lines and lines[-1] == line, err[-4000:]
    others = lines[:-1]
    if progress_allowed:
        others = [text for text in others if not text.startswith("[")]   # the plain view's progress lines
    assert others == [], err[-4000:]


@pytest.fixture(scope="module")
def ws_address() -> Iterator[str]:
    with start_workstation_process(["--planner", "embedded", "--quiet"]) as proc:
        yield proc.address


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_a_serving_robot_ends_in_one_line(sig: int, status: int) -> None:
    child = Child(["-m", "robot", "--serve", "--listen", "127.0.0.1:0", "--view", "quiet", "--mem-limit", "none"])
    child.wait_for("stdout", "robot listening on")
    code, _out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "robot: interrupted")


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_a_robot_with_a_dashboard_ends_in_one_line_and_takes_the_dashboard_with_it(sig: int, status: int) -> None:
    child = Child(["-m", "robot", "--serve", "--dashboard", "--view", "quiet"])
    child.wait_for("stdout", "robot listening on")
    assert psutil.Process(child.proc.pid).children(), "the dashboard process should have started"
    code, _out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "robot: interrupted")


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_a_robot_mid_job_ends_in_one_line(ws_address: str, sig: int, status: int) -> None:
    child = Child(["-m", "robot", "--workstation", ws_address, "--task", TASK, "--realtime", "1",
                   "--view", "plain"])
    child.wait_for("stderr", "POB FOLLOW_LINE")
    code, out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "robot: interrupted", progress_allowed=True)
    assert "job" not in out   # no summary of a job that did not end


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_the_forklift_demo_mid_job_ends_in_one_line_with_both_children_gone(sig: int, status: int) -> None:
    child = Child(["-m", "robot.demo", "--realtime", "1", "--view", "plain"])
    child.wait_for("stderr", "POB FOLLOW_LINE")
    assert len(psutil.Process(child.proc.pid).children()) == 2   # the workstation and the robot
    code, _out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "robot: interrupted", progress_allowed=True)
    assert "FAILED" not in err


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_the_workstation_ends_in_one_line(sig: int, status: int) -> None:
    child = Child(["-m", "workstation", "--port", "0", "--quiet"])
    child.wait_for("stdout", "listening on")
    code, _out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "workstation: interrupted; shutting down")


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_clamr_listen_ends_in_one_line(sig: int, status: int) -> None:
    child = Child(["-m", "clamr", "listen"])
    child.wait_for("stdout", "listening on")
    code, _out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "clamr: interrupted")


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_clamr_send_waiting_for_an_answer_ends_in_one_line(sig: int, status: int) -> None:
    listener = Child(["-m", "clamr", "listen"])      # prints what it receives and never answers
    try:
        listener.wait_for("stdout", "listening on")
        address = listener.seen["stdout"][-1].split()[-1]
        sender = Child(["-m", "clamr", "send", address, "(REQUEST :sender r1 :id q1 :action PLAN)"])
        listener.wait_for("stdout", "REQUEST")     # the request arrived: the sender now waits for the answer
        code, _out, err = sender.interrupt(sig)
        assert code == status, err[-4000:]
        assert_one_line_end(err, "clamr: interrupted")
    finally:
        listener.proc.kill()
        listener.proc.communicate()


#: One precondition of about 10^8 combinations: minutes of proof, with the trace's first line at once.
ITEMS = " ".join(f"(item i{k})" for k in range(10))
PONDER = ("(defdomain big ((:operator (!noop) () () ()) (:method (ponder) ((item ?a) (item ?b) (item ?c) (item ?d) "
          "(item ?e) (item ?f) (item ?g) (item ?h) (never)) ((!noop)) () ((!noop)))))\n"
          f"(defproblem p big ({ITEMS}) ((ponder)))\n")


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_shop_planning_ends_in_one_line(tmp_path: Path, sig: int, status: int) -> None:
    (tmp_path / "big.lisp").write_text(PONDER)
    child = Child(["-m", "shop", "big.lisp", "big.lisp", "--trace", "tasks"], cwd=tmp_path)
    child.wait_for("stderr", "PONDER")
    code, out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "shop: interrupted")
    assert out == ""


@pytest.mark.parametrize(("sig", "status"), SIGNALS)
def test_fleet_demo_ends_in_one_line_with_every_process_gone(sig: int, status: int) -> None:
    child = Child(["-m", "robot.fleet.demo", "--robots", "2", "--boxes", "2", "--realtime", "1", "--view", "plain"])
    child.wait_for("stderr", "the world started")
    assert len(psutil.Process(child.proc.pid).children(recursive=True)) >= 4   # workstation, world, 2 robots
    code, _out, err = child.interrupt(sig)
    assert code == status, err[-4000:]
    assert_one_line_end(err, "fleet-demo: interrupted; every process of the fleet stopped", progress_allowed=True)
