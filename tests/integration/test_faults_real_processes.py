"""Faults injected into real processes: a workstation killed mid-plan, a link cut mid-reply,
a robot killed mid-job, a plan library damaged on disk.

Every party is a real process (``python -m workstation``, ``python -m
robot``) on loopback; the faults are real signals, real socket cuts and real
bytes on disk. Each test fails if the protection it is about is removed: the
robot that does not resend fails its job, a workstation that plans a resend
again writes a second problem file, a library that is not written atomically
or not checked on load stops the robot.

Planner children that hang, crash or flood are in
``tests/workstation/test_workstation_faults.py`` (fork backend),
``test_workstation_server.py`` (an embedded worker killed mid-plan, time
limits) and ``test_workstation_sbcl.py`` (SHOP2 under SBCL); an unwritable or
full work directory in ``test_workstation_server.py``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import psutil

from robot.lpl.library import PlanLibrary
from workstation import start_workstation_process

REPO = Path(__file__).resolve().parents[2]
PLANNERS = REPO / "tests" / "workstation" / "data" / "planners"
TASK = "(unload robot1 block1 node11)"
FIG9 = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]
ROBOT = [sys.executable, "-m", "robot", "--view", "plain", "--mem-limit", "none"]


@contextlib.contextmanager
def held_port() -> Iterator[int]:
    """A loopback port kept ours (bound with SO_REUSEADDR, never listening) for the whole block,
    so a workstation can listen on it, die, and listen on it again."""
    with socket.socket() as held:
        held.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        held.bind(("127.0.0.1", 0))
        yield int(held.getsockname()[1])


class RobotProcess:
    """``python -m robot`` with its stderr read line by line as it comes (a thread collects it)."""

    def __init__(self, *args: str) -> None:
        self.process = subprocess.Popen([*ROBOT, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self.lines.append("")  # end of stream
            self._changed.notify_all()

    def wait_for_line(self, matches: Callable[[str], bool], count: int = 1, timeout_s: float = 60.0) -> None:
        """Block until ``count`` stderr lines match (fail if the robot ends or ``timeout_s`` passes first)."""
        with self._changed:
            ok = self._changed.wait_for(
                lambda: sum(map(matches, self.lines)) >= count or self.process.poll() is not None, timeout_s)
            assert ok and sum(map(matches, self.lines)) >= count, "\n".join(self.lines[-30:])

    def finish(self, timeout_s: float = 120.0) -> tuple[int, str, str]:
        """Wait for the robot to end; its exit status, stdout and stderr."""
        assert self.process.stdout is not None
        out = self.process.stdout.read()  # stderr is the reader thread's alone
        self.process.stdout.close()
        self.process.wait(timeout_s)
        self._reader.join(10)
        return self.process.returncode, out, "\n".join(self.lines)

    def kill(self) -> None:
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(30)
        self._reader.join(10)
        if self.process.stdout is not None:
            self.process.stdout.close()


def pobs_of(stdout: str) -> list[str]:
    lines = stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("POBs executed: "))
    return lines[head + 1: head + 1 + int(lines[head].split(": ")[1])]


def acked(line: str) -> bool:
    return "<- workstation" in line and "(ACK-LEDGE" in line


def request_ids(stderr: str) -> list[str]:
    return [line.split(":id ")[1].split()[0] for line in stderr.splitlines()
            if "-> workstation" in line and "(REQUEST " in line]


def test_a_workstation_killed_mid_plan_and_restarted_still_gets_the_robot_its_plan(tmp_path: Path) -> None:
    with held_port() as port:
        # The first workstation's planner never finishes: the kill always lands mid-plan.
        hanging = ["--port", str(port), "--planner", "fork", "--timeout", "120",
                   "--fork-command", f"{sys.executable} {PLANNERS / 'misbehaving_planner.py'} hang"]
        with start_workstation_process(hanging) as first:
            robot = RobotProcess("--workstation", f"127.0.0.1:{port}", "--task", TASK, "--give-up-after", "60",
                                 "--reply-timeout", "120")
            robot.wait_for_line(acked)
            planners = psutil.Process(first.process.pid).children(recursive=True)
            first.process.send_signal(signal.SIGKILL)
            first.process.wait(30)
            for planner in planners:  # its planner (own session) would outlive it; not part of the test
                with contextlib.suppress(psutil.NoSuchProcess):
                    planner.kill()
            # The robot notices, keeps trying, and finds the restarted workstation on the same port.
            robot.wait_for_line(lambda line: "lost before the answer" in line)
            with start_workstation_process(["--port", str(port), "--planner", "embedded"]):
                code, out, err = robot.finish()
    assert code == 0, err[-3000:]
    assert pobs_of(out) == FIG9 and "plan: 4 steps from the workstation" in out
    assert "reconnecting to send it again with the same id" in err
    ids = request_ids(err)
    assert len(ids) >= 2 and set(ids) == {ids[0]}, err  # the same request, same id, sent again


async def _cutting_proxy(listen_port: int, upstream: tuple[str, int], cuts: list[int]) -> asyncio.Server:
    """Forward TCP to ``upstream``; on the first connection, cut the link halfway through the
    second line the workstation sends (the INFORM after the ACK-LEDGE)."""

    async def pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, cut: bool) -> None:
        lines = 0
        try:
            while data := await reader.read(65536):
                if cut:
                    end = 0
                    while lines < 1 and (newline := data.find(b"\n", end)) >= 0:
                        lines, end = lines + 1, newline + 1
                    if lines >= 1 and len(data) > end:  # the next line has begun: send half of it, then cut
                        writer.write(data[: end + max(1, (len(data) - end) // 2)])
                        await writer.drain()
                        cuts.append(1)
                        writer.transport.abort()
                        return
                writer.write(data)
                await writer.drain()
        except ConnectionError:
            pass
        finally:
            writer.close()

    async def on_connect(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        up_reader, up_writer = await asyncio.open_connection(*upstream)
        first = not cuts
        await asyncio.gather(pipe(reader, up_writer, False), pipe(up_reader, writer, first))

    server = await asyncio.start_server(on_connect, "127.0.0.1", listen_port)
    return server


def test_a_link_cut_in_the_middle_of_the_reply_is_resent_and_answered_without_planning_again(
        tmp_path: Path) -> None:
    workdir = tmp_path / "work"
    workdir.mkdir()
    with start_workstation_process(["--planner", "embedded", "--workdir", str(workdir), "--keep-files"]) as ws, \
            held_port() as port:

        async def scenario() -> tuple[int, str, str, list[int]]:
            cuts: list[int] = []
            proxy = await _cutting_proxy(port, (ws.host, ws.port), cuts)
            robot = await asyncio.create_subprocess_exec(
                *ROBOT, "--workstation", f"127.0.0.1:{port}", "--task", TASK, "--give-up-after", "30",
                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            out, err = await asyncio.wait_for(robot.communicate(), 120)
            proxy.close()
            await proxy.wait_closed()
            assert robot.returncode is not None
            return robot.returncode, out.decode(), err.decode(), cuts

        code, out, err, cuts = asyncio.run(scenario())
        log = ws.stderr_text()
    assert cuts == [1]  # the first reply really was cut in half
    assert code == 0, err[-3000:]
    assert pobs_of(out) == FIG9
    ids = request_ids(err)
    assert len(ids) == 2 and ids[0] == ids[1], err
    # The workstation answered the second copy from what it kept: one problem file, one planner run.
    assert len(list(workdir.glob("*.lisp"))) == 1
    assert "answer sent again" in log


def test_a_robot_killed_mid_job_leaves_its_library_intact_and_does_the_job_when_restarted(tmp_path: Path) -> None:
    library = tmp_path / "lib.json"
    with start_workstation_process(["--planner", "embedded"]) as ws:
        robot = RobotProcess("--workstation", ws.address, "--task", TASK, "--library", str(library))
        robot.wait_for_line(lambda line: "] POB " in line, count=5)  # planned, stored, driving
        robot.kill()
        assert "job done" not in "\n".join(robot.lines)  # it really died mid-job
        kept = PlanLibrary(library)
        assert kept.reports == [] and len(kept) == 1
        again = RobotProcess("--workstation", ws.address, "--task", TASK, "--library", str(library))
        code, out, err = again.finish()
    assert code == 0, err[-3000:]
    assert "=== job 1 done: (UNLOAD ROBOT1 BLOCK1 NODE11) ===" in out
    assert "plan: 4 steps from the plan library" in out and "plan requests sent: 0" in out
    assert pobs_of(out) == FIG9


def test_a_restarted_robot_never_reuses_an_id_of_its_last_run(tmp_path: Path) -> None:
    """The workstation remembers (sender, id) for minutes; a new run asking something else must get a plan."""
    with start_workstation_process(["--planner", "embedded"]) as ws:
        first = RobotProcess("--workstation", ws.address, "--task", TASK)
        code, out, err = first.finish()
        assert code == 0, err[-3000:]
        again = RobotProcess("--workstation", ws.address, "--task", "(unload robot1 block1 node12)")
        code, out, second_err = again.finish()
    assert code == 0, second_err[-3000:]
    assert "plan: 4 steps from the workstation" in out
    assert not set(request_ids(err)) & set(request_ids(second_err))


def test_a_garbled_plan_library_is_set_aside_reported_and_not_fatal(tmp_path: Path) -> None:
    library = tmp_path / "lib.json"
    with start_workstation_process(["--planner", "embedded"]) as ws:
        first = RobotProcess("--workstation", ws.address, "--task", TASK, "--library", str(library))
        assert first.finish()[0] == 0
        raw = library.read_bytes()
        for n, damaged in enumerate([raw[: len(raw) // 2], raw.replace(b"NODE6", b"NODE7", 1), b"\x00\xff"]):
            library.write_bytes(damaged)
            robot = RobotProcess("--workstation", ws.address, "--task", TASK, "--library", str(library))
            code, out, err = robot.finish()
            assert code == 0, err[-3000:]
            assert f"plan library {library} was corrupt" in err and "set aside as" in err
            assert "plan: 4 steps from the workstation" in out and pobs_of(out) == FIG9
            aside = sorted(p for p in tmp_path.iterdir() if p.name != "lib.json")
            assert len(aside) == n + 1 and aside[-1].read_bytes() == damaged  # kept for a person to look at
            assert json.loads(library.read_text())  # a fresh, readable library was written
