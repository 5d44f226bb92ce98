"""Where one forklift request's time goes inside a workstation process, stage by stage (issue 25).

Runs the stages the plan pipeline runs for one embedded forklift request,
each on its own in a loop in this process (no sockets, no event loop, no
other connections), and prints the median time of each over ``--rounds``
rounds of ``--repeat`` calls. The sum is the server's CPU cost per request
without the socket system calls and the event loop's own work; the load
benchmark (``workstation_load.py``) measures those, with real robots.

    python benchmarks/workstation_request_path.py
    python benchmarks/workstation_request_path.py --repeat 2000 --rounds 7
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import clamr  # noqa: E402
import shop  # noqa: E402
from workstation.answers import RecentAnswers, fingerprint  # noqa: E402
from workstation.backends.direct_problem import problem_of  # noqa: E402
from workstation.backends.shop_run import DomainCache, run_problem  # noqa: E402
from workstation.problem import render_problem, write_problem  # noqa: E402
from workstation.registry import DomainRegistry  # noqa: E402
from workstation.shared_answers import SharedAnswers, create_store  # noqa: E402
from workstation.wire import plan_request_of, plan_to_wire  # noqa: E402

FORKLIFT = dict(domain="forklift", problem="example",
                state=[("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
                       ("at", "robot1", "node1")],
                tasks=[("unload", "robot1", "block1", "node11")])


def timed(fn: Callable[[], Any], repeat: int, rounds: int) -> float:
    """Median microseconds per call of ``fn`` over ``rounds`` rounds of ``repeat`` calls."""
    per = []
    for _ in range(rounds):
        started = time.perf_counter()
        for _ in range(repeat):
            fn()
        per.append((time.perf_counter() - started) * 1e6 / repeat)
    return statistics.median(per)


#: Requests per event-loop pass assumed for the shared store's stage (about what one of two processes
#: handles per pass with 100 robots).
PER_PASS = 8


def shared_store_us(workdir: Path, line: bytes, repeat: int, rounds: int) -> tuple[float, float]:
    """CPU microseconds per new request the shared answer store costs (``--processes``): now, and as before.

    Now: a ``SELECT`` per request, each answer written at once (the lock free, tried without waiting), in
    passes of :data:`PER_PASS` requests. Before (issue 25's start): the same ``SELECT`` and a blocking write.
    """
    path = workdir / "answers.sqlite"
    create_store(path)
    store = SharedAnswers(path, 10_000, 600.0)
    counter = iter(range(10**9))

    async def now(passes: int) -> None:
        for _ in range(passes):
            for _ in range(PER_PASS):
                key = ("robot1", f"n{next(counter)}")
                store.get(key)
                await store.put_first_soon(key, b"0123456789abcdef", line)
            await asyncio.sleep(0)

    async def before(passes: int) -> None:  # the same passes, with the start's SELECT and blocking write
        for _ in range(passes):
            for _ in range(PER_PASS):
                key = ("robot1", f"b{next(counter)}")
                store._db.execute("SELECT fp, line, at FROM answers WHERE sender = ? AND id = ?", key).fetchone()
                store.put_first(key, b"0123456789abcdef", line)
            await asyncio.sleep(0)

    passes = max(1, repeat // PER_PASS)
    try:
        per_now, per_before = [], []
        for _ in range(rounds):  # CPU time, the two alternating: what the store costs a server process
            started = time.process_time()
            asyncio.run(now(passes))
            per_now.append((time.process_time() - started) * 1e6 / (passes * PER_PASS))
            started = time.process_time()
            asyncio.run(before(passes))
            per_before.append((time.process_time() - started) * 1e6 / (passes * PER_PASS))
        return statistics.median(per_now), statistics.median(per_before)
    finally:
        store.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    registry = DomainRegistry(REPO / "shop" / "domains")
    entry = registry.lookup("forklift")
    domains = DomainCache()
    domains.get(str(entry.path))
    request = clamr.request_plan(id="r1-1", sender="robot1", receiver="workstation", **FORKLIFT)  # type: ignore[arg-type]
    line = clamr.encode(request)
    message = clamr.decode(line)
    assert isinstance(message, clamr.Message)
    plan_request = entry.admit(plan_request_of(message.params))
    text = render_problem(plan_request)
    run = run_problem(domains, str(entry.path), plan_request.problem, text, 5.0)
    assert run.plan is not None
    steps = run.plan.full_steps
    reply = clamr.inform_plan(message, plan_to_wire(steps), id="ws-2", sender="workstation", cost=4.0,
                              backend="embedded", elapsed_ms=1.234)
    parsed = problem_of(plan_request)
    library = domains.current(str(entry.path))
    answers = RecentAnswers()
    counter = iter(range(10**9))

    def idempotency() -> None:
        key = ("robot1", f"r{next(counter)}")
        claim = answers.claim(key, fingerprint(text))
        answers.settle(claim, reply, True)

    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)

        def file_round_trip() -> None:
            write_problem(plan_request, workdir, "000001-robot1-r1-1", text).unlink()

        stages: list[tuple[str, Callable[[], Any]]] = [
            ("decode the request line", lambda: clamr.decode(line)),
            ("validate (plan_request_of, admit)", lambda: entry.admit(plan_request_of(message.params))),
            ("render the problem text", lambda: render_problem(plan_request)),
            ("write and delete the problem file", file_round_trip),
            ("the planner's problem, built from the request (problem_of)", lambda: problem_of(plan_request)),
            ("plan in the server (run_problem given that problem)",
             lambda: run_problem(domains, str(entry.path), plan_request.problem, text, 5.0,
                                 parsed=parsed, library=library)),
            ("ACK: build and encode", lambda: clamr.encode(clamr.acknowledge(message, id="ws-1",
                                                                             sender="workstation"))),
            ("answer: plan_to_wire + inform_plan", lambda: clamr.inform_plan(
                message, plan_to_wire(steps), id="ws-2", sender="workstation", cost=4.0, backend="embedded",
                elapsed_ms=1.234)),
            ("answer: encode", lambda: clamr.encode(reply)),
            ("idempotency (fingerprint, claim, settle)", idempotency),
        ]
        print(f"one forklift request's stages, median of {args.rounds} rounds x {args.repeat} calls:")
        total = 0.0
        for name, fn in stages:
            us = timed(fn, args.repeat, args.rounds)
            total += us
            print(f"  {name:<58} {us:8.1f} us")
        print(f"  {'sum':<58} {total:8.1f} us")
        before = timed(lambda: shop.read_problems(text), args.repeat, args.rounds)
        print(f"  (not in the sum: reading the problem text back instead, as before, read_problems {before:.1f} us)")
        shared_now, shared_before = shared_store_us(workdir, clamr.encode(reply), args.repeat, args.rounds)
        print(f"  (only with --processes: the shared answer store, {PER_PASS} new requests a loop pass, "
              f"{shared_now:.1f} us of CPU a request; a blocking write each, as before, "
              f"{shared_before:.1f} us)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
