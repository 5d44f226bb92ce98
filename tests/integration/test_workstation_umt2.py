"""SHOP2's own UMT2 domain served by every backend (issue 28, item 4).

UMT2 is a file our planner reads leniently (a method calls ``!!do-nothing``,
which no ``:operator`` defines: a warning, as ``python -m shop`` gives it) and
whose ``defdomain`` sits inside a function that the file calls from an
``(eval-when (:load-toplevel) ...)``: SHOP2 under SBCL defines the domain only
when the file is loaded as SHOP2's example systems load it, compiled. Each
test starts a real ``python -m workstation --domains DIR`` process with the
unchanged UMT2 file, sends problem ``umt.pfile1`` over a loopback socket and
checks the plan against the one the real SHOP2 gives
(``data/umt2-pfile1.plan``, re-asked from the oracle where SBCL is installed).

The problem's first task hands ``assert-goals`` its goal list, which UMT2
takes apart by unification: the registry's copy declares that argument a
pattern (a comment SHOP2 never reads; docs/security.md, "Data stays data").
"""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from shared_dirs import EXAMPLES, ORACLE, missing, needs_oracle

import clamr
from workstation.sbcl_image import sbcl_available
from workstation.shop2_output import read_forms
from workstation.testing import start_workstation_process

UMT2_DIR = EXAMPLES / "UMT2"
RECORDED = Path(__file__).resolve().parent / "data" / "umt2-pfile1.plan"
_SBCL_OK, _SBCL_WHY = sbcl_available()
_NO_SBCL = pytest.mark.skipif(not _SBCL_OK, reason=f"SBCL backends unavailable: {_SBCL_WHY}")
BACKENDS = [pytest.param("embedded"), pytest.param("fork"),
            pytest.param("sbcl", marks=_NO_SBCL), pytest.param("sbcl-pool", marks=_NO_SBCL)]

pytestmark = pytest.mark.skipif(not (UMT2_DIR / "UMT2.lisp").is_file(),
                                reason=missing("SHOP2's UMT2 example", UMT2_DIR / "UMT2.lisp"))


def recorded_plan() -> list[tuple[Any, ...]]:
    return [tuple(step) for step in read_forms(RECORDED.read_text())]  # type: ignore[arg-type]


def pfile1() -> tuple[list[Any], list[Any]]:
    """State and tasks of ``umt.pfile1``, read from SHOP2's file (in package SHOP2-USER, one defproblem)."""
    forms = [f for f in read_forms((UMT2_DIR / "pfile1.lisp").read_text())
             if isinstance(f, tuple) and str(f[0]).lower() == "defproblem"]
    (form,) = forms
    return list(form[3]), [form[4]]  # type: ignore[index]


@pytest.fixture(params=BACKENDS)
def workstation_address(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[tuple[str, int]]:
    domains = tmp_path / "domains"
    domains.mkdir()
    text = (UMT2_DIR / "UMT2.lisp").read_text(encoding="utf-8")
    (domains / "UMT2.lisp").write_text(";;; pattern-arguments: (assert-goals 1)\n" + text, encoding="utf-8")
    with start_workstation_process(["--planner", request.param, "--domains", str(domains), "--quiet",
                                    "--timeout", "120"]) as ws:
        yield ws.host, ws.port
        assert ws.process.poll() is None, ws.stderr_text()[-2000:]


def test_every_backend_serves_umt2_with_shop2s_plan(workstation_address: tuple[str, int]) -> None:
    state, tasks = pfile1()
    message = clamr.request_plan(domain="um-translog-2", problem="umt-pfile1", state=state, tasks=tasks,
                                 id="umt2-1", sender="robot1", receiver="workstation")
    with socket.create_connection(workstation_address, timeout=180) as sock, sock.makefile("rb") as lines:
        sock.sendall(clamr.encode(message))
        while True:
            line = lines.readline()
            assert line, "the workstation dropped the connection"
            answer = clamr.decode(line)
            assert isinstance(answer, clamr.Message)
            if answer.performative is not clamr.Performative.ACK_LEDGE:
                break
    steps = clamr.plan_steps(answer)
    assert steps is not None, clamr.encode_text(answer)
    assert [tuple(s) for s in steps] == recorded_plan()


def test_strict_refuses_umt2_at_start(tmp_path: Path) -> None:
    """``--strict`` makes the static checks' findings errors: the server names the finding and exits 2."""
    domains = tmp_path / "domains"
    domains.mkdir()
    (domains / "UMT2.lisp").write_text((UMT2_DIR / "UMT2.lisp").read_text(encoding="utf-8"), encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "workstation", "--host", "127.0.0.1", "--port", "0",
                           "--domains", str(domains), "--strict", "--quiet"],
                          capture_output=True, text=True, timeout=120, check=False,
                          cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 2, done.stdout + done.stderr
    assert "--strict" in done.stderr and "!!DO-NOTHING" in done.stderr, done.stderr


@needs_oracle
def test_the_recorded_plan_is_shop2s() -> None:
    done = subprocess.run([str(ORACLE), "--timeout", "120", str(UMT2_DIR / "UMT2.lisp"),
                           str(UMT2_DIR / "pfile1.lisp"), "umt.pfile1"],
                          capture_output=True, text=True, timeout=180, check=False)
    assert done.returncode == 0, done.stderr
    assert [tuple(s) for s in read_forms(done.stdout)] == recorded_plan()
