"""What the bounded builtins cost on normal data: this tree against another checkout, in one run.

The builtins that walk, compare, hash and print structure poll the fuel
and charge the memory cap (docs/shop-lisp.md, "Bounded builtins").  This
times them on ordinary values (short lists of atoms, an alist, a nested
list, an ``equal`` hash table, FORMAT of a list) and on benchmarks/shop_lisp.py's
two all-pairs cases (the hot path of a helper-heavy domain; milliseconds
there, shown as microseconds like the rest), so that the cost of the
polling shows: CPU microseconds per evaluation, medians over --repeats,
for this tree and, with ``--peer DIR`` (a checkout of another commit, e.g.
``git archive COMMIT | tar -x -C DIR``), for that tree: each tree runs in a
child process and the two are asked in turn, case by case, so the
machine's load falls on both alike; the ratio is ours / peer.

    python benchmarks/shop_lisp_bounded.py [--repeats 9] [--peer DIR]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

PROGRAM = """
(defparameter *alist* (loop for i below 50 collect (cons (list 'k i) i)))
(defparameter *tree* '((a (b c) (d (e f))) (g h) ((i) j) k (l m (n (o p)))))
(defparameter *table* (let ((h (make-hash-table :test 'equal)))
                        (dolist (p *alist* h) (setf (gethash (car p) h) (cdr p)))))
(defparameter *row* (loop for i below 20 collect i))
"""

CASES = {
    "equal-tree": "(equal *tree* (copy-tree *tree*))",
    "assoc-equal": "(assoc '(k 49) *alist* :test #'equal)",
    "gethash-equal": "(gethash (list 'k 25) *table*)",
    "member-equal": "(member '(k 40) (mapcar #'car *alist*) :test 'equal)",
    "copy-tree": "(copy-tree *tree*)",
    "subst": "(subst 'z 'e *tree*)",
    "prin1-tree": "(prin1-to-string *tree*)",
    "format-row": "(format nil \"~{~a~^, ~}\" *row*)",
    "format-pad": "(format nil \"~10@a|~5,'0d\" 'abc 42)",
    "remove-duplicates": "(remove-duplicates *row*)",
    "sort": "(sort (copy-list *row*) #'>)",
    "expt": "(expt 3 40)",
}

APSP = {  # benchmarks/shop_lisp.py's two cases, over the same graph: the hot path of a helper-heavy domain
    "apsp-floyd": "(shortest-distance 'n0 'n49)",
    "apsp-bfs": "(total-hops)",
}


def serve(root: Path) -> None:
    """Answer each case name read on stdin with the CPU microseconds of one evaluation of it (ROOT's shop.lisp)."""
    sys.path.insert(0, str(root))
    import random

    from shop.lisp import LispProgram, PlannerView, read_program

    rnd = random.Random(7)
    facts = [("EDGE", f"N{i}", f"N{j}", rnd.randint(1, 9))
             for i in range(50) for j in rnd.sample([k for k in range(50) if k != i], 4)]
    program = LispProgram.from_files([root / "benchmarks" / "lisp" / "apsp.lisp"])
    program.load_text(PROGRAM, "bench.lisp")
    run = program.interpreter(view=PlannerView(atoms_for=lambda p: [f for f in facts if f[0] == p]))
    forms = {}
    for name, text in {**CASES, **APSP}.items():
        (forms[name],) = read_program(text).forms
        run.evaluate(forms[name])  # compiled once
    for line in sys.stdin:
        name = line.strip()
        form = forms[name]
        inner = 5 if name in APSP else 1000
        t0 = time.process_time()
        for _ in range(inner):
            run.evaluate(form)
        print((time.process_time() - t0) / inner * 1e6, flush=True)


class _Child:
    def __init__(self, root: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve", str(root.resolve())],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def time(self, name: str) -> float:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(name + "\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--peer", type=Path, default=None, help="another checkout to compare with")
    parser.add_argument("--serve", type=Path, default=None, help=argparse.SUPPRESS)  # a measuring child
    args = parser.parse_args()
    if args.serve is not None:
        serve(args.serve)
        return
    ours = _Child(Path(__file__).resolve().parents[1])
    peer = _Child(args.peer) if args.peer is not None else None
    names = [*CASES, *APSP]
    mine: dict[str, list[float]] = {n: [] for n in names}
    theirs: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(args.repeats):  # interleaved, so that the machine's load falls on both alike
        for name in names:
            mine[name].append(ours.time(name))
            if peer is not None:
                theirs[name].append(peer.time(name))
    ours.close()
    if peer is not None:
        peer.close()
    print(f"bounded builtins on normal data: CPU us per evaluation, medians of {args.repeats} (interleaved)")
    print(f"{'case':20s} {'ours':>9s}" + (f" {'peer':>9s} {'ratio':>7s}" if peer else ""))
    ratios = []
    for name in names:
        us = statistics.median(mine[name])
        line = f"{name:20s} {us:9.2f}"
        if peer is not None:
            them = statistics.median(theirs[name])
            ratios.append(us / them)
            line += f" {them:9.2f} {us / them:7.2f}"
        print(line)
    if ratios:
        ratios.sort()
        print(f"median ratio {statistics.median(ratios):.2f} (min {ratios[0]:.2f}, max {ratios[-1]:.2f})")


if __name__ == "__main__":
    main()
