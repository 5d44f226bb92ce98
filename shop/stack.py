"""How many levels a proof, or a task network, may nest on the stack the current thread really has.

The prover is written in continuation-passing style: a proof nests one call
per goal it works through and per axiom it expands, as deep as the facts lead
it.  Run from source, those calls are Python frames, which live on the heap
and are bounded by Python's recursion limit (``RecursionError``).  Compiled
by mypyc (``shop.native.CORE``), they are C calls on the thread's own stack,
with no limit at all: past the end of the stack the process dies of a
segmentation fault.  So the prover counts its levels (``Prover._depth``) and
raises ``RecursionError`` itself once a proof nests deeper than
:func:`proof_depth_limit` levels: the number the thread's stack holds at the
measured cost of a level, less a reserve for the callers below the proof and
the uncounted calls between two levels, and no more than Python's recursion
limit would allow the same proof run from source.  Callers already handle
``RecursionError`` (the workstation passes such a problem to a worker, whose
planning thread has a deep stack).

The task-network functions (``shop.tasknet``, compiled too) recurse once per
level of ``:ordered``/``:unordered`` nesting, and a method whose recursive
task comes before its other steps nests the network one level deeper per
reduction.  The planner keeps each network it makes within
:func:`network_depth_limit` levels (a bound per search node, checked
against the network itself only when the bound passes the limit) and
raises ``RecursionError`` for a deeper one, before any of those functions
could run past the stack.

The stack a thread has: its real size from the C library where it says
(``pthread_getattr_np``: glibc, musl), else the main thread's
``RLIMIT_STACK`` soft limit and another thread's ``threading.stack_size()``
(the platform's default taken as :data:`DEFAULT_THREAD_STACK` when 0).  An
unlimited stack counts as :data:`MAX_STACK`, and a main thread's, which grows
on demand, as no more than half of the address space left under
``RLIMIT_AS``.  Worked out once per thread (a thread's stack does not
change), so the check per plan is one thread-local read.

This module is pure Python (never compiled) and imports only the standard
library and ``shop.native``.  Figures and the command measuring them:
docs/shop.md, "The prover compiled, with a depth guard".
"""

from __future__ import annotations

import ctypes
import sys
import threading

from . import native

__all__ = ["BYTES_PER_LEVEL", "BYTES_PER_NET_LEVEL", "RESERVE", "FRAMES_PER_LEVEL", "MAX_STACK", "DEFAULT_THREAD_STACK",
           "thread_stack_bytes", "proof_depth_limit", "network_depth_limit", "too_deep", "too_deep_network"]

BYTES_PER_LEVEL = 3072
"""C stack a level of a compiled proof may take, with a margin over the most measured (see the module's
docstring); a level is one call of ``Prover._prove``, ``Prover._axiom`` or ``Prover.ground_holds``."""

BYTES_PER_NET_LEVEL = 208
"""C stack a level of a compiled task-network function may take (``shop.tasknet``: replacing, deleting and finding
tasks, the top tasks, the immediate reductions recurse once per level of ``:ordered``/``:unordered`` nesting), with a
margin over the most measured: 147 bytes for replacing a task and for the immediate reductions (a network 3,567
levels deep fits a 512 KiB thread, 3,606 do not; see docs/shop.md, "The compiled core")."""

RESERVE = 96 * 1024
"""Stack kept free below the deepest level allowed: the callers' frames, what runs between two counted
levels (a compiled precondition's chain, at most ``shop.compiled.CHAIN_GOALS`` goals), the handler
of the RecursionError and the code that reports it."""

FRAMES_PER_LEVEL = 4
"""Python frames a level takes from source (measured: 5 to 6 per link of a recursive axiom's chain, fewer for
other shapes), for the bound :func:`proof_depth_limit` takes from ``sys.getrecursionlimit()``."""

MAX_STACK = 256 * 1024 * 1024
"""What an unlimited (or larger) stack counts as."""

DEFAULT_THREAD_STACK = 512 * 1024
"""What a thread started with ``threading.stack_size() == 0`` counts as where the C library does not say
(the smallest platform default among those Python runs on)."""

_local = threading.local()


def _pthread_stack() -> int | None:
    """The current thread's stack size as the C library reports it, or None where it cannot."""
    try:
        libc = ctypes.CDLL(None)
        getattr_np = libc.pthread_getattr_np
        getstack = libc.pthread_attr_getstack
        destroy = libc.pthread_attr_destroy
        self_ = libc.pthread_self
    except (OSError, AttributeError):
        return None
    self_.restype = ctypes.c_void_p
    self_.argtypes = []
    getattr_np.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    getstack.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_size_t)]
    destroy.argtypes = [ctypes.c_void_p]
    attr = ctypes.create_string_buffer(256)  # larger than any pthread_attr_t
    if getattr_np(self_(), attr) != 0:
        return None
    try:
        addr = ctypes.c_void_p()
        size = ctypes.c_size_t()
        if getstack(attr, ctypes.byref(addr), ctypes.byref(size)) != 0:
            return None
        return int(size.value) or None
    finally:
        destroy(attr)


def _address_space_left() -> int | None:
    """Bytes of address space left under RLIMIT_AS (None: no limit or cannot tell)."""
    try:
        import resource

        soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
        if soft == resource.RLIM_INFINITY:
            return None
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return max(0, soft - int(line.split()[1]) * 1024)
    except (ImportError, OSError, ValueError):
        return None
    return None


def _main_rlimit() -> int | None:
    try:
        import resource

        soft, _hard = resource.getrlimit(resource.RLIMIT_STACK)
    except (ImportError, OSError, ValueError):
        return None
    return MAX_STACK if soft == resource.RLIM_INFINITY else int(soft)


def thread_stack_bytes() -> int:
    """The size of the current thread's stack, in bytes (worked out as the module's docstring says)."""
    main = threading.current_thread() is threading.main_thread()
    size = _pthread_stack() if sys.platform != "win32" else None
    if size is None:
        if main:
            size = _main_rlimit() or 1024 * 1024
        else:
            size = threading.stack_size() or DEFAULT_THREAD_STACK
    if main:
        rlimit = _main_rlimit()
        if rlimit is not None:
            size = min(size, rlimit)  # the main thread grows on demand up to the soft limit
        left = _address_space_left()
        if left is not None:
            size = min(size, left // 2)
    return min(size, MAX_STACK)


_COMPILED: dict[str, bool] = {}


def _compiled(module: str = "shop.prover") -> bool:
    """Whether MODULE runs compiled (its frames on the C stack); decided once per process."""
    compiled = _COMPILED.get(module)
    if compiled is None:
        compiled = _COMPILED[module] = native.status().compiled and module in native.CORE
    return compiled


def _room() -> int:
    """Bytes of the current thread's stack that counted levels may take: all of it less the reserve."""
    stack = thread_stack_bytes()
    return stack - max(RESERVE, stack // 8)


def _stack_levels() -> int:
    """How many levels of a proof the current thread's stack holds compiled (worked out once per thread)."""
    levels: int | None = getattr(_local, "levels", None)
    if levels is None:
        levels = _local.levels = max(16, _room() // BYTES_PER_LEVEL)
    return levels


def _net_levels() -> int:
    """How many levels of task-network nesting the current thread's stack holds compiled (once per thread)."""
    levels: int | None = getattr(_local, "net_levels", None)
    if levels is None:
        levels = _local.net_levels = max(16, _room() // BYTES_PER_NET_LEVEL)
    return levels


def proof_depth_limit() -> int:
    """How many levels a proof may nest in the current thread.

    Compiled: what the thread's stack holds, and no more than Python's recursion limit allows a
    proof from source (a level counted as :data:`FRAMES_PER_LEVEL` frames), so that both builds
    give up on about the same proofs and a caller's ``sys.setrecursionlimit`` bounds either.
    From source: no limit of its own (Python's recursion limit applies to its frames)."""
    if not _compiled():
        return sys.maxsize
    return max(16, min(_stack_levels(), sys.getrecursionlimit() // FRAMES_PER_LEVEL))


def network_depth_limit() -> int:
    """How many levels of ``:ordered``/``:unordered`` nesting a task network may have in the current thread.

    The planner keeps every network it makes within this (``Planner.run``), so that the compiled
    task-network functions, which recurse once per level, never run past the thread's stack.
    Compiled: what the thread's stack holds at :data:`BYTES_PER_NET_LEVEL` a level, and no more than
    three quarters of Python's recursion limit (from source a level is one frame, with the callers'
    frames under it), so both builds give up on about the same networks.  From source: no limit of
    its own."""
    if not _compiled("shop.tasknet"):
        return sys.maxsize
    return max(16, min(_net_levels(), sys.getrecursionlimit() * 3 // 4))


def _why(by_stack: bool) -> str:
    return (f"as many as this thread's stack of {thread_stack_bytes() // 1024} KiB holds: plan in a thread "
            "started with a larger threading.stack_size()" if by_stack else
            f"as many as Python's recursion limit of {sys.getrecursionlimit()} allows")


def too_deep_network(limit: int) -> RecursionError:
    """The error a task network nested deeper than LIMIT levels raises."""
    return RecursionError(f"task network nested deeper than {limit} levels, {_why(_net_levels() <= limit)} (see "
                          "docs/shop.md, 'The compiled core')")


def too_deep(limit: int) -> RecursionError:
    """The error a proof nested deeper than LIMIT levels raises."""
    return RecursionError(f"proof nested deeper than {limit} levels, {_why(_stack_levels() <= limit)} (see "
                          "docs/shop.md, 'The compiled core')")
