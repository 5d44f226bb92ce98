"""Our SHOP2-language planner against SHOP3 4.3.1 under SBCL, side by side (issue 25).

SHOP3 is SHOP2's successor from the same authors and finds the same first
plans on these suites, 2.6-5x faster than SHOP2.  Each side is timed inside
its own process: SHOP3 in one SBCL image that loads every file first, then
per problem runs a full GC and times ``(find-plans NAME :which :first
:verbose 0)`` inside Lisp; ours times the in-process ``find_plans`` call on
a domain read beforehand.  Printed per problem: steps (both sides), our time,
SHOP3's, the ratio ours/SHOP3; then per suite and overall the median ratio,
the worst ratio and the total ratio, against the goals (every problem <= 0.5,
total <= 0.35).  Times are CPU seconds (--wall for wall-clock), medians over
--repeats runs.  Without SBCL or the SHOP3 sources it says which is missing
and stops (exit 0: nothing to compare).

    python benchmarks/shop_vs_shop3.py [--suite blocks --suite depots] [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))

from shop_suites import THIRD_PARTY, Case, cases  # noqa: E402
from shop_vs_sbcl import _ours, bench_driver  # noqa: E402

SHOP3_DIR = THIRD_PARTY / "shop3"
SHOP3_ORACLE = SHOP3_DIR / "oracle"
ORACLE_LIB = THIRD_PARTY / "oracle" / "oracle-lib.lisp"
DEFAULT_SUITES = ("blocks", "logistic", "depots")
GOAL_EACH = 0.5
GOAL_TOTAL = 0.35

_DRIVER = bench_driver("shop")  # the same timing loop as against SHOP2, in SHOP3's package


def missing_peer() -> str | None:
    """Why SHOP3 cannot be run here, or None."""
    if shutil.which("sbcl") is None:
        return "sbcl is not installed (apt-get install -y sbcl cl-iterate cl-alexandria cl-trivial-garbage)"
    if not (SHOP3_ORACLE / "load-shop3.lisp").is_file() or not (SHOP3_DIR / "src").is_dir():
        return f"SHOP3 4.3.1 is not in {SHOP3_DIR} (its src/ and oracle/load-shop3.lisp)"
    if not ORACLE_LIB.is_file():
        return f"the oracle's helpers {ORACLE_LIB} are missing"
    return None


def _shop3(group: list[Case], repeats: int, wall: bool) -> dict[str, tuple[float, int]]:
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
             "--non-interactive", "--load", str(SHOP3_ORACLE / "load-shop3.lisp"),
             "--eval", "(in-package :shop2-user)", "--load", str(ORACLE_LIB), "--load", str(driver)],
            capture_output=True, text=True, cwd=str(group[0].problem_file.parent), env=dict(os.environ))
    out: dict[str, tuple[float, int]] = {}
    for line in proc.stdout.splitlines():
        if line.startswith("BENCH\t"):
            _, label, cpu, real, steps = line.split("\t")
            values = [float(v) for v in (real if wall else cpu).split(",")]
            out[label] = (statistics.median(values), int(steps))
    if not out:
        print(proc.stderr[-2000:], file=sys.stderr)
        raise SystemExit("SHOP3 under SBCL produced no results")
    return out


def _summary(name: str, rows: list[tuple[Case, int, int, float, float]]) -> str:
    ratios = [o / s for _c, _st, _ss, o, s in rows if s > 0]
    to, ts = sum(r[3] for r in rows), sum(r[4] for r in rows)
    worst = max(ratios) if ratios else float("nan")
    over = sum(1 for r in ratios if r > GOAL_EACH)
    return (f"{name:10s} n={len(rows):3d}  ours {to:8.2f}s  SHOP3 {ts:8.2f}s  total ratio {to / ts:5.2f}  "
            f"median {statistics.median(ratios):5.2f}  worst {worst:5.2f}  above {GOAL_EACH}: {over}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", action="append", help="suite(s) to run (default: blocks, logistic, depots)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="only the first 5 problems of each suite")
    ap.add_argument("--wall", action="store_true", help="wall-clock instead of CPU seconds")
    args = ap.parse_args(argv)
    why = missing_peer()
    if why is not None:
        print(f"skipped: {why}", file=sys.stderr)
        return 0
    suites = tuple(args.suite or DEFAULT_SUITES)
    rows: list[tuple[Case, int, int, float, float]] = []
    for suite in suites:
        group = cases((suite,))
        if args.quick:
            group = group[:5]
        print(f"suite {suite}: {len(group)} problems", file=sys.stderr, flush=True)
        ours = _ours(group, args.repeats, args.wall)
        theirs = _shop3(group, args.repeats, args.wall)
        for c in group:
            o, steps = ours[c.label]
            s, ssteps = theirs.get(c.label, (float("nan"), -1))
            rows.append((c, steps, ssteps, o, s))
    unit = "wall s" if args.wall else "CPU s"
    print(f"# python benchmarks/shop_vs_shop3.py {' '.join(argv if argv is not None else sys.argv[1:])}"
          f"  (medians of {args.repeats} runs per problem, {unit})")
    print(f"{'problem':40s} {'steps':>6s} {'ours':>9s} {'SHOP3':>9s} {'ratio':>7s}")
    for c, steps, ssteps, o, s in rows:
        flag = "" if steps == ssteps else f"  (SHOP3: {ssteps} steps)"
        mark = "  > goal" if s and o / s > GOAL_EACH else ""
        print(f"{c.id:40s} {steps:6d} {o:9.3f} {s:9.3f} {o / s if s else float('nan'):7.2f}{mark}{flag}")
    print()
    for suite in suites:
        print(_summary(suite, [r for r in rows if r[0].suite == suite]))
    print(_summary("all", rows))
    ratios = [r[3] / r[4] for r in rows if r[4] > 0]
    worst = max(ratios) if ratios else float("nan")
    total = sum(r[3] for r in rows) / sum(r[4] for r in rows)
    each = "met" if worst <= GOAL_EACH else "not met"
    overall = "met" if total <= GOAL_TOTAL else "not met"
    print(f"goals: every problem <= {GOAL_EACH}x SHOP3 (worst {worst:.2f}: {each}), "
          f"total <= {GOAL_TOTAL}x (total {total:.2f}: {overall})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
