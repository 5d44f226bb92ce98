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
import shutil
import statistics
import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sbcl_side_by_side import (  # noqa: E402
    DEFAULT_SUITES,
    ORACLE_LIB,
    THIRD_PARTY,
    Row,
    add_case_options,
    side_by_side,
    time_in_sbcl,
)

import shop  # noqa: E402

SHOP3_DIR = THIRD_PARTY / "shop3"
SHOP3_ORACLE = SHOP3_DIR / "oracle"
GOAL_EACH = 0.5
GOAL_TOTAL = 0.35

# the same timing loop as against SHOP2, in SHOP3's package
_shop3 = partial(time_in_sbcl, loader=SHOP3_ORACLE / "load-shop3.lisp", planner_package="shop", peer="SHOP3")


def missing_peer() -> str | None:
    """Why SHOP3 cannot be run here, or None."""
    if shutil.which("sbcl") is None:
        return "sbcl is not installed (apt-get install -y sbcl cl-iterate cl-alexandria cl-trivial-garbage)"
    if not (SHOP3_ORACLE / "load-shop3.lisp").is_file() or not (SHOP3_DIR / "src").is_dir():
        return f"SHOP3 4.3.1 is not in {SHOP3_DIR} (its src/ and oracle/load-shop3.lisp)"
    if not ORACLE_LIB.is_file():
        return f"the oracle's helpers {ORACLE_LIB} are missing"
    return None


def _summary(name: str, rows: list[Row]) -> str:
    ratios = [o / s for _c, _st, _ss, o, s in rows if s > 0]
    to, ts = sum(r[3] for r in rows), sum(r[4] for r in rows)
    worst = max(ratios) if ratios else float("nan")
    over = sum(1 for r in ratios if r > GOAL_EACH)
    return (f"{name:10s} n={len(rows):3d}  ours {to:8.2f}s  SHOP3 {ts:8.2f}s  total ratio {to / ts:5.2f}  "
            f"median {statistics.median(ratios):5.2f}  worst {worst:5.2f}  above {GOAL_EACH}: {over}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_case_options(ap, repeats=3)
    args = ap.parse_args(argv)
    why = missing_peer()
    if why is not None:
        print(f"skipped: {why}", file=sys.stderr)
        return 0
    suites = tuple(args.suite or DEFAULT_SUITES)
    rows = side_by_side(suites, quick=args.quick, repeats=args.repeats, wall=args.wall, peer=_shop3)
    unit = "wall s" if args.wall else "CPU s"
    print(f"# python benchmarks/shop_vs_shop3.py {' '.join(argv if argv is not None else sys.argv[1:])}"
          f"  (medians of {args.repeats} runs per problem, {unit})")
    print(f"# our planner's core: {shop.native.status().reason}")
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
