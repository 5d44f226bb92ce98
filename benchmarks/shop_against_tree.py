"""This checkout's planner against another checkout's, side by side, on shop_profile.py's problems.

On a shared machine a figure taken minutes apart says little; a ratio taken
in alternation says more.  For each problem of ``shop_profile.py``
(``blocks19``, ``log-ran-60-3``, ``pfile18``) each round runs this tree's
``benchmarks/shop_profile.py`` and the other tree's, one after the other
(which goes first alternates), each in its own process importing its own
``shop``, and reads the planning CPU time it prints (median of --repeats
calls without the profiler).  Printed per problem: both medians over the
rounds and the median of the per-round ratios (this tree / the other).

    python benchmarks/shop_against_tree.py --other ../main [--rounds 6] [--repeats 3] [--problem pfile18]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ("blocks19", "log-ran-60-3", "pfile18")
_FIGURE = re.compile(r"planning ([0-9.]+) ms CPU")


def planning_ms(tree: Path, problem: str, repeats: int) -> float:
    """The planning CPU ms that TREE's shop_profile.py reports for PROBLEM."""
    out = subprocess.run([sys.executable, str(tree / "benchmarks" / "shop_profile.py"), "--problem", problem,
                          "--repeats", str(repeats), "--top", "1"], cwd=tree, capture_output=True, text=True,
                         check=False)
    found = _FIGURE.search(out.stdout)
    if found is None:
        raise SystemExit(f"{tree}: expected a 'planning ... ms CPU' line for {problem}, got:\n"
                         f"{out.stdout[-500:]}{out.stderr[-500:]}")
    return float(found.group(1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, required=True, help="the other checkout (its root folder)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--problem", action="append", choices=PROBLEMS)
    args = ap.parse_args(argv)
    other = args.other.resolve()
    if not (other / "benchmarks" / "shop_profile.py").is_file():
        raise SystemExit(f"--other: expected a checkout with benchmarks/shop_profile.py, found {other}")
    print(f"# python benchmarks/shop_against_tree.py {' '.join(argv if argv is not None else sys.argv[1:])}")
    for problem in args.problem or PROBLEMS:
        ours: list[float] = []
        theirs: list[float] = []
        for i in range(args.rounds):
            if i % 2 == 0:
                ours.append(planning_ms(ROOT, problem, args.repeats))
                theirs.append(planning_ms(other, problem, args.repeats))
            else:
                theirs.append(planning_ms(other, problem, args.repeats))
                ours.append(planning_ms(ROOT, problem, args.repeats))
        ratios = [a / b for a, b in zip(ours, theirs)]
        print(f"{problem:14s} this tree {statistics.median(ours):8.1f} ms  other {statistics.median(theirs):8.1f} ms  "
              f"ratio {statistics.median(ratios):.2f} (per round: {', '.join(f'{r:.2f}' for r in ratios)})",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
