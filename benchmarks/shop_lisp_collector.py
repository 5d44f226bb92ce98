"""How far past its time limit ``python -m shop`` ends when a form keeps conses alive: this tree against another.

Python's collector runs full passes that no tick can interrupt, over every
live cons (docs/shop-lisp.md, "Fuel").  For each form (a copied tree, a
growing list, both kept alive until the time limit) a child runs
``shop.cli.main`` on a one-operator domain with ``--time-limit`` at the
default memory cap, with a ``gc.callbacks`` entry timing the collector's
full passes.  Printed per form, in seconds from the time limit (the
child's clock, from just before ``main()``): when ``main`` returned
(freeing the structure included) and when the last full pass ended, and the
child's CPU seconds; medians and maxima over --repeats.  With ``--peer DIR``
(a checkout of another commit, e.g. ``git archive COMMIT | tar -x -C DIR``)
the same children run that tree's ``shop``, in turn with ours, so the
machine's load falls on both alike.

    python benchmarks/shop_lisp_collector.py [--repeats 5] [--limit 2] [--peer DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

FORMS = {
    "copy-tree": "(length (copy-tree (dag 40)))",
    "push-list": "(let ((l nil)) (loop (push (list 1 2) l)))",
}

DOMAIN = """(defun dag (n) (let ((x (list 1 2))) (dotimes (i n) (setq x (list x x))) x))
(defdomain growing ((:operator (!go ?x) ((assign ?v {form})) () ())))
(defproblem p growing () ((!go a)))
"""

CHILD = """
import gc, json, sys, time
sys.path.insert(0, sys.argv.pop(1))
passes = []
began = [0.0]
def watch(phase, info):
    if phase == "start":
        began[0] = time.monotonic()
    elif info["generation"] == 2:
        passes.append((began[0], time.monotonic()))
gc.callbacks.append(watch)
from shop.cli import main
start = time.monotonic()
code = main(sys.argv[1:])
end = time.monotonic()
gc.callbacks.remove(watch)
print(json.dumps({"start": start, "end": end, "passes": passes}), file=sys.stderr)
"""


def measure(root: Path, domain: Path, limit: float) -> tuple[float, float, float]:
    """Main's return and the last full pass's end (seconds from the limit), and the child's CPU seconds."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(root), str(domain), str(domain), "--time-limit",
                             str(limit)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, _, usage = os.wait4(proc.pid, 0)
    proc.stderr.close()
    got = json.loads(err.splitlines()[-1])
    deadline = got["start"] + limit
    last = max((end for _, end in got["passes"]), default=got["start"]) - deadline
    return got["end"] - deadline, last, usage.ru_utime + usage.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--limit", type=float, default=2.0, help="the --time-limit of each run (seconds)")
    ap.add_argument("--peer", type=Path, default=None, help="a checkout of another commit to compare with")
    args = ap.parse_args()
    trees = {"ours": Path(__file__).resolve().parent.parent}
    if args.peer is not None:
        trees["peer"] = args.peer.resolve()
    with tempfile.TemporaryDirectory() as tmp:
        for name, form in FORMS.items():
            domain = Path(tmp) / f"{name}.lisp"
            domain.write_text(DOMAIN.format(form=form))
            runs: dict[str, list[tuple[float, float, float]]] = {tree: [] for tree in trees}
            for _ in range(args.repeats):
                for tree, root in trees.items():
                    runs[tree].append(measure(root, domain, args.limit))
            for tree, got in runs.items():
                ended, last, cpu = zip(*got, strict=True)
                print(f"{name:10} {tree:5} main returned {statistics.median(ended):+.2f} s (max {max(ended):+.2f}), "
                      f"last full pass ended {statistics.median(last):+.2f} s (max {max(last):+.2f}) from the "
                      f"{args.limit:g} s limit; CPU {statistics.median(cpu):.2f} s")


if __name__ == "__main__":
    main()
