"""Plan small problems in a thread of the server, for a short budget only.

Most robot requests are small: the forklift plan takes our planner well under
a millisecond, while sending it to a worker process and back costs about as
much again. So the ``embedded`` backend first gives a request to this one
planning thread for a budget of a few milliseconds. What the budget cannot
finish goes to the worker processes, where a plan of any length can be
stopped for certain; the thread never holds a long plan.

Why this is safe:

- the planner stops itself at the budget (shop's time limit, checked every
  few nodes) or when the server sets the cancel event;
- if a single step runs long without reaching a check (a huge precondition
  proof), the thread is interrupted with an exception raised inside it
  (``PyThreadState_SetAsyncExc``; the planner is pure Python, so it arrives
  at once, and it is repeated until the run has ended) and the request goes
  to a worker;
- there is one thread, taken by one request at a time; while it is taken,
  or until an interrupted run has really ended, requests go straight to the
  workers, so a slow problem can never queue others behind it;
- a plan too deep for the thread's stack (``RecursionError``) goes to a worker,
  which has a deeper one.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import logging
import queue
import threading
from typing import Callable

from workstation.shop_run import DomainCache, ShopRun, run_problem

__all__ = ["InlinePlanner", "DEFAULT_BUDGET_S"]

log = logging.getLogger(__name__)

#: Planning time the thread may spend on one request before it goes to a worker.
DEFAULT_BUDGET_S = 0.02
#: Past the budget, how long the planner gets to notice by itself before it is interrupted.
INTERRUPT_AFTER_S = 0.05
#: How often an interrupt is repeated (every INTERRUPT_AFTER_S) while the run has not ended.
INTERRUPT_TRIES = 100


class _Interrupted(BaseException):
    """Raised inside the planning thread to end a run that overran its budget.

    A BaseException so that no ``except Exception`` in the planner swallows it.
    """


_Work = tuple[Callable[[], "ShopRun | None"], Callable[["ShopRun | None | BaseException"], None]]


class InlinePlanner:
    """One planning thread in the server process, used only when it is free."""

    def __init__(self, domains: DomainCache, budget_s: float = DEFAULT_BUDGET_S) -> None:
        self.domains = domains
        self.budget_s = budget_s
        self._queue: queue.SimpleQueue[_Work | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._main, name="inline-planner", daemon=True)
        self._guard = threading.Lock()  # held while deciding to interrupt, and while a run starts or ends
        self._running = False  # a run is inside run_problem (interrupting is only allowed then)
        self._busy = False  # taken by a request, or an interrupted run has not ended yet
        self._closed = False
        self._cancel: threading.Event | None = None
        self._next_run = 0
        self._run_id = 0  # which request's run the thread is on, so a late interrupt never hits the next
        #: Counters for STATUS and tests: plans made here, requests passed on to the workers.
        self.planned = 0
        self.passed_on = 0
        self.interrupted = 0
        self._thread.start()

    @property
    def available(self) -> bool:
        return not self._busy and not self._closed

    def _main(self) -> None:
        while True:
            work = self._queue.get()  # no interrupt can be pending here: _end_run cleared it
            if work is None:
                return
            run, deliver = work
            try:
                result = self._attempt(run)
            except _Interrupted:  # landed while an earlier exception was handled; the run has ended all the same
                result = None
            deliver(result)

    def _attempt(self, run: Callable[[], ShopRun | None]) -> ShopRun | None | BaseException:
        try:
            return run()
        except _Interrupted:
            return None
        except BaseException as exc:  # noqa: BLE001  (delivered to the loop, which decides)
            return exc
        finally:
            self._end_run()

    def _run(self, run_id: int, domain_file: str, problem: str, text: str,
             cancel: threading.Event) -> ShopRun | None:
        with self._guard:
            self._running, self._run_id = True, run_id
        try:
            return run_problem(self.domains, domain_file, problem, text, self.budget_s, cancel)
        except RecursionError:
            return None

    def _end_run(self) -> None:
        """Mark the run ended and drop an interrupt that was raised for it but has not landed yet.

        Under the guard, so no new interrupt can be set after it; repeated if
        the pending one lands inside, which it may until it is cleared.
        """
        while True:
            try:
                with self._guard:
                    self._running = False
                    ident = self._thread.ident
                    if ident is not None:
                        _clear_async_exc(ident, None)
                return
            except _Interrupted:
                continue

    def _interrupt(self, run_id: int, tries: int = 0) -> None:
        """Raise :class:`_Interrupted` in the thread while run ``run_id`` is still going.

        An exception that lands in a finalizer the garbage collector happens to
        run in the thread is swallowed there, so the interrupt is repeated
        until the run has ended.
        """
        with self._guard:
            if not self._running or self._run_id != run_id:
                return
            ident = self._thread.ident
            if ident is None:
                return
            _set_async_exc(ident, _Interrupted)
        if tries == 0:
            self.interrupted += 1
        if tries < INTERRUPT_TRIES:
            asyncio.get_running_loop().call_later(INTERRUPT_AFTER_S, self._interrupt, run_id, tries + 1)

    async def try_plan(self, domain_file: str, problem: str, text: str) -> ShopRun | None:
        """The run, or None when this thread could not finish it in the budget (a worker must).

        A ``TIMEOUT`` run is never returned: past the budget the problem is
        simply not small. Call only when :attr:`available`.
        """
        if not self.available:
            return None
        loop = asyncio.get_running_loop()
        future: asyncio.Future[ShopRun | None | BaseException] = loop.create_future()

        def deliver(result: ShopRun | None | BaseException) -> None:
            with contextlib.suppress(RuntimeError):  # the loop has closed: nobody is waiting any more
                loop.call_soon_threadsafe(_settle, future, result, self)

        cancel = threading.Event()
        self._busy = True  # cleared by _settle, once the thread has really finished the run
        self._cancel = cancel
        self._next_run += 1
        run_id = self._next_run
        self._queue.put((lambda: self._run(run_id, domain_file, problem, text, cancel), deliver))
        try:
            try:
                async with asyncio.timeout(self.budget_s + INTERRUPT_AFTER_S):
                    result = await asyncio.shield(future)
            except TimeoutError:
                cancel.set()
                self._interrupt(run_id)
                self.passed_on += 1
                return None
        except asyncio.CancelledError:
            cancel.set()  # the request is gone (shutdown): stop planning for it
            raise
        if isinstance(result, BaseException):
            raise result
        if result is None or result.status == "TIMEOUT":
            self.passed_on += 1
            return None
        self.planned += 1
        return result

    def close(self) -> None:
        """Stop the thread: cancel a run in progress; the thread ends once it returns."""
        self._closed = True
        if self._cancel is not None:
            self._cancel.set()
            self._interrupt(self._run_id)
        self._queue.put(None)

    def join(self, timeout_s: float) -> bool:
        self._thread.join(timeout_s)
        return not self._thread.is_alive()


def _settle(future: asyncio.Future[ShopRun | None | BaseException], result: ShopRun | None | BaseException,
            planner: InlinePlanner) -> None:
    planner._busy = False  # noqa: SLF001  (the run has ended in the thread)
    planner._cancel = None  # noqa: SLF001
    if not future.done():
        future.set_result(result)


# CPython's PyThreadState_SetAsyncExc, typed twice: to raise an exception class in a
# thread, and with NULL to clear one that is pending there.
_set_async_exc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.py_object)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi))
_clear_async_exc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi))
