"""A worker process for the ``embedded`` backend: our ``shop`` planner behind a pipe.

Run as ``python -m workstation.shop_worker``. It speaks the warm-worker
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
time, and are re-read when their file changes.

Planning runs in this separate process so that the server stays responsive
and a plan that overruns its time limit can be stopped for certain: the
planner is asked to stop cooperatively, and the server kills the process if
it does not.
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, BinaryIO

__all__ = ["main"]

_domains: dict[str, tuple[float, Any]] = {}

#: Symbols that read back as themselves: upper case, no reader syntax, cannot be taken for a number.
_PLAIN_SYMBOL = re.compile(r"[A-Z!][A-Z0-9!_.*+/<>=?$%&^~-]*\Z")
#: Costs up to this size are exact in a double, so ``float(cost)`` is what the printout would read back.
_EXACT_COST = 2.0 ** 52


def _domain(path: str) -> Any:
    import shop

    stamp = os.stat(path).st_mtime
    cached = _domains.get(path)
    if cached is None or cached[0] != stamp:
        cached = (stamp, shop.read_domain(Path(path)))
        _domains[path] = cached
        gc.freeze()  # the parsed domain lives as long as the worker: keep it out of every collection
    return cached[1]


def _one_line(text: str) -> str:
    return " ".join(text.split())[:2000]


def _plain_term(term: Any) -> bool:
    """True if ``term`` prints and reads back unchanged as JSON (symbols, integers, non-empty lists)."""
    kind = type(term)
    if kind is str:
        return _PLAIN_SYMBOL.match(term) is not None
    if kind is int:
        return True
    if kind is tuple:
        return bool(term) and all(_plain_term(t) for t in term)
    return False


def _compact_plan(plan: Any, stats: Any) -> str | None:
    """The ``;;WS-JSON`` line for ``plan``, or None when only the Lisp printout is exact."""
    if not plan.full_steps:
        return None  # an empty plan is rare; the printout gives it exactly the cost the other backends report
    costs: list[float] = []
    for cost in plan.costs:
        if type(cost) is bool or not isinstance(cost, (int, float)):
            return None
        value = float(cost)
        if not value.is_integer() or abs(value) > _EXACT_COST:
            return None
        costs.append(value)
    if len(costs) != len(plan.full_steps) or not all(_plain_term(s) for s in plan.full_steps):
        return None
    return ";;WS-JSON " + json.dumps({
        "steps": plan.full_steps, "costs": costs,
        "expansions": int(getattr(stats, "expansions", 0)), "inferences": int(getattr(stats, "inferences", 0)),
    }, separators=(",", ":"))


def _plan(domain_file: str, problem_name: str, text: str, timeout_s: float) -> tuple[str, list[str]]:
    import shop

    domain = _domain(domain_file)
    problems = shop.read_problems(text)
    problem = problems.get(problem_name.upper())
    if problem is None:
        raise LookupError(f"expected problem {problem_name.upper()} in the problem file, found {sorted(problems)}")
    # No plan tree: nobody asks for it, and recording it costs time on every expansion.
    result = shop.find_plans(domain, problem, which="first", time_limit_s=timeout_s, plan_tree=False)
    if getattr(result, "timed_out", False) and not result.plans:
        return "TIMEOUT", []
    stats = getattr(result, "stats", None)
    if result.plans:
        compact = _compact_plan(result.plans[0], stats)
        if compact is not None:
            return "PLAN", [compact]
    lines = ["Plans:", shop.format_plans_lisp(result.plans[:1], with_costs=True) if result.plans else "NIL"]
    if stats is not None:
        lines.append(f";;WS-STATS {getattr(stats, 'expansions', 0)} {getattr(stats, 'inferences', 0)}")
    return ("PLAN" if result.plans else "NOPLAN"), lines


def serve(stdin: BinaryIO, stdout: BinaryIO) -> None:
    """Answer requests until stdin closes."""
    import shop  # for the error types that say a problem, not the planner, is at fault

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
        lines: list[str]
        try:
            # Anything the planner prints must not corrupt the protocol on stdout.
            with contextlib.redirect_stdout(sys.stderr):
                if verb == "LOAD":
                    _domain(domain_file)
                    status, lines = "LOADED", []
                else:
                    status, lines = _plan(domain_file, problem_name, text, timeout_s)
        except RecursionError:
            status, lines = "ERROR", [";;WS-ERROR the planner ran out of stack (plan too deep)"]
        except (shop.PlanningError, shop.ShopSyntaxError) as exc:  # the problem's fault, not ours
            status, lines = "REJECTED", [f";;WS-ERROR {_one_line(str(exc))}"]
        except Exception as exc:  # reported to the robot, never raised
            status, lines = "ERROR", [f";;WS-ERROR {type(exc).__name__}: {_one_line(str(exc))}"]
        emit(lines + [f";;WS-END {token} {status}"])


def main() -> int:
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
    import shop  # noqa: F401  (import before READY so the first request does not pay for it)

    gc.freeze()  # modules and their constants: never garbage, never worth scanning
    serve(sys.stdin.buffer, sys.stdout.buffer)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
