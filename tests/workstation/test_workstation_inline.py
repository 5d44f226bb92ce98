"""The embedded backend's in-server path: small plans in the event loop, the rest in workers.

Real server, real sockets, real worker processes. Each test checks where a
plan was made (the in-server planner's and the pool's own counters) as well as what the
robot got, so a test fails if either path silently stops being used.
"""

from __future__ import annotations

import asyncio
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from ws_testkit import DATA, FORKLIFT_PLAN, ITEMS, Robot, failure_code, make_registry, run, steps_of

import clamr
from workstation import WorkstationConfig, running_workstation
from workstation.backends.embedded import EmbeddedBackend, _compact_outcome, _printout_outcome, _run_outcome
from workstation.backends.shop_run import JSON_PREFIX, DomainCache, run_problem
from workstation.backends.shop_worker import answer_lines
from workstation.errors import SetupError

#: How long one test's event loop may run before it fails instead of hanging (ws_testkit.run).
RUN_BOUND_S = 120.0


def chain(links: int) -> list[tuple[str, str, str]]:
    return [("next", f"n{i}", f"n{i + 1}") for i in range(links)]


#: A problem text of about 14 KB: under the size the server tries, long enough to outrun a short budget.
WALK = chain(700)



@pytest.fixture
def domains(tmp_path: Path) -> Path:
    return make_registry(tmp_path / "domains", "inline.lisp", "endless.lisp")


#: A budget no small plan can overrun, however loaded the test machine: where a test says a
#: plan is made in the server, a slow moment must not send it to a worker instead.
AMPLE_MS = 1000.0


def config(domains: Path, **kw: Any) -> WorkstationConfig:
    kw.setdefault("concurrency", 1)
    return WorkstationConfig(domains_dir=domains, **kw)


def served_by_workers(ws: Any) -> int:
    return sum(w.served for w in ws.server.backend.pool._all)  # noqa: SLF001


def test_a_small_plan_is_made_in_the_server_without_a_worker(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, inline_budget_ms=AMPLE_MS)) as ws:
            backend = ws.server.backend
            assert isinstance(backend, EmbeddedBackend) and backend.inline is not None
            before = served_by_workers(ws)
            robot = await Robot.connect(ws.host, ws.port)
            for _ in range(3):
                _, answer = await robot.ask_plan()
                assert steps_of(answer) == FORKLIFT_PLAN
                assert answer.param("backend").name == "embedded"
            assert backend.inline.planned == 3 and backend.inline.passed_on == 0
            assert served_by_workers(ws) == before  # no worker saw these requests
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_plan_longer_than_the_budget_is_made_by_a_worker(domains: Path) -> None:
    async def body() -> None:
        # the walk takes some 15 ms with the compiled core on a quiet machine, 22 ms from source: 8x the budget
        async with running_workstation(config(domains, inline_budget_ms=2)) as ws:
            backend = ws.server.backend
            before = served_by_workers(ws)
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(domain="inline", state=WALK, tasks=[("walk", "n0")])
            steps = steps_of(answer)
            assert len(steps) == 700 and steps[0] == ("!STEP", "N0", "N1") and steps[-1] == ("!STEP", "N699", "N700")
            assert backend.inline.passed_on == 1 and backend.inline.planned == 0
            assert backend.inline.longest_s > 0.002  # it was tried in the server, for the budget
            assert served_by_workers(ws) == before + 1
            # The next small plan is made in the server again.
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN and backend.inline.planned == 1
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_proof_that_outruns_the_budget_stops_itself_and_goes_to_a_worker(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=2, inline_budget_ms=50, timeout_s=30)) as ws:
            backend = ws.server.backend
            slow = await Robot.connect(ws.host, ws.port, "slow")
            fast = await Robot.connect(ws.host, ws.port, "fast")
            await slow.send(slow.plan_request(domain="inline", state=ITEMS, tasks=[("ponder",)]))
            await slow.receive()  # ACK: the in-server attempt has ended, the proof is in a worker now
            assert backend.inline.passed_on == 1 and backend.inline.planned == 0
            # Another robot's small plan is made in the server at once, while the worker still proves.
            _, answer = await fast.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN and backend.inline.planned == 1
            answer = await slow.receive(timeout_s=60)
            assert steps_of(answer) == [("!NOOP",)]  # the worker finished the proof; the second branch applies
            await slow.close()
            await fast.close()

    run(body(), RUN_BOUND_S)


#: The big request's time limit: its proof alone would take tens of seconds.
BIG_LIMIT_S = 3.0
#: Bounds for a loaded 2-core machine (a CPU hog, other test runs): far below what a
#: loop held for the whole time limit would give (seconds), far above the usual (~2 ms).
SMALL_P99_S = 0.1
SMALL_MAX_S = 1.0
ANSWER_SLACK_S = 2.0


def test_a_huge_proof_never_holds_up_another_robots_small_plans(domains: Path) -> None:
    """One robot's 10^8-combination proof beside another robot's stream of forklift requests.

    The in-server attempt must stop itself at its budget (the planner's own
    check inside the proof), so the loop keeps answering the small requests
    while a worker spends the rest of the time limit on the big one.
    """
    async def body() -> None:
        # No rate limit: the small robot asks as fast as it is answered.
        async with running_workstation(config(domains, concurrency=2, timeout_s=BIG_LIMIT_S, rate_per_s=1e6,
                                              rate_burst=10**6)) as ws:
            backend = ws.server.backend
            slow = await Robot.connect(ws.host, ws.port, "slow")
            fast = await Robot.connect(ws.host, ws.port, "fast")
            await fast.ask_plan()  # connections warm, workers started
            sent = time.monotonic()
            await slow.send(slow.plan_request(domain="inline", state=ITEMS, tasks=[("ponder-huge",)]))
            assert (await slow.receive()).performative is clamr.Performative.ACK_LEDGE

            async def big_answer() -> tuple[clamr.Message, float]:
                answer = await slow.receive(timeout_s=60)
                return answer, time.monotonic()

            big = asyncio.ensure_future(big_answer())
            latencies: list[float] = []
            while not big.done() or len(latencies) < 50:
                started = time.monotonic()
                _, answer = await fast.ask_plan()
                latencies.append(time.monotonic() - started)
                assert steps_of(answer) == FORKLIFT_PLAN
            answer, answered_at = big.result()
            assert failure_code(answer) == "timeout"
            assert answered_at - sent < BIG_LIMIT_S + ANSWER_SLACK_S
            latencies.sort()
            p99 = latencies[max(0, int(len(latencies) * 0.99) - 1)]
            assert p99 < SMALL_P99_S, f"p99 {p99 * 1000:.1f} ms over {len(latencies)} small requests"
            assert latencies[-1] < SMALL_MAX_S
            assert backend.inline.passed_on == 1  # the big one; the small ones were all made in the server
            assert backend.inline.longest_s < SMALL_MAX_S
            await slow.close()
            await fast.close()

    run(body(), RUN_BOUND_S)


def test_the_time_limit_still_stops_a_plan_passed_on_to_a_worker(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, timeout_s=0.5)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            started = time.monotonic()
            _, answer = await robot.ask_plan(domain="inline", state=ITEMS, tasks=[("ponder-long",)])
            assert failure_code(answer) == "timeout"
            assert time.monotonic() - started < 0.5 + 0.5 + 1.0  # limit, the worker's grace, slack
            assert ws.server.backend.inline.passed_on == 1
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN
            await robot.close()

    run(body(), RUN_BOUND_S)


@pytest.fixture
def default_recursion_limit() -> Iterator[None]:
    """Python's default depth for the server's thread (shop.lisp raises it for the process when imported)."""
    before = sys.getrecursionlimit()
    sys.setrecursionlimit(1000)
    try:
        yield
    finally:
        sys.setrecursionlimit(before)


@pytest.mark.usefixtures("default_recursion_limit")
def test_a_proof_too_deep_for_the_servers_stack_is_made_by_a_worker(domains: Path) -> None:
    async def body() -> None:
        # A budget no proof of this size reaches: only running out of stack passes it on.
        async with running_workstation(config(domains, inline_budget_ms=AMPLE_MS)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(domain="inline", state=chain(500), tasks=[("check-reach", "n0", "n500")])
            assert steps_of(answer) == [("!NOOP",)]
            assert ws.server.backend.inline.passed_on == 1
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_problem_text_too_large_to_read_within_the_budget_goes_straight_to_a_worker(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, inline_budget_ms=AMPLE_MS)) as ws:
            backend = ws.server.backend
            before = served_by_workers(ws)
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(domain="inline", state=chain(2000), tasks=[("walk", "n0")])  # ~40 KB
            assert len(steps_of(answer)) == 2000
            assert backend.inline.passed_on == 1 and backend.inline.longest_s == 0.0  # not even tried here
            assert served_by_workers(ws) == before + 1
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_with_no_budget_every_request_goes_to_a_worker(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, inline_budget_ms=0)) as ws:
            assert ws.server.backend.inline is None
            before = served_by_workers(ws)
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN
            assert served_by_workers(ws) == before + 1
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_negative_budget_is_a_setup_error() -> None:
    with pytest.raises(SetupError, match="expected --inline-ms to be 0 or more, found -1"):
        WorkstationConfig(inline_budget_ms=-1)


@pytest.mark.parametrize("task", ["(handle box1)", "(simple box1)"])
def test_a_plan_made_in_the_server_converts_exactly_as_one_from_a_worker(task: str) -> None:
    """Floats, strings, NIL and fractional costs (printout) and a plain plan (JSON line) alike."""
    text = f"(defproblem p convert () ({task}))"
    made = run_problem(DomainCache(), str(DATA / "convert.lisp"), "p", text, 10.0)
    assert made.status == "PLAN"
    sent = "\n".join(answer_lines(made))  # what a worker would write for this run
    from_worker = _compact_outcome(sent) if sent.startswith(JSON_PREFIX) else _printout_outcome("PLAN", sent)
    assert _run_outcome(made, 10.0) == from_worker
    assert [type(a) for a in _run_outcome(made, 10.0).steps[0]] == [type(a) for a in from_worker.steps[0]]


def test_the_robot_gets_the_same_plan_from_the_server_and_from_a_worker(tmp_path: Path) -> None:
    domains = make_registry(tmp_path / "domains", "convert.lisp")

    async def plans(budget_ms: float) -> list[tuple[Any, Any]]:
        async with running_workstation(config(domains, inline_budget_ms=budget_ms)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            answers = []
            for task in (("handle", "box1"), ("simple", "box1")):
                _, answer = await robot.ask_plan(domain="convert", state=[], tasks=[task])
                answers.append((answer.param("plan"), answer.param("cost")))
            inline = ws.server.backend.inline
            assert (inline.planned if inline else 0) == (2 if budget_ms else 0)
            await robot.close()
            return answers

    in_server, in_worker = run(plans(AMPLE_MS), RUN_BOUND_S), run(plans(0), RUN_BOUND_S)
    assert in_server == in_worker
    weigh, label, tag, _ = in_server[0][0]
    assert weigh[2] == 2.5 and label[2] == "fragile" and type(label[2]) is str  # a CLAMR string, not a symbol
    assert tag[2] == clamr.Symbol("nil") and tag[3] == 7 and in_server[0][1] == 4.5


def test_a_domain_file_changed_on_disk_is_read_beside_the_loop_not_in_its_budget(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, inline_budget_ms=AMPLE_MS)) as ws:
            backend = ws.server.backend
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan()
            assert backend.inline.planned == 1
            path = domains / "forklift.lisp"
            later = path.stat().st_mtime_ns + 10**9
            os.utime(path, ns=(later, later))
            before = served_by_workers(ws)
            _, answer = await robot.ask_plan()  # the server's copy is stale: a worker (which re-reads) plans
            assert steps_of(answer) == FORKLIFT_PLAN and served_by_workers(ws) == before + 1
            assert backend.inline.planned == 1 and backend.inline.passed_on == 0
            for _ in range(100):
                if backend.inline.domains.fresh(str(path.resolve())):
                    break
                await asyncio.sleep(0.02)
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN and backend.inline.planned == 2
            await robot.close()

    run(body(), RUN_BOUND_S)
