"""Plan small problems right in the server's event loop, for a short budget only.

Most robot requests are small: the forklift plan takes our planner well under
a millisecond, while handing it to a worker process (or even to another
thread) and back costs about as much again, most of it waking sleeping
threads. So the ``embedded`` backend first plans a request on the spot, in
the event loop, for a budget of a few milliseconds. What the budget cannot
finish goes to the worker processes, where a plan of any length can be
stopped for certain.

While a request is planned here every other connection waits, so the budget
is the longest any robot can delay another. It is kept so:

- the planner stops itself at the budget (shop's time limit, checked every
  few nodes);
- if a single step runs long without reaching a check (a huge precondition
  proof), a watchdog thread interrupts the loop with an exception raised in
  it (``PyThreadState_SetAsyncExc``; the planner is pure Python, so it
  arrives at once, and it is repeated until the run has ended), and the
  request goes to a worker;
- a plan too deep for the loop's stack (``RecursionError``) goes to a worker,
  which has a deeper one.

The exception is only ever raised while a run is inside the planner (a lock
guards the decision), and one still pending when the run ends is given a
place to land before the planner returns, so it cannot land anywhere else
in the server. Garbage collection is off during a run (a few milliseconds),
so no finalizer or weakref callback of some other object runs inside it
and takes the interrupt instead.
"""

from __future__ import annotations

import ctypes
import gc
import threading
import time

from workstation.shop_run import DomainCache, ShopRun, run_problem

__all__ = ["InlinePlanner", "DEFAULT_BUDGET_S"]

#: Planning time a request may take in the loop before it goes to a worker.
DEFAULT_BUDGET_S = 0.005
#: Past the budget, how long the planner gets to notice by itself before it is interrupted.
INTERRUPT_AFTER_S = 0.005
#: Between repeated interrupts while a run has not ended.
INTERRUPT_EVERY_S = 0.005
#: Loop turns in which a pending interrupt lands (it does on the first; the rest is margin).
_LANDING_TURNS = 100


class _Interrupted(BaseException):
    """Raised in the planning thread to end a run that overran its budget.

    A BaseException so that no ``except Exception`` in the planner swallows it.
    """


class InlinePlanner:
    """Plans in the calling thread within a budget; a watchdog thread enforces it."""

    def __init__(self, domains: DomainCache, budget_s: float = DEFAULT_BUDGET_S,
                 interrupt_after_s: float = INTERRUPT_AFTER_S) -> None:
        self.domains = domains
        self.budget_s = budget_s
        self.interrupt_after_s = interrupt_after_s
        self._guard = threading.Lock()  # held while deciding to interrupt, and while a run starts or ends
        self._running = False  # a run is inside the planner (interrupting is only allowed then)
        self._run_id = 0
        self._runner = 0  # the thread the current run is in
        self._deadline = 0.0  # when the watchdog interrupts the current run
        self._fired = 0  # the last run the watchdog interrupted
        self._armed = threading.Event()  # set when a run starts; the watchdog sleeps on it otherwise
        self._closed = False
        #: Counters for STATUS and tests: plans made here, requests passed on to the workers, interrupts.
        self.planned = 0
        self.passed_on = 0
        self.interrupted = 0
        self._watchdog = threading.Thread(target=self._watch, name="inline-watchdog", daemon=True)
        self._watchdog.start()

    @property
    def available(self) -> bool:
        return not self._closed

    def plan_now(self, domain_file: str, problem: str, text: str) -> ShopRun | None:
        """The run, or None when it did not finish in the budget (a worker must plan it).

        Blocks the caller for at most the budget plus the watchdog's reaction
        time. A ``TIMEOUT`` run is never returned: past the budget the
        problem is simply not small.

        The interrupt may land at any bytecode from the moment the run is
        marked started until it is marked ended, including inside the code
        that marks it so; the whole of that is one ``try`` that is re-entered
        until the end has been recorded.
        """
        result: ShopRun | None = None
        step = "start"
        # No garbage collection meanwhile: it runs finalizers and weakref callbacks of
        # unrelated objects (asyncio's, say), and an interrupt must land only in the planner.
        collecting = gc.isenabled()
        gc.disable()
        while True:
            try:
                if step == "start":
                    step = "plan"
                    self._start_run()
                    result = run_problem(self.domains, domain_file, problem, text, self.budget_s)
                step = "end"
                self._end_run()
                break
            except (RecursionError, _Interrupted):
                if step == "plan":
                    result = None  # interrupted or too deep: the run is over, without a plan
                continue
            except BaseException:
                self._end_run()
                if collecting:
                    gc.enable()
                raise
        if collecting:
            gc.enable()  # no interrupt can come any more: _end_run has let the last one land
        if result is None or result.status == "TIMEOUT":
            self.passed_on += 1
            return None
        self.planned += 1
        return result

    def _start_run(self) -> None:
        # The watchdog is woken first: ``Event.set`` is Python code around a lock, and an
        # interrupt landing inside it would leave that lock held. None can be raised yet.
        self._armed.set()
        with self._guard:  # a C lock: acquired and released without a bytecode between
            self._run_id += 1
            self._running, self._runner = True, threading.get_ident()
            self._deadline = time.monotonic() + self.budget_s + self.interrupt_after_s

    def _end_run(self) -> None:
        """Mark the run ended and let an interrupt raised for it, but not landed yet, land here.

        Setting ``_running`` under the guard means no new interrupt can be
        raised after it. One raised just before may still be pending; it lands
        at the next check the interpreter makes between bytecodes, so a short
        loop (each turn is such a check) gives it a place to land, inside the
        caller's ``try``. (Clearing it through the C API instead leaves the
        interpreter's pending-work flag set, and every later bytecode pays.)
        """
        with self._guard:
            self._running = False
            fired = self._fired == self._run_id
        if fired:
            turns = 0
            while turns < _LANDING_TURNS:
                turns += 1

    def _watch(self) -> None:
        """Sleep until a run starts; interrupt it if it is still going at its deadline."""
        while True:
            self._armed.wait()
            if self._closed:
                return
            with self._guard:
                if not self._running:
                    self._armed.clear()  # a run sets it again under this lock: no start is missed
                    continue
                delay = self._deadline - time.monotonic()
                if delay <= 0:
                    _set_async_exc(self._runner, _Interrupted)
                    if self._fired != self._run_id:
                        self.interrupted += 1  # count each run once; repeats follow below
                    self._fired = self._run_id
                    delay = INTERRUPT_EVERY_S
            time.sleep(delay)

    def close(self) -> None:
        """Stop the watchdog (a run in progress, if any, is in the caller's thread and ends with it)."""
        self._closed = True
        self._armed.set()

    def join(self, timeout_s: float) -> bool:
        self._watchdog.join(timeout_s)
        return not self._watchdog.is_alive()


# CPython's PyThreadState_SetAsyncExc: raise an exception class in another thread.
_set_async_exc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.py_object)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi))
