"""A worker process for the ``embedded`` backend: our ``shop`` planner behind a pipe.

Run as ``python -m workstation.backends.shop_worker``. It speaks the warm-worker
protocol of :mod:`workstation.backends.warm`: a header line
``PLAN <token> <domain-file> <problem-name> <nbytes> <timeout-s>`` and the
problem text; it answers with the plan and the end line. A plan made only of
symbols and integers with whole-number costs (the usual case) is sent as one
``;;WS-JSON {"steps": [...], "costs": [...], "expansions": N, "inferences": N}``
line, which the server reads with :func:`json.loads` instead of the Lisp
reader; any other plan (strings, floats, ``NIL`` arguments, odd symbols) is
sent as a ``Plans:`` section in SHOP2's printed form plus a ``;;WS-STATS``
line, and parsed by the parser every other backend's answer goes through.
Domains stay parsed between requests, keyed by file path and modification
time, and are re-read when their file changes (:mod:`workstation.backends.shop_run`,
shared with the server's in-process path).

Planning runs in this separate process so that the server stays responsive
and a plan that overruns its time limit can be stopped for certain: the
planner is asked to stop cooperatively, and the server kills the process if
it does not. The process also has a deeper stack than the server's threads,
so a plan too deep for the in-process path is made here: requests are served
in a thread started with a stack of :data:`PLAN_STACK_BYTES` (virtual memory:
a plan touches only the pages its depth needs) and Python's recursion limit
raised to :data:`RECURSION_LIMIT`, which bound a proof run from source and,
compiled, the prover's own count of its levels (:mod:`shop.stack`).
"""

from __future__ import annotations

import contextlib
import gc
import sys
import threading
from typing import BinaryIO

from workstation.backends.shop_run import (
    WHY_PREFIX,
    DomainCache,
    ShopRun,
    compact_plan_line,
    printout_lines,
    run_problem,
)

__all__ = ["main", "serve", "answer_lines", "PLAN_STACK_BYTES", "RECURSION_LIMIT"]

#: The stack of the thread that plans: a proof compiled takes up to about 3 KiB of it a level.
PLAN_STACK_BYTES = 64 * 1024 * 1024
#: Python's recursion limit in the worker: about 7,500 links of a recursive axiom's chain from source,
#: 10,000 levels compiled (a level counted as four frames, see shop.stack).
RECURSION_LIMIT = 40_000

#: The parsed domain lives as long as the worker: keep it out of every collection.
_domains = DomainCache(on_load=gc.freeze)


def answer_lines(run: ShopRun) -> list[str]:
    """The lines a worker sends for ``run`` before its end line."""
    if run.status == "PLAN":
        compact = compact_plan_line(run)
        return [compact] if compact is not None else printout_lines(run)
    if run.status == "NOPLAN":
        return printout_lines(run) + ([WHY_PREFIX + run.diagnosis] if run.diagnosis else [])
    if run.error:
        return [f";;WS-ERROR {run.error}"]
    return []


def serve(stdin: BinaryIO, stdout: BinaryIO) -> None:
    """Answer requests until stdin closes."""

    def emit(lines: list[str]) -> None:
        stdout.write(("\n".join(lines) + "\n").encode("utf-8"))
        stdout.flush()

    emit([";;WS-READY"])
    while True:
        header = stdin.readline()
        if not header:
            return
        fields = header.decode("utf-8", "replace").rstrip("\r\n").split("\t")
        if len(fields) < 5:
            emit([";;WS-ERROR malformed request header", ";;WS-END - ERROR"])
            continue
        verb, token, domain_file, problem_name, nbytes = fields[:5]
        timeout_s = float(fields[5]) if len(fields) > 5 else 30.0
        text = stdin.read(int(nbytes)).decode("ascii", "replace")
        run: ShopRun
        try:
            # Anything the planner prints must not corrupt the protocol on stdout.
            with contextlib.redirect_stdout(sys.stderr):
                if verb == "LOAD":
                    _domains.get(domain_file)
                    run = ShopRun("LOADED")
                else:
                    run = run_problem(_domains, domain_file, problem_name, text, timeout_s)
        except RecursionError:
            run = ShopRun("ERROR", error="the planner ran out of stack (plan too deep)")
        except Exception as exc:  # a domain file that cannot be read at LOAD, ...: reported, never raised
            run = ShopRun("ERROR", error=f"{type(exc).__name__}: {' '.join(str(exc).split())[:2000]}")
        emit(answer_lines(run) + [f";;WS-END {token} {run.status}"])


def main(argv: list[str] | None = None) -> int:
    """``--lisp FILE`` (repeatable): companion Lisp files loaded before every domain; ``--strict``: static
    checks' findings refuse a domain file instead of warning."""
    global _domains
    args = sys.argv[1:] if argv is None else argv
    lisp = [args[i + 1] for i in range(len(args) - 1) if args[i] == "--lisp"]
    strict = "--strict" in args
    if lisp or strict:
        _domains = DomainCache(on_load=gc.freeze, lisp_files=lisp, strict=strict)
    sys.setrecursionlimit(max(sys.getrecursionlimit(), RECURSION_LIMIT))
    import shop  # noqa: F401  (import before READY so the first request does not pay for it)

    gc.freeze()  # modules and their constants: never garbage, never worth scanning
    serve_deep(sys.stdin.buffer, sys.stdout.buffer)
    return 0


def serve_deep(stdin: BinaryIO, stdout: BinaryIO) -> None:
    """:func:`serve` in a thread with a stack of :data:`PLAN_STACK_BYTES`, or in this thread where such a
    thread cannot be started (an address-space cap, a platform refusing the size)."""
    planner = threading.Thread(target=serve, args=(stdin, stdout), name="shop-worker-plans", daemon=True)
    try:
        before = threading.stack_size(PLAN_STACK_BYTES)
    except (ValueError, RuntimeError):
        serve(stdin, stdout)
        return
    try:
        planner.start()
    except RuntimeError:  # no memory for the stack
        started = False
    else:
        started = True
    finally:
        threading.stack_size(before)
    if started:
        planner.join()
    else:
        serve(stdin, stdout)


if __name__ == "__main__":
    raise SystemExit(main())
