"""Per-request cost of the embedded planner on small problems.

The planning server parses the domain once and then, per robot request, calls
``shop.read_problems`` on a short problem text and ``shop.find_plans`` with
``which="first"``, ``plan_tree=False``.  On such problems fixed per-call costs
dominate, so this script times exactly those two calls, in microseconds per
call, for the paper's forklift request and, when the SHOP2 example suites are
present, one logistics and one blocks-world problem (the smallest of each).
Each figure is the median over --repeats batches of --calls calls.

    python benchmarks/shop_small.py [--repeats 7] [--calls 2000]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))

from shop_suites import EXAMPLES  # noqa: E402

import shop  # noqa: E402
from shop.reader import read_all  # noqa: E402

FORKLIFT_PROBLEM = """(defproblem example forklift
  ((free node11) (blockloc block1 node6) (holding robot1 nothing) (at robot1 node1))
  ((unload robot1 block1 node11)))"""


def _median_us(fn: Callable[[], Any], calls: int, repeats: int) -> float:
    """Median over REPEATS batches of the mean time of one call, in microseconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(times)


def _first_form_text(path: Path) -> str:
    """The text of the first problem form of PATH (what a server would be sent)."""
    text = path.read_text()
    src = read_all(text)
    for form, (line, _col) in zip(src.forms, src.form_positions):
        if type(form) is tuple and form and form[0] in ("DEFPROBLEM", "MAKE-PROBLEM"):
            start = sum(len(ln) + 1 for ln in text.split("\n")[: line - 1])
            _value, end = shop.read_form(text, start)
            return text[start:end]
    raise SystemExit(f"{path}: no problem form")


def _cases() -> list[tuple[str, shop.Domain, str]]:
    out = [("forklift", shop.read_domain(shop.domain_path("forklift")), FORKLIFT_PROBLEM)]
    logistic = EXAMPLES / "logistic"
    blocks = EXAMPLES / "blocks"
    if (logistic / "logistic.lisp").exists():
        out.append(("logistic log-ran-15-1", shop.read_domain(logistic / "logistic.lisp"),
                    _first_form_text(logistic / "Log_ran_problems_15.lisp")))
    else:
        print(f"{logistic}: missing, skipped")
    if (blocks / "block2.lisp").exists():
        out.append(("blocks bw_ran_100_1", shop.read_domain(blocks / "block2.lisp"),
                    _first_form_text(blocks / "problem100.lisp")))
    else:
        print(f"{blocks}: missing, skipped")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--calls", type=int, default=2000, help="calls per batch for the forklift problem "
                    "(larger problems use proportionally fewer)")
    args = ap.parse_args(argv)
    print(f"options: --repeats {args.repeats} --calls {args.calls}; median of {args.repeats} batches, "
          f"us per call")
    print(f"{'problem':24s} {'KB':>5s} {'steps':>6s} {'expand':>7s} {'infer':>7s} "
          f"{'read_problems us':>17s} {'find_plans us':>14s}")
    for label, dom, text in _cases():
        prob = next(iter(shop.read_problems(text).values()))

        def plan(dom: shop.Domain = dom, prob: shop.Problem = prob) -> shop.PlanResult:
            return shop.find_plans(dom, prob, which="first", time_limit_s=5, plan_tree=False)

        res = plan()
        t0 = time.perf_counter()
        plan()
        one = time.perf_counter() - t0
        calls = max(3, min(args.calls, int(args.calls * 1e-3 / max(one, 1e-6))))
        read_us = _median_us(lambda text=text: shop.read_problems(text), calls, args.repeats)
        plan_us = _median_us(plan, calls, args.repeats)
        steps = len(res.plans[0].steps) if res.plans else 0
        print(f"{label:24s} {len(text) / 1024:5.1f} {steps:6d} {res.stats.expansions:7d} "
              f"{res.stats.inferences:7d} {read_us:17.1f} {plan_us:14.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
