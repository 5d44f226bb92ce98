"""Small plans beside a huge proof: does one robot's hard problem hold up another's forklift requests?

Issue 11's soundness goal, measured on a real ``python -m workstation`` child
over loopback: while one robot asks for a plan whose method precondition tries
10^6 (``ponder``) or 10^7 (``ponder-long``) combinations of facts before it
fails, with no search node in between, another robot sends the paper's
forklift request back to back. The in-server attempt of the big problem must
stop itself at its budget (the prover's own countdown) and go to a worker, so
the small requests keep their latency. Each round prints the small requests'
p50, p99 and max while the big one was in flight, and when the big answer came
(its time limit plus a little, for ``ponder-long``); the summary gives the
medians over the rounds.

    python benchmarks/workstation_big_proof.py                   # 5 rounds of ponder
    python benchmarks/workstation_big_proof.py --task ponder-long --limit 3 --rounds 3

Goal: small-request p99 under 50 ms while the big proof runs.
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

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import clamr  # noqa: E402
from workstation import start_workstation_process  # noqa: E402
from workstation.stats import percentile  # noqa: E402

#: One precondition whose proof enumerates every combination of the items before it fails.
PONDER_DOMAIN = """
(defdomain ponder
  ((:operator (!noop) () () ())
   (:method (ponder)
            ((item ?a) (item ?b) (item ?c) (item ?d) (item ?e) (item ?f) (never)) ((!noop))
            () ((!noop)))
   (:method (ponder-long)
            ((item ?a) (item ?b) (item ?c) (item ?d) (item ?e) (item ?f) (item ?g) (never)) ((!noop))
            () ((!noop)))))
"""
ITEMS = [("item", f"i{n}") for n in range(10)]
FORKLIFT = dict(domain="forklift", problem="example",
                state=[("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
                       ("at", "robot1", "node1")],
                tasks=[("unload", "robot1", "block1", "node11")])


class Peer:
    """One robot's connection: send a request, read to its INFORM."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, name: str) -> None:
        self.reader, self.writer, self.name, self.sent = reader, writer, name, 0

    @classmethod
    async def open(cls, host: str, port: int, name: str) -> Peer:
        reader, writer = await asyncio.open_connection(host, port, limit=16 * 1024 * 1024)
        return cls(reader, writer, name)

    async def send(self, run: int, **params: object) -> None:
        self.sent += 1
        request = clamr.request_plan(id=f"{self.name}-{run}-{self.sent}", sender=self.name, receiver="workstation",
                                     **params)  # type: ignore[arg-type]
        self.writer.write(clamr.encode(request))
        await self.writer.drain()

    async def answer(self) -> clamr.Message:
        while True:
            message = clamr.decode(await asyncio.wait_for(self.reader.readline(), 300))
            if isinstance(message, clamr.Message) and message.performative is not clamr.Performative.ACK_LEDGE:
                return message

    def close(self) -> None:
        self.writer.close()


async def one_round(host: str, port: int, run: int, task: str) -> tuple[list[float], float, str]:
    big, small = await Peer.open(host, port, "big"), await Peer.open(host, port, "small")
    try:
        await small.send(run, **FORKLIFT)
        await small.answer()  # warm: the connection, the domain cache, the workers
        started = time.perf_counter()
        await big.send(run, domain="ponder", problem="p", state=ITEMS, tasks=[(task,)])
        big_answer = asyncio.ensure_future(big.answer())
        latencies: list[float] = []
        while not big_answer.done():
            asked = time.perf_counter()
            await small.send(run, **FORKLIFT)
            answer = await small.answer()
            if answer.is_failure:
                raise SystemExit(f"a forklift request failed: {clamr.encode(answer).decode().strip()}")
            latencies.append((time.perf_counter() - asked) * 1000.0)
        outcome = big_answer.result()
        verdict = str(outcome.param("code")) if outcome.is_failure else "plan"
        return latencies, time.perf_counter() - started, verdict
    finally:
        big.close()
        small.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", choices=("ponder", "ponder-long"), default="ponder",
                        help="10^6 (ponder) or 10^7 (ponder-long) combinations")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--limit", type=float, default=120.0, help="the workstation's time limit per plan, s")
    parser.add_argument("--inline-ms", type=float, default=None, help="the in-server budget (default: the server's)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="big-proof-") as tmp:
        registry = Path(tmp)
        shutil.copy(REPO / "shop" / "domains" / "forklift.lisp", registry / "forklift.lisp")
        (registry / "ponder.lisp").write_text(PONDER_DOMAIN)
        cli = ["--domains", str(registry), "--concurrency", "2", "--timeout", str(args.limit),
               "--rate", "1000000", "--burst", "1000000", "--quiet"]
        if args.inline_ms is not None:
            cli += ["--inline-ms", str(args.inline_ms)]
        print(f"small forklift requests beside one {args.task} request, {args.rounds} rounds, "
              f"time limit {args.limit:g} s")
        print(f"{'round':>5} {'small':>6} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8} {'big s':>7}  big answer")
        p50s, p99s, maxes, bigs = [], [], [], []
        with start_workstation_process(cli) as ws:
            for run in range(1, args.rounds + 1):
                latencies, big_s, verdict = asyncio.run(one_round(ws.host, ws.port, run, args.task))
                ordered = sorted(latencies)
                p50, p99 = percentile(ordered, 0.5), percentile(ordered, 0.99)
                p50s.append(p50)
                p99s.append(p99)
                maxes.append(ordered[-1])
                bigs.append(big_s)
                print(f"{run:>5} {len(ordered):>6} {p50:>8.2f} {p99:>8.2f} {ordered[-1]:>8.2f} {big_s:>7.2f}"
                      f"  {verdict}", flush=True)
        p99 = statistics.median(p99s)
        print(f"median over rounds: p50 {statistics.median(p50s):.2f} ms, p99 {p99:.2f} ms, "
              f"max {statistics.median(maxes):.2f} ms, big answer after {statistics.median(bigs):.2f} s")
        print(f"small-request p99 {p99:.2f} ms (goal < 50 ms): {'met' if p99 < 50 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
