"""Benchmark the CLAMR codec: encode/decode rates and bytes on the wire.

    python benchmarks/clamr_codec.py [--repeats 7] [--quick]

Prints medians over repeats for the paper's exchange (docs/design.md) and for a
2,000-step plan, the robot's whole codec cost for the paper's exchange
(encode its REQUEST, decode the ACK-LEDGE and the INFORM PLAN through the
state machine, extract the steps), the size of a 10,000-step plan against
the default line cap, and, when ``sbcl`` is installed, the ratio against
SBCL's own Lisp reader (``read-from-string``) on the same lines.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import clamr  # noqa: E402
from clamr import Connection  # noqa: E402

STATE = [("free", "node11"), ("blockloc", "block1", "node6"), ("holding", "robot1", "nothing"),
         ("at", "robot1", "node1")]
TASKS = [("unload", "robot1", "block1", "node11")]
PAPER_PLAN = [
    ("!move", "robot1", "node1", "node6"),
    ("!pickup", "robot1", "block1"),
    ("!move", "robot1", "node6", "node11"),
    ("!putdown", "robot1", "block1", "node11"),
]


def long_plan(n: int) -> list[tuple[str, ...]]:
    """A plan of n forklift steps (move, pickup, move, putdown, ...)."""
    steps: list[tuple[str, ...]] = []
    for i in range(n):
        k = i % 4
        if k in (0, 2):
            steps.append(("!MOVE", "ROBOT1", f"NODE{i % 97}", f"NODE{(i + 1) % 97}"))
        elif k == 1:
            steps.append(("!PICKUP", "ROBOT1", f"BLOCK{i % 53}"))
        else:
            steps.append(("!PUTDOWN", "ROBOT1", f"BLOCK{i % 53}", f"NODE{i % 97}"))
    return steps


def median_seconds(fn: Callable[[], object], number: int, repeats: int) -> float:
    """Median over repeats of the time of one call (seconds)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:9.1f} us"
    return f"{seconds * 1e3:9.2f} ms"


def robot_side_exchange(req: clamr.Message, ack_line: bytes, inform_line: bytes) -> object:
    conn = Connection()
    conn.send(req)
    conn.receive_data(ack_line)
    conn.next_event()
    conn.receive_data(inform_line)
    reply = conn.next_event()
    assert isinstance(reply, clamr.Message)
    return clamr.plan_steps(reply)


def sbcl_read_seconds(line: str, number: int) -> float | None:
    """Seconds per read-from-string of ``line`` in SBCL (median of 5), or None without sbcl."""
    if shutil.which("sbcl") is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "line.txt"
        data.write_text(line)
        script = f"""
(let* ((line (with-open-file (s "{data}") (read-line s)))
       (times nil))
  (dotimes (r 5)
    (let ((t0 (get-internal-real-time)))
      (dotimes (i {number}) (read-from-string line))
      (push (/ (- (get-internal-real-time) t0) (float internal-time-units-per-second 1d0) {number}) times)))
  (format t "~,9f~%" (nth 2 (sort times #'<))))
"""
        try:
            out = subprocess.run(
                ["sbcl", "--noinform", "--non-interactive", "--no-userinit", "--eval", script],
                capture_output=True, text=True, timeout=300, check=True,
            ).stdout.strip().splitlines()
            return float(out[-1])
        except (subprocess.SubprocessError, ValueError, IndexError):
            return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="fewer iterations (smoke run)")
    args = parser.parse_args(argv)
    scale = 0.05 if args.quick else 1.0
    reps = args.repeats

    req = clamr.request_plan(domain="forklift", problem="example", state=STATE, tasks=TASKS,
                             id="r1-7", sender="robot1", receiver="workstation")
    ack = clamr.acknowledge(req, id="ws-31")
    inform = clamr.inform_plan(req, PAPER_PLAN, id="ws-32")
    req_line, ack_line, inform_line = clamr.encode(req), clamr.encode(ack), clamr.encode(inform)
    plan2k = clamr.inform_plan(req, long_plan(2000), id="ws-33")
    plan2k_line = clamr.encode(plan2k)
    plan10k_line = clamr.encode(clamr.inform_plan(req, long_plan(10_000), id="ws-34"))

    n_small = max(50, int(20_000 * scale))
    n_big = max(3, int(60 * scale))
    rows: list[tuple[str, float, int]] = []

    def bench(name: str, fn: Callable[[], object], number: int, nbytes: int) -> float:
        t = median_seconds(fn, number, reps)
        rows.append((name, t, nbytes))
        return t

    print(f"clamr codec benchmark  (python {sys.version.split()[0]}, {os.cpu_count()} cpus, median of {reps} repeats)")
    print()
    t_enc_req = bench("encode paper REQUEST PLAN", lambda: clamr.encode(req), n_small, len(req_line))
    t_dec_req = bench("decode paper REQUEST PLAN", lambda: clamr.decode(req_line), n_small, len(req_line))
    bench("encode paper ACK-LEDGE", lambda: clamr.encode(ack), n_small, len(ack_line))
    bench("decode paper ACK-LEDGE", lambda: clamr.decode(ack_line), n_small, len(ack_line))
    bench("encode paper INFORM PLAN (4 steps)", lambda: clamr.encode(inform), n_small, len(inform_line))
    bench("decode paper INFORM PLAN (4 steps)", lambda: clamr.decode(inform_line), n_small, len(inform_line))
    t_robot = bench("robot side of the paper exchange*", lambda: robot_side_exchange(req, ack_line, inform_line),
                    n_small // 4, len(req_line) + len(ack_line) + len(inform_line))
    t_enc_2k = bench("encode INFORM PLAN, 2,000 steps", lambda: clamr.encode(plan2k), n_big, len(plan2k_line))
    t_dec_2k = bench("decode INFORM PLAN, 2,000 steps", lambda: clamr.decode(plan2k_line), n_big, len(plan2k_line))
    def receive_2k() -> object:
        conn = Connection()
        conn.send(req)
        conn.receive_data(ack_line)
        conn.next_event()
        conn.receive_data(plan2k_line)
        return clamr.plan_steps(conn.next_event())  # type: ignore[arg-type]

    bench("receive 2,000-step plan via Connection**", receive_2k, n_big, len(plan2k_line))
    bench("build inform_plan(2,000 plain steps)", lambda: clamr.inform_plan(req, long_plan(2000), id="x"), n_big,
          len(plan2k_line))

    print(f"{'operation':42s} {'time/op':>12s} {'ops/s':>12s} {'bytes':>9s} {'MB/s':>8s}")
    for name, t, nbytes in rows:
        print(f"{name:42s} {fmt(t):>12s} {1 / t:12,.0f} {nbytes:9,d} {nbytes / t / 1e6:8.1f}")
    print()
    print("* encode the REQUEST, decode the ACK-LEDGE and INFORM through a Connection, extract the steps.")
    print("** framing, depth pre-scan, decode, state machine and plan_steps() to plain tuples.")
    print()
    print("bytes on the wire (one line each, with its newline):")
    print(f"  paper REQUEST PLAN      {len(req_line):9,d}")
    print(f"  paper ACK-LEDGE         {len(ack_line):9,d}")
    print(f"  paper INFORM PLAN       {len(inform_line):9,d}")
    print(f"  INFORM PLAN 2,000 steps {len(plan2k_line):9,d}  ({(len(plan2k_line)) / 2000:.1f} bytes/step)")
    print(f"  INFORM PLAN 10,000 steps{len(plan10k_line):9,d}  "
          f"({len(plan10k_line) / clamr.DEFAULT_MAX_LINE_BYTES:.0%} of the default cap of "
          f"{clamr.DEFAULT_MAX_LINE_BYTES:,d} bytes; the cap holds 10,000 steps of up to "
          f"{clamr.DEFAULT_MAX_LINE_BYTES // 10_000 - 1} bytes each)")
    print()
    print(f"robot's codec cost for the paper's exchange: {fmt(t_robot).strip()} "
          f"(budget: well under 1 ms; the forked-SHOP2 path it feeds takes ~410 ms, ratio {t_robot / 0.41:.5f})")
    print(f"2,000-step plan: encode {fmt(t_enc_2k).strip()}, decode {fmt(t_dec_2k).strip()} "
          f"({2000 / t_dec_2k:,.0f} steps/s decoded)")

    peer = sbcl_read_seconds(plan2k_line.decode().rstrip("\n"), max(3, int(100 * scale)))
    peer_req = sbcl_read_seconds(req_line.decode().rstrip("\n"), max(50, int(20_000 * scale)))
    if peer is None or peer_req is None:
        print("peer: sbcl not found (or failed); no ratio against SBCL's reader")
    else:
        print(f"peer, SBCL read-from-string on the same lines: paper REQUEST {fmt(peer_req).strip()} "
              f"(clamr decode / sbcl read = {t_dec_req / peer_req:.2f}x), "
              f"2,000-step plan {fmt(peer).strip()} (ratio {t_dec_2k / peer:.2f}x)")
    _ = t_enc_req
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
