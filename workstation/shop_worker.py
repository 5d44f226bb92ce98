"""A worker process for the ``embedded`` backend: our ``shop`` planner behind a pipe.

Run as ``python -m workstation.shop_worker``. It speaks the warm-worker
protocol of :mod:`workstation.backends.warm`: a header line
``PLAN <token> <domain-file> <problem-name> <nbytes> <timeout-s>`` and the
problem text; it answers with a ``Plans:`` section in SHOP2's printed form
(so the server parses every backend's answer with one parser), a
``;;WS-STATS`` line and the end line. Domains stay parsed between requests
and are re-read when their file changes.

Planning runs in this separate process so that the server stays responsive
and a plan that overruns its time limit can be stopped for certain: the
planner is asked to stop cooperatively, and the server kills the process if
it does not.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Any, BinaryIO

__all__ = ["main"]

_domains: dict[str, tuple[float, Any]] = {}


def _domain(path: str) -> Any:
    import shop

    stamp = os.stat(path).st_mtime
    cached = _domains.get(path)
    if cached is None or cached[0] != stamp:
        cached = (stamp, shop.read_domain(Path(path)))
        _domains[path] = cached
    return cached[1]


def _one_line(text: str) -> str:
    return " ".join(text.split())[:2000]


def _plan(domain_file: str, problem_name: str, text: str, timeout_s: float) -> tuple[str, list[str]]:
    import shop

    domain = _domain(domain_file)
    problems = shop.read_problems(text)
    problem = problems.get(problem_name.upper())
    if problem is None:
        raise LookupError(f"expected problem {problem_name.upper()} in the problem file, found {sorted(problems)}")
    result = shop.find_plans(domain, problem, which="first", time_limit_s=timeout_s)
    if getattr(result, "timed_out", False) and not result.plans:
        return "TIMEOUT", []
    lines = ["Plans:", shop.format_plans_lisp(result.plans[:1], with_costs=True) if result.plans else "NIL"]
    stats = getattr(result, "stats", None)
    if stats is not None:
        lines.append(f";;WS-STATS {getattr(stats, 'expansions', 0)} {getattr(stats, 'inferences', 0)}")
    return ("PLAN" if result.plans else "NOPLAN"), lines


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
        except Exception as exc:  # reported to the robot, never raised
            status, lines = "ERROR", [f";;WS-ERROR {type(exc).__name__}: {_one_line(str(exc))}"]
        emit(lines + [f";;WS-END {token} {status}"])


def main() -> int:
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
    import shop  # noqa: F401  (import before READY so the first request does not pay for it)

    serve(sys.stdin.buffer, sys.stdout.buffer)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
