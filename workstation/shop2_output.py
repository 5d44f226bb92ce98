"""Parse what SHOP2 prints on standard output into plans.

This is the paper's step "reads SHOP2's standard output, parses it into plan
steps". SHOP2 2.11's ``find-plans`` with ``:verbose :plans`` (or
``:long-plans``) prints, per problem::

    Defining domain FORKLIFT...            (while files load)
    Defining problem EXAMPLE ...
    -----------------------------------------------------------------
    Problem #<SHOP2::PROBLEM EXAMPLE> with :WHICH = :FIRST, :VERBOSE = :PLANS

    Totals: Plans Mincost Maxcost Expansions Inferences  CPU time  Real time
               1     4.0     4.0          8         15     0.069      0.072

    Plans:
    (((!MOVE ROBOT1 NODE1 NODE6) (!PICKUP ROBOT1 BLOCK1)
      (!MOVE ROBOT1 NODE6 NODE11) (!PUTDOWN ROBOT1 BLOCK1 NODE11)))

The plan list is pretty-printed, so it wraps over lines; with ``:long-plans``
every step is followed by its cost; ``Plans: NIL`` (and a zero in the Plans
column) is SHOP2's "no plan". The same parser reads our own ``shop`` CLI's
``--format lisp`` output, which prints the same list.

The Lisp text is read by shop's reader (:func:`shop.read_form`), with symbols
kept as printed (``NIL`` too, as a symbol) and floats as doubles, and then made
plain for CLAMR: numbers are ``int`` or ``float``, strings
:class:`shop.LispString`, lists tuples.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TypeAlias

from shop import Dotted, LispString, ShopSyntaxError, read_form
from workstation.errors import PlannerOutputError

__all__ = ["LispString", "SExpr", "Step", "Plan", "Totals", "ProblemRun", "Shop2Output", "parse_shop2_output",
           "parse_plan_list", "parse_planner_stdout", "read_lisp", "read_forms"]

#: Lisp data as read from a planner: symbols as ``str`` (case as printed), numbers, strings, lists.
SExpr: TypeAlias = str | int | float | LispString | tuple["SExpr", ...]
Step = tuple[SExpr, ...]

_DEFINING = re.compile(r"^Defining (domain|problem) (\S+?)\s*\.\.\.\s*$", re.MULTILINE)
_HEADER = re.compile(
    r"^Problem (?:#<[^>]*?PROBLEM )?(?P<name>[^\s>]+)>? with :WHICH = :(?P<which>\S+), "
    r":VERBOSE = :(?P<verbose>\S+)\s*$",
    re.MULTILINE,
)
_TOTALS = re.compile(r"^Totals:\s+Plans\s+Mincost\s+Maxcost\s+Expansions\s+Inferences\s+CPU time\s+Real time\s*$",
                     re.MULTILINE)
_PLANS = re.compile(r"^Plans:\s*$", re.MULTILINE)
_NUMBER_OR_DASH = r"(-|[+-]?\d+(?:\.\d*)?(?:[eEdD][+-]?\d+)?)"
_TOTALS_ROW = re.compile(r"^\s*" + r"\s+".join([_NUMBER_OR_DASH] * 7) + r"\s*$")


@dataclass(frozen=True)
class Plan:
    """One plan: its primitive steps in order and, when SHOP2 gave them, costs."""

    steps: tuple[Step, ...]
    step_costs: tuple[float, ...] | None = None

    @property
    def cost(self) -> float | None:
        """Total cost when the printout carried per-step costs."""
        return None if self.step_costs is None else float(sum(self.step_costs))


@dataclass(frozen=True)
class Totals:
    """SHOP2's statistics row. Costs are ``None`` when SHOP2 printed ``-``."""

    plans: int
    min_cost: float | None
    max_cost: float | None
    expansions: int
    inferences: int
    cpu_s: float
    real_s: float


@dataclass(frozen=True)
class ProblemRun:
    """Everything SHOP2 printed for one ``find-plans`` call."""

    problem: str
    which: str
    verbose: str
    totals: Totals | None
    plans: tuple[Plan, ...]

    @property
    def found(self) -> bool:
        return bool(self.plans)

    @property
    def cost(self) -> float | None:
        """The first plan's cost: from per-step costs, else SHOP2's Mincost."""
        if not self.plans:
            return None
        if self.plans[0].cost is not None:
            return self.plans[0].cost
        return None if self.totals is None else self.totals.min_cost


@dataclass(frozen=True)
class Shop2Output:
    """A whole printout: defined domains/problems and one run per find-plans."""

    domains: tuple[str, ...] = ()
    problems: tuple[str, ...] = ()
    runs: tuple[ProblemRun, ...] = field(default_factory=tuple)

    def run_for(self, problem: str) -> ProblemRun:
        """The last run of ``problem`` (case-insensitive)."""
        for run in reversed(self.runs):
            if run.problem.upper() == problem.upper():
                return run
        raise PlannerOutputError(
            f"expected SHOP2 output for problem {problem.upper()}, found runs for "
            f"{[r.problem for r in self.runs] or 'no problem at all'}"
        )


def _number(token: str) -> float | None:
    return None if token == "-" else float(re.sub("[dD]", "e", token))


def _parse_totals(text: str, start: int) -> tuple[Totals, int]:
    newline = text.find("\n", start)
    rest = text[newline + 1 :] if newline >= 0 else ""
    row = rest.split("\n", 1)[0]
    match = _TOTALS_ROW.match(row)
    if not match:
        raise PlannerOutputError(f"expected SHOP2's Totals row of 7 numbers, found {row.strip()!r}")
    plans, mincost, maxcost, expansions, inferences, cpu, real = (_number(g) for g in match.groups())
    totals = Totals(
        plans=int(plans or 0),
        min_cost=mincost,
        max_cost=maxcost,
        expansions=int(expansions or 0),
        inferences=int(inferences or 0),
        cpu_s=float(cpu or 0.0),
        real_s=float(real or 0.0),
    )
    return totals, newline + 1 + len(row)


def _plain(value: object, source: str) -> SExpr:
    """Shop's reader data as CLAMR can carry it: single-floats and ratios become ``float``."""
    if isinstance(value, tuple):
        return tuple(_plain(item, source) for item in value)
    if isinstance(value, (float, Fraction)):
        return float(value)
    if isinstance(value, (str, int)):
        return value
    if isinstance(value, Dotted):
        raise PlannerOutputError(f"expected proper lists in {source}, found the dotted list {value!r}")
    raise PlannerOutputError(f"expected symbols, numbers, strings and lists in {source}, found {value!r}")


def read_lisp(text: str, start: int = 0, source: str = "planner stdout") -> tuple[SExpr, int]:
    """Read the one form of ``text`` that begins at ``start``; return it and its end offset.

    Raises :class:`PlannerOutputError` (saying file, line and column in the
    whole text) when the text there is not a well-formed form.
    """
    try:
        value, end = read_form(text, start, source, upcase=False, float_format="double")
    except ShopSyntaxError as exc:
        raise PlannerOutputError(str(exc)) from exc
    return _plain(value, source), end


def read_forms(text: str, source: str = "<text>") -> list[SExpr]:
    """Every top-level form of ``text``, read as :func:`read_lisp` reads one.

    For the Lisp files the workstation exchanges with SHOP2: the problem files
    it writes and SHOP2's printed plans (tests and benchmarks read both back).
    """
    forms: list[SExpr] = []
    pos = 0
    while True:
        try:
            value, pos = read_form(text, pos, source, upcase=False, float_format="double", eof=None)
        except ShopSyntaxError as exc:
            raise PlannerOutputError(str(exc)) from exc
        if value is None:
            return forms
        forms.append(_plain(value, source))


def _is_step(value: SExpr) -> bool:
    return isinstance(value, tuple) and bool(value) and isinstance(value[0], str)


def parse_plan_list(value: SExpr) -> tuple[Plan, ...]:
    """Turn SHOP2's printed list of plans into :class:`Plan` objects.

    Each plan is a list of steps, each step optionally followed by a number
    (its cost, in the ``:long-plans`` form). ``NIL`` is the empty list.
    """
    if isinstance(value, str) and value.upper() == "NIL":
        return ()
    if not isinstance(value, tuple):
        raise PlannerOutputError(f"expected a list of plans after 'Plans:', found {value!r}")
    plans: list[Plan] = []
    for index, plan in enumerate(value, 1):
        if isinstance(plan, str) and plan.upper() == "NIL":
            plans.append(Plan(steps=()))
            continue
        if not isinstance(plan, tuple):
            raise PlannerOutputError(f"expected plan {index} to be a list of steps, found {plan!r}")
        steps: list[Step] = []
        costs: list[float] = []
        for item in plan:
            if _is_step(item):
                assert isinstance(item, tuple)
                steps.append(item)
            elif isinstance(item, (int, float)) and not isinstance(item, bool) and steps and len(costs) < len(steps):
                costs.append(float(item))
            else:
                raise PlannerOutputError(
                    f"expected a step such as (!MOVE ...) or its cost in plan {index}, found {item!r}"
                )
        if costs and len(costs) != len(steps):
            raise PlannerOutputError(
                f"expected a cost after every step of plan {index}, found {len(costs)} costs for {len(steps)} steps"
            )
        plans.append(Plan(steps=tuple(steps), step_costs=tuple(costs) if costs else None))
    return tuple(plans)


def parse_shop2_output(text: str) -> Shop2Output:
    """Parse a SHOP2 printout (one or more ``find-plans`` calls).

    Lines SHOP2 prints that carry no plan data (separators, blank lines,
    warnings of the loader) are skipped. Raises :class:`PlannerOutputError`
    when a section is malformed or no ``Plans:`` section is present at all.
    """
    domains = tuple(m.group(2) for m in _DEFINING.finditer(text) if m.group(1) == "domain")
    problems = tuple(m.group(2) for m in _DEFINING.finditer(text) if m.group(1) == "problem")
    runs: list[ProblemRun] = []
    headers = list(_HEADER.finditer(text))
    plan_marks = list(_PLANS.finditer(text))
    if not plan_marks:
        raise PlannerOutputError(
            "expected SHOP2's 'Plans:' section in the planner's output, found none "
            f"(output began {text[:120]!r})"
        )
    # Each Plans: section belongs to the nearest header before it (a header may be
    # missing when the planner is our shop CLI, which prints only the list).
    for index, mark in enumerate(plan_marks):
        section_start = plan_marks[index - 1].end() if index else 0
        header = None
        for candidate in headers:
            if section_start <= candidate.start() < mark.start():
                header = candidate
        totals = None
        totals_match = _TOTALS.search(text, header.end() if header else section_start, mark.start())
        if totals_match:
            totals, _ = _parse_totals(text, totals_match.start())
        try:
            value, _end = read_lisp(text, mark.end())
        except PlannerOutputError as exc:
            raise PlannerOutputError(f"expected a list of plans after 'Plans:': {exc}") from exc
        plans = parse_plan_list(value)
        if totals is not None and totals.plans != len(plans):
            raise PlannerOutputError(
                f"expected {totals.plans} plans (SHOP2's Totals row), found {len(plans)} in the list"
            )
        runs.append(
            ProblemRun(
                problem=header.group("name") if header else "",
                which=header.group("which") if header else "FIRST",
                verbose=header.group("verbose") if header else "PLANS",
                totals=totals,
                plans=plans,
            )
        )
    return Shop2Output(domains=domains, problems=problems, runs=tuple(runs))


def parse_planner_stdout(text: str) -> ProblemRun:
    """The (last) run in a planner's stdout: SHOP2's whole printout or a bare plan list.

    Our ``shop`` CLI with ``--format lisp`` may print only the list that SHOP2
    prints after ``Plans:``; both forms are accepted, nothing else is.
    """
    if _PLANS.search(text):
        return parse_shop2_output(text).runs[-1]
    if not text.strip():
        raise PlannerOutputError("expected the planner to print a list of plans, found no output")
    try:
        value, end = read_lisp(text)
    except PlannerOutputError as exc:
        raise PlannerOutputError(f"expected a list of plans on the planner's stdout: {exc}") from exc
    if text[end:].strip():
        rest = text[end:end + 80].strip()
        raise PlannerOutputError(f"expected only a list of plans on the planner's stdout, found more: {rest!r}")
    plans = parse_plan_list(value)
    return ProblemRun(problem="", which="FIRST", verbose="PLANS", totals=None, plans=plans)
