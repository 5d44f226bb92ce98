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

One kind of work is never tried here: Lisp. A domain that hands anything to
the Lisp interpreter (``call``, ``eval``, ``assign``, ``:sort-by``, a cost
that is not a number, a ``call`` in a task list) runs code whose cost the
planner cannot bound between two of its clock checks: one builtin may walk a
structure that doubles with every level, or allocate without end. Such a
domain goes straight to a worker, whose time limit is enforced by killing a
process, so the server's loop is never held by it however hostile the form
(see :func:`evaluates_lisp`). Deciding that is one walk over the domain's
terms, done once per version of the file, and in a thread when a loop is
running, so that a large domain file does not hold the loop either.
"""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

import shop
from shop.terms import Dotted
from workstation.backends.shop_run import DomainCache, ShopRun, run_problem
from workstation.errors import WorkstationError

__all__ = ["InlinePlanner", "DEFAULT_BUDGET_S", "MAX_TEXT_BYTES", "evaluates_lisp", "LISP_HEADS"]

#: Planning time a request may take in the loop before it goes to a worker.
DEFAULT_BUDGET_S = 0.005
#: Problem texts longer than this go straight to a worker: reading and indexing one this size
#: takes a few milliseconds already (the forklift request is ~300 bytes).
MAX_TEXT_BYTES = 16 * 1024
#: Symbols that hand a form to the Lisp interpreter wherever they appear in a domain's terms (or,
#: for ``:external`` and ``enforce``, stop a plan in ways not worth trying in the loop). Matching any
#: occurrence, not only in head position, errs on the side of a worker: a fact named ``call`` costs a
#: round trip, never a frozen loop.
LISP_HEADS = frozenset({"CALL", "EVAL", "ASSIGN", "ASSIGN*", ":SORT-BY", "FUNCALL", "APPLY", "ENFORCE", ":EXTERNAL"})


#: Terms walked in the caller's thread when a domain file is first classified; a larger domain is walked
#: in a thread instead (a few thousand nodes take well under a millisecond).
WALK_IN_PLACE_NODES = 20_000


class _TooLarge(WorkstationError):
    """The walk ran past its node budget (an internal signal, never seen outside this module)."""


class _Walk:
    """Looks for :data:`LISP_HEADS` in terms, iteratively (domains may nest deeply), within a node budget."""

    def __init__(self, budget: int | None) -> None:
        self.left = budget

    def mentions_lisp(self, term: Any) -> bool:
        stack = [term]
        while stack:
            item = stack.pop()
            if self.left is not None:
                self.left -= 1
                if self.left < 0:
                    raise _TooLarge
            kind = type(item)
            if kind is str:
                if item in LISP_HEADS:
                    return True
            elif kind is tuple or kind is list:
                stack.extend(item)
            elif kind is Dotted:
                stack.extend(item.items)
                stack.append(item.tail)
        return False


def evaluates_lisp(domain: shop.Domain, budget: int | None = None) -> bool:
    """Whether planning in ``domain`` can run Lisp code (so it must never run in the server's loop).

    Lisp runs for ``call``/``eval``/``assign`` goals in preconditions, axioms
    and effect conditions, for ``:sort-by`` keys and predicates, for a
    ``call`` in a method's task list, and for an operator cost that is not a
    number. A domain with none of these plans by unification and fact lookups
    alone, whose work between two clock checks the problem's size bounds.
    With ``budget``, raises ``_TooLarge`` after that many terms.
    """
    walk = _Walk(budget)
    for op in domain.operators.values():
        if not isinstance(op.cost, (int, float)) or isinstance(op.cost, bool):
            return True
        if walk.mentions_lisp((op.pre, op.dels, op.adds)):
            return True
    for methods in domain.methods.values():
        for method in methods:
            for branch in method.branches:
                if branch.evaluate or walk.mentions_lisp((branch.pre, branch.tasks)):
                    return True
    for axioms in domain.axioms.values():
        for axiom in axioms:
            if walk.mentions_lisp(tuple(body for _, body in axiom.branches)):
                return True
    return False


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
        #: Requests sent on without a try because their domain file runs Lisp (counted in ``passed_on`` too).
        self.kept_out = 0
        #: Per domain file: the library last classified and whether any of its domains runs Lisp.
        self._lisp: dict[str, tuple[object, bool]] = {}
        self._classifying: set[str] = set()
        self._lock = threading.Lock()

    def runs_lisp(self, domain_file: str, library: Any = None) -> bool | None:
        """Whether ``domain_file`` (parsed already) runs Lisp; None while that is being found out.

        Found once per parsed version of the file, in place for a domain of
        up to :data:`WALK_IN_PLACE_NODES` terms. A larger one, in a running
        event loop, is walked in a thread, and this answers None meanwhile
        (the caller then uses a worker, as for Lisp).
        """
        if library is None:
            library = self.domains._library(domain_file)  # parsed already (the caller checks): a look-up and a stat
        known = self._lisp.get(domain_file)
        if known is not None and known[0] is library:
            return known[1]
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return self._classify(domain_file, library)
        try:
            return self._classify(domain_file, library, WALK_IN_PLACE_NODES)
        except _TooLarge:
            pass
        with self._lock:
            if domain_file in self._classifying:
                return None
            self._classifying.add(domain_file)
        future = loop.run_in_executor(None, self._classify, domain_file, library)
        future.add_done_callback(lambda done: self._classified(domain_file, done))
        return None

    def _classified(self, domain_file: str, done: asyncio.Future[bool]) -> None:
        self._classifying.discard(domain_file)
        if not done.cancelled():
            done.exception()  # a file that vanished meanwhile: the workers say what is wrong with it

    def _classify(self, domain_file: str, library: Any, budget: int | None = None) -> bool:
        verdict = any(evaluates_lisp(domain, budget) for domain in library.domains.values())
        self._lisp[domain_file] = (library, verdict)
        return verdict

    def plan_now(self, domain_file: str, problem: str, text: str, parsed: shop.Problem | None = None,
                 library: shop.Library | None = None) -> ShopRun | None:
        """The run, or None when it did not finish in the budget (a worker must plan it).

        A ``TIMEOUT`` run is never returned, nor a ``NOPLAN`` without its
        diagnosis (a worker has the time to work it out): past the budget the problem is
        simply not small. A text over ``max_text_bytes`` is not tried at all.
        """
        if len(text) > self.max_text_bytes:
            self.passed_on += 1
            return None
        if self.runs_lisp(domain_file, library) is not False:  # Lisp, or not known yet: a worker, never the loop
            self.kept_out += 1
            self.passed_on += 1
            return None
        started = time.monotonic()
        result: ShopRun | None
        try:
            result = run_problem(self.domains, domain_file, problem, text, self.budget_s, parsed=parsed,
                                 library=library)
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
