"""The embedded backend's worker process makes plans too deep for the server's stack, in either build.

The worker (``python -m workstation.backends.shop_worker``, a real child
process spoken to over its pipes) plans in a thread with a deep stack and a
raised recursion limit, so a proof through a chain of 5,000 facts, which
the server's own thread gives up on, is made there, compiled or from
source; one deeper than even that stack ends in the worker's error answer,
and the worker goes on serving.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

DOMAIN = """(defdomain deep ((:operator (!noop) () () ())
   (:- (reach ?x ?z) ((next ?x ?z)) ((next ?x ?y) (reach ?y ?z)))
   (:method (check-reach ?x ?z) ((reach ?x ?z)) ((!noop)))))"""


def _problem(links: int) -> str:
    facts = " ".join(f"(next n{i} n{i + 1})" for i in range(links))
    return f"(defproblem p deep ({facts}) ((check-reach n0 n{links})))"


class _Worker:
    def __init__(self, domain_file: Path) -> None:
        self.domain_file = domain_file
        self.process = subprocess.Popen([sys.executable, "-m", "workstation.backends.shop_worker"],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        assert self._line() == ";;WS-READY"

    def _line(self) -> str:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        assert line, f"the worker died ({self.process.poll()})"
        return line.decode("utf-8").rstrip("\n")

    def plan(self, token: str, text: str) -> list[str]:
        assert self.process.stdin is not None
        payload = text.encode("ascii")
        header = "\t".join(["PLAN", token, str(self.domain_file), "p", str(len(payload)), "120"])
        self.process.stdin.write(header.encode("utf-8") + b"\n" + payload)
        self.process.stdin.flush()
        lines = []
        while not (line := self._line()).startswith(";;WS-END"):
            lines.append(line)
        return [*lines, line]

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        assert self.process.wait(timeout=60) == 0


@pytest.fixture
def worker(tmp_path: Path) -> _Worker:
    domain_file = tmp_path / "deep.lisp"
    domain_file.write_text(DOMAIN, encoding="utf-8")
    return _Worker(domain_file)


def test_the_worker_plans_a_proof_through_five_thousand_facts(worker: _Worker) -> None:
    answer = worker.plan("t1", _problem(5000))
    assert answer[-1] == ";;WS-END t1 PLAN", answer[-3:]
    assert '"!NOOP"' in answer[0], answer[0][:300]
    worker.close()


def test_a_proof_deeper_than_the_workers_stack_is_an_error_answer_and_the_worker_goes_on(worker: _Worker) -> None:
    answer = worker.plan("t1", _problem(60000))
    assert answer == [";;WS-ERROR the planner ran out of stack (plan too deep)", ";;WS-END t1 ERROR"], answer
    assert worker.plan("t2", _problem(10))[-1] == ";;WS-END t2 PLAN"
    worker.close()
