"""The C stack a level of a compiled proof takes, and where a thread's stack gives out without the guard.

The prover counts its levels (``shop.stack``) and raises ``RecursionError``
past the number the thread's stack holds at ``shop.stack.BYTES_PER_LEVEL``
bytes a level.  This measures, per recursive shape of
tests/shop/deep_shapes.py, in child processes:

* levels: how many counted levels a proof of size N nests (the smallest
  guard limit it passes);
* bytes/level: the thread stack it touched (the Rss of its stack mapping in
  /proc/self/smaps, unguarded, in a 256 MiB thread) at N and 2N, the
  difference over the difference of levels;
* with --crash: per thread stack size, the largest N (doubling, then
  bisection) an unguarded proof survives, and what the guarded proof of
  twice that size does (it must say RecursionError, never die).

    python benchmarks/prover_stack.py [--shapes reach-ground ...] [--n 400] [--crash] [--stacks 256 512 1024 8192]

Linux only (smaps). Prints which build it measured; the figures are the
compiled build's (the pure one nests Python frames, on the heap).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHAPES_PY = ROOT / "tests" / "shop" / "deep_shapes.py"
sys.path.insert(0, str(ROOT / "tests" / "shop"))

from deep_shapes import SHAPES  # noqa: E402

_PROBE = r"""
import sys, threading, ctypes
sys.path.insert(0, {shapes_dir!r})
import shop, shop.stack
from deep_shapes import plan
shape, n, limit = {shape!r}, {n}, {limit}
shop.stack.proof_depth_limit = lambda: limit
out = []
def run():
    out.append(plan(shape, n))
    addr = ctypes.c_void_p(); size = ctypes.c_size_t(); attr = ctypes.create_string_buffer(256)
    libc = ctypes.CDLL(None)
    libc.pthread_self.restype = ctypes.c_void_p
    libc.pthread_getattr_np(ctypes.c_void_p(libc.pthread_self()), attr)
    libc.pthread_attr_getstack(attr, ctypes.byref(addr), ctypes.byref(size))
    lo = addr.value
    rss = None
    with open("/proc/self/smaps") as f:
        inside = False
        for line in f:
            head = line.split()[0]
            if "-" in head and not head.endswith(":"):
                a, b = (int(x, 16) for x in head.split("-"))
                inside = a <= lo < b or (lo <= a < lo + size.value)
            elif inside and head == "Rss:":
                rss = (rss or 0) + int(line.split()[1]) * 1024
    out.append(rss)
threading.stack_size(256 * 1024 * 1024)
t = threading.Thread(target=run); t.start(); t.join()
print(out[0].split()[0], out[1])
"""


def _probe(shape: str, n: int, limit: int) -> tuple[str, int]:
    code = _PROBE.format(shapes_dir=str(SHAPES_PY.parent), shape=shape, n=n, limit=limit)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=False)
    if out.returncode != 0:
        raise SystemExit(f"probe {shape} {n} died ({out.returncode}): {out.stderr[-1500:]}")
    word, rss = out.stdout.split()
    return word, int(rss)


def levels(shape: str, n: int) -> int:
    """The smallest guard limit the proof of SHAPE at N passes: the levels it nests."""
    lo, hi = 1, 64
    while _probe(shape, n, hi)[0] == "RecursionError":
        lo, hi = hi, hi * 2
    while lo < hi:
        mid = (lo + hi) // 2
        if _probe(shape, n, mid)[0] == "RecursionError":
            lo = mid + 1
        else:
            hi = mid
    return lo


def _child(shape: str, n: int, kib: int, *flags: str) -> tuple[int, str]:
    out = subprocess.run([sys.executable, str(SHAPES_PY), shape, str(n), str(kib), *flags], capture_output=True,
                         text=True, timeout=600, check=False)
    return out.returncode, (out.stdout.strip().splitlines() or [""])[-1][:100]


def survives(shape: str, kib: int) -> int:
    """The largest N whose unguarded proof a thread of KIB KiB survives (0: not even 1)."""
    lo, hi = 0, 16
    while _child(shape, hi, kib, "--unguarded", "--recursion-limit", "1000000")[0] == 0:
        lo, hi = hi, hi * 2
        if hi > 1 << 20:
            return lo
    while hi - lo > max(1, lo // 50):
        mid = (lo + hi) // 2
        if _child(shape, mid, kib, "--unguarded", "--recursion-limit", "1000000")[0] == 0:
            lo = mid
        else:
            hi = mid
    return lo


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--shapes", nargs="+", default=["reach-ground", "reach-operator", "reach-first", "reach-open",
                                                   "reach-tabled", "conjunction", "nested-not", "nested-forall"],
                   choices=sorted(SHAPES))
    p.add_argument("--n", type=int, default=400, help="the smaller size measured (default 400; 2N too)")
    p.add_argument("--crash", action="store_true", help="also find where unguarded threads die")
    p.add_argument("--stacks", nargs="+", type=int, default=[256, 512, 1024, 8192], help="thread stacks, KiB")
    args = p.parse_args()
    import shop.native
    import shop.stack

    status = shop.native.status()
    print(f"build: {status.reason}; guard: {shop.stack.BYTES_PER_LEVEL} B/level, reserve "
          f"{shop.stack.RESERVE // 1024} KiB")
    if "shop.prover" not in shop.native.CORE or not status.compiled:
        print("(the prover is not compiled here: the figures are the source build's)")
    worst = 0.0
    print(f"{'shape':22} {'levels@N':>9} {'levels@2N':>9} {'stack@N KiB':>11} {'stack@2N KiB':>12} {'B/level':>8}")
    for shape in args.shapes:
        n = args.n
        l1, l2 = levels(shape, n), levels(shape, 2 * n)
        s1, s2 = _probe(shape, n, 1 << 40)[1], _probe(shape, 2 * n, 1 << 40)[1]
        per = (s2 - s1) / (l2 - l1) if l2 > l1 else float("nan")
        worst = max(worst, per) if per == per else worst
        print(f"{shape:22} {l1:9d} {l2:9d} {s1 / 1024:11.0f} {s2 / 1024:12.0f} {per:8.0f}")
    print(f"most bytes per level: {worst:.0f} (the guard assumes {shop.stack.BYTES_PER_LEVEL})")
    if args.crash:
        print(f"\n{'shape':22} " + " ".join(f"{str(k) + ' KiB':>22}" for k in args.stacks))
        print(f"{'':22} " + " ".join(f"{'survives N / guarded 2N':>22}" for _ in args.stacks))
        for shape in args.shapes:
            cells = []
            for kib in args.stacks:
                n_max = survives(shape, kib)
                rc, said = _child(shape, max(2 * n_max, 2), kib)
                # rc < 0: killed by a signal (-11: the stack overflowed); rc > 0: an error outside the proof
                verdict = f"rc {rc}" if rc != 0 else ("RecErr" if said.startswith("RecursionError") else said[:8])
                cells.append(f"{n_max:>12} / {verdict:>7}")
            print(f"{shape:22} " + " ".join(f"{c:>22}" for c in cells))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
