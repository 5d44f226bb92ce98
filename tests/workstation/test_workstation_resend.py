"""A request asked again (same :sender and :id) is answered without planning again.

Real server, real sockets, real worker processes, real problem files
(``keep_files``: every planning run leaves its file behind, so counting the
files counts the runs). Each test also reads the planners' own counters.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest
from ws_testkit import (
    FORKLIFT_PLAN,
    FORKLIFT_STATE,
    FORKLIFT_TASKS,
    ITEMS,
    Robot,
    failure_code,
    make_registry,
    run,
    steps_of,
)

import clamr
from workstation import WorkstationConfig, running_workstation
from workstation.answers import RecentAnswers, fingerprint
from workstation.cli import build_parser, config_from_args
from workstation.errors import SetupError

#: How long one test's event loop may run before it fails instead of hanging (ws_testkit.run).
RUN_BOUND_S = 120.0


@pytest.fixture
def domains(tmp_path: Path) -> Path:
    return make_registry(tmp_path / "domains", "inline.lisp")


def config(domains: Path, workdir: Path, **kw: Any) -> WorkstationConfig:
    kw.setdefault("concurrency", 2)
    kw.setdefault("inline_budget_ms", 1000.0)  # small plans are made in the server however loaded the machine
    return WorkstationConfig(domains_dir=domains, workdir=workdir, keep_files=True, **kw)


def request(sender: str | None, request_id: str, state: Any = FORKLIFT_STATE) -> clamr.Message:
    return clamr.request_plan(domain="forklift", problem="example", state=state, tasks=FORKLIFT_TASKS,
                              id=request_id, sender=sender, receiver="workstation")


def problem_files(workdir: Path) -> list[Path]:
    return sorted(workdir.glob("*.lisp"))


def planner_runs(ws: Any) -> int:
    backend = ws.server.backend
    return backend.inline.planned + sum(w.served for w in backend.pool._all)  # noqa: SLF001


async def ask_on_a_new_connection(ws: Any, request: clamr.Message) -> clamr.Message:
    robot = await Robot.connect(ws.host, ws.port, str(request.sender))
    await robot.send(request)
    ack = await robot.receive()
    assert ack.performative is clamr.Performative.ACK_LEDGE and ack.in_reply_to == request.id
    answer = await robot.receive()
    await robot.close()
    return answer


def test_a_request_asked_again_on_a_new_connection_gets_the_identical_reply_without_planning(
        domains: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir)) as ws:
            asked = request("robot1", "r1-1")
            first = await ask_on_a_new_connection(ws, asked)
            assert steps_of(first) == FORKLIFT_PLAN
            runs, files = planner_runs(ws), problem_files(workdir)
            assert len(files) == 1
            again = await ask_on_a_new_connection(ws, asked)
            assert clamr.encode_text(again) == clamr.encode_text(first)  # byte for byte, :id and :elapsed-ms too
            assert planner_runs(ws) == runs and problem_files(workdir) == files
            status = ws.server.status()
            assert status["answers-repeated"] == 1 and status["answers-kept"] == 1

    run(body(), RUN_BOUND_S)


def test_a_request_asked_again_while_it_is_planned_joins_the_first(domains: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir, inline_budget_ms=5.0, timeout_s=60)) as ws:
            # A proof of 10^7 combinations: seconds in a worker, long after the second copy arrives.
            runs = planner_runs(ws)
            lost = await Robot.connect(ws.host, ws.port, "robot1")
            asked = lost.plan_request(domain="inline", state=ITEMS, tasks=[("ponder-long",)])
            await lost.send(asked)
            assert (await lost.receive()).performative is clamr.Performative.ACK_LEDGE
            await lost.close()  # the link is lost before the answer
            answer = await ask_on_a_new_connection(ws, asked)
            assert steps_of(answer) == [("!NOOP",)]
            assert len(problem_files(workdir)) == 1
            assert ws.server.backend.inline.passed_on == 1 and planner_runs(ws) == runs + 1  # one worker run
            assert ws.server.status()["answers-joined"] == 1

    run(body(), RUN_BOUND_S)


def test_the_same_id_for_a_different_request_is_a_duplicate_id_failure(domains: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir)) as ws:
            assert steps_of(await ask_on_a_new_connection(ws, request("robot1", "r1-1"))) == FORKLIFT_PLAN
            elsewhere = [("at", "robot1", "node2")]
            answer = await ask_on_a_new_connection(ws, request("robot1", "r1-1", elsewhere))
            assert failure_code(answer) == "duplicate-id"
            assert "r1-1" in str(answer.param("reason"))
            assert len(problem_files(workdir)) == 1
            # Another robot may use the same id: it is another request.
            answer = await ask_on_a_new_connection(ws, request("robot2", "r1-1", elsewhere))
            assert failure_code(answer) == "no-plan"
            assert len(problem_files(workdir)) == 2
            assert ws.server.status()["duplicate-ids"] == 1

    run(body(), RUN_BOUND_S)


def test_without_a_sender_nothing_is_kept_and_every_copy_is_planned(domains: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir)) as ws:
            anonymous = request(None, "anon-1")
            for _ in range(2):
                assert steps_of(await ask_on_a_new_connection(ws, anonymous)) == FORKLIFT_PLAN
            assert len(problem_files(workdir)) == 2

    run(body(), RUN_BOUND_S)


def test_a_transient_failure_is_not_kept_so_asking_again_plans_again(domains: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir)) as ws:
            asked = request("robot1", "r1-1")
            workdir.rmdir()
            workdir.write_text("a file where the work directory was")
            assert failure_code(await ask_on_a_new_connection(ws, asked)) == "workdir-unwritable"
            workdir.unlink()
            assert steps_of(await ask_on_a_new_connection(ws, asked)) == FORKLIFT_PLAN
            assert len(problem_files(workdir)) == 1

    run(body(), RUN_BOUND_S)


def test_an_answer_beyond_the_count_limit_is_forgotten_and_planned_again(domains: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "work"

    async def body() -> None:
        async with running_workstation(config(domains, workdir, answer_cache_count=1)) as ws:
            first, second = request("robot1", "r1-1"), request("robot1", "r1-2")
            for asked in (first, second, second, first):
                assert steps_of(await ask_on_a_new_connection(ws, asked)) == FORKLIFT_PLAN
            # first, second (kept; first forgotten), second again (repeated), first (planned again)
            assert len(problem_files(workdir)) == 3
            assert ws.server.status()["answers-repeated"] == 1

    run(body(), RUN_BOUND_S)


def test_the_cache_is_bounded_by_count_bytes_and_age() -> None:
    async def body() -> None:
        now = [0.0]
        answers = RecentAnswers(max_answers=3, max_bytes=3000, max_age_s=60.0, clock=lambda: now[0])
        reply = clamr.inform_failure("x", reason="no-plan: none")

        def answer(sender: str, reason: str = "none") -> None:
            claim = answers.claim((sender, "1"), fingerprint(sender))
            assert claim.kind == "new"
            answers.settle(claim, clamr.inform_failure("r1", reason=f"no-plan: {reason}"), keep=True)

        for name in "abcd":
            answer(name)
        assert len(answers) == 3 and answers.claim(("a", "1"), fingerprint("a")).kind == "new"  # a was the oldest
        again = answers.claim(("d", "1"), fingerprint("d"))
        assert again.kind == "answered" and again.reply == clamr.inform_failure("r1", reason="no-plan: none")
        answer("big", "x" * 2400)  # together over 3000 bytes: the oldest go until it fits
        assert len(answers) == 1 and 2400 < answers.bytes <= 3000
        now[0] = 61.0
        assert answers.claim(("big", "1"), fingerprint("big")).kind == "new" and len(answers) == 0
        claim = answers.claim(("e", "1"), fingerprint("e"))
        reply = clamr.inform_failure("r1", reason="busy: later")
        answers.settle(claim, reply, keep=False)
        assert len(answers) == 0 and claim.pending.result() is reply

    asyncio.run(body())


def test_the_cache_flags_have_defaults_and_sizes() -> None:
    defaults = config_from_args(build_parser().parse_args([]))
    assert (defaults.answer_cache_count, defaults.answer_cache_bytes, defaults.answer_cache_age_s) == (
        10_000, 64 * 1024 * 1024, 600.0)
    args = build_parser().parse_args(["--answer-cache", "5", "--answer-cache-bytes", "512K",
                                      "--answer-cache-age", "30"])
    cfg = config_from_args(args)
    assert (cfg.answer_cache_count, cfg.answer_cache_bytes, cfg.answer_cache_age_s) == (5, 512 * 1024, 30.0)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--answer-cache-bytes", "lots"])
    with pytest.raises(SetupError, match="0 or more"):
        WorkstationConfig(answer_cache_count=-1)
