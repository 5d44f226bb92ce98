"""Proofs and task networks nested deeper than a thread's stack end in RecursionError, never in a dead process.

Compiled by mypyc, the prover's calls run on the C stack, which Python's
recursion limit does not watch: past its end the process dies (a
segmentation fault, returncode -11).  The prover counts its levels against
the stack its thread has (``shop.stack``).  Every recursive path of the
prover (tests/shop/deep_shapes.py: recursive axioms proved ground, searched,
tabled, from operators and methods; long conjunctions, compiled or not;
nested not, and, or, imply, forall; a deeply nested axiom body) is planned
in child processes, in a thread with the robot's 512 KiB stack and in the
main thread, at a size far past either.  So are task networks nested by a
recursive method (``:ordered``, ``:unordered`` and both in turn) and a
problem's own nested task list: the planner bounds each network it makes
(``shop.stack.network_depth_limit``), since the compiled task-network
functions recurse once per level.  Read on whichever build the install
made; run with ``SHOP_PURE_PYTHON=1`` too.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import shop.stack
from shop import native

HERE = Path(__file__).resolve().parent
SHAPES_PY = HERE / "deep_shapes.py"
ROBOT_THREAD_KIB = 512  # robot/cli.py and robot/fleet/member.py start their threads so
COMPILED = native.status().compiled and "shop.prover" in native.CORE

sys.path.insert(0, str(HERE))
from deep_shapes import SHAPES  # noqa: E402


def _outcome(shape: str, n: int, kib: int, *flags: str) -> str:
    out = subprocess.run([sys.executable, str(SHAPES_PY), shape, str(n), str(kib), *flags], capture_output=True,
                         text=True, timeout=600, check=False)
    assert out.returncode == 0, f"{shape} {n} in {kib} KiB: the process died ({out.returncode}): {out.stderr[-2000:]}"
    return out.stdout.strip()


def _size(shape: str) -> int:
    # as deep as the reader reads in a main thread (nested expressions), or far deeper (chains)
    return 2500 if shape.startswith("nested") else 20000


#: The shapes that nest the task network, not a proof (the planner's own guard, shop.stack.network_depth_limit).
NETWORKS = ("nested-network", "nested-unordered-network", "nested-mixed-network", "nested-task-list")


@pytest.mark.parametrize("where", ["robot-thread", "main-thread"])
@pytest.mark.parametrize("shape", sorted(set(SHAPES) - {"lisp-call", *NETWORKS}))
def test_a_proof_too_deep_for_the_stack_raises_recursion_error(shape: str, where: str) -> None:
    flags = ("--main",) if where == "main-thread" else ()
    said = _outcome(shape, _size(shape), ROBOT_THREAD_KIB, *flags)
    # the source build nests Python frames (on the heap): a (not (not ...)) 2,500 deep is within its limit
    assert said.startswith("RecursionError ") or (not COMPILED and said == "plans 1"), said
    if COMPILED:
        assert "proof nested deeper than" in said, said


@pytest.mark.parametrize(("shape", "n"), [("reach-ground", 100), ("reach-first", 100), ("conjunction", 100),
                                          ("nested-forall", 50)])
def test_a_proof_the_robots_thread_holds_is_still_made_there(shape: str, n: int) -> None:
    assert _outcome(shape, n, ROBOT_THREAD_KIB) == "plans 1"


@pytest.mark.parametrize("shape", NETWORKS)
def test_a_network_too_deep_for_the_robots_thread_raises_recursion_error(shape: str) -> None:
    # 5,000 levels (the mixed shape 10,000) killed a compiled 512 KiB thread before the guard; a task list is read
    # as deep as the reader goes in a main thread
    said = _outcome(shape, 2500 if shape == "nested-task-list" else 5000, ROBOT_THREAD_KIB)
    if COMPILED:
        assert said.startswith("RecursionError task network nested deeper than "), said
        assert f"this thread's stack of {ROBOT_THREAD_KIB} KiB" in said, said
    else:  # from source the network's levels are Python frames, bounded by Python's recursion limit alone
        assert said == "plans 1" or said.startswith("RecursionError "), said


@pytest.mark.parametrize(("shape", "n"), [("nested-network", 1000), ("nested-unordered-network", 1000),
                                          ("nested-mixed-network", 900), ("nested-task-list", 1000)])
def test_a_network_the_robots_thread_holds_is_still_planned_there(shape: str, n: int) -> None:
    assert _outcome(shape, n, ROBOT_THREAD_KIB) == "plans 1"


def test_a_main_thread_still_plans_a_network_five_thousand_levels_deep() -> None:
    assert _outcome("nested-network", 5000, ROBOT_THREAD_KIB, "--main") == "plans 1"


def test_a_lisp_function_recursing_without_end_from_a_precondition_is_a_clean_error() -> None:
    said = _outcome("lisp-call", 100000, ROBOT_THREAD_KIB)
    assert said.startswith("ShopError LispRuntimeError") and "too deep" in said, said


@pytest.mark.skipif(not COMPILED, reason="the prover runs from source here: its frames are not on the C stack")
def test_compiled_a_thread_with_a_larger_stack_holds_a_deeper_proof() -> None:
    # 1,200 links: past the guard's 138 levels in the robot's thread, within a 64 MiB one
    assert _outcome("reach-ground", 1200, ROBOT_THREAD_KIB).startswith("RecursionError proof nested deeper than")
    assert _outcome("reach-ground", 1200, 64 * 1024) == "plans 1"


_THREADS = """
import json, sys, threading
import shop.stack
out = []
for kib in map(int, sys.argv[1:]):
    threading.stack_size(kib * 1024)
    t = threading.Thread(target=lambda: out.append((shop.stack.thread_stack_bytes(), shop.stack.proof_depth_limit(),
                                                   shop.stack.network_depth_limit())))
    t.start()
    t.join()
print(json.dumps(out))
"""
"""Threads started with each stack size in turn, in a fresh process: glibc gives a new thread the cached stack
of a finished one when that is big enough (up to four times what was asked), so in this process, after other
tests' threads, a thread asking for 4 MiB may really get 8 MiB (and the guard rightly counts on 8)."""


def test_the_stack_a_thread_was_started_with_is_what_the_guard_counts_on() -> None:
    out = subprocess.run([sys.executable, "-c", _THREADS, "512", "4096"], capture_output=True, text=True,
                         timeout=60, check=True)
    (small_bytes, small, small_net), (large_bytes, large, large_net) = json.loads(out.stdout)
    assert 448 * 1024 <= small_bytes <= 512 * 1024 + 64 * 1024, small_bytes  # glibc may add its guard page
    assert 4032 * 1024 <= large_bytes <= 4096 * 1024 + 64 * 1024, large_bytes
    if COMPILED:
        assert 100 < small < small_bytes // 2048 and small < large <= large_bytes // shop.stack.BYTES_PER_LEVEL
        # a network level takes at most 147 bytes compiled (measured): the robot's thread holds 2,048 of them
        assert 1000 < small_net < small_bytes // 147 and small_net < large_net, (small_net, large_net)
    else:
        assert small == large == small_net == large_net == sys.maxsize  # from source: Python's recursion limit alone


@pytest.mark.skipif(not COMPILED, reason="the prover runs from source here: only Python's recursion limit applies")
def test_compiled_the_guard_allows_no_more_than_pythons_recursion_limit_would() -> None:
    before = sys.getrecursionlimit()
    try:
        sys.setrecursionlimit(1000)
        assert shop.stack.proof_depth_limit() == 1000 // shop.stack.FRAMES_PER_LEVEL
        sys.setrecursionlimit(10**6)
        assert shop.stack.proof_depth_limit() < 10**6 // shop.stack.FRAMES_PER_LEVEL  # the stack bounds it
    finally:
        sys.setrecursionlimit(before)
