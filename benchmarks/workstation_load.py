"""Load benchmark of the workstation: 1, 10 and 100 robots asking for plans at once.

Starts ``python -m workstation`` (a real child process) for each backend that
can run here, connects N concurrent robot connections over loopback, and has
each send ``REQUEST PLAN`` back to back for a bounded time. Reports p50/p99
latency (ACK to INFORM is not split: the time is request sent -> INFORM
received and decoded; the request is encoded before the clock starts), plans
per second, the server's resident memory (server process, and with its
planner children), failures by reason and, for the embedded backend, the
share of plans made in the server's own thread (``in-srv``). The backend
``embedded-workers`` is the embedded backend with ``--inline-ms 0`` (every
plan in a worker process), to compare the two paths in one run. The paper's
fork-per-request SBCL path (start SBCL, load compiled SHOP2, plan, print:
``--planner sbcl --sbcl-mode fasl``) runs in the same process as the baseline.

    python benchmarks/workstation_load.py                 # 10 s per cell
    python benchmarks/workstation_load.py --duration 2    # quick
    python benchmarks/workstation_load.py --duration 60 --connections 100 --backends embedded

Old against new, side by side (issue 25): ``--baseline-src DIR`` names the
source tree of another version (for instance ``git archive REV | tar -x -C
DIR``); the embedded backend of that tree and of this one (with
``--processes N``) then alternate, ``--rounds`` times, on the forklift
request at each ``--connections`` count, and the medians and their ratios
are printed. On a machine shared with other work only the ratios mean much.

    python benchmarks/workstation_load.py --baseline-src old-src --processes 2 --connections 100 --rounds 3 \
        --client-processes 2

``--simultaneous`` runs the two at the same time instead, each with its own
client processes: on a machine whose load from other work changes from one
second to the next, that load then weighs on both alike.

``--baseline-processes N`` runs the old tree with ``--processes N`` too (default
1), so that several processes of the old tree are compared with several of
this one. With several processes each cell also prints, per server process,
the robot connections the supervisor handed it, its plans/s and its p50/p99 (the
process is read from the ``ws-pK-`` of each reply's ``:id``).
``--new-args``/``--old-args`` add server options to one side (``--new-args
"--answer-cache 0"``: without the answer store); ``--baseline-src .`` with
``--baseline-processes 1 --processes 2`` compares this tree's one and two
processes.

The robots run on the same cores as the servers. ``--light-robots`` makes
their side cheaper (each request encoded once, its id put into the same
bytes; one reply in 64 decoded, the others checked by their bytes) and
``--client-nice N`` runs their processes niced: both to see how much of the
machine, and of the tail, the robots' side takes.

Goals (issue 5): embedded p50 < 2 ms for the forklift request; sbcl-pool at
least 50x faster than fork-per-request SBCL; no failures below the
concurrency limit (the queue is sized above the connection count).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import multiprocessing
import os
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import psutil  # noqa: E402

import clamr  # noqa: E402
from workstation import start_workstation_process  # noqa: E402
from workstation.registry import _strip_comments  # noqa: E402
from workstation.sbcl_image import sbcl_available  # noqa: E402
from workstation.shop2_output import read_forms as read_all  # noqa: E402
from workstation.stats import percentile  # noqa: E402

EXAMPLES = REPO.parent / "shared" / "third_party" / "shop2" / "examples"
FORKLIFT = dict(domain="forklift", problem="example",
                state=[("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
                       ("at", "robot1", "node1")],
                tasks=[("unload", "robot1", "block1", "node11")])


def cut_form(text: str, head: str) -> str:
    clean = _strip_comments(text)
    start = clean.lower().index("(" + head)
    depth = 0
    for i in range(start, len(clean)):
        if clean[i] == "(":
            depth += 1
        elif clean[i] == ")":
            depth -= 1
            if depth == 0:
                return clean[start : i + 1]
    raise ValueError(f"unbalanced {head} form")


def make_registry(directory: Path) -> dict[str, dict[str, Any]]:
    """Domains for the run and the problems to send: forklift, and Depots pfile1 when SHOP2's examples exist."""
    shutil.copy(REPO / "shop" / "domains" / "forklift.lisp", directory / "forklift.lisp")
    problems: dict[str, dict[str, Any]] = {"forklift": FORKLIFT}
    if (EXAMPLES / "depots").is_dir():
        (directory / "depot.lisp").write_text(cut_form((EXAMPLES / "depots" / "depots.lisp").read_text(), "defdomain"))
        (form,) = read_all(cut_form((EXAMPLES / "depots" / "pfile1.lisp").read_text(), "defproblem"))
        assert isinstance(form, tuple)
        problems["depot-pfile1"] = dict(domain="depot", problem="pfile1", state=list(form[3]), tasks=list(form[4]))  # type: ignore[arg-type]
    return problems


@dataclass
class Cell:
    backend: str
    problem: str
    connections: int
    seconds: float = 0.0
    latencies_ms: list[float] = field(default_factory=list)
    failures: Counter[str] = field(default_factory=Counter)
    server_rss_mb: float = 0.0
    tree_rss_mb: float = 0.0
    tree_rss_start_mb: float = 0.0
    #: embedded: share of the cell's plans made in the server's own thread (None for other backends).
    in_server_share: float | None = None
    #: CPU time the server's process tree spent per plan during the cell (ms; with --baseline-src only):
    #: what a plan costs whatever else the machine runs, so (cores / this) bounds plans/s on an idle machine.
    cpu_ms_per_plan: float = 0.0
    #: With --processes: each plan's latency by the server process that answered it (read from the reply's
    #: ``:id ws-pK-N``), and how many robot connections each process was handed (the supervisor's split).
    by_process: dict[int, list[float]] = field(default_factory=dict)
    connections_by_process: Counter[int] = field(default_factory=Counter)

    @property
    def plans_per_s(self) -> float:
        return len(self.latencies_ms) / self.seconds if self.seconds else 0.0

    def p(self, q: float) -> float:
        return percentile(sorted(self.latencies_ms), q)


def process_of(line: bytes) -> int:
    """The server process that wrote a reply line: K of its ``:id ws-pK-N`` (-1 with one process)."""
    at = line.find(b" :id ws-p")
    if at < 0:
        return -1
    end = line.find(b"-", at + 9)
    return int(line[at + 9 : end]) if end > 0 else -1


#: Numbers the robots' runs: a request id is never used twice, so the workstation's recent answers
#: (asked again with the same sender and id: answered without planning) never serve a measured request.
_RUNS = itertools.count(1)
#: ``--light-robots``: each robot builds its request once and puts each new id into the same bytes, and
#: decodes one reply in :data:`_DECODE_EVERY` (and every one that is not a plan), checking the others by
#: their bytes. The workstation's side is the same; the robots' own CPU, on the same cores, is less.
LIGHT = False
_DECODE_EVERY = 64
_PLAN_MARK = b" :action PLAN :params (:steps "
#: ``--client-nice N``: the client processes run at this niceness (0: as the benchmark itself).
CLIENT_NICE = 0


def _id_template(data: bytes, request_id: str) -> tuple[bytes, bytes]:
    """The encoded request around its id, to put another id in (the id must appear once, as a whole value)."""
    mark = f" :id {request_id} ".encode()
    if data.count(mark) != 1:
        raise RuntimeError(f"expected the id {request_id} once in the encoded request, found {data!r}")
    head, _, tail = data.partition(mark)
    return head + b" :id ", b" " + tail


async def robot(host: str, port: int, index: int, params: dict[str, Any], deadline: float, cell: Cell,
                max_requests: int | None) -> None:
    reader, writer = await asyncio.open_connection(host, port, limit=16 * 1024 * 1024)
    sent = 0
    run = next(_RUNS)
    own: list[float] | None = None
    template: tuple[bytes, bytes] | None = None
    try:
        while time.perf_counter() < deadline and (max_requests is None or sent < max_requests):
            sent += 1
            request_id = f"b{run}-{sent}"
            if template is not None:
                data = template[0] + request_id.encode() + template[1]
            else:
                request = clamr.request_plan(id=request_id, sender=f"robot{index}", receiver="workstation", **params)
                data = clamr.encode(request)  # building the request is the robot's work, not the workstation's
                if LIGHT and sent > 1:  # the second request checks that the template gives what encode gives
                    head, tail = _id_template(data, request_id)
                    if head + request_id.encode() + tail != data:
                        raise RuntimeError("expected the request template to give the encoded request")
                    template = (head, tail)
            started = time.perf_counter()
            failed: str | None = None
            async with asyncio.timeout(300):  # one timer per request (wait_for would start a task per line)
                writer.write(data)
                await writer.drain()
                while True:
                    line = await reader.readline()
                    if line.startswith(b"(ACK-LEDGE "):
                        continue  # the robots' side of the machine is not measured: an ACK is not decoded
                    if LIGHT and sent % _DECODE_EVERY != 1 and line.startswith(b"(INFORM ") and _PLAN_MARK in line:
                        break
                    message = clamr.decode(line)
                    if isinstance(message, clamr.Message) and message.performative is not clamr.Performative.ACK_LEDGE:
                        failed = str(message.param("code")) if message.is_failure else None
                        break
            elapsed_ms = (time.perf_counter() - started) * 1000.0
            if own is None:  # a connection stays with the process it was handed to
                process = process_of(line)
                cell.connections_by_process[process] += 1
                own = cell.by_process.setdefault(process, [])
            if failed is not None:
                cell.failures[failed] += 1
            else:
                cell.latencies_ms.append(elapsed_ms)
                own.append(elapsed_ms)
    finally:
        writer.close()


def tree_cpu_s(pid: int) -> float:
    """User and system CPU time of the server's process tree so far (the supervisor, servers and workers)."""
    process = psutil.Process(pid)
    total = 0.0
    for p in (process, *process.children(recursive=True)):
        with contextlib.suppress(psutil.Error):
            times = p.cpu_times()
            total += times.user + times.system
    return total


def tree_rss_mb(pid: int) -> tuple[float, float]:
    process = psutil.Process(pid)
    own = process.memory_info().rss
    children = sum(c.memory_info().rss for c in process.children(recursive=True) if c.is_running())
    return own / 2**20, (own + children) / 2**20


async def in_server_plans(host: str, port: int) -> int | None:
    """The embedded backend's count of plans made in the server's thread (QUERY STATUS), else None.

    With several server processes on the port each STATUS is one process's: new connections are opened
    until every process has answered once (the supervisor picks the process), and their counts are added.
    """
    seen: dict[int, int] = {}
    for _ in range(64):
        reader, writer = await asyncio.open_connection(host, port)
        try:
            writer.write(clamr.encode(clamr.query_status(id="bench-status", sender="bench")))
            await writer.drain()
            answer = clamr.decode(await asyncio.wait_for(reader.readline(), 30))
        finally:
            writer.close()
        if not isinstance(answer, clamr.Message) or not isinstance(answer.param("in-server-plans"), int):
            return None
        process, processes = answer.param("process"), answer.param("processes")
        seen[process if isinstance(process, int) else 0] = int(answer.param("in-server-plans"))  # type: ignore[arg-type]
        if len(seen) >= (processes if isinstance(processes, int) else 1):
            return sum(seen.values())
    return None


async def drive(host: str, port: int, pid: int, cell: Cell, params: dict[str, Any], duration_s: float,
                max_requests: int | None) -> None:
    # One warm-up request per connection slot so first-call costs are not measured.
    warm = Cell(cell.backend, cell.problem, 1)
    await robot(host, port, 10_000, params, time.perf_counter() + 60, warm, max_requests=2)
    _, cell.tree_rss_start_mb = tree_rss_mb(pid)
    inline_before = await in_server_plans(host, port)
    started = time.perf_counter()
    deadline = started + duration_s
    await asyncio.gather(*(robot(host, port, i, params, deadline, cell, max_requests) for i in range(cell.connections)))
    cell.seconds = time.perf_counter() - started
    cell.server_rss_mb, cell.tree_rss_mb = tree_rss_mb(pid)
    inline_after = await in_server_plans(host, port)
    if inline_before is not None and inline_after is not None and cell.latencies_ms:
        cell.in_server_share = (inline_after - inline_before) / len(cell.latencies_ms)


def run_backend(label: str, cli_args: list[str], registry: Path, problems: dict[str, dict[str, Any]],
                connections: list[int], duration_s: float, max_requests: int | None) -> list[Cell]:
    cells = []
    args = ["--domains", str(registry), "--queue", "1000", "--rate", "1000000", "--burst", "1000000",
            "--timeout", "120", "--quiet", "--max-connections-per-host", "0", *cli_args]
    with start_workstation_process(args) as ws:
        for problem, params in problems.items():
            for n in connections:
                cell = Cell(label, problem, n)
                asyncio.run(drive(ws.host, ws.port, ws.process.pid, cell, params, duration_s, max_requests))
                cells.append(cell)
                print(row(cell), flush=True)
    return cells


HEADER = (f"{'backend':<22} {'problem':<13} {'conns':>5} {'plans':>7} {'plans/s':>9} {'p50 ms':>9} {'p99 ms':>9} "
          f"{'fail':>5} {'RSS MB':>8} {'+kids MB':>9} {'(start)':>8} {'in-srv':>6}")


def split(cell: Cell) -> str:
    """Per server process: robot connections, plans/s, p50/p99 (empty with one process)."""
    if len(cell.by_process) < 2 or not cell.seconds:
        return ""
    parts = []
    for process in sorted(cell.by_process):
        values = sorted(cell.by_process[process])
        parts.append(f"p{process}: {cell.connections_by_process[process]} conns {len(values) / cell.seconds:.0f}/s "
                     f"p50 {percentile(values, 0.5):.1f} p99 {percentile(values, 0.99):.1f}")
    return "  [" + "; ".join(parts) + "]"


def row(cell: Cell) -> str:
    failures = sum(cell.failures.values())
    return (f"{cell.backend:<22} {cell.problem:<13} {cell.connections:>5} {len(cell.latencies_ms):>7} "
            f"{cell.plans_per_s:>9.1f} {cell.p(0.5):>9.2f} {cell.p(0.99):>9.2f} {failures:>5} "
            f"{cell.server_rss_mb:>8.1f} {cell.tree_rss_mb:>9.1f} {cell.tree_rss_start_mb:>8.1f} "
            f"{'' if cell.in_server_share is None else format(cell.in_server_share, '.0%'):>6}"
            + (f"  {dict(cell.failures)}" if failures else ""))


@dataclass
class Server:
    """A ``python -m workstation`` child of some source tree, and where it listens."""

    process: subprocess.Popen[bytes]
    host: str
    port: int


@contextlib.contextmanager
def server_from(src: Path, args: list[str]) -> Iterator[Server]:
    """The workstation of the source tree ``src`` (run from there, so that its own packages are imported)."""
    env = dict(os.environ, PYTHONPATH=str(src))
    process = subprocess.Popen([sys.executable, "-m", "workstation", "--host", "127.0.0.1", "--port", "0", *args],
                               cwd=src, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        assert process.stdout is not None
        first = process.stdout.readline().decode().strip()
        if not first.startswith("listening on "):
            raise RuntimeError(f"expected 'listening on H:P' from the workstation of {src}, found {first!r}")
        host, _, port = first[len("listening on "):].rpartition(":")
        yield Server(process, host, int(port))
    finally:
        process.terminate()
        try:
            process.wait(60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()


def _robots_part(host: str, port: int, indices: list[int], params: dict[str, Any], duration_s: float,
                 run_base: int) -> tuple[list[float], Counter[str], dict[int, list[float]], Counter[int]]:
    """One client process's share of the robots (``--client-processes``): their latencies and failures."""
    global _RUNS
    _RUNS = itertools.count(run_base)  # request ids stay unique across the client processes
    if CLIENT_NICE:
        os.nice(CLIENT_NICE)
    cell = Cell("part", "forklift", len(indices))
    deadline = time.perf_counter() + duration_s

    async def go() -> None:
        await asyncio.gather(*(robot(host, port, i, params, deadline, cell, None) for i in indices))

    asyncio.run(go())
    return cell.latencies_ms, cell.failures, cell.by_process, cell.connections_by_process


def _merge(cell: Cell, part: tuple[list[float], Counter[str], dict[int, list[float]], Counter[int]]) -> None:
    latencies, failures, by_process, connections = part
    cell.latencies_ms += latencies
    cell.failures += failures
    for process, values in by_process.items():
        cell.by_process.setdefault(process, []).extend(values)
    cell.connections_by_process += connections


def drive_split(host: str, port: int, pid: int, cell: Cell, params: dict[str, Any], duration_s: float,
                clients: int) -> None:
    """:func:`drive` with the robots spread over ``clients`` client processes.

    The robots' side encodes every request and decodes every plan: in one process, on a 2-core
    machine, it can reach its one core before a server on both cores reaches its limit.
    """
    warm = Cell(cell.backend, cell.problem, 1)
    asyncio.run(robot(host, port, 10_000, params, time.perf_counter() + 60, warm, max_requests=2))
    _, cell.tree_rss_start_mb = tree_rss_mb(pid)
    inline_before = asyncio.run(in_server_plans(host, port))
    parts = [list(range(k, cell.connections, clients)) for k in range(clients)]
    started = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(clients) as pool:
        results = pool.starmap(_robots_part, [(host, port, part, params, duration_s, 1_000_000 * (k + 1) + next(_RUNS))
                                              for k, part in enumerate(parts)])
    cell.seconds = time.perf_counter() - started
    for result in results:
        _merge(cell, result)
    cell.server_rss_mb, cell.tree_rss_mb = tree_rss_mb(pid)
    inline_after = asyncio.run(in_server_plans(host, port))
    if inline_before is not None and inline_after is not None and cell.latencies_ms:
        cell.in_server_share = (inline_after - inline_before) / len(cell.latencies_ms)


def drive_both(servers: dict[str, Server], cells: dict[str, Cell], params: dict[str, Any], duration_s: float,
               clients: int) -> None:
    """Both servers at once, each with its own ``clients`` client processes (see ``--simultaneous``)."""
    for label, ws in servers.items():
        asyncio.run(robot(ws.host, ws.port, 10_000, params, time.perf_counter() + 60, Cell(label, "warm", 1), 2))
    jobs, owners = [], []
    for label, ws in servers.items():
        n = cells[label].connections
        for k in range(clients):
            jobs.append((ws.host, ws.port, list(range(k, n, clients)), params, duration_s,
                         1_000_000 * (len(jobs) + 1) + next(_RUNS)))
            owners.append(label)
    started = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(len(jobs)) as pool:
        results = pool.starmap(_robots_part, jobs)
    seconds = time.perf_counter() - started
    for label, result in zip(owners, results, strict=True):
        cells[label].seconds = seconds
        _merge(cells[label], result)
    for label, ws in servers.items():
        cells[label].server_rss_mb, cells[label].tree_rss_mb = tree_rss_mb(ws.process.pid)


def compare(baseline_src: Path, processes: int, registry: Path, params: dict[str, Any], connections: list[int],
            duration_s: float, rounds: int, pool_size: int, clients: int = 1, simultaneous: bool = False,
            baseline_processes: int = 1, new_args: tuple[str, ...] = (), old_args: tuple[str, ...] = ()) -> None:
    """Old (``baseline_src``, ``--baseline-processes``) and new (this tree, ``--processes``) alternating (or at
    once); medians and ratios."""
    common = ["--domains", str(registry), "--queue", "1000", "--rate", "1000000", "--burst", "1000000",
              "--timeout", "120", "--quiet", "--max-connections-per-host", "0", "--planner", "embedded",
              "--concurrency", str(pool_size)]
    old_side = [*common, *old_args] if baseline_processes == 1 else [*common, "--processes", str(baseline_processes),
                                                                      *old_args]
    sides = {"old": (baseline_src, old_side), "new": (REPO, [*common, "--processes", str(processes), *new_args])}
    cells: dict[tuple[str, int], list[Cell]] = {}
    for round_ in range(rounds):
        if simultaneous:
            with server_from(baseline_src, sides["old"][1]) as old, server_from(REPO, sides["new"][1]) as new:
                servers = {"old": old, "new": new}
                for n in connections:
                    both = {label: Cell(f"{label} r{round_ + 1}", "forklift", n) for label in servers}
                    before = {label: tree_cpu_s(ws.process.pid) for label, ws in servers.items()}
                    drive_both(servers, both, params, duration_s, max(1, clients))
                    for label, ws in servers.items():
                        cell = both[label]
                        plans = len(cell.latencies_ms) + 2  # the warm-up requests count too
                        cell.cpu_ms_per_plan = (tree_cpu_s(ws.process.pid) - before[label]) * 1000.0 / plans
                        cells.setdefault((label, n), []).append(cell)
                        print(row(cell) + f"  cpu {cell.cpu_ms_per_plan:.2f} ms/plan" + split(cell), flush=True)
            continue
        for label, (src, args) in (sides.items() if round_ % 2 == 0 else reversed(sides.items())):
            with server_from(src, args) as ws:
                for n in connections:
                    cell = Cell(f"{label} r{round_ + 1}", "forklift", n)
                    cpu_before = tree_cpu_s(ws.process.pid)
                    if clients > 1:
                        drive_split(ws.host, ws.port, ws.process.pid, cell, params, duration_s, clients)
                    else:
                        asyncio.run(drive(ws.host, ws.port, ws.process.pid, cell, params, duration_s, None))
                    plans = len(cell.latencies_ms) + 4  # the warm-up requests count too
                    cell.cpu_ms_per_plan = (tree_cpu_s(ws.process.pid) - cpu_before) * 1000.0 / plans
                    cells.setdefault((label, n), []).append(cell)
                    print(row(cell) + f"  cpu {cell.cpu_ms_per_plan:.2f} ms/plan" + split(cell), flush=True)
    print()
    for n in connections:
        old, new = cells[("old", n)], cells[("new", n)]
        med = {label: (statistics.median(c.plans_per_s for c in side), statistics.median(c.p(0.99) for c in side),
                       statistics.median(c.p(0.5) for c in side)) for label, side in (("old", old), ("new", new))}
        cpu = {label: statistics.median(c.cpu_ms_per_plan for c in side)
               for label, side in (("old", old), ("new", new))}
        (old_rate, old_p99, old_p50), (new_rate, new_p99, new_p50) = med["old"], med["new"]
        print(f"x{n}: plans/s old {old_rate:.0f}, new {new_rate:.0f} (ratio {new_rate / old_rate:.2f}); "
              f"p99 old {old_p99:.1f} ms, new {new_p99:.1f} ms (ratio {new_p99 / old_p99:.2f}); "
              f"p50 old {old_p50:.1f} ms, new {new_p50:.1f} ms; medians of {rounds} rounds")
        print(f"x{n}: server CPU per plan old {cpu['old']:.2f} ms, new {cpu['new']:.2f} ms (ratio "
              f"{cpu['new'] / cpu['old']:.2f}); on an idle machine with {psutil.cpu_count()} cores that bounds "
              f"old at {psutil.cpu_count() * 1000 / cpu['old']:.0f} plans/s on the server's side (one process: "
              f"{1000 / cpu['old']:.0f}), new at {psutil.cpu_count() * 1000 / cpu['new']:.0f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per (backend, problem, connections) cell")
    parser.add_argument("--connections", default="1,10,100", help="comma-separated connection counts")
    parser.add_argument("--backends", default="embedded,fork,sbcl,sbcl-pool", help="comma-separated backends")
    parser.add_argument("--problems", default="forklift,depot-pfile1", help="comma-separated problems")
    parser.add_argument("--pool-size", type=int, default=2, help="sbcl-pool processes / embedded workers (default 2)")
    parser.add_argument("--baseline-requests", type=int, default=20,
                        help="requests for the paper's fork-per-request baseline")
    parser.add_argument("--baseline-src", type=Path, help="source tree of the old version: old against new, "
                        "alternating (see above)")
    parser.add_argument("--processes", type=int, default=2, help="with --baseline-src: the new side's --processes")
    parser.add_argument("--baseline-processes", type=int, default=1,
                        help="with --baseline-src: the old side's --processes (default 1: its options as before)")
    parser.add_argument("--rounds", type=int, default=3, help="with --baseline-src: rounds of old and new")
    parser.add_argument("--client-processes", type=int, default=1,
                        help="with --baseline-src: robots spread over this many client processes (default 1)")
    parser.add_argument("--simultaneous", action="store_true",
                        help="with --baseline-src: run old and new at the same time, each with its own client "
                             "processes, so that the machine's other work weighs on both alike (each gets about "
                             "half of what is left: compare the ratios, not the absolute figures)")
    parser.add_argument("--new-args", default="", help="with --baseline-src: more options for the new side's "
                        "server, for instance \"--answer-cache 0\" (split like a shell would)")
    parser.add_argument("--old-args", default="", help="with --baseline-src: more options for the old side's server")
    parser.add_argument("--light-robots", action="store_true",
                        help="robots that encode their request once and decode one reply in 64 (the others "
                             "checked by their bytes): less of the machine's CPU for the robots' side")
    parser.add_argument("--client-nice", type=int, default=0,
                        help="with --client-processes: run the client processes at this niceness (analysis: "
                             "how much the robots' side, on the same cores, takes from the servers)")
    args = parser.parse_args(argv)
    global LIGHT, CLIENT_NICE
    LIGHT, CLIENT_NICE = args.light_robots, args.client_nice
    connections = [int(c) for c in args.connections.split(",")]
    if args.baseline_src is not None:
        print(f"old ({args.baseline_src}, --processes {args.baseline_processes}) against new (this tree, "
              f"--processes {args.processes}), "
              f"{'at the same time' if args.simultaneous else 'alternating'}, robots in "
              f"{args.client_processes} client processes{' per side' if args.simultaneous else ''}"
              f"{', light robots' if LIGHT else ''}{f', clients at nice {CLIENT_NICE}' if CLIENT_NICE else ''}: "
              f"{args.duration:g} s per cell, connections {connections}, {psutil.cpu_count()} CPUs, "
              f"load average {psutil.getloadavg()[0]:.2f}")
        with tempfile.TemporaryDirectory(prefix="ws-bench-") as tmp:
            problems = make_registry(Path(tmp))
            print(HEADER)
            compare(args.baseline_src.resolve(), args.processes, Path(tmp), problems["forklift"], connections,
                    args.duration, args.rounds, args.pool_size, args.client_processes, args.simultaneous,
                    args.baseline_processes, tuple(shlex.split(args.new_args)),
                    tuple(shlex.split(args.old_args)))
        return 0
    wanted = args.backends.split(",")
    sbcl_ok, why = sbcl_available()
    print(f"workstation load benchmark: {args.duration:g} s per cell, connections {connections}, "
          f"{psutil.cpu_count()} CPUs, load average {psutil.getloadavg()[0]:.2f}")
    skipped = [b for b in wanted if b.startswith("sbcl")]
    if not sbcl_ok and skipped:
        print(f"SBCL backends skipped ({', '.join(skipped)}): {why}")
    with tempfile.TemporaryDirectory(prefix="ws-bench-") as tmp:
        registry = Path(tmp)
        all_problems = make_registry(registry)
        problems = {k: v for k, v in all_problems.items() if k in args.problems.split(",")}
        print(HEADER)
        cells: list[Cell] = []
        baseline: Cell | None = None
        if sbcl_ok:
            # The paper's path: one SBCL per request that loads compiled SHOP2, plans and prints.
            baseline_cells = run_backend("sbcl-fork-fasl (paper)", ["--planner", "sbcl", "--sbcl-mode", "fasl",
                                         "--concurrency", "1"], registry, {"forklift": all_problems["forklift"]}, [1],
                                         duration_s=600.0, max_requests=args.baseline_requests)
            baseline = baseline_cells[0]
            cells += baseline_cells
        for backend in wanted:
            if backend.startswith("sbcl") and not sbcl_ok:
                continue
            extra = ["--planner", backend]
            if backend == "embedded-workers":
                extra = ["--planner", "embedded", "--inline-ms", "0"]
            if backend in ("sbcl-pool", "embedded", "embedded-workers"):
                extra += ["--concurrency", str(args.pool_size)]
            cells += run_backend(backend, extra, registry, problems, connections, args.duration, None)
    print()
    if baseline is not None and baseline.latencies_ms:
        base = baseline.p(0.5)
        print(f"baseline (paper's fork-per-request SBCL, forklift, 1 connection): p50 {base:.1f} ms")
        for cell in cells:
            if cell.problem == "forklift" and cell.connections == 1 and cell is not baseline and cell.latencies_ms:
                print(f"  {cell.backend:<10} p50 {cell.p(0.5):8.2f} ms  -> {base / cell.p(0.5):7.1f}x faster "
                      "than the baseline")
    embedded = [c for c in cells if c.backend == "embedded" and c.problem == "forklift" and c.connections == 1]
    if embedded and embedded[0].latencies_ms:
        print(f"embedded forklift p50 {embedded[0].p(0.5):.2f} ms (goal < 2 ms)")
    for cell in cells:
        twin = [c for c in cells if c.backend == "embedded-workers" and c.problem == cell.problem
                and c.connections == cell.connections and c.latencies_ms]
        if cell.backend == "embedded" and twin and cell.latencies_ms:
            print(f"  {cell.problem} x{cell.connections}: in-server path p50 {cell.p(0.5):.2f} ms vs workers only "
                  f"{twin[0].p(0.5):.2f} ms (ratio {cell.p(0.5) / twin[0].p(0.5):.2f}); plans/s "
                  f"{cell.plans_per_s:.0f} vs {twin[0].plans_per_s:.0f}")
    total_failures = sum(sum(c.failures.values()) for c in cells)
    print(f"failures over the run: {total_failures}")
    return 0 if total_failures == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
