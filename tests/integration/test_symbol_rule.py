"""One symbol rule (issue 23 item 3): the longest name CLAMR allows goes robot -> workstation -> plan, and back.

The rule is :data:`clamr.symbols.NAME_PATTERN` (a task adds ``!``/``!!``,
:data:`clamr.symbols.TASK_NAME_PATTERN`). The robot's task parser, the
CLAMR codec and the workstation's problem writer all use it, so a name the
robot accepts is one the workstation plans with, up to the last character,
and one character more is refused by all three, each saying so.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest

import clamr
from clamr.symbols import MAX_SYMBOL_CHARS, NAME_PATTERN, TASK_NAME_PATTERN
from robot.errors import BadTaskError
from robot.lpl.terms import SYMBOL_RE, parse_atom
from workstation.errors import RequestError
from workstation.problem import SYMBOL_PATTERN, TASK_HEAD_PATTERN, make_plan_request
from workstation.sbcl_image import sbcl_available
from workstation.testing import WorkstationProcess, start_workstation_process

_SBCL_OK, _SBCL_WHY = sbcl_available()
LONGEST = "r" + "0123456789abcdef" * 7 + "x" * (MAX_SYMBOL_CHARS - 1 - 16 * 7)
TOO_LONG = LONGEST + "z"
STATE = [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", LONGEST, "nothing"), ("at", LONGEST, "node1")]


def test_robot_clamr_and_workstation_share_one_rule() -> None:
    assert SYMBOL_RE is TASK_NAME_PATTERN and TASK_HEAD_PATTERN is TASK_NAME_PATTERN
    assert SYMBOL_PATTERN is NAME_PATTERN
    assert len(LONGEST) == MAX_SYMBOL_CHARS == 128


def test_one_character_more_is_refused_by_all_three() -> None:
    with pytest.raises(clamr.ValidationError, match=f"at most {MAX_SYMBOL_CHARS} characters"):
        clamr.check_symbol(TOO_LONG)
    with pytest.raises(BadTaskError, match="expected symbols"):
        parse_atom(f"(unload {TOO_LONG} block1 node11)")
    with pytest.raises(RequestError, match=f"at most {MAX_SYMBOL_CHARS} characters"):
        make_plan_request("forklift", "example", [("at", TOO_LONG, "node1")], [("unload", "robot1", "b", "n")])
    for dotted in ("node.1", "."):  # nor has any of them a '.'
        assert not clamr.is_valid_symbol(dotted) and not SYMBOL_RE.fullmatch(dotted)
        with pytest.raises(RequestError):
            make_plan_request("forklift", "example", [("at", dotted, "node1")], [("unload", "robot1", "b", "n")])


@pytest.fixture(scope="module", params=[
    pytest.param("embedded"),
    pytest.param("sbcl", marks=pytest.mark.skipif(not _SBCL_OK, reason=f"SBCL backends unavailable: {_SBCL_WHY}")),
])
def ws(request: pytest.FixtureRequest) -> Iterator[WorkstationProcess]:
    with start_workstation_process(["--planner", request.param, "--quiet"]) as process:
        yield process


def ask(ws: WorkstationProcess, message: clamr.Message) -> clamr.Message:
    with socket.create_connection((ws.host, ws.port), timeout=120) as sock, sock.makefile("rb") as lines:
        sock.sendall(clamr.encode(message))
        while True:
            answer = clamr.decode(lines.readline())
            assert isinstance(answer, clamr.Message)
            if answer.performative is not clamr.Performative.ACK_LEDGE:
                return answer


def test_the_longest_name_travels_from_the_robot_to_the_planner_and_back(ws: WorkstationProcess) -> None:
    task = parse_atom(f"(unload {LONGEST} block1 node11)")  # as the robot's command line reads it
    message = clamr.request_plan(domain="forklift", problem="example", state=STATE, tasks=[task], id="long-1",
                                 sender="robot1", receiver="workstation")
    answer = ask(ws, message)
    robot = LONGEST.upper()
    assert clamr.plan_steps(answer) == [("!MOVE", robot, "NODE1", "NODE6"), ("!PICKUP", robot, "BLOCK1"),
                                        ("!MOVE", robot, "NODE6", "NODE11"), ("!PUTDOWN", robot, "BLOCK1", "NODE11")], \
        clamr.encode_text(answer)


def test_one_character_more_on_the_wire_is_a_bad_request(ws: WorkstationProcess) -> None:
    line = (f"(REQUEST :sender robot1 :id long-2 :action PLAN :params (:domain forklift :problem example "
            f":state ((at {TOO_LONG} node1)) :tasks ((unload {TOO_LONG} block1 node11))))\n").encode()
    with socket.create_connection((ws.host, ws.port), timeout=120) as sock, sock.makefile("rb") as lines:
        sock.sendall(line)
        answer = clamr.decode(lines.readline())
    assert isinstance(answer, clamr.Message) and answer.is_failure
    assert str(answer.param("code")) == "bad-request", clamr.encode_text(answer)
