"""Soak test of the workstation: its concurrency limit, for a bounded time, with links dropped at random.

Starts ``python -m workstation --planner embedded`` (a real child process)
and keeps every planner slot busy: ``--clients`` robots (twice the slots by
default) send plan requests back to back, a mix of the forklift request
(planned in the server) and a 300-step walk (too long for the in-server
budget: planned in a worker). With probability ``--drop`` a robot drops its
connection right after sending, or right after the ACK-LEDGE, and then either
asks again with the same id on a new connection (the workstation must answer
from its recent answers, or join the run in progress) or walks away (the
answer has nowhere to go). Every answer is checked.

Before the soak (after a warm-up) and after it (once the server is idle
again) it prints the server's open file descriptors, its child processes,
the resident memory of the server and of its workers, and the files left in
its work directory. The goal is flat: nothing leaks per request or per
dropped link. The recent-answer cache grows by design up to its bounds, so
the server runs with a small one (``--answer-cache``, full after the
warm-up); its size is printed beside the rest.

    python benchmarks/workstation_soak.py                  # 60 s
    python benchmarks/workstation_soak.py --duration 20 --drop 0.3
"""

from __future__ import annotations

import argparse
import asyncio
import random
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import psutil  # noqa: E402

import clamr  # noqa: E402
from workstation import start_workstation_process  # noqa: E402

FORKLIFT = dict(domain="forklift", problem="example",
                state=[("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
                       ("at", "robot1", "node1")],
                tasks=[("unload", "robot1", "block1", "node11")])
WALK_STEPS = 300
WALK = dict(domain="soak", problem="walk", state=[("next", f"n{i}", f"n{i + 1}") for i in range(WALK_STEPS)],
            tasks=[("walk", "n0")])
SOAK_DOMAIN = """(defdomain soak
  ((:operator (!step ?x ?y) () () ((visited ?y)))
   (:method (walk ?x) ((next ?x ?y)) ((!step ?x ?y) (walk ?y)) () ())))
"""


@dataclass
class Tally:
    sent: int = 0
    answered: int = 0
    dropped: int = 0
    resent: int = 0
    abandoned: int = 0
    wrong: int = 0
    failures: Counter[str] = field(default_factory=Counter)


class Link:
    """A robot's connection: raw lines over a real socket."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def open(cls, host: str, port: int) -> Link:
        reader, writer = await asyncio.open_connection(host, port, limit=8 * 1024 * 1024)
        return cls(reader, writer)

    async def send(self, message: clamr.Message) -> None:
        self.writer.write(clamr.encode(message))
        await self.writer.drain()

    async def receive(self) -> clamr.Message:
        line = await asyncio.wait_for(self.reader.readline(), 120)
        if not line:
            raise ConnectionError("the workstation closed the connection")
        message = clamr.decode(line)
        assert isinstance(message, clamr.Message)
        return message

    def drop(self) -> None:
        self.writer.transport.abort()

    async def close(self) -> None:
        self.writer.close()
        try:
            await self.writer.wait_closed()
        except ConnectionError:
            pass


def check(answer: clamr.Message, kind: str, tally: Tally) -> None:
    if answer.is_failure:
        tally.failures[str(answer.param("code"))] += 1
        return
    steps = clamr.plan_steps(answer) or []
    expected = 4 if kind == "forklift" else WALK_STEPS
    if len(steps) != expected:
        tally.wrong += 1
    tally.answered += 1


async def ask(link: Link, request: clamr.Message, kind: str, tally: Tally) -> None:
    await link.send(request)
    ack = await link.receive()
    if ack.performative is not clamr.Performative.ACK_LEDGE:  # refused at once (busy, limit)
        check(ack, kind, tally)
        return
    check(await link.receive(), kind, tally)


async def robot(index: int, run: str, host: str, port: int, until: float, drop: float, tally: Tally) -> None:
    rng = random.Random(f"{run}-{index}")
    name = f"{run}{index}"
    link = await Link.open(host, port)
    n = 0
    while time.monotonic() < until:
        n += 1
        kind = "walk" if rng.random() < 0.3 else "forklift"
        request = clamr.request_plan(**(WALK if kind == "walk" else FORKLIFT), id=f"{name}-{n}",  # type: ignore[arg-type]
                                     sender=name, receiver="workstation")
        tally.sent += 1
        if rng.random() >= drop:
            await ask(link, request, kind, tally)
            continue
        tally.dropped += 1
        await link.send(request)
        if rng.random() < 0.5:
            await link.receive()  # the ACK-LEDGE: dropped while it plans
        link.drop()
        link = await Link.open(host, port)
        if rng.random() < 0.5:
            tally.abandoned += 1
            continue
        tally.resent += 1
        await ask(link, request, kind, tally)
    await link.close()


async def status(host: str, port: int) -> dict[str, Any]:
    link = await Link.open(host, port)
    await link.send(clamr.query_status(id="soak-status", sender="soak"))
    reply = await link.receive()
    await link.close()
    return {str(k): v for k, v in reply.params.items()}


async def wait_idle(host: str, port: int) -> dict[str, Any]:
    """Until nothing is planned or queued and only our status connection is open."""
    while True:
        current = await status(host, port)
        if current["in-flight"] == 0 and current["queued"] == 0 and current["connections"] <= 1:
            return current
        await asyncio.sleep(0.2)


def measure(pid: int, workdir: Path, current: dict[str, Any]) -> dict[str, float]:
    server = psutil.Process(pid)
    children = server.children(recursive=True)
    return {
        "open fds (server)": server.num_fds(),
        "child processes": len(children),
        "RSS server MiB": server.memory_info().rss / 2**20,
        "RSS workers MiB": sum(c.memory_info().rss for c in children) / 2**20,
        "files in workdir": len(list(workdir.iterdir())),
        "answers kept": current["answers-kept"],
        "answers kept KiB": current["answers-kept-bytes"] / 1024,
    }


async def drive(run: str, host: str, port: int, clients: int, seconds: float, drop: float, tally: Tally) -> None:
    """``clients`` robots named ``<run><n>`` (so no two runs share a request id) until ``seconds`` pass."""
    until = time.monotonic() + seconds
    await asyncio.gather(*(robot(i, run, host, port, until, drop, tally) for i in range(1, clients + 1)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of soak (default 60)")
    ap.add_argument("--warmup", type=float, default=10.0,
                    help="seconds of traffic before the first figures (default 10)")
    ap.add_argument("--concurrency", type=int, default=2, help="the server's planner slots (default 2)")
    ap.add_argument("--clients", type=int, default=0, help="robots at once (default: twice the slots)")
    ap.add_argument("--drop", type=float, default=0.2, help="share of requests whose link is dropped (default 0.2)")
    ap.add_argument("--answer-cache", type=int, default=500,
                    help="the server's --answer-cache (default 500: full after the warm-up, so flat means no leak)")
    args = ap.parse_args(argv)
    clients = args.clients or 2 * args.concurrency
    with tempfile.TemporaryDirectory(prefix="soak-") as tmp:
        domains, workdir = Path(tmp) / "domains", Path(tmp) / "work"
        domains.mkdir()
        workdir.mkdir()
        (domains / "forklift.lisp").write_text((REPO / "shop" / "domains" / "forklift.lisp").read_text())
        (domains / "soak.lisp").write_text(SOAK_DOMAIN)
        server_args = ["--planner", "embedded", "--concurrency", str(args.concurrency), "--domains", str(domains),
                       "--workdir", str(workdir), "--quiet", "--rate", "100000", "--burst", "100000",
                       "--answer-cache", str(args.answer_cache), "--max-connections-per-host", "0"]
        with start_workstation_process(server_args) as ws:
            pid = ws.process.pid
            warm = Tally()
            asyncio.run(drive("warm", ws.host, ws.port, clients, args.warmup, args.drop, warm))
            before = measure(pid, workdir, asyncio.run(wait_idle(ws.host, ws.port)))
            tally = Tally()
            started = time.monotonic()
            asyncio.run(drive("soak", ws.host, ws.port, clients, args.duration, args.drop, tally))
            elapsed = time.monotonic() - started
            final = asyncio.run(wait_idle(ws.host, ws.port))
            after = measure(pid, workdir, final)
    print(f"workstation soak: embedded, {args.concurrency} planner slots, {clients} robots, "
          f"{args.duration:g} s (+{args.warmup:g} s warm-up), drop {args.drop:g}")
    print(f"{'':22s} {'before':>10s} {'after':>10s}")
    for key in before:
        print(f"{key:22s} {before[key]:10.1f} {after[key]:10.1f}")
    print()
    print(f"requests {tally.sent} in {elapsed:.1f} s ({tally.sent / elapsed:.0f}/s): answered {tally.answered}, "
          f"links dropped {tally.dropped} (asked again {tally.resent}, walked away {tally.abandoned}), "
          f"wrong plans {tally.wrong}, failures {dict(tally.failures) or 0}")
    print(f"server: answers repeated {final['answers-repeated']}, joined {final['answers-joined']}, "
          f"in-server plans {final['in-server-plans']}, passed to workers {final['passed-to-workers']}, "
          f"longest in-server hold {final['in-server-longest-ms']} ms")
    return 1 if tally.wrong or tally.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
