"""Plan small problems right in the server's event loop, for a short budget only.

Most robot requests are small: the forklift plan takes our planner well under
a millisecond, while handing it to a worker process (or even to another
thread) and back costs about as much again, most of it waking sleeping
threads. So the ``embedded`` backend first plans a request on the spot, in
the event loop, for a budget of a few milliseconds. What the budget cannot
finish goes to the worker processes, with the rest of its time limit.

While a request is planned here every other connection waits, so the budget
is the longest any robot can delay another. Nothing from outside stops the
run: the planner stops itself. It looks at the clock every few search nodes
and, inside a proof, every few hundred inferences (long fact scans and
evaluations count too), and returns a timed-out result at the budget. So the
loop is held for the budget plus at most one check interval, whatever the
problem, by construction:

- the budget covers reading the problem and indexing its state too, and the
  work between two checks is bounded by the size of the problem; a problem
  text larger than :data:`MAX_TEXT_BYTES` is not tried here at all (reading
  it could take longer than the budget, with no check on the way);
- a plan too deep for the loop's stack ends in ``RecursionError``, raised in
  the planner's own frames like any other exception; it goes to a worker,
  which has a deeper stack.

There is no watchdog, no exception raised into the loop's thread, and the
garbage collector is left alone.
"""

from __future__ import annotations

import time

from workstation.backends.shop_run import DomainCache, ShopRun, run_problem

__all__ = ["InlinePlanner", "DEFAULT_BUDGET_S", "MAX_TEXT_BYTES"]

#: Planning time a request may take in the loop before it goes to a worker.
DEFAULT_BUDGET_S = 0.005
#: Problem texts longer than this go straight to a worker: reading and indexing one this size
#: takes a few milliseconds already (the forklift request is ~300 bytes).
MAX_TEXT_BYTES = 16 * 1024


class InlinePlanner:
    """Plans in the calling thread within a budget that the planner enforces on itself."""

    def __init__(self, domains: DomainCache, budget_s: float = DEFAULT_BUDGET_S,
                 max_text_bytes: int = MAX_TEXT_BYTES) -> None:
        self.domains = domains
        self.budget_s = budget_s
        self.max_text_bytes = max_text_bytes
        #: Counters for STATUS and tests: plans made here, requests passed on to the workers.
        self.planned = 0
        self.passed_on = 0
        #: The longest one attempt held the caller (the event loop), seconds.
        self.longest_s = 0.0

    def plan_now(self, domain_file: str, problem: str, text: str) -> ShopRun | None:
        """The run, or None when it did not finish in the budget (a worker must plan it).

        A ``TIMEOUT`` run is never returned, nor a ``NOPLAN`` without its
        diagnosis (a worker has the time to work it out): past the budget the problem is
        simply not small. A text over ``max_text_bytes`` is not tried at all.
        """
        if len(text) > self.max_text_bytes:
            self.passed_on += 1
            return None
        started = time.monotonic()
        result: ShopRun | None
        try:
            result = run_problem(self.domains, domain_file, problem, text, self.budget_s)
        except RecursionError:
            result = None  # too deep for this stack; a worker's is deeper
        held = time.monotonic() - started
        if held > self.longest_s:
            self.longest_s = held
        if result is None or result.status == "TIMEOUT" or (result.status == "NOPLAN" and not result.diagnosis):
            # past the budget (a "no plan" whose diagnosis did not fit in it too): not small
            self.passed_on += 1
            return None
        self.planned += 1
        return result
