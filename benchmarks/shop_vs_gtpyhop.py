"""Our planner on SHOP2's blocks domain against GTPyhop 2.0.2's ``blocks_htn``, on the same states (issue 25).

Both encode Gupta and Nau's near-optimal blocks-world algorithm.  Every
problem is one :class:`blocks_states.BlocksProblem`, written out for SHOP2's
``block2.lisp`` and built as GTPyhop ``State``/``Multigoal`` dictionaries:
GTPyhop's own 19-block example (``bw_large_d``), SHOP2's problem files
(100, 200, 300 blocks) and seeded random problems of 50 to 800 blocks.
Only the planning call is timed, in CPU seconds (``time.process_time``): our
``find_plans`` on a domain read beforehand, GTPyhop's ``find_plan`` with the
domain declared beforehand; the two alternate within one process (which one
goes first alternates too), each call after the collector's young generation
is settled (so neither pays for the other's garbage), and each figure is the
median over --repeats.
Every plan of both sides is replayed by ``blocks_states.check_plan``, a
simulator of the four blocks actions of its own.  Also printed: the fixed cost
of a small problem with the domain loaded (the 19-block call, goal <= 3 ms;
the paper's forklift problem, goal <= 0.2 ms).  Without GTPyhop (the ``bench``
extra) or SHOP2's example suites it says so and stops.

    python benchmarks/shop_vs_gtpyhop.py [--repeats 5] [--sizes 50,100,200,400,800] [--seeds 2]
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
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
sys.path.insert(0, str(ROOT / "benchmarks"))

from blocks_states import (  # noqa: E402
    TABLE,
    BlocksProblem,
    check_plan,
    from_shop2_file,
    gtpyhop_bw_large_d,
    random_problem,
    shop2_problem_text,
)
from shop_suites import EXAMPLES, SKIP_REASON, available  # noqa: E402

import shop  # noqa: E402
from shop.model import Domain  # noqa: E402

ACTIONS = ("pickup", "putdown", "stack", "unstack")
GOAL_RATIO = 1.0
GOAL_19_MS = 3.0
GOAL_FORKLIFT_MS = 0.2


def _gtpyhop() -> Any:
    """GTPyhop with its blocks_htn domain declared and current (its import prints; that is dropped)."""
    with contextlib.redirect_stdout(io.StringIO()):
        import gtpyhop
        import gtpyhop.examples.blocks_htn as blocks_htn
        gtpyhop.set_current_domain(blocks_htn.the_domain)
        gtpyhop.set_verbose_level(0)
    return gtpyhop


def _gt_inputs(gt: Any, p: BlocksProblem) -> tuple[Any, list[tuple[Any, ...]]]:
    state = gt.State(p.name)
    state.pos = dict(p.pos)
    covered = set(p.pos.values())
    state.clear = {b: b not in covered for b in p.pos}
    state.holding = {"hand": False}
    goal = gt.Multigoal(p.name + "-goal")
    goal.pos = dict(p.goal_pos)
    goal.clear = {b: True for b in p.goal_clear}
    return state, [("achieve", goal)]


def _ours_plan(domain: Domain, problem: Any) -> list[tuple[str, ...]]:
    res = shop.find_plans(domain, problem, plan_tree=False)
    if not res.plans:
        return []
    steps = []
    for step in res.plans[0].steps:
        name = str(step[0]).lstrip("!").lower()
        if name in ACTIONS:
            steps.append((name,) + tuple(str(a).lower() for a in step[1:]))
    return steps


def _theirs_plan(gt: Any, p: BlocksProblem) -> list[tuple[str, ...]]:
    state, todo = _gt_inputs(gt, p)
    with contextlib.redirect_stdout(io.StringIO()):
        plan = gt.find_plan(state, todo)
    if plan is False or plan is None:
        return []
    return [tuple(str(a) for a in step) for step in plan]


def _cpu(fn: Callable[[], Any]) -> float:
    """FN's CPU seconds, the collector's young generation settled first (outside the clock).

    The two planners alternate in one process: without this, a call pays for
    collecting what the other side's call just left in the young generation
    (GTPyhop's copied states left enough that the collector ran inside 38 of
    40 of our 19-block calls that followed one of its, and only 1 in 40 of
    ours run alone).  Collections a call's own allocations trigger still
    fall inside its time.
    """
    gc.collect(0)
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _median_ms(fn: Callable[[], Any], calls: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        times.append((time.process_time() - t0) / calls * 1000)
    return statistics.median(times)


def problems(sizes: list[int], seeds: int) -> list[BlocksProblem]:
    out = [gtpyhop_bw_large_d()]
    out += [from_shop2_file(EXAMPLES / "blocks" / f"problem{n}.lisp") for n in (100, 200, 300)]
    out += [random_problem(n, seed) for n in sizes for seed in range(1, seeds + 1)]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", default="50,100,200,400,800", help="random problem sizes (blocks)")
    ap.add_argument("--seeds", type=int, default=2, help="random problems per size")
    args = ap.parse_args(argv)
    if not available():
        print(f"skipped: {SKIP_REASON}", file=sys.stderr)
        return 0
    try:
        gt = _gtpyhop()
    except ImportError:
        print("skipped: GTPyhop is not installed (python -m pip install -c constraints.txt -e '.[bench]')",
              file=sys.stderr)
        return 0
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
    domain = shop.read_domain(EXAMPLES / "blocks" / "block2.lisp", check=False)
    print(f"# python benchmarks/shop_vs_gtpyhop.py {' '.join(argv if argv is not None else sys.argv[1:])}"
          f"  (GTPyhop strategy {gt.main._current_seek_plan.__name__}; medians of {args.repeats}, CPU ms, "
          "the young generation collected before each call)")
    print(f"# our planner's core: {shop.native.status().reason}")
    print(f"{'problem':22s} {'blocks':>6s} {'steps':>6s} {'GT steps':>8s} {'ours ms':>9s} {'GTPyhop ms':>10s} "
          f"{'ratio':>6s}")
    by_size: dict[int, list[float]] = {}
    for p in problems([int(s) for s in args.sizes.split(",") if s], args.seeds):
        problem = shop.read_problems(shop2_problem_text(p))[p.name.upper()]
        ours_plan = _ours_plan(domain, problem)
        theirs_plan = _theirs_plan(gt, p)
        check_plan(p, ours_plan)
        check_plan(p, theirs_plan)
        ours_t: list[float] = []
        theirs_t: list[float] = []
        for i in range(args.repeats):
            run_ours = lambda: shop.find_plans(domain, problem, plan_tree=False)  # noqa: E731, B023
            state, todo = _gt_inputs(gt, p)
            run_theirs = lambda: gt.find_plan(state, todo)  # noqa: E731, B023
            if i % 2 == 0:
                ours_t.append(_cpu(run_ours))
                theirs_t.append(_cpu(run_theirs))
            else:
                theirs_t.append(_cpu(run_theirs))
                ours_t.append(_cpu(run_ours))
        o, t = statistics.median(ours_t) * 1000, statistics.median(theirs_t) * 1000
        by_size.setdefault(p.size, []).append(o / t)
        mark = "  > goal" if o / t > GOAL_RATIO else ""
        print(f"{p.name:22s} {p.size:6d} {len(ours_plan):6d} {len(theirs_plan):8d} {o:9.2f} {t:10.2f} "
              f"{o / t:6.2f}{mark}", flush=True)
    print()
    for size in sorted(by_size):
        print(f"{size:4d} blocks: ratio ours/GTPyhop median {statistics.median(by_size[size]):5.2f} "
              f"(worst {max(by_size[size]):.2f}, n={len(by_size[size])})")
    p19 = gtpyhop_bw_large_d()
    prob19 = shop.read_problems(shop2_problem_text(p19))[p19.name.upper()]
    fixed19 = _median_ms(lambda: shop.find_plans(domain, prob19, plan_tree=False), 20, max(args.repeats, 5))
    fdom = shop.read_domain(shop.domain_path("forklift"))
    fprob = shop.read_problems(shop.domain_path("forklift-example"))["EXAMPLE"]
    fixedf = _median_ms(lambda: shop.find_plans(fdom, fprob, plan_tree=False), 500, max(args.repeats, 5))
    print(f"fixed cost, domain loaded: 19 blocks {fixed19:.2f} ms (goal <= {GOAL_19_MS}), "
          f"forklift {fixedf:.3f} ms (goal <= {GOAL_FORKLIFT_MS})")
    print(f"goal: ours <= {GOAL_RATIO}x GTPyhop at every size; table name in both encodings: {TABLE!r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
