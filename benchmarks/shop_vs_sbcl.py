"""Our SHOP2-language planner against the real SHOP2 2.11 under SBCL, side by side.

Runs the blocks-world, logistics and depots example suites (or those named with
--suite) through both planners in one run and prints, per problem: plan steps,
our planning time, SHOP2's planning time (inside SBCL, start-up excluded) and
the ratio ours/SHOP2; then totals, the ratio on the largest problems, and our
peak memory.  Times are CPU seconds by default (fair on a shared machine);
--wall uses wall-clock seconds.  Medians over --repeats runs.

    python benchmarks/shop_vs_sbcl.py [--suite blocks --suite depots] [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))

from shop_suites import THIRD_PARTY, Case, cases  # noqa: E402

import shop  # noqa: E402
from shop.loader import Library, load_source  # noqa: E402

ORACLE_DIR = THIRD_PARTY / "oracle"
DEFAULT_SUITES = ("blocks", "logistic", "depots")


def _ours(group: list[Case], repeats: int, wall: bool) -> dict[str, tuple[float, int]]:
    out: dict[str, tuple[float, int]] = {}
    libs: dict[tuple[Path, Path], Library] = {}
    clock = time.perf_counter if wall else time.process_time
    for c in group:
        key = (c.domain_file, c.problem_file)
        if key not in libs:
            lib = Library()
            load_source(c.domain_file, lib, check=False)
            if c.problem_file != c.domain_file:
                load_source(c.problem_file, lib, check=False)
            libs[key] = lib
        lib = libs[key]
        prob = lib.problems[c.problem]
        dom = lib.domains[prob.domain_name if prob.domain_name in lib.domains else lib.last_domain]
        times = []
        steps = 0
        for _ in range(repeats):
            t0 = clock()
            res = shop.find_plans(dom, prob, plan_tree=False)
            times.append(clock() - t0)
            steps = len(res.plans[0].steps) if res.plans else 0
        out[c.label] = (statistics.median(times), steps)
        print(f"  ours  {c.id:40s} {out[c.label][0]:8.3f}s", file=sys.stderr, flush=True)
    return out


_DRIVER_TEMPLATE = """
(in-package :shop2-user)
(defun bench-one (name label repeats)
  (let ((cpu nil) (real nil) (steps 0))
    (dotimes (i repeats)
      (sb-ext:gc :full t)
      (let* ((c0 (get-internal-run-time)) (r0 (get-internal-real-time))
             (plans (find-plans name :which :first :verbose 0 :gc nil))
             (c1 (get-internal-run-time)) (r1 (get-internal-real-time)))
        (push (/ (- c1 c0) (float internal-time-units-per-second 1d0)) cpu)
        (push (/ (- r1 r0) (float internal-time-units-per-second 1d0)) real)
        (setf steps (if plans
                        (count-if-not (lambda (x) (or (numberp x) (PLANNER::internal-operator-p (car x))))
                                      (first plans))
                        0))))
    (format t "~&BENCH~a~a~a~{~,5f~^,~}~a~{~,5f~^,~}~a~d~%"
            #\\Tab label #\\Tab cpu #\\Tab real #\\Tab steps)
    (finish-output)))
"""


def bench_driver(planner_package: str) -> str:
    """The Lisp that times ``find-plans`` inside the image: SHOP2's package is ``shop2``, SHOP3's ``shop``."""
    return _DRIVER_TEMPLATE.replace("PLANNER::", f"{planner_package}::")


_DRIVER = bench_driver("shop2")


def _shop2(group: list[Case], repeats: int, wall: bool) -> dict[str, tuple[float, int]]:
    files: list[Path] = []
    for c in group:
        for f in (c.domain_file, c.problem_file):
            if f not in files:
                files.append(f)
    with tempfile.TemporaryDirectory() as tmp:
        driver = Path(tmp) / "driver.lisp"
        body = [_DRIVER]
        body += [f'(anchor-load "{f}")' for f in files]
        body += [f'(bench-one \'{c.problem} "{c.label}" {repeats})' for c in group]
        driver.write_text("\n".join(body) + "\n")
        proc = subprocess.run(
            ["sbcl", "--dynamic-space-size", "6000", "--control-stack-size", "256MB", "--noinform",
             "--non-interactive", "--load", str(ORACLE_DIR / "load-shop2.lisp"),
             "--eval", "(in-package :shop2-user)", "--load", str(ORACLE_DIR / "oracle-lib.lisp"),
             "--load", str(driver)],
            capture_output=True, text=True, cwd=str(group[0].problem_file.parent))
    out: dict[str, tuple[float, int]] = {}
    for line in proc.stdout.splitlines():
        if line.startswith("BENCH\t"):
            _, label, cpu, real, steps = line.split("\t")
            values = [float(v) for v in (real if wall else cpu).split(",")]
            out[label] = (statistics.median(values), int(steps))
    if not out:
        print(proc.stderr[-2000:], file=sys.stderr)
        raise SystemExit("SHOP2 under SBCL produced no results")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", action="append", help="suite(s) to run (default: blocks, logistic, depots)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="only the first 5 problems of each suite")
    ap.add_argument("--wall", action="store_true", help="wall-clock instead of CPU seconds")
    ap.add_argument("--largest", type=int, default=5, help="how many largest problems to summarise")
    args = ap.parse_args(argv)
    if shutil.which("sbcl") is None:
        print("sbcl is not installed: cannot run SHOP2 side by side", file=sys.stderr)
        return 2
    suites = tuple(args.suite or DEFAULT_SUITES)
    rows = []
    for suite in suites:
        group = cases((suite,))
        if args.quick:
            group = group[:5]
        print(f"suite {suite}: {len(group)} problems", file=sys.stderr, flush=True)
        ours = _ours(group, args.repeats, args.wall)
        theirs = _shop2(group, args.repeats, args.wall)
        for c in group:
            o, steps = ours[c.label]
            s, ssteps = theirs.get(c.label, (float("nan"), -1))
            rows.append((c, steps, ssteps, o, s))
    unit = "wall s" if args.wall else "CPU s"
    print(f"{'problem':40s} {'steps':>6s} {'ours ' + unit:>12s} {'SHOP2 ' + unit:>13s} {'ratio':>7s}")
    for c, steps, ssteps, o, s in rows:
        flag = "" if steps == ssteps else f"  (SHOP2: {ssteps} steps)"
        print(f"{c.id:40s} {steps:6d} {o:12.3f} {s:13.3f} {o / s if s else float('nan'):7.2f}{flag}")
    print()
    for suite in suites:
        sub = [r for r in rows if r[0].suite == suite]
        to, ts = sum(r[3] for r in sub), sum(r[4] for r in sub)
        print(f"total {suite:12s} ours {to:9.2f}  SHOP2 {ts:9.2f}  ratio {to / ts:5.2f}")
    to, ts = sum(r[3] for r in rows), sum(r[4] for r in rows)
    print(f"total {'all':12s} ours {to:9.2f}  SHOP2 {ts:9.2f}  ratio {to / ts:5.2f}")
    largest = sorted(rows, key=lambda r: r[4], reverse=True)[: args.largest]
    lo, ls = sum(r[3] for r in largest), sum(r[4] for r in largest)
    print(f"largest {len(largest)} (by SHOP2 time): ours {lo:.2f}  SHOP2 {ls:.2f}  ratio {lo / ls:.2f}  "
          f"[{', '.join(r[0].id for r in largest)}]")
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(f"our peak memory (max RSS of this process): {peak_kb / 1024:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
