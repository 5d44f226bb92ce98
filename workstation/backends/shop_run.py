"""One planning request to our ``shop`` planner, shared by the worker process and the in-process path.

The ``embedded`` backend plans in two places (see
:mod:`workstation.backends.embedded`): in a thread of the server for a short
budget, and in warm worker processes (:mod:`workstation.backends.shop_worker`). Both
must read the same domain the same way, classify failures the same way and
turn a plan into exactly the same answer, so that where a plan was made never
shows in what the robot gets. That shared part lives here; it does no I/O of
its own beyond reading domain files.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import shop
from clamr.symbols import is_canonical_symbol
from shop.observe import find_plans_observed

__all__ = ["DomainCache", "ShopRun", "run_problem", "diagnose", "compact_plan_line", "printout_lines", "JSON_PREFIX",
           "STATS_PREFIX", "WHY_PREFIX", "DIAGNOSIS_CHARS"]

log = logging.getLogger(__name__)

JSON_PREFIX = ";;WS-JSON "
STATS_PREFIX = ";;WS-STATS "
WHY_PREFIX = ";;WS-WHY "
#: Longest diagnosis a no-plan answer carries (characters), far inside any CLAMR line limit.
DIAGNOSIS_CHARS = 400

#: Costs up to this size are exact in a double, so ``float(cost)`` is what the printout would read back.
_EXACT_COST = 2.0 ** 52


class DomainCache:
    """Every domain of a file, parsed once and re-read when the file's modification time changes.

    Thread-safe: the in-process path reads from a planning thread while the
    event loop preloads. ``on_load`` runs after each fresh read (the worker
    uses it to move the long-lived domains out of the garbage collector's way).

    A file is read with ``python -m shop``'s leniency: what SHOP2 accepts but
    our static checks find odd (a method calling an operator no ``:operator``
    defines, as SHOP2's own UMT2 does) goes to the log as a warning. With
    ``strict`` (the workstation's ``--strict``) such a finding refuses the file.
    """

    def __init__(self, on_load: Callable[[], None] | None = None, lisp_files: Sequence[str] = (),
                 strict: bool = False) -> None:
        self._files: dict[str, tuple[int, shop.Library]] = {}
        #: companion Lisp files loaded before every domain file (``--lisp``)
        self.lisp_files = list(lisp_files)
        self.strict = strict
        self._lock = threading.Lock()
        self._on_load = on_load

    def _library(self, path: str) -> shop.Library:
        stamp = os.stat(path).st_mtime_ns
        cached = self._files.get(path)
        if cached is not None and cached[0] == stamp:
            return cached[1]
        with self._lock:
            cached = self._files.get(path)
            if cached is None or cached[0] != stamp:
                warn = None if self.strict else _log_finding
                cached = (stamp, shop.read_library([Path(path)], warn=warn, lisp_files=self.lisp_files))
                self._files[path] = cached
                if self._on_load is not None:
                    self._on_load()
        return cached[1]

    def fresh(self, path: str) -> bool:
        """True if ``path`` is parsed and unchanged since (a ``stat``; never reads the file)."""
        return self.current(path) is not None

    def current(self, path: str) -> shop.Library | None:
        """The library of ``path`` if it is parsed and unchanged since (one ``stat``), else None.

        The in-server planner checks once per request and hands the library
        on (:meth:`get`'s ``library``), instead of a ``stat`` at every step.
        """
        cached = self._files.get(path)
        try:
            return cached[1] if cached is not None and cached[0] == os.stat(path).st_mtime_ns else None
        except OSError:
            return None

    def get(self, path: str, name: str | None = None, library: shop.Library | None = None) -> shop.Domain:
        """Domain ``name`` of file ``path`` (the file's last domain without a name); ``library``: that file's,
        checked already by :meth:`current`."""
        if library is None:
            library = self._library(path)
        key = name.upper() if name else library.last_domain
        domain = library.domains.get(key) if key else None
        if domain is None:
            found = ", ".join(library.domains) or "no defdomain form"
            raise shop.ShopSyntaxError(f"expected domain {key or 'a defdomain form'} in this file, found {found}",
                                       path, 1, 1)
        return domain


def _log_finding(finding: shop.ShopSyntaxError) -> None:
    """A static check's finding in a domain file read leniently: SHOP2 accepts the file, so it only warns."""
    log.warning("warning: %s", finding)


@dataclass(frozen=True)
class ShopRun:
    """What one planning run came to.

    ``status`` is ``PLAN``, ``NOPLAN``, ``TIMEOUT`` (the time limit or a cancel
    stopped the search), ``REJECTED`` (the problem's fault: a syntax error, a
    task the domain cannot mean) or ``ERROR`` (anything else; ``error`` says what).
    """

    status: str
    plan: shop.Plan | None = None
    expansions: int = 0
    inferences: int = 0
    error: str = ""
    diagnosis: str = ""
    """For ``NOPLAN``: why, in one line (:func:`diagnose`); empty when working it out overran the limit."""


def _one_line(text: str) -> str:
    return " ".join(text.split())[:2000]


def run_problem(domains: DomainCache, domain_file: str, problem_name: str, text: str, time_limit_s: float,
                cancel: threading.Event | None = None, parsed: shop.Problem | None = None,
                library: shop.Library | None = None) -> ShopRun:
    """Plan problem ``problem_name`` of ``text`` in the domain it names; never raises for a bad problem.

    ``parsed``: the problem ``text`` reads as, when the caller has built it
    already (:func:`workstation.backends.direct_problem.problem_of`); the text is then not read.
    ``library``: the domain file's, just checked by :meth:`DomainCache.current`.

    ``time_limit_s`` counts from the call: reading the problem and indexing
    its state spend it too, so the whole run, not only the search, fits in it.
    ``RecursionError`` is the exception: the caller decides whether a deeper
    stack elsewhere is worth a try.
    """
    started = time.monotonic()
    try:
        problems = {parsed.name: parsed} if parsed is not None else shop.read_problems(text)
        problem = problems.get(problem_name.upper())
        if problem is None:
            return ShopRun("ERROR", error=f"expected problem {problem_name.upper()} in the problem file, "
                                          f"found {sorted(problems)}")
        domain = domains.get(domain_file, problem.domain_name, library)
        # No plan tree: nobody asks for it, and recording it costs time on every expansion.
        left = max(0.0, time_limit_s - (time.monotonic() - started))
        result = shop.find_plans(domain, problem, which="first", time_limit_s=left, cancel=cancel, plan_tree=False)
    except RecursionError:
        raise
    except (shop.PlanningError, shop.ShopSyntaxError) as exc:  # the problem's fault, not the planner's
        return ShopRun("REJECTED", error=_one_line(str(exc)))
    except Exception as exc:  # reported to the robot, never raised
        return ShopRun("ERROR", error=f"{type(exc).__name__}: {_one_line(str(exc))}")
    stats = result.stats
    if result.plans:
        return ShopRun("PLAN", result.plans[0], stats.expansions, stats.inferences)
    if result.timed_out:
        return ShopRun("TIMEOUT", None, stats.expansions, stats.inferences)
    why = diagnose(domain, problem, time_limit_s - (time.monotonic() - started), cancel)
    return ShopRun("NOPLAN", None, stats.expansions, stats.inferences, diagnosis=why)


def diagnose(domain: shop.Domain, problem: shop.Problem, time_limit_s: float,
             cancel: threading.Event | None = None) -> str:
    """Why PROBLEM has no plan, in at most :data:`DIAGNOSIS_CHARS` characters; "" if that takes
    longer than TIME_LIMIT_S.

    The search is run again, watched (:mod:`shop.observe`), rather than
    watching every search: only answers that are "no plan" pay for it, and a
    plan costs what it always did.
    """
    if time_limit_s <= 0:
        return ""
    try:
        result = find_plans_observed(domain, problem, which="first", time_limit_s=time_limit_s, cancel=cancel)
    except (shop.ShopError, RecursionError):  # the first run did not fail so; say nothing rather than fail now
        return ""
    if result.plans or result.timed_out or result.diagnosis is None:
        return ""
    return str(result.diagnosis.short(DIAGNOSIS_CHARS))


#: Names already checked by :func:`_canonical` (a plan's steps repeat the same few names); bounded.
_CANONICAL: dict[str, bool] = {}
_CANONICAL_MAX = 4096


def _canonical(name: str) -> bool:
    """:func:`clamr.symbols.is_canonical_symbol`, remembered: two pattern matches per name, once (issue 25)."""
    known = _CANONICAL.get(name)
    if known is None:
        known = is_canonical_symbol(name)
        if len(_CANONICAL) >= _CANONICAL_MAX:
            _CANONICAL.clear()
        _CANONICAL[name] = known
    return known


def _plain_term(term: Any) -> bool:
    """True if ``term`` prints and reads back unchanged as JSON (symbols, integers, non-empty lists).

    A symbol qualifies when it is a CLAMR symbol as SHOP2 prints it (the one
    rule, :func:`clamr.symbols.is_canonical_symbol`); any other goes as a printout.
    """
    kind = type(term)
    if kind is str:
        return _canonical(term)
    if kind is int:
        return True
    if kind is tuple:
        return bool(term) and all(_plain_term(t) for t in term)
    return False


def plain_costs(plan: shop.Plan) -> list[float] | None:
    """The plan's step costs as floats, or None when only the Lisp printout is exact."""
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
    return costs


def compact_plan_line(run: ShopRun) -> str | None:
    """The one-line ``;;WS-JSON`` form of a plan made of plain symbols and integers, else None."""
    if run.plan is None:
        return None
    costs = plain_costs(run.plan)
    if costs is None:
        return None
    return JSON_PREFIX + json.dumps({"steps": run.plan.full_steps, "costs": costs, "expansions": run.expansions,
                                     "inferences": run.inferences}, separators=(",", ":"))


def printout_lines(run: ShopRun) -> list[str]:
    """The plan in SHOP2's printed form, as every other backend's answer is parsed."""
    plans = [run.plan] if run.plan is not None else []
    return ["Plans:", shop.format_plans_lisp(plans, with_costs=True) if plans else "NIL",
            f"{STATS_PREFIX}{run.expansions} {run.inferences}"]
