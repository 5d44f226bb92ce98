"""Driving a robot process by hand over loopback: action requests, sequences, conditionals, STOP.

Each test starts ``python -m robot --listen 127.0.0.1:0 --serve`` as a child
process (no workstation: action requests need no planner) and talks CLAMR to
it over real sockets, the way ``python -m clamr send`` or ``nc`` would.
"""

from __future__ import annotations

import re
import shlex
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from clamr import AnyMessage, Message, Performative, Symbol, decode, encode, from_plain

FIG9 = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]
#: Fig. 9's first nine POBs as the action requests an operator would send for them.
FIG9_BY_HAND = ("(REQUEST :action FOLLOW-LINE) (REQUEST :action FOLLOW-LINE) "
                "(REQUEST :action TURN :params (:direction right)) (REQUEST :action FOLLOW-LINE) "
                "(REQUEST :action FOLLOW-LINE) (REQUEST :action TURN :params (:direction right)) "
                "(REQUEST :action FOLLOW-LINE) (REQUEST :action TURN :params (:direction right)) "
                "(REQUEST :action PICKUP)")


class Line:
    """One CLAMR connection to the robot: a line out, a line in (60 s per read)."""

    def __init__(self, address: tuple[str, int]) -> None:
        self.sock = socket.create_connection(address, timeout=60)
        self.lines = self.sock.makefile("rb")
        self.count = 0

    def send(self, message: AnyMessage | str) -> None:
        self.sock.sendall(encode(message) if not isinstance(message, str) else message.encode() + b"\n")

    def receive(self) -> Message:
        got = decode(self.lines.readline())
        assert isinstance(got, Message)
        return got

    def ask(self, text: str) -> Message:
        """Send one message (CLAMR text, as typed by hand) and return its final answer."""
        self.send(text)
        answer = self.receive()
        if answer.performative is Performative.ACK_LEDGE:
            answer = self.receive()
        return answer

    def status(self) -> dict[str, Any]:
        self.count += 1
        answer = self.ask(f"(QUERY :sender operator :id st-{self.count} :action STATUS)")
        assert answer.action_name == "STATUS", answer
        return {key: answer.params[key] for key in answer.params}

    def close(self) -> None:
        self.lines.close()
        self.sock.close()


@contextmanager
def robot(*args: str) -> Iterator[tuple[subprocess.Popen[str], Line, tuple[str, int]]]:
    """A serving robot process; on leaving, SHUTDOWN, and the process is waited for."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot", "--listen", "127.0.0.1:0", "--serve", "--idle-exit", "120",
         "--view", "plain", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith("robot listening on "), first
        host, port = first.rsplit(" ", 1)[1].rsplit(":", 1)
        address = (host, int(port))
        line = Line(address)
        try:
            yield proc, line, address
            line.send("(REQUEST :sender operator :id bye :action SHUTDOWN)")
            assert line.receive().performative is Performative.ACK_LEDGE  # SHUTDOWN's only answer
        finally:
            line.close()
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def field(outcome: tuple[Any, ...], key: str) -> Any:
    return dict(zip(outcome[::2], outcome[1::2]))[from_plain(f":{key}")]


def outcomes(answer: Message, key: str = "outcomes") -> Any:
    """A list-valued parameter of an answer (the members' outcomes), for indexing."""
    value = answer.param(key)
    assert isinstance(value, tuple), answer
    return value


def names(value: Any) -> list[str]:
    return [str(v) for v in value]


def test_fig9_by_hand_a_conditional_on_holding_and_a_nested_sequence() -> None:
    with robot() as (proc, line, _):
        first = line.ask(f"(SEQUENCE :sender operator :id s1 :messages ({FIG9_BY_HAND}))")
        assert first.action_name == "SEQUENCE" and first.param("status") == Symbol("done"), first
        assert names(first.param("executed")) == FIG9[:9]
        assert [str(field(o, "status")) for o in outcomes(first)] == ["done"] * 9
        status = line.status()
        assert status["at"] == Symbol("node6") and status["holding"] == Symbol("block1"), status
        assert status["heading"] == Symbol("west") and status["running"] == Symbol("nil")
        # Holding block1, so :then runs: a sequence nested in a sequence, the rest of Fig. 9.
        second = line.ask(
            "(CONDITIONAL :sender operator :id c1 :if (holding robot1 block1)"
            " :then (SEQUENCE :messages ((REQUEST :action GOTO :params (:node node11))"
            "   (SEQUENCE :messages ((REQUEST :action TURN :params (:direction left)) (REQUEST :action PUTDOWN)))))"
            " :else (REQUEST :action GOTO :params (:node node6)))")
        assert second.action_name == "CONDITIONAL" and second.param("branch") == Symbol("then"), second
        assert second.param("status") == Symbol("done")
        assert names(second.param("executed")) == FIG9[9:]
        branch = outcomes(second, "outcome")
        assert str(field(branch, "action")) == "sequence"
        inner = field(branch, "outcomes")
        assert [str(field(o, "action")) for o in inner] == ["goto", "sequence"]
        assert [str(field(o, "action")) for o in field(inner[1], "outcomes")] == ["turn", "putdown"]
        status = line.status()
        assert status["at"] == Symbol("node11") and status["holding"] == Symbol("nothing")
        holds = line.ask("(QUERY :sender operator :id h1 :action HOLDS :params (:literal (blockloc block1 node11)))")
        assert holds.param("holds") == Symbol("t")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "=== job 1 done: (SEQUENCE S1) ===" in out and "=== job 2 done: (CONDITIONAL C1) ===" in out
    assert "block1: on the place at node11 (shelf1)" in out  # the simulator's ground truth agrees
    assert out.rstrip().splitlines()[-1].startswith("robot: 2 jobs, 0 failed; peak RSS")


def test_bad_actions_are_refused_nothing_moves_and_a_failing_member_stops_its_sequence() -> None:
    with robot() as (proc, line, _):
        before = line.status()
        refusals = {
            "(REQUEST :sender operator :id b1 :action TURN :params (:direction sideways))":
                "TURN :direction: expected right or left, found sideways",
            "(REQUEST :sender operator :id b2 :action GOTO :params (:node node99))":
                "GOTO :node: expected a node of map 'forklift'",
            "(REQUEST :sender operator :id b3 :action JUMP)": "found REQUEST :action JUMP",
            f"(SEQUENCE :sender operator :id b4 :messages ({FIG9_BY_HAND} (REQUEST :action TURN "
            "  :params (:direction sideways))))": "member 10: TURN :direction",
        }
        for text, reason in refusals.items():
            line.send(text)
            answer = line.receive()  # refused outright: no ACK-LEDGE
            assert answer.is_failure and reason in str(answer.param("reason")), answer
        after = line.status()
        # The robot's own clock and wheel encoders: not one control tick, not one encoder count.
        assert after["clock"] == before["clock"] and after["encoders"] == before["encoders"], (before, after)
        assert after["at"] == Symbol("node1") and after["heading"] == Symbol("north")
        # PICKUP at node1's empty ramp place: the POB's own check finds no box; FOLLOW-LINE never starts.
        failed = line.ask("(SEQUENCE :sender operator :id s2 :messages ((REQUEST :action TURN :params"
                          " (:direction right)) (REQUEST :action PICKUP :params (:block block1))"
                          " (REQUEST :action FOLLOW-LINE)))")
        assert failed.is_failure and failed.param("code") == Symbol("pob-failed"), failed
        assert "member 2 (pickup) failed: PICKUP at node1 failed: no box in reach" in str(failed.param("reason"))
        assert [str(field(o, "status")) for o in outcomes(failed)] == ["done", "failed", "skipped"]
        status = line.status()
        assert status["at"] == Symbol("node1") and status["heading"] == Symbol("east")
        assert status["holding"] == Symbol("nothing")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err  # a job failed
    assert "=== job 1 FAILED: (SEQUENCE S2) ===" in out


def test_stop_gets_through_while_a_long_sequence_runs() -> None:
    laps = " ".join(f"(REQUEST :action GOTO :params (:node {n}))" for n in ("node14", "node1") * 16)
    with robot() as (proc, line, address):
        line.send(f"(SEQUENCE :sender operator :id long :messages ({laps}))")
        assert line.receive().performative is Performative.ACK_LEDGE
        operator = Line(address)  # a second peer, as an operator at a console would be
        try:
            start = operator.status()
            while True:  # until the sequence is running and the wheels have turned
                now = operator.status()
                if now["running"] == Symbol("long") and now["encoders"] != start["encoders"]:
                    break
            stop = operator.ask("(REQUEST :sender operator :id halt :action STOP)")
            assert stop.action_name == "STOP" and stop.param("stopped") == 1, stop
            seq = line.receive()
            assert seq.in_reply_to == Symbol("long") and seq.param("status") == Symbol("cancelled"), seq
            assert "stopped by REQUEST :action STOP from operator (halt)" in str(seq.param("reason"))
            statuses = [str(field(o, "status")) for o in outcomes(seq)]
            assert "cancelled" in statuses and statuses[-1] == "skipped", statuses
            rest = operator.status()
            assert rest["running"] == Symbol("nil") and rest["queued"] == 0
            assert rest["at"] == stop.param("at") and rest["heading"] == stop.param("heading")
        finally:
            operator.close()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err  # a cancelled job is not a failed one
    assert "=== job 1 CANCELLED: (SEQUENCE LONG) ===" in out
    assert out.rstrip().splitlines()[-1].startswith("robot: 1 job, 0 failed, 1 cancelled; peak RSS")


def readme_block(marker: str) -> list[str]:
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    match = re.search(rf"<!-- {marker} -->\s*```sh\n(.+?)\n```", text, re.S)
    assert match, f"README.md has no command block after <!-- {marker} -->"
    return match.group(1).splitlines()


def test_the_readmes_drive_by_hand_example_works_as_written() -> None:
    (robot_command,) = readme_block("drive-by-hand-robot")
    argv = shlex.split(robot_command)
    assert argv[:3] == ["python", "-m", "robot"] and "--serve" in argv
    listen = argv[argv.index("--listen") + 1]
    # As written, but what robot() sets itself (a free port, --serve) and the workstation (the example's
    # actions need no planner) are left to it.
    args, rest = [], iter(argv[3:])
    for arg in rest:
        if arg in ("--listen", "--workstation"):
            next(rest)
        elif arg != "--serve":
            args.append(arg)
    sends = readme_block("drive-by-hand")
    with robot(*args) as (_, _line, address):
        for command in sends:
            argv = shlex.split(command.replace(listen, f"{address[0]}:{address[1]}"))
            assert argv[:4] == ["python", "-m", "clamr", "send"], command
            done = subprocess.run([sys.executable, *argv[1:]], capture_output=True, text=True, timeout=120,
                                  check=False)
            assert done.returncode == 0, (command, done.stdout, done.stderr)
        last = done.stdout.splitlines()[-1]
        assert ":at node11" in last and ":holding block1" in last, last
