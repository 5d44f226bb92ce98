"""Is the workstation still there for everyone while one peer is hostile? Two measurements on a real server.

1. **STATUS during hostile Lisp.** A domain whose Lisp runs for seconds
   inside one builtin (``equal`` on two lists that double with every level)
   is kept planning in every slot (each request is sent again when
   answered), while an observer on another connection asks QUERY STATUS
   ``--status`` times; the same observer is measured with no hostile load
   first, in the same run (the peer). Goal: p99 under 50 ms while the
   hostile forms run.
2. **A flood from one sender.** One sender sends 34 exponential searches
   (the ``endless`` domain) over 3 connections at once, filling its share of
   the slots and the queue; then another robot asks for the forklift plan
   ``--plans`` times, one after the other. Goal: every one planned (never
   ``busy``), p99 under 1 s. Then the flooding connections close, and the
   time until every slot is free and the queue empty is printed (goal: 1 s).

    python benchmarks/workstation_fairness.py
    python benchmarks/workstation_fairness.py --status 400 --plans 40
"""

from __future__ import annotations

import argparse
import asyncio
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import clamr  # noqa: E402
from workstation import start_workstation_process  # noqa: E402
from workstation.stats import percentile  # noqa: E402

FORKLIFT: dict[str, Any] = dict(
    domain="forklift", problem="example",
    state=[("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
           ("at", "robot1", "node1")],
    tasks=[("unload", "robot1", "block1", "node11")])
HOSTILE_DOMAIN = REPO / "tests" / "workstation" / "data" / "hostile.lisp"  # equal over 2^N paths in one call
ENDLESS = REPO / "tests" / "workstation" / "data" / "endless.lisp"


class Peer:
    """One CLAMR connection of the benchmark (asyncio streams)."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, name: str) -> None:
        self.reader, self.writer, self.name = reader, writer, name
        self.count = 0

    @classmethod
    async def open(cls, host: str, port: int, name: str) -> Peer:
        reader, writer = await asyncio.open_connection(host, port, limit=8 * 1024 * 1024)
        return cls(reader, writer, name)

    def next_id(self) -> str:
        self.count += 1
        return f"{self.name}-{self.count}"

    async def send(self, message: clamr.AnyMessage) -> None:
        self.writer.write(clamr.encode(message))
        await self.writer.drain()

    async def receive(self) -> clamr.Message:
        line = await asyncio.wait_for(self.reader.readline(), 120)
        if not line:
            raise ConnectionError(f"{self.name}: the workstation closed the connection")
        message = clamr.decode(line)
        assert isinstance(message, clamr.Message)
        return message

    async def final(self, request_id: str) -> clamr.Message:
        while True:
            message = await self.receive()
            if str(message.in_reply_to) == request_id and message.performative is not clamr.Performative.ACK_LEDGE:
                return message

    async def status(self) -> tuple[float, clamr.Message]:
        query = clamr.query_status(id=self.next_id(), sender=self.name)
        started = time.perf_counter()
        await self.send(query)
        reply = await self.final(str(query.id))
        return (time.perf_counter() - started) * 1000.0, reply

    def close(self) -> None:
        self.writer.close()


async def status_latencies(observer: Peer, count: int, interval_s: float) -> list[float]:
    figures = []
    for _ in range(count):
        ms, _ = await observer.status()
        figures.append(ms)
        await asyncio.sleep(interval_s)
    return figures


async def keep_hostile(host: str, port: int, depth: int, stop: asyncio.Event, sent: list[int], index: int) -> None:
    """One hostile robot (a sender of its own, so each can hold a slot) keeping one hostile request in flight."""
    peer = await Peer.open(host, port, f"hostile{index}")
    try:
        while not stop.is_set():
            request = clamr.request_plan(domain="hostile", problem="p", state=[], tasks=[("spin", depth)],
                                         id=peer.next_id(), sender=peer.name, receiver="workstation")
            await peer.send(request)
            sent[index] += 1
            await peer.final(str(request.id))
    finally:
        peer.close()


def summary(figures: list[float]) -> str:
    ordered = sorted(figures)
    return (f"p50 {statistics.median(ordered):7.2f} ms   p99 {percentile(ordered, 0.99):8.2f} ms   "
            f"max {ordered[-1]:8.2f} ms")


async def hostile_part(args: argparse.Namespace, domains: Path) -> None:
    with start_workstation_process(["--domains", str(domains), "--timeout", str(args.timeout), "--quiet",
                                    "--concurrency", str(args.concurrency)]) as ws:
        observer = await Peer.open(ws.host, ws.port, "observer")
        await status_latencies(observer, 20, 0.0)  # warm-up
        quiet = await status_latencies(observer, args.status, args.interval)
        stop, sent = asyncio.Event(), [0] * args.concurrency
        hostile = [asyncio.ensure_future(keep_hostile(ws.host, ws.port, args.depth, stop, sent, i))
                   for i in range(args.concurrency)]
        while True:  # measure only once every slot is planning a hostile form
            _, reply = await observer.status()
            if reply.param("in-flight") == args.concurrency:
                break
            await asyncio.sleep(0.05)
        loaded = await status_latencies(observer, args.status, args.interval)
        _, reply = await observer.status()
        stop.set()
        for task in hostile:
            task.cancel()
        await asyncio.gather(*hostile, return_exceptions=True)
        observer.close()
        print(f"1. STATUS on another connection ({args.status} each, every {args.interval * 1000:.0f} ms; "
              f"hostile depth {args.depth}, --timeout {args.timeout:g}, {args.concurrency} slots)")
        print(f"   no hostile load        {summary(quiet)}")
        print(f"   hostile Lisp in slots  {summary(loaded)}   "
              f"(p99 ratio {percentile(sorted(loaded), 0.99) / max(1e-9, percentile(sorted(quiet), 0.99)):.2f}; "
              f"{sum(sent)} hostile requests sent, in-server plans {reply.param('in-server-plans')}, "
              f"longest in-server attempt {reply.param('in-server-longest-ms')} ms)")
        p99 = percentile(sorted(loaded), 0.99)
        print(f"   goal p99 < 50 ms: {'met' if p99 < 50 else 'NOT met'}")


async def forklift_plans(robot: Peer, count: int) -> tuple[list[float], int]:
    """``count`` forklift plans one after the other: their latencies (ms) and how many were refused."""
    latencies, refused = [], 0
    for _ in range(count):
        request = clamr.request_plan(id=robot.next_id(), sender=robot.name, receiver="workstation", **FORKLIFT)
        started = time.perf_counter()
        await robot.send(request)
        answer = await robot.final(str(request.id))
        latencies.append((time.perf_counter() - started) * 1000.0)
        if answer.is_failure:
            refused += 1
    return latencies, refused


async def flood_part(args: argparse.Namespace, domains: Path) -> None:
    with start_workstation_process(["--domains", str(domains), "--quiet", "--timeout", "30"]) as ws:
        robot2 = await Peer.open(ws.host, ws.port, "robot2")
        await forklift_plans(robot2, 5)  # warm-up
        quiet, _ = await forklift_plans(robot2, args.plans)  # the peer: the same robot with no flood
        flooders = [await Peer.open(ws.host, ws.port, "flooder") for _ in range(3)]
        for i in range(34):
            peer = flooders[i % 3]
            await peer.send(clamr.request_plan(domain="endless", problem="p", state=[("item", x) for x in "abcdefghij"],
                                               tasks=[("search-forever",)], id=f"flood-{i}", sender="flooder",
                                               receiver="workstation"))
        observer = await Peer.open(ws.host, ws.port, "observer")
        while True:  # the flood has arrived: every request is running, queued or refused
            _, reply = await observer.status()
            if reply.param("in-flight") + reply.param("queued") + reply.param("failures") >= 34 or \
                    reply.param("queued") >= 32:
                break
            await asyncio.sleep(0.05)
        slots, queued = reply.param("in-flight"), reply.param("queued")
        latencies, refused = await forklift_plans(robot2, args.plans)
        _, during = await observer.status()
        for peer in flooders:
            peer.close()
        closed = time.perf_counter()
        while True:
            _, reply = await observer.status()
            if reply.param("in-flight") == 0 and reply.param("queued") == 0:
                break
            await asyncio.sleep(0.01)
        freed_ms = (time.perf_counter() - closed) * 1000.0
        robot2.close()
        observer.close()
        print(f"2. forklift plans from robot2 during a flood of 34 endless searches from one sender over 3 "
              f"connections ({slots} slots held by the flood, {queued} of its requests queued, "
              f"{during.param('failures')} refused busy)")
        print(f"   no flood (peer)  {summary(quiet)}")
        print(f"   during the flood {summary(latencies)}   refused: {refused}   "
              f"(p99 ratio {percentile(sorted(latencies), 0.99) / max(1e-9, percentile(sorted(quiet), 0.99)):.2f})")
        p99 = percentile(sorted(latencies), 0.99)
        print(f"   goal p99 < 1000 ms and none refused: {'met' if p99 < 1000 and refused == 0 else 'NOT met'}")
        print(f"   flood connections closed -> every slot free and the queue empty after {freed_ms:.0f} ms "
              f"(goal 1000 ms; {reply.param('dropped')} requests dropped)")


async def main(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory(prefix="fairness-") as folder:
        domains = Path(folder) / "domains"
        domains.mkdir()
        shutil.copy(REPO / "shop" / "domains" / "forklift.lisp", domains / "forklift.lisp")
        shutil.copy(ENDLESS, domains / "endless.lisp")
        shutil.copy(HOSTILE_DOMAIN, domains / "hostile.lisp")
        print(f"options: {' '.join(sys.argv[1:]) or '(defaults)'}")
        if not args.skip_hostile:
            await hostile_part(args, domains)
        if not args.skip_flood:
            await flood_part(args, domains)


def parse() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--status", type=int, default=200, help="STATUS requests measured per condition (default 200)")
    p.add_argument("--interval", type=float, default=0.025, help="seconds between two STATUS (default 0.025)")
    p.add_argument("--depth", type=int, default=24, help="levels of the hostile lists (default 24: 2^24 steps)")
    p.add_argument("--timeout", type=float, default=5.0, help="the server's --timeout in part 1 (default 5)")
    p.add_argument("--concurrency", type=int, default=2, help="planner slots in part 1 (default 2)")
    p.add_argument("--plans", type=int, default=20, help="forklift plans asked during the flood (default 20)")
    p.add_argument("--skip-hostile", action="store_true")
    p.add_argument("--skip-flood", action="store_true")
    return p.parse_args()


if __name__ == "__main__":
    asyncio.run(main(parse()))
