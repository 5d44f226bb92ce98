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
import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sbcl_side_by_side import (  # noqa: E402
    DEFAULT_SUITES,
    THIRD_PARTY,
    add_case_options,
    side_by_side,
    time_in_sbcl,
)

import shop  # noqa: E402

_shop2 = partial(time_in_sbcl, loader=THIRD_PARTY / "oracle" / "load-shop2.lisp", planner_package="shop2",
                 peer="SHOP2")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_case_options(ap, repeats=1)
    ap.add_argument("--largest", type=int, default=5, help="how many largest problems to summarise")
    args = ap.parse_args(argv)
    if shutil.which("sbcl") is None:
        print("sbcl is not installed: cannot run SHOP2 side by side", file=sys.stderr)
        return 2
    suites = tuple(args.suite or DEFAULT_SUITES)
    rows = side_by_side(suites, quick=args.quick, repeats=args.repeats, wall=args.wall, peer=_shop2)
    unit = "wall s" if args.wall else "CPU s"
    print(f"# our planner's core: {shop.native.status().reason}")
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
