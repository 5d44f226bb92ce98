"""Hostile Lisp in a domain, end to end: ``python -m shop --time-limit 2 --mem-limit 64M`` as a real child.

Each domain's operator precondition assigns a hostile form (as a domain
file's ``assign`` or a robot's fact reaching ``call`` would).  The child
must end within its time limit + 0.5 s, with exit status 1 (``no plan found
... (time limit reached)``) or 2 (``error: ...``, the memory cap or a
refusal), one line on stderr and no traceback, and its peak RSS (from
``wait4``) must stay under the cap plus what a benign run of the same
command peaks at (the interpreter's own size).  The wall time is compared
with a benign run measured just before (CPU seconds strictly; wall seconds
allowing the time either run waited for a CPU, nothing on an idle machine, up
to half the bound).

Forms that keep what they build alive (a copied tree, a growing list) also
run at the default memory cap in a child that times the collector's full
passes: after the first, none may begin that twice the last would end past
the limit, and the child may spend at most 0.25 s of CPU past it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shop.lisp.fuel import GC_LOOKAHEAD

LIMIT_S = 2.0
CAP = 64 << 20
MARGIN = 16 << 20
"""Beyond the benign run's peak: a traceback's frames, a DAG's conses, allocator slack."""
WAIT_ALLOWANCE_S = (LIMIT_S + 0.5) / 2
"""The most wall time past its CPU time a hostile child may spend waiting for a CPU (half its bound)."""
GC_MARGIN_S = 0.25
"""The CPU seconds a run that keeps conses alive may spend past its time limit: the last tick, freeing them."""

DAG = "(defun dag (n) (let ((x (list 1 2))) (dotimes (i n) (setq x (list x x))) x))"
RING = "(defun ring () (let ((l (list 1 2 3))) (setf (cdr (last l)) l) l))"

CASES = {
    "equal-shared": ("(equal (dag 40) (dag 40))", 1, "time limit reached"),
    "print-shared": ("(length (prin1-to-string (dag 40)))", None, ""),
    "format-s-shared": ("(length (format nil \"~S\" (dag 40)))", None, ""),
    # a copy, unlike a walk, keeps what it builds: the collector's full passes over it grow with it, and the
    # run stops before one that would end past the deadline (test_the_collector_runs_no_full_pass_past_...)
    "copy-tree-shared": ("(length (copy-tree (dag 40)))", None, ""),
    "print-circular": ("(prin1-to-string (ring))", 2, "printing circular structure is refused"),
    "equal-circular": ("(equal (ring) (ring))", 1, "time limit reached"),
    "big-powers": ("(let ((l nil)) (dotimes (i 3000) (push (expt 7 150000) l)) (length l))", None, ""),
    "big-shifts": ("(let ((l nil)) (dotimes (i 3000) (push (ash 1 500000) l)) (length l))", 2,
                   "memory cap of 67108864 bytes exceeded"),
    "format-padding": ("(format nil \"~v@A\" 100000000 1)", 2, "memory cap of 67108864 bytes exceeded"),
    "string-doubling": ("(let ((s \"ab\")) (dotimes (i 40) (setq s (concatenate 'string s s))) (length s))", 2,
                        "memory cap of 67108864 bytes exceeded"),
}


def _domain(tmp_path: Path, name: str, form: str) -> Path:
    path = tmp_path / f"{name}.lisp"
    path.write_text(f"{DAG}\n{RING}\n(defdomain hostile ((:operator (!go ?x) ((assign ?v {form})) () ())))\n"
                    "(defproblem p hostile () ((!go a)))\n")
    return path


def _run(path: Path, cap: int = CAP) -> tuple[int, str, str, float, float, int]:
    """Exit status, stdout, stderr, wall and CPU seconds, and peak RSS in bytes of one child."""
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "shop", str(path), str(path), "--time-limit", str(LIMIT_S),
                             "--mem-limit", f"{cap >> 20}M"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None and proc.stderr is not None
    out = proc.stdout.read()  # a line or two each: neither pipe can fill while the other is read
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)  # reaped here, with the child's own rusage
    wall = time.monotonic() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stdout.close()
    proc.stderr.close()
    return proc.returncode, out, err, wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024


@pytest.fixture(scope="module")
def benign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _domain(tmp_path_factory.mktemp("benign"), "benign", "(+ 1 2)")


def test_the_benign_domain_plans(benign: Path) -> None:
    code, out, err, _, _, _ = _run(benign)
    assert (code, out, err) == (0, "(((!GO A)))\n", "")


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_hostile_domain_ends_within_its_limits(name: str, benign: Path, tmp_path: Path) -> None:
    form, want_code, want_text = CASES[name]
    cap = CAP
    hostile = _domain(tmp_path, name, form)
    _, _, _, base_wall, base_cpu, base_peak = _run(benign)
    code, out, err, wall, cpu, peak = _run(hostile, cap)
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    if want_code is None:  # the clock or the cap, whichever the machine's speed reaches first
        assert (code, lines[0]) in ((1, "no plan found for problem P (time limit reached)"),) or (
            code == 2 and f"memory cap of {cap} bytes exceeded" in lines[0]), err
    else:
        assert code == want_code, err
        assert want_text in lines[0]
    assert out.strip() in ("NIL", ""), out
    # CPU seconds are the machine-independent figure: an unpolled builtin keeps computing past the deadline
    assert cpu <= base_cpu + LIMIT_S + 0.5, f"{name}: {cpu:.2f} s of CPU against a benign {base_cpu:.2f} s"
    # wall seconds too: the child never blocks once it has read its files, so what it did not spend on a CPU
    # it spent waiting for one (the suite's other worker shares a 2-core machine).  That waiting is allowed,
    # but never more than half the limit: a child that blocked or slept past its deadline still fails.
    waiting = min(max(0.0, base_wall - base_cpu, wall - cpu), WAIT_ALLOWANCE_S)
    assert wall <= base_wall + LIMIT_S + 0.5 + waiting, \
        f"{name}: {wall:.2f} s against a benign {base_wall:.2f} s ({waiting:.2f} s of it allowed as waiting)"
    assert peak <= base_peak + cap + MARGIN, f"{name}: peak {peak >> 20} MiB against a benign {base_peak >> 20} MiB"


COLLECTED = """
import gc, json, sys, time
import shop.cli
log = []  # (what, wall, cpu): the collector's full passes, the planner's start, main's end
def watch(phase, info):
    if info["generation"] == 2:
        log.append((phase, time.monotonic(), time.process_time()))
def planned(*args, **kwargs):  # the real find_plans, with the moment its time limit starts noted
    log.append(("plan", time.monotonic(), time.process_time()))
    return find_plans(*args, **kwargs)
find_plans, shop.cli.find_plans = shop.cli.find_plans, planned
gc.callbacks.append(watch)
code = shop.cli.main(sys.argv[1:])
log.append(("end", time.monotonic(), time.process_time()))
gc.callbacks.remove(watch)
print(json.dumps({"code": code, "log": log}), file=sys.stderr)
"""
"""``python -m shop`` with the collector's full passes timed, wall and CPU: a real child, nothing replaced."""

GROWING = {
    # every copied cons stays alive: a tree costs the collector about a microsecond a cons, and on the code
    # before the fix the deadline fell inside a pass that ended up to 0.8 s late
    "copy-tree": "(length (copy-tree (dag 40)))",
    # a million conses in one list: cheaper passes, the same look-ahead
    "push": "(let ((l nil)) (loop (push (list 1 2) l)))",
}
TICK_S = 0.1
"""Between two looks at the clock (4096 steps, a few milliseconds of CPU; more when the machine is loaded)."""


def _cpu_at(log: list[tuple[str, float, float]], when: float) -> float:
    """The child's CPU seconds at the wall time WHEN, between the two logged moments around it."""
    before = max((e for e in log if e[1] <= when), key=lambda e: e[1])
    after = min((e for e in log if e[1] >= when), key=lambda e: e[1], default=None)
    if after is None or after[1] == before[1]:
        return before[2]
    return before[2] + (after[2] - before[2]) * (when - before[1]) / (after[1] - before[1])


@pytest.mark.parametrize("name", sorted(GROWING))
def test_the_collector_runs_no_full_pass_past_the_time_limit(name: str, tmp_path: Path) -> None:
    # At the default memory cap (256 MiB).  What is checked is what the code decides, not the wall time a
    # loaded machine stretches: after the run's first full pass (which nothing can foresee), no pass began
    # when twice the last one would end past the deadline, and the child spent at most GC_MARGIN_S seconds
    # of CPU past the deadline (the pass under way, the error's way out, freeing the structure).
    path = _domain(tmp_path, name, GROWING[name])
    proc = subprocess.run([sys.executable, "-c", COLLECTED, str(path), str(path), "--time-limit", str(LIMIT_S)],
                          capture_output=True, text=True, timeout=120)
    *lines, report = proc.stderr.splitlines()
    assert lines == ["no plan found for problem P (time limit reached)"], proc.stderr
    got = json.loads(report)
    assert got["code"] == 1
    log = [tuple(e) for e in got["log"]]
    (planned,) = [wall for what, wall, _ in log if what == "plan"]
    deadline = planned + LIMIT_S
    starts = [wall for what, wall, _ in log if what == "start" and wall >= planned]
    ends = [wall for what, wall, _ in log if what == "stop" and wall >= planned]
    passes = list(zip(starts, ends, strict=False))
    # one is enough: under a heavy load the first pass can be long enough to stop the run right after it
    assert passes, "the form kept too little alive to make the collector run a full pass"
    timeline = ", ".join(f"{start - deadline:+.2f} to {end - deadline:+.2f}" for start, end in passes)
    for (start0, end0), (start1, _) in zip(passes, passes[1:], strict=False):
        assert start1 + GC_LOOKAHEAD * (end0 - start0) <= deadline + TICK_S, \
            f"a full pass began that twice the last would end past the deadline: {timeline}"
    end_wall, end_cpu = log[-1][1], log[-1][2]
    past = end_cpu - _cpu_at(log, deadline) if end_wall > deadline else 0.0
    assert past <= GC_MARGIN_S, f"{past:.2f} s of CPU past the deadline; full passes: {timeline}"


def test_mem_limit_sets_the_cap_of_each_evaluation(tmp_path: Path) -> None:
    # 8 MB of string: within the default 256 MiB, over a 4M cap
    path = _domain(tmp_path, "eight", "(length (make-string 2000000))")
    ok = subprocess.run([sys.executable, "-m", "shop", str(path), str(path)], capture_output=True, text=True,
                        timeout=120)
    assert (ok.returncode, ok.stdout, ok.stderr) == (0, "(((!GO A)))\n", "")
    capped = subprocess.run([sys.executable, "-m", "shop", str(path), str(path), "--mem-limit", "4M"],
                            capture_output=True, text=True, timeout=120)
    assert capped.returncode == 2 and capped.stdout == ""
    assert capped.stderr.startswith("error: memory cap of 4194304 bytes exceeded (make-string of 2000000 characters")
    assert len(capped.stderr.splitlines()) == 1


def test_mem_limit_needs_a_size(tmp_path: Path) -> None:
    path = _domain(tmp_path, "benign", "(+ 1 2)")
    bad = subprocess.run([sys.executable, "-m", "shop", str(path), str(path), "--mem-limit", "lots"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "expected a size such as 64M, 512K or 1G, found 'lots'" in bad.stderr
