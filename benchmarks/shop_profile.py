"""Where our planner spends its time: cProfile of one planning call on the problems issue 25 names.

The problems: GTPyhop's 19-block example (``bw_large_d``, written for
SHOP2's ``block2.lisp``), logistics ``log-ran-60-3`` and depots ``pfile18``.
For each, the domain is read and planned once (warm-up), then one
``find_plans`` call runs under cProfile; the top functions by their own time
(tottime) and by cumulative time are printed, with the call's time without
the profiler (median of --repeats) for scale.

    python benchmarks/shop_profile.py [--problem blocks19|log-ran-60-3|pfile18] [--top 25]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from blocks_states import gtpyhop_bw_large_d, shop2_problem_text  # noqa: E402
from shop_suites import EXAMPLES, SKIP_REASON, available  # noqa: E402

import shop  # noqa: E402
from shop.model import Domain, Problem  # noqa: E402

PROBLEMS = ("blocks19", "log-ran-60-3", "pfile18")


def load(name: str) -> tuple[Domain, Problem]:
    """The domain and problem NAME names (see the module's docstring)."""
    if name == "blocks19":
        domain = shop.read_domain(EXAMPLES / "blocks" / "block2.lisp", check=False)
        problem = shop.read_problems(shop2_problem_text(gtpyhop_bw_large_d()))["BW_LARGE_D"]
        return domain, problem
    if name == "log-ran-60-3":
        domain = shop.read_domain(EXAMPLES / "logistic" / "logistic.lisp", check=False)
        return domain, shop.read_problems(EXAMPLES / "logistic" / "Log_ran_problems_60.lisp")["LOG-RAN-60-3"]
    if name == "pfile18":
        domain = shop.read_domain(EXAMPLES / "depots" / "depots.lisp", check=False)
        return domain, shop.read_problems(EXAMPLES / "depots" / "pfile18.lisp")["PFILE18"]
    raise SystemExit(f"unknown problem {name!r}: expected one of {', '.join(PROBLEMS)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", action="append", choices=PROBLEMS)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if not available():
        print(f"skipped: {SKIP_REASON}", file=sys.stderr)
        return 0
    for name in args.problem or PROBLEMS:
        domain, problem = load(name)
        res = shop.find_plans(domain, problem, plan_tree=False)
        times = []
        for _ in range(args.repeats):
            t0 = time.process_time()
            shop.find_plans(domain, problem, plan_tree=False)
            times.append(time.process_time() - t0)
        prof = cProfile.Profile()
        prof.enable()
        shop.find_plans(domain, problem, plan_tree=False)
        prof.disable()
        steps = len(res.plans[0].steps) if res.plans else 0
        print(f"== {name}: {steps} steps, {res.stats.expansions} expansions, {res.stats.inferences} inferences; "
              f"planning {statistics.median(times) * 1000:.1f} ms CPU (median of {args.repeats}, no profiler); "
              f"core: {shop.native.status().reason}")
        for key in ("tottime", "cumulative"):
            out = io.StringIO()
            pstats.Stats(prof, stream=out).sort_stats(key).print_stats(args.top)
            text = out.getvalue()
            print(text[text.find("   ncalls"):].rstrip() + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
