"""Python's cyclic collector cannot run a Lisp evaluation past its deadline.

A form that keeps hundreds of thousands of conses alive makes every full
(generation 2) pass of the collector visit them all, and a pass cannot be
interrupted: over a tree of half a million conses one takes about half a
second.  The fuel times the passes and stops the run before one that would
end past the deadline begins.  Each test records the passes itself (its own
``gc.callbacks`` entry) and checks that none ran past the deadline by more
than the margin, and that the evaluation was over by then; the collector
keeps running throughout (nothing here switches it off or freezes it).

A run's first full pass cannot be foreseen (when CPython starts it depends
on the heap the process had before), so the end-to-end case, a form that
grows a tree until its time limit in a fresh ``python -m shop``, is in
``tests/shop/test_shop_cli_hostile.py``.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from lisp_run import form, interpreter

from shop.lisp import Limits, LispTimeLimit
from shop.lisp.fuel import GC_LOOKAHEAD

MARGIN_S = 0.25
"""What the run may take past its deadline: the last tick, the error's way out."""

DAG = "(defun dag (n) (let ((x (list 1 2))) (dotimes (i n) (setq x (list x x))) x))\n(defparameter *keep* nil)"


@contextmanager
def full_passes() -> Iterator[list[tuple[float, float]]]:
    """The (start, end) monotonic times of every full collection while the block runs."""
    passes: list[tuple[float, float]] = []
    began = [0.0]

    def watch(phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            began[0] = time.monotonic()
        elif info["generation"] == 2:
            passes.append((began[0], time.monotonic()))

    gc.callbacks.append(watch)
    try:
        yield passes
    finally:
        gc.callbacks.remove(watch)


def _late(passes: list[tuple[float, float]], deadline: float) -> bool:
    """Whether a pass ended past DEADLINE + the margin."""
    return any(end > deadline + MARGIN_S for _, end in passes)


def _timeline(passes: list[tuple[float, float]], deadline: float) -> str:
    """The passes as seconds from the deadline, for a failure message."""
    return ", ".join(f"{start - deadline:+.2f} to {end - deadline:+.2f}" for start, end in passes)


def test_a_run_whose_next_full_pass_would_cross_its_deadline_stops_at_once() -> None:
    # A structure kept from an earlier evaluation of the run (half a million conses in a global) makes every
    # full pass long.  The next evaluation grows it with less time left than a pass takes: on the code before
    # the fix a pass began within that time and ended well past the deadline.
    run = interpreter(DAG)
    with full_passes() as built:
        run.evaluate(form("(progn (setq *keep* (copy-tree (dag 17))) nil)"))
    assert built, "building half a million conses ran no full collection"
    # One full pass now, over the kept tree, timed by the fuel as any other: what the next one will cost.  It
    # also empties the collector's count of objects new to the oldest generation, which otherwise holds what
    # the build left after its last pass (up to a quarter of the tree: how much depends on the heap earlier
    # tests left), so that the next pass may come only from what this run allocates, not at its first conses.
    with full_passes() as settled:
        gc.collect()
    start, end = settled[-1]
    pass_s = end - start
    deadline = time.monotonic() + pass_s / 4
    run.fuel.limits = Limits(deadline=deadline)
    with full_passes() as passes, pytest.raises(LispTimeLimit) as info:
        run.evaluate(form("(loop (push (list 1 2) *keep*))"))
    ended = time.monotonic()
    assert not _late(passes, deadline), f"full passes (s from the deadline): {_timeline(passes, deadline)}"
    assert ended <= deadline + MARGIN_S, \
        f"ended {ended - deadline:.2f} s past the deadline ({pass_s:.2f} s passes): {_timeline(passes, deadline)}"
    assert "the collector's next full pass would end past it" in str(info.value)


def test_a_run_that_keeps_nothing_alive_is_stopped_by_its_deadline_alone() -> None:
    # garbage that dies young is freed at once and makes no full pass: nothing to foresee, the run gets its
    # whole time (a full pass that ran since the run began, compiling it, may only take off twice its length)
    with full_passes() as passes:
        run = interpreter(DAG)
        deadline = time.monotonic() + 0.5
        run.fuel.limits = Limits(deadline=deadline)
        with pytest.raises(LispTimeLimit) as info:
            run.evaluate(form("(loop (list 1 2 3))"))
        ended = time.monotonic()
    if not passes:
        assert "collector" not in str(info.value)
        assert ended >= deadline
    else:
        start, end = passes[-1]
        assert ended >= deadline - GC_LOOKAHEAD * (end - start)
