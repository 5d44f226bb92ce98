"""Our Lisp interpreter against SBCL on a helper-heavy case, side by side in one run.

The same Lisp file (``benchmarks/lisp/apsp.lisp``) runs under both: all-pairs
shortest paths over a graph built from the current state's EDGE facts,
read with SHOP2's ``query-current-state``, as a precondition's ``call``
would ask for it.  Two cases:

* ``floyd``: Floyd-Warshall over an N x N array (arithmetic and ``aref``);
* ``bfs``: a breadth-first search from every node (hash tables and lists).

SBCL compiles the file (``compile-file``) and times each case inside one
process, after a warm-up call; we compile the file once and time
:meth:`shop.lisp.Interpreter.evaluate` of the same call.  CPU seconds per
call, medians over --repeats; the ratio is ours / SBCL.  Also printed: the
one-off costs (compiling the program, starting a run) and the cost of a
trivial precondition form, and our peak memory.  --profile prints where our
time goes (cProfile of the Floyd-Warshall case).

    python benchmarks/shop_lisp.py [--nodes 50] [--degree 4] [--repeats 9] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import random
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shop.lisp import LispProgram, PlannerView, read_program  # noqa: E402

SOURCE = ROOT / "benchmarks" / "lisp" / "apsp.lisp"
CASES = {
    "floyd": "(shortest-distance 'n0 'n{last})",
    "bfs": "(total-hops)",
}


def edges(nodes: int, degree: int, seed: int) -> list[tuple[str, str, str, int]]:
    """A random directed graph: each node has DEGREE successors, weights 1-9."""
    rnd = random.Random(seed)
    out = []
    for i in range(nodes):
        for j in rnd.sample([k for k in range(nodes) if k != i], degree):
            out.append(("EDGE", f"N{i}", f"N{j}", rnd.randint(1, 9)))
    return out


def _median_cpu(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def ours(facts: list[tuple[Any, ...]], nodes: int, repeats: int, profile: bool) -> dict[str, Any]:
    t0 = time.process_time()
    program = LispProgram.from_files([SOURCE])
    compile_s = time.process_time() - t0
    view = PlannerView(atoms_for=lambda p: [f for f in facts if f[0] == p])
    start_s = _median_cpu(lambda: program.interpreter(view=view), repeats)
    run = program.interpreter(view=view)
    out: dict[str, Any] = {"compile": compile_s, "start": start_s}
    for name, text in CASES.items():
        (form,) = read_program(text.format(last=nodes - 1)).forms
        out[name + "-value"] = run.evaluate(form)  # warm-up (and the form is compiled once)
        out[name] = _median_cpu(lambda form=form: run.evaluate(form), repeats)
    (small,) = read_program("(< (+ ?x 1) ?y)").forms
    bindings = {"?X": 3, "?Y": 9}
    run.evaluate(small, bindings)
    out["precondition"] = _median_cpu(lambda: [run.evaluate(small, bindings) for _ in range(1000)], repeats) / 1000
    if profile:
        (form,) = read_program(CASES["floyd"].format(last=nodes - 1)).forms
        prof = cProfile.Profile()
        prof.runcall(lambda: [run.evaluate(form) for _ in range(5)])
        print("\nwhere our time goes (cProfile, 5 Floyd-Warshall calls, by own time):", file=sys.stderr)
        pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(8)
    out["rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


_DRIVER = """
(defparameter *facts* '({facts}))
(defun query-current-state (predicate)
  (remove-if-not (lambda (atom) (eq (car atom) predicate)) *facts*))
(load (compile-file "{source}" :output-file "{fasl}"))
(defun median-seconds (thunk repeats)
  (funcall thunk)
  (let ((times nil))
    (dotimes (i repeats)
      (let ((t0 (get-internal-run-time)))
        (funcall thunk)
        (push (- (get-internal-run-time) t0) times)))
    (/ (nth (floor repeats 2) (sort times #'<)) (float internal-time-units-per-second 1d0))))
(defun bench (name thunk repeats)
  (format t "~&BENCH ~a ~,9f ~s~%" name (/ (median-seconds (lambda () (dotimes (i 10) (funcall thunk))) repeats) 10)
          (funcall thunk)))
{cases}
"""


def sbcl(facts: list[tuple[Any, ...]], nodes: int, repeats: int) -> dict[str, Any] | None:
    if shutil.which("sbcl") is None:
        return None
    fact_text = " ".join("(" + " ".join(str(x) for x in f) + ")" for f in facts)
    cases = "\n".join(f"(bench \"{name}\" (lambda () {text.format(last=nodes - 1)}) {repeats})"
                      for name, text in CASES.items())
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "driver.lisp"
        script.write_text(_DRIVER.format(facts=fact_text, source=SOURCE, fasl=Path(tmp) / "apsp.fasl", cases=cases))
        proc = subprocess.run(["sbcl", "--script", str(script)], capture_output=True, text=True, timeout=600)
    out: dict[str, Any] = {}
    for line in proc.stdout.splitlines():
        if line.startswith("BENCH "):
            _, name, seconds, value = line.split(" ", 3)
            out[name] = float(seconds)
            out[name + "-value"] = value
    if set(CASES) - set(out):
        raise SystemExit(f"SBCL did not report every case:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--nodes", type=int, default=50)
    parser.add_argument("--degree", type=int, default=4)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--profile", action="store_true", help="print where our time goes (cProfile)")
    args = parser.parse_args()
    facts = edges(args.nodes, args.degree, args.seed)
    print(f"shop_lisp: {args.nodes} nodes, {len(facts)} edge facts, seed {args.seed}, "
          f"medians of {args.repeats} (CPU seconds per call)")
    mine = ours(facts, args.nodes, args.repeats, args.profile)
    theirs = sbcl(facts, args.nodes, args.repeats)
    if theirs is None:
        print("SBCL is not installed: our figures alone")
    print(f"{'case':10s} {'ours (ms)':>10s} {'SBCL (ms)':>10s} {'ratio':>7s}  value")
    for name in CASES:
        row = f"{name:10s} {mine[name] * 1e3:10.3f}"
        if theirs is not None:
            if str(mine[name + "-value"]) != theirs[name + "-value"]:
                raise SystemExit(f"{name}: ours gives {mine[name + '-value']}, SBCL {theirs[name + '-value']}")
            row += f" {theirs[name] * 1e3:10.3f} {mine[name] / theirs[name]:7.1f}"
        print(row + f"  {mine[name + '-value']}")
    print(f"compiling the program once: {mine['compile'] * 1e3:.1f} ms; starting a run: {mine['start'] * 1e3:.3f} ms; "
          f"a precondition (< (+ ?x 1) ?y): {mine['precondition'] * 1e6:.1f} us")
    print(f"our peak RSS: {mine['rss_mib']:.1f} MiB")


if __name__ == "__main__":
    main()
