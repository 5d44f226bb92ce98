"""One operator applied (and undone) over and over: the planner's fast path against its general path.

The cases are the operators the profiled problems apply most (see
``shop_profile.py``): logistics' ``!fly-airplane`` deleting a protected
``airplane-at`` (a violation: 9,612 of the 10,212 operators of
``log-ran-60-3``), a ``!load-truck`` that takes a protection off under
about thirty, and the 19-block problem's ``!unstack``, ``!assert`` of a
one-atom list and ``!!inop``.  Each is applied to the problem's initial
state by ``Planner.apply_operator`` N times (undone after each success),
once by a planner with its fast paths and once by one without
(``fast_paths=False``, the reference the fast paths are tested against),
alternately; printed: microseconds per application (median of --repeats)
and their ratio.

    python benchmarks/shop_operators.py [--n 5000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from shop_profile import load  # noqa: E402
from shop_suites import SKIP_REASON, available  # noqa: E402

from shop.model import Domain, Operator, Problem  # noqa: E402
from shop.planner import Planner  # noqa: E402

Case = tuple[str, Operator, tuple[Any, ...], tuple[Any, ...]]


def _facts(planner: Planner, pred: str) -> list[tuple[Any, ...]]:
    return [a for a in planner.state.atoms() if a[0] == pred]


def _cases(name: str, domain: Domain, problem: Problem) -> list[Case]:
    """The cases of the module's docstring on problem NAME: (label, operator, task, protections)."""
    planner = Planner(domain, problem)
    ops = domain.operators
    if name == "log-ran-60-3":
        planes = _facts(planner, "AIRPLANE-AT")
        trucks = _facts(planner, "TRUCK-AT")
        prot = tuple((a, 1) for a in planes + trucks)
        plane = planes[0]
        obj = next(o for o in _facts(planner, "OBJ-AT") if any(t[2] == o[2] for t in trucks))
        truck = next(t for t in trucks if t[2] == obj[2])
        return [("fly-airplane, protected (violated)", ops["!FLY-AIRPLANE"],
                 ("!FLY-AIRPLANE", plane[1], plane[2], "NOWHERE"), prot),
                ("load-truck, 1 of ~30 protections off", ops["!LOAD-TRUCK"],
                 ("!LOAD-TRUCK", obj[1], truck[1], obj[2]), prot)]
    clear = {a[1] for a in _facts(planner, "CLEAR")}
    on = next(a for a in _facts(planner, "ON") if a[1] in clear)
    return [("unstack", ops["!UNSTACK"], ("!UNSTACK", on[1], on[2]), ()),
            ("assert of one atom", ops["!ASSERT"], ("!ASSERT", (("DONT-MOVE", on[1]),)), ()),
            ("!!inop", ops["!!INOP"], ("!!INOP",), ())]


def _us_per_application(planner: Planner, case: Case, n: int) -> float:
    _label, op, task, prot = case
    apply = planner.apply_operator
    retract = planner.state.retract
    t0 = time.process_time()
    for _ in range(n):
        applied = apply(op, task, {}, prot)
        if applied is not None:
            retract(applied.tag)
    return (time.process_time() - t0) / n * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000, help="applications per measurement")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    if not available():
        print(f"skipped: {SKIP_REASON}", file=sys.stderr)
        return 0
    print(f"# python benchmarks/shop_operators.py {' '.join(argv if argv is not None else sys.argv[1:])}")
    print(f"{'case':52s} {'fast us':>8s} {'general us':>10s} {'ratio':>6s}")
    for name in ("log-ran-60-3", "blocks19"):
        domain, problem = load(name)
        for case in _cases(name, domain, problem):
            fast_planner = Planner(domain, problem)
            general = Planner(domain, problem, fast_paths=False)
            fast: list[float] = []
            slow: list[float] = []
            for _ in range(args.repeats):
                fast.append(_us_per_application(fast_planner, case, args.n))
                slow.append(_us_per_application(general, case, args.n))
            f, g = statistics.median(fast), statistics.median(slow)
            print(f"{name + ': ' + case[0]:52s} {f:8.2f} {g:10.2f} {f / g:6.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
