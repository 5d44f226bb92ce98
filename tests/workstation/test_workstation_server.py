"""The server over real loopback sockets, with the default (embedded) planner.

Every test starts a real workstation in this process, connects real TCP
clients and plans with our shop planner in real worker processes.
"""

from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path
from typing import Any

import psutil
import pytest
from ws_testkit import (
    FORKLIFT_PLAN,
    FORKLIFT_STATE,
    ITEMS,
    Robot,
    failure_code,
    make_registry,
    needs_sbcl,
    run,
    steps_of,
)

import clamr
from workstation import WorkstationConfig, running_workstation

#: How long one test's event loop may run before it fails instead of hanging (ws_testkit.run).
RUN_BOUND_S = 120.0


@pytest.fixture
def domains(tmp_path: Path) -> Path:
    return make_registry(tmp_path / "domains", "endless.lisp", "choices.lisp")


def config(domains: Path, **kw: Any) -> WorkstationConfig:
    kw.setdefault("concurrency", 2)
    return WorkstationConfig(domains_dir=domains, **kw)


def test_the_papers_exchange_ack_then_four_step_plan(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            ack, answer = await robot.ask_plan()
            assert ack.sender == clamr.Symbol("workstation") and ack.receiver == clamr.Symbol("robot1")
            assert answer.performative is clamr.Performative.INFORM and answer.action == clamr.PLAN
            assert answer.param("steps") == 4
            assert steps_of(answer) == FORKLIFT_PLAN
            assert answer.param("cost") == 4.0
            assert answer.param("backend") == clamr.Symbol("embedded")
            assert answer.param("elapsed-ms") > 0
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_many_robots_at_once_all_get_the_right_plan(domains: Path) -> None:
    async def one_robot(host: str, port: int, index: int) -> list[Any]:
        robot = await Robot.connect(host, port, name=f"robot{index}")
        plans = []
        for _ in range(3):
            _, answer = await robot.ask_plan()
            plans.append(steps_of(answer))
        await robot.close()
        return plans

    async def body() -> None:
        async with running_workstation(config(domains)) as ws:
            results = await asyncio.gather(*(one_robot(ws.host, ws.port, i) for i in range(8)))
            assert all(plan == FORKLIFT_PLAN for plans in results for plan in plans)
            assert ws.server.stats.served == 24 and ws.server.stats.failures == 0

    run(body(), RUN_BOUND_S)


def test_a_slow_plan_does_not_block_other_robots(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, timeout_s=5.0)) as ws:
            slow = await Robot.connect(ws.host, ws.port, "slow")
            await slow.send(slow.plan_request(domain="endless", state=ITEMS, tasks=[("search-forever",)]))
            await slow.receive()  # ACK
            fast = await Robot.connect(ws.host, ws.port, "fast")
            _, answer = await fast.ask_plan(timeout_s=4.0)
            assert steps_of(answer) == FORKLIFT_PLAN
            await slow.close()
            await fast.close()

    run(body(), RUN_BOUND_S)


def _bad(n: int, params: str) -> bytes:
    return f"(REQUEST :sender robot1 :id b{n} :action PLAN :params {params})\n".encode()


@pytest.mark.parametrize(
    ("line", "code"),
    [
        (_bad(1, "(:domain nosuch :problem p :state () :tasks ((carry)))"), "unknown-domain"),
        (_bad(2, '(:domain forklift :problem p :state ((at "robot1" node1)) :tasks ((unload a b c)))'), "bad-request"),
        (_bad(3, "(:domain forklift :problem p :state ((at robot1 node1)))"), "bad-request"),
        (_bad(4, "(:domain forklift :problem p :state (at) :tasks ((unload a b c)))"), "bad-request"),
        (_bad(5, "(:domain forklift :problem p :state () :tasks ((:eval (quit))))"), "bad-request"),
    ],
)
def test_bad_requests_get_a_failure_and_the_connection_stays_up(domains: Path, line: bytes, code: str) -> None:
    async def body() -> None:
        async with running_workstation(config(domains)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.send_raw(line)
            ack = await robot.receive()
            assert ack.performative is clamr.Performative.ACK_LEDGE
            failure = await robot.receive()
            assert failure_code(failure) == code
            assert "expected" in str(failure.param("reason"))
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN
            await robot.close()

    run(body(), RUN_BOUND_S)


@pytest.mark.parametrize(
    "line",
    [
        b"(REQUEST :sender robot1 :id x1 :action PLAN :params (:domain #.(run-program) :tasks ()))\n",
        b"(REQUEST :sender robot1 :id x2 :action PLAN :params (:domain forklift :tasks ((unload |evil sym| b c))))\n",
        b"(REQUEST :sender robot1 :id x3 :action PLAN :params (:domain forklift :tasks ((unload cl-user::x b c))))\n",
        b"this is not CLAMR\n",
    ],
)
def test_lisp_reader_tricks_never_reach_a_file(domains: Path, tmp_path: Path, line: bytes) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir=workdir, keep_files=True)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.send_raw(line)
            failure = await robot.receive()
            assert failure_code(failure) == "bad-request"
            await robot.close()
        assert not list(workdir.glob("*.lisp"))

    run(body(), RUN_BOUND_S)


async def _still_serving(robot: Robot) -> None:
    await robot.send(clamr.query_status(id=f"q-{robot.next_id()}", sender="robot1"))
    status = await robot.receive(10)
    assert status.action_name == "STATUS"


def test_an_unwritable_work_directory_is_a_clear_failure_and_the_server_stays_up(domains: Path,
                                                                                 tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir=workdir)) as ws:
            workdir.rmdir()
            workdir.write_text("a file where the work directory was")
            robot = await Robot.connect(ws.host, ws.port)
            try:
                _, answer = await robot.ask_plan(timeout_s=10)
            except TimeoutError:
                pytest.fail("expected an INFORM FAILURE, found no answer after the ACK-LEDGE")
            assert failure_code(answer) == "workdir-unwritable"
            assert f"expected to write the problem file under {workdir}" in str(answer.param("reason"))
            await _still_serving(robot)
            workdir.unlink()  # the operator fixes it: the next request is planned
            _, answer = await robot.ask_plan(timeout_s=10)
            assert steps_of(answer) == FORKLIFT_PLAN
            await robot.close()

    run(body(), RUN_BOUND_S)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (writes to it fail with ENOSPC)")
def test_a_full_disk_when_the_problem_file_is_written_is_a_clear_failure(domains: Path, tmp_path: Path) -> None:
    """The problem file's name points at /dev/full: the kernel's own "no space left"."""
    workdir = tmp_path / "work"
    workdir.mkdir()
    (workdir / "000001-robot1-robot1-1.lisp").symlink_to("/dev/full")

    async def body() -> None:
        async with running_workstation(config(domains, workdir=workdir)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(timeout_s=10)
            assert failure_code(answer) == "workdir-full"
            assert "No space left on device" in str(answer.param("reason"))
            await _still_serving(robot)
            _, answer = await robot.ask_plan(timeout_s=10)  # the next file has another name
            assert steps_of(answer) == FORKLIFT_PLAN
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_no_plan_is_a_failure_saying_so(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(state=[("at", "robot1", "node1"), ("holding", "robot1", "nothing")])
            assert failure_code(answer) == "no-plan"
            assert "no plan for (unload robot1 block1 node11)" in str(answer.param("reason"))
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_query_status_reports_counters_and_latency(domains: Path) -> None:
    async def body() -> None:
        # A budget no forklift plan overruns on a loaded machine: the counters below are exact.
        async with running_workstation(config(domains, inline_budget_ms=1000)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.ask_plan()
            await robot.ask_plan(domain="nosuch")
            await robot.send(clamr.query_status(id="q1", sender="robot1"))
            status = await robot.receive()
            assert status.action == clamr.STATUS and status.in_reply_to == clamr.Symbol("q1")
            assert status.param("backend") == clamr.Symbol("embedded")
            assert status.param("served") == 2 and status.param("failures") == 1
            assert status.param("in-flight") == 0
            assert status.param("uptime-s") > 0
            assert status.param("latency-p50-ms") > 0
            assert status.param("latency-p99-ms") >= status.param("latency-p50-ms")
            assert clamr.Symbol("forklift") in status.param("domains")
            assert status.param("in-server-plans") == 1 and status.param("passed-to-workers") == 0
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_full_queue_answers_busy_at_once(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=1, queue_limit=1, timeout_s=3.0)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            hang = dict(domain="endless", state=ITEMS, tasks=[("search-forever",)])
            first, second, third = (robot.plan_request(**hang) for _ in range(3))
            for message in (first, second, third):
                await robot.send(message)
            replies: dict[Any, list[clamr.Message]] = {}
            # Third: ACK then busy, well before the 3 s limit of the first.
            while third.id not in replies or len(replies[third.id]) < 2:
                reply = await robot.receive(timeout_s=2.5)
                replies.setdefault(reply.in_reply_to, []).append(reply)
            assert failure_code(replies[third.id][1]) == "busy"
            assert "retry" in str(replies[third.id][1].param("reason"))
            # The first two run in turn and time out.
            for _ in range(2):
                reply = await robot.receive(timeout_s=10)
                assert failure_code(reply) == "timeout"
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_a_time_limit_really_stops_the_embedded_planner(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=1, timeout_s=0.5)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(domain="endless", state=ITEMS, tasks=[("search-forever",)])
            assert failure_code(answer) == "timeout"
            # The only worker is free again (stopped or replaced): the next plan comes at once.
            _, answer = await robot.ask_plan(timeout_s=10)
            assert steps_of(answer) == FORKLIFT_PLAN
            await robot.close()

    run(body(), RUN_BOUND_S)


async def worker_busy(pid: int, timeout_s: float = 60.0) -> None:
    """Wait until worker ``pid`` is planning: it burns CPU, which a worker idle on its pipe never does.

    What is waited for is the worker's own state (its CPU time, as the kernel counts it), not a guessed delay.
    """
    process = psutil.Process(pid)

    def cpu() -> float:
        times = process.cpu_times()
        return float(times.user + times.system)

    start = cpu()
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while cpu() - start < 0.05:
        assert loop.time() < deadline, f"expected worker {pid} to start planning within {timeout_s} s"
        await asyncio.sleep(0.01)


def test_a_worker_that_dies_mid_plan_is_reported_and_replaced(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, concurrency=1, timeout_s=20.0)) as ws:
            pool = ws.server.backend.pool  # type: ignore[attr-defined]
            (pid,) = pool.pids()
            robot = await Robot.connect(ws.host, ws.port)
            await robot.send(robot.plan_request(domain="endless", state=ITEMS, tasks=[("search-forever",)]))
            await robot.receive()  # ACK: the request is on its way to the worker
            await worker_busy(pid)
            os.kill(pid, signal.SIGKILL)
            answer = await robot.receive(timeout_s=10)
            assert failure_code(answer) == "planner-crashed"
            assert "dead" in str(answer.param("reason"))
            _, answer = await robot.ask_plan(timeout_s=30)
            assert steps_of(answer) == FORKLIFT_PLAN
            assert pid not in pool.pids()
            assert not psutil.pid_exists(pid)  # killed and reaped, not a zombie
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_message_rate_is_capped_per_connection(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, rate_per_s=0.5, rate_burst=2)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            for i in range(4):
                await robot.send(clamr.query_status(id=f"q{i}", sender="robot1"))
            answers = [await robot.receive() for _ in range(4)]
            assert [a.action for a in answers[:2]] == [clamr.STATUS, clamr.STATUS]
            assert [failure_code(a) for a in answers[2:]] == ["limit", "limit"]
            assert answers[2].in_reply_to == clamr.Symbol("q2")
            other = await Robot.connect(ws.host, ws.port, "robot2")  # the cap is per connection
            await other.send(clamr.query_status(id="q9", sender="robot2"))
            assert (await other.receive()).action == clamr.STATUS
            await robot.close()
            await other.close()

    run(body(), RUN_BOUND_S)


def test_an_oversized_line_is_refused_and_the_next_one_served(domains: Path) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, max_line_bytes=2000)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            big = robot.plan_request(state=FORKLIFT_STATE + [("junk", f"j{i}") for i in range(400)])
            await robot.send(big)
            failure = await robot.receive()
            assert failure_code(failure) == "limit"
            assert "at most 2000 bytes" in str(failure.param("reason"))
            _, answer = await robot.ask_plan()
            assert steps_of(answer) == FORKLIFT_PLAN
            await robot.close()

    run(body(), RUN_BOUND_S)


def test_problem_files_are_named_after_the_request_and_kept_when_asked(domains: Path, tmp_path: Path) -> None:
    kept, cleaned = tmp_path / "kept", tmp_path / "cleaned"

    async def body() -> None:
        async with running_workstation(config(domains, workdir=kept, keep_files=True)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.ask_plan()
            await robot.close()
        async with running_workstation(config(domains, workdir=cleaned)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.ask_plan()
            await robot.close()

    run(body(), RUN_BOUND_S)
    (path,) = kept.glob("*.lisp")
    assert path.name == "000001-robot1-robot1-1.lisp"
    assert path.read_text().splitlines()[1] == "(defproblem example forklift"
    assert list(cleaned.iterdir()) == []


def test_the_temporary_work_directory_is_removed_at_close(domains: Path) -> None:
    async def body() -> Path:
        async with running_workstation(config(domains)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            await robot.ask_plan()
            await robot.close()
            workdir = ws.server.workdir
            assert workdir.is_dir()
        return workdir

    assert not run(body(), RUN_BOUND_S).exists()


def test_in_flight_requests_are_failed_at_shutdown_and_workers_reaped(domains: Path) -> None:
    async def body() -> None:
        cfg = config(domains, concurrency=1, timeout_s=30.0, shutdown_grace_s=0.5)
        ctx = running_workstation(cfg)
        ws = await ctx.__aenter__()
        pids = ws.server.backend.pool.pids()  # type: ignore[attr-defined]
        robot = await Robot.connect(ws.host, ws.port)
        await robot.send(robot.plan_request(domain="endless", state=ITEMS, tasks=[("search-forever",)]))
        await robot.receive()  # ACK
        closing = asyncio.ensure_future(ctx.__aexit__(None, None, None))
        answer = await robot.receive(timeout_s=10)
        assert failure_code(answer) == "shutting-down"
        await closing
        assert not any(psutil.pid_exists(pid) for pid in pids)
        assert psutil.Process().children(recursive=True) == []
        await robot.close()

    run(body(), RUN_BOUND_S)


def test_workers_are_recycled_after_a_number_of_requests(domains: Path) -> None:
    async def body() -> None:
        # No in-process path: every request must reach a worker for the recycling to show.
        async with running_workstation(config(domains, concurrency=1, inline_budget_ms=0)) as ws:
            pool = ws.server.backend.pool  # type: ignore[attr-defined]
            pool.max_requests_per_worker = 2
            robot = await Robot.connect(ws.host, ws.port)
            seen = set()
            for _ in range(5):
                seen.update(pool.pids())
                _, answer = await robot.ask_plan(timeout_s=30)
                assert steps_of(answer) == FORKLIFT_PLAN
            assert len(seen) >= 2 and pool.replaced >= 1
            await robot.close()
        assert psutil.Process().children(recursive=True) == []

    run(body(), RUN_BOUND_S)


@pytest.mark.parametrize("planner", ["embedded", "fork", pytest.param("sbcl", marks=needs_sbcl),
                                     pytest.param("sbcl-pool", marks=needs_sbcl)])
@pytest.mark.parametrize("task, words", [
    (("nosuch", "robot1"), "expected task 1 to be a task domain forklift defines "
                           "(compound tasks: goto, load, unload; primitive: !move, !pickup, !putdown), found nosuch"),
    (("unload", "robot1", "block1"),
     "expected task 1 (unload) to have 3 arguments as domain forklift defines it, found 2"),
    ((":ordered", ("goto", "robot1", "node6"), ("!move", "robot1")),
     "expected task 1 (!move) to have 3 arguments as domain forklift defines it, found 1"),
])
def test_a_task_the_domain_cannot_mean_is_a_bad_request_from_every_backend(
        domains: Path, planner: str, task: tuple[Any, ...], words: str) -> None:
    async def body() -> None:
        async with running_workstation(config(domains, planner=planner, keep_files=True)) as ws:
            robot = await Robot.connect(ws.host, ws.port)
            _, answer = await robot.ask_plan(tasks=[task], timeout_s=60)
            assert failure_code(answer) == "bad-request", clamr.encode_text(answer)
            assert words in str(answer.param("reason"))
            assert list(ws.server.workdir.glob("*.lisp")) == []  # refused before any problem file or planner
            _, answer = await robot.ask_plan(timeout_s=60)
            assert steps_of(answer) == FORKLIFT_PLAN
            assert ws.server.stats.failure_reasons == {"bad-request": 1}
            await robot.close()

    run(body(), RUN_BOUND_S)
