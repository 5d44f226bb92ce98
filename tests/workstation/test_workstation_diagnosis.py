"""``INFORM FAILURE :code no-plan`` carries a short diagnosis (real workstation process, real socket)."""

from __future__ import annotations

import socket

import pytest
from ws_testkit import FORKLIFT_STATE, FORKLIFT_TASKS

import clamr
from workstation import start_workstation_process
from workstation.backends.shop_run import DIAGNOSIS_CHARS

NO_BLOCKLOC = [fact for fact in FORKLIFT_STATE if fact[0] != "blockloc"]


def _ask(address: tuple[str, int], request: clamr.Message) -> tuple[clamr.Message, bytes]:
    with socket.create_connection(address, timeout=60) as sock, sock.makefile("rb") as lines:
        sock.sendall(clamr.encode(request))
        ack = clamr.decode(lines.readline())
        assert isinstance(ack, clamr.Message) and ack.performative is clamr.Performative.ACK_LEDGE
        line = lines.readline()
        answer = clamr.decode(line)
        assert isinstance(answer, clamr.Message)
        return answer, line


def _request(id: str, state: object) -> clamr.Message:
    return clamr.request_plan(id=id, sender="robot1", receiver="workstation", domain="forklift", problem="example",
                              state=state, tasks=FORKLIFT_TASKS)  # type: ignore[arg-type]


# --inline-ms 0 sends every request to a worker process; 5 plans the forklift request in the server
@pytest.mark.parametrize("inline_ms", ["5", "0"], ids=["in-server", "worker"])
def test_no_plan_answer_names_the_unsatisfied_blockloc_of_unload(inline_ms: str) -> None:
    with start_workstation_process(["--planner", "embedded", "--inline-ms", inline_ms, "--concurrency", "1"]) as ws:
        answer, line = _ask((ws.host, ws.port), _request("r1-1", NO_BLOCKLOC))
        assert answer.action_name == "FAILURE" and str(answer.param("code")) == "no-plan"
        diagnosis = str(answer.param("diagnosis"))
        assert diagnosis.startswith("cannot reduce (UNLOAD ROBOT1 BLOCK1 NODE11): ")
        assert "UNLOAD/ALREADY-THERE needs (BLOCKLOC BLOCK1 ?N) [?BLOCK=BLOCK1]" in diagnosis
        assert "UNLOAD/GO-THERE-FIRST needs (BLOCKLOC BLOCK1 ?N)" in diagnosis
        reason = str(answer.param("reason"))
        assert reason.startswith("no-plan: the planner found no plan for (unload robot1 block1 node11)")
        assert diagnosis in reason
        assert len(diagnosis) <= DIAGNOSIS_CHARS and len(line) < 2 * DIAGNOSIS_CHARS + 600
        # a plan still comes as before, without anything added
        plan, _ = _ask((ws.host, ws.port), _request("r1-2", FORKLIFT_STATE))
        assert plan.action_name == "PLAN" and plan.param("steps") == 4
        log = ws.stderr_text()
    assert "FAILURE no-plan" in log


def test_a_long_diagnosis_is_cut_to_the_limit() -> None:
    # the longest symbols a request may hold, repeated by every branch of the diagnosis
    tasks = [("unload", "robot1", "block1" + "x" * 58, "node11")]
    request = clamr.request_plan(id="r1-3", sender="robot1", receiver="workstation", domain="forklift",
                                 problem="example", state=NO_BLOCKLOC, tasks=tasks)  # type: ignore[arg-type]
    with start_workstation_process(["--planner", "embedded", "--concurrency", "1"]) as ws:
        answer, _ = _ask((ws.host, ws.port), request)
    assert str(answer.param("code")) == "no-plan"
    diagnosis = str(answer.param("diagnosis"))
    assert len(diagnosis) <= DIAGNOSIS_CHARS and diagnosis.endswith("...")
