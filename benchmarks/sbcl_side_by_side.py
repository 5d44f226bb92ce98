"""Our planner and a SHOP under SBCL (SHOP2 or SHOP3), timed on the same example problems in one run.

``shop_vs_sbcl.py`` and ``shop_vs_shop3.py`` differ only in the peer they
load into the SBCL image and in how they print the comparison; the timing
on both sides lives here so that the two ratios mean the same thing. Ours
is the in-process ``find_plans`` call on a domain read beforehand; the
peer's is ``find-plans`` timed inside one SBCL image that loads every file
first and runs a full GC before each call (SBCL's start-up excluded).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))

from shop_suites import THIRD_PARTY, Case, cases  # noqa: E402

import shop  # noqa: E402
from shop.loader import Library, load_source  # noqa: E402

ORACLE_LIB = THIRD_PARTY / "oracle" / "oracle-lib.lisp"  # defines anchor-load, used by the driver
DEFAULT_SUITES = ("blocks", "logistic", "depots")

Timings = dict[str, tuple[float, int]]  # a case's label -> (median seconds, plan steps)
Row = tuple[Case, int, int, float, float]  # case, our steps, the peer's steps, our seconds, the peer's seconds
__all__ = ["DEFAULT_SUITES", "ORACLE_LIB", "THIRD_PARTY", "Row", "Timings", "add_case_options", "bench_driver",
           "side_by_side", "time_in_sbcl", "time_ours"]


def add_case_options(ap: argparse.ArgumentParser, repeats: int) -> None:
    """The options both comparisons take: which problems, how many runs each, which clock."""
    ap.add_argument("--suite", action="append", help="suite(s) to run (default: blocks, logistic, depots)")
    ap.add_argument("--repeats", type=int, default=repeats)
    ap.add_argument("--quick", action="store_true", help="only the first 5 problems of each suite")
    ap.add_argument("--wall", action="store_true", help="wall-clock instead of CPU seconds")


def time_ours(group: list[Case], repeats: int, wall: bool) -> Timings:
    """Our ``find_plans`` on each case, each library read once and outside the clock."""
    out: Timings = {}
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


def _lisp_files(group: list[Case]) -> list[Path]:
    """Every domain and problem file the group needs, each once, in the order first needed."""
    files: list[Path] = []
    for c in group:
        for f in (c.domain_file, c.problem_file):
            if f not in files:
                files.append(f)
    return files


def time_in_sbcl(group: list[Case], repeats: int, wall: bool, *, loader: Path, planner_package: str,
                 peer: str) -> Timings:
    """The peer's ``find-plans`` on each case, in one SBCL image that ``loader`` loads the peer into.

    Exits (saying so, with the end of SBCL's stderr) when the image printed
    no result at all: a comparison with nothing on one side means nothing.
    """
    with tempfile.TemporaryDirectory() as tmp:
        driver = Path(tmp) / "driver.lisp"
        body = [bench_driver(planner_package)]
        body += [f'(anchor-load "{f}")' for f in _lisp_files(group)]
        body += [f'(bench-one \'{c.problem} "{c.label}" {repeats})' for c in group]
        driver.write_text("\n".join(body) + "\n")
        proc = subprocess.run(
            ["sbcl", "--dynamic-space-size", "6000", "--control-stack-size", "256MB", "--noinform",
             "--non-interactive", "--load", str(loader),
             "--eval", "(in-package :shop2-user)", "--load", str(ORACLE_LIB), "--load", str(driver)],
            capture_output=True, text=True, cwd=str(group[0].problem_file.parent))
    out: Timings = {}
    for line in proc.stdout.splitlines():
        if line.startswith("BENCH\t"):
            _, label, cpu, real, steps = line.split("\t")
            values = [float(v) for v in (real if wall else cpu).split(",")]
            out[label] = (statistics.median(values), int(steps))
    if not out:
        print(proc.stderr[-2000:], file=sys.stderr)
        raise SystemExit(f"{peer} under SBCL produced no results")
    return out


def side_by_side(suites: tuple[str, ...], *, quick: bool, repeats: int, wall: bool,
                 peer: Callable[[list[Case], int, bool], Timings]) -> list[Row]:
    """One row per problem of each suite (its first 5 with ``quick``): ours, then the peer, suite by suite.

    A problem the peer gave no figure for gets NaN seconds and -1 steps, so
    the table shows it rather than dropping it.
    """
    rows: list[Row] = []
    for suite in suites:
        group = cases((suite,))
        if quick:
            group = group[:5]
        print(f"suite {suite}: {len(group)} problems", file=sys.stderr, flush=True)
        ours = time_ours(group, repeats, wall)
        theirs = peer(group, repeats, wall)
        for c in group:
            o, steps = ours[c.label]
            s, ssteps = theirs.get(c.label, (float("nan"), -1))
            rows.append((c, steps, ssteps, o, s))
    return rows
