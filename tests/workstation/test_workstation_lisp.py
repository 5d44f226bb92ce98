"""``python -m workstation --lisp FILE``: companion Lisp files for the embedded planner's domains.

The route below is what SHOP2 2.11 plans with graph-helpers.lisp loaded
before data/graph-walk.lisp (asked of the oracle, recorded here); the
workstation must plan it both in the server and in its worker processes.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from ws_testkit import DATA, REPO, make_registry

import clamr
from workstation import start_workstation_process

HELPERS = REPO / "tests" / "shop" / "data" / "lisp_domains" / "graph-helpers.lisp"
EDGES = [("edge", "n0", "n1"), ("edge", "n1", "n2"), ("edge", "n0", "n3"), ("edge", "n3", "n4"),
         ("edge", "n2", "n5"), ("edge", "n4", "n5"), ("edge", "n5", "n6")]
ROUTE = [("!MOVE", "N0", "N3"), ("!MOVE", "N3", "N4"), ("!MOVE", "N4", "N5"), ("!MOVE", "N5", "N6")]


def _ask(host: str, port: int) -> clamr.Message:
    request = clamr.request_plan(id="r1-1", sender="robot1", receiver="workstation", domain="graph-walk",
                                 problem="p", state=[("at", "n0"), *EDGES], tasks=[("go", "n6")])
    with socket.create_connection((host, port), timeout=60) as sock, sock.makefile("rb") as lines:
        sock.sendall(clamr.encode(request))
        replies = [clamr.decode(lines.readline()) for _ in range(2)]
    answer = replies[1]
    assert isinstance(answer, clamr.Message)
    return answer


@pytest.mark.parametrize("inline_ms", ["5", "0"], ids=["in-server", "worker"])
def test_a_domain_plans_with_its_companion_file(tmp_path: Path, inline_ms: str) -> None:
    domains = make_registry(tmp_path / "domains", "graph-walk.lisp")
    with start_workstation_process(["--domains", str(domains), "--lisp", str(HELPERS), "--concurrency", "1",
                                    "--inline-ms", inline_ms]) as ws:
        answer = _ask(ws.host, ws.port)
    assert clamr.plan_steps(answer) == ROUTE, clamr.encode_text(answer)


def test_without_the_companion_file_the_function_is_undefined(tmp_path: Path) -> None:
    domains = make_registry(tmp_path / "domains", "graph-walk.lisp")
    with start_workstation_process(["--domains", str(domains), "--concurrency", "1"]) as ws:
        answer = _ask(ws.host, ws.port)
    assert answer.is_failure and "SHORTEST-PATH is undefined" in clamr.encode_text(answer)


def test_lisp_with_another_planner_is_a_setup_error(tmp_path: Path) -> None:
    shutil.copy(DATA / "graph-walk.lisp", tmp_path / "graph-walk.lisp")
    done = subprocess.run([sys.executable, "-m", "workstation", "--port", "0", "--planner", "fork",
                           "--domains", str(tmp_path), "--lisp", str(HELPERS)],
                          capture_output=True, text=True, timeout=60, cwd=REPO, check=False)
    assert done.returncode == 2
    assert "expected --lisp with the embedded planner, found --planner fork" in done.stderr
