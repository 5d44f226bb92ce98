"""Validate a robot's PLAN request and write it as a SHOP2 problem file.

The writer escapes nothing because it accepts nothing that would need
escaping: every symbol must match :data:`SYMBOL_PATTERN` (CLAMR's one rule
for a name, :data:`clamr.symbols.NAME_PATTERN`: letters, digits, ``-`` and
``_``, starting with a letter, at most 128 characters; a task head may start
with ``!`` or ``!!``), every number :data:`NUMBER_PATTERN`, and the only keywords
allowed are the task-list markers SHOP2 defines. So no ``#.``, quote, bar,
colon-qualified symbol, string or comment can reach the Lisp reader, and the
file is always one well-formed ``defproblem`` form.

Reading is not the only danger: SHOP2 evaluates ``call``, ``eval`` and
``assign`` forms, ``:sort-by`` keys and operator costs after putting the
bound values in, so a list in a fact would run as Lisp. Lists pass
:func:`make_plan_request` (its checks are about the reader); the domain
decides where one may go (:meth:`workstation.registry.DomainEntry.admit`),
and one it admits is written ``(quote LIST)`` (:func:`quoted`), a constant.

The robot has a ``PlanRequest`` too (``robot/lpl/request.py``), and the two
are kept apart on purpose: robot and workstation share only the CLAMR wire
format, never code, so that any CLAMR peer can ask for a plan.  The robot's
is built from beliefs it trusts; this one is built from whatever arrived on
a socket, so it exists only once every symbol and number has passed the
checks above, and only it may be rendered into a problem file.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeAlias

from clamr.symbols import MAX_SYMBOL_CHARS, NAME_PATTERN, TASK_NAME_PATTERN
from workstation.errors import LimitError, PlannerCrashed, PlanRejected, RequestError

__all__ = [
    "SYMBOL_PATTERN",
    "NUMBER_PATTERN",
    "TASK_KEYWORDS",
    "LISP_CONSTANTS",
    "Term",
    "Limits",
    "PlanRequest",
    "validate_symbol",
    "validate_name",
    "quoted",
    "with_data_note",
    "make_plan_request",
    "render_problem",
    "write_problem",
]

#: CLAMR's rule for a name (one rule for robot, wire and workstation); used with ``fullmatch``.
SYMBOL_PATTERN = NAME_PATTERN
TASK_HEAD_PATTERN = TASK_NAME_PATTERN
_STEM_PATTERN = re.compile(r"[A-Za-z0-9_.\-]{1,120}\Z")
# ASCII digits only: ``\d`` would admit any Unicode digit, which Lisp does not read as a number.
NUMBER_PATTERN = re.compile(r"-?[0-9]{1,15}(\.[0-9]{1,15})?\Z")
#: Lisp constants: as a name they would not mean a symbol of the robot's world
#: (NIL is the empty list), so they are refused where a name is expected.
LISP_CONSTANTS = frozenset({"nil", "t"})
TASK_KEYWORDS = frozenset({":ordered", ":unordered", ":task", ":immediate"})

#: A validated term: a symbol or number (as its text) or a list of terms.
Term: TypeAlias = str | tuple["Term", ...]


@dataclass(frozen=True)
class Limits:
    """Caps on what one request may hold, so a robot cannot exhaust the planner."""

    max_facts: int = 50_000
    max_tasks: int = 2_000
    max_atoms: int = 500_000
    max_depth: int = 8


@dataclass(frozen=True)
class PlanRequest:
    """A validated PLAN request: every piece is safe to print into Lisp."""

    domain: str
    problem: str
    state: tuple[Term, ...]
    tasks: tuple[Term, ...]
    structured: tuple[str, ...] = ()
    """Where this request holds lists its domain declared as data (written quoted), as a planner
    error would have to name them: ``"argument 2 of state fact 3 (busy ...)"``."""

    def data_note(self) -> str:
        """What to add to a planner error so the robot learns which of its lists the planner was given."""
        if not self.structured:
            return ""
        shown = "; ".join(self.structured[:3]) + ("; ..." if len(self.structured) > 3 else "")
        return f" (the planner was given these lists of the request as constants, never as Lisp: {shown})"

    @property
    def task_summary(self) -> str:
        """A short human-readable rendering of the tasks, for the request log."""
        text = " ".join(_render(t) for t in self.tasks)
        return text if len(text) <= 80 else text[:77] + "..."


def _atom_text(value: object) -> str | None:
    """The text of a symbol-like or number value, or None if it is a list."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return repr(value) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return value
    name = getattr(value, "name", None)
    if isinstance(name, str) and not isinstance(value, (list, tuple)):
        return name
    return None


def validate_symbol(value: object, what: str, pattern: re.Pattern[str] = SYMBOL_PATTERN) -> str:
    """Return ``value`` as a symbol's text, or raise saying what was wrong."""
    text = _atom_text(value)
    if text is None or not pattern.fullmatch(text):
        raise RequestError(
            f"expected {what} to be a symbol of letters, digits, '-' or '_' "
            f"starting with a letter (at most {MAX_SYMBOL_CHARS} characters), found {_show(value)}"
        )
    return text


def validate_name(value: object, what: str, pattern: re.Pattern[str] = SYMBOL_PATTERN) -> str:
    """Like :func:`validate_symbol`, for what names a thing: a domain, problem, predicate or task.

    NIL and T are fine as arguments (they match themselves), but a fact
    ``(nil a)`` or a problem named ``nil`` would not mean what the robot meant.
    """
    text = validate_symbol(value, what, pattern)
    if text.lower() in LISP_CONSTANTS:
        raise RequestError(
            f"expected {what} to be a name, found {text!r}, which Lisp reads as a constant "
            f"(NIL and T may not name a domain, problem, predicate or task)"
        )
    return text


def _show(value: object) -> str:
    if value is None:
        return "nothing"  # the parameter is absent; a robot need not know Python's None
    text = repr(value) if not isinstance(value, (list, tuple)) else "a list"
    return text if len(text) <= 60 else text[:57] + "..."


class _Counter:
    def __init__(self, limits: Limits) -> None:
        self.atoms = 0
        self.limits = limits

    def tick(self) -> None:
        self.atoms += 1
        if self.atoms > self.limits.max_atoms:
            raise LimitError(f"expected at most {self.limits.max_atoms} atoms in a request, found more")


def _term(value: object, what: str, depth: int, counter: _Counter, keywords: frozenset[str]) -> Term:
    if depth > counter.limits.max_depth:
        raise LimitError(f"expected {what} nested at most {counter.limits.max_depth} lists deep, found deeper")
    counter.tick()
    if isinstance(value, (list, tuple)):
        return tuple(_term(v, what, depth + 1, counter, keywords) for v in value)
    text = _atom_text(value)
    if text is not None and NUMBER_PATTERN.match(text):
        return text
    if text is not None and text.lower() in keywords:
        return text.lower()
    return validate_symbol(value, f"every symbol in {what}")


def _fact(value: object, index: int, counter: _Counter) -> Term:
    what = f"state fact {index}"
    if not isinstance(value, (list, tuple)) or not value:
        raise RequestError(f"expected {what} to be a non-empty list such as (at robot1 node1), found {_show(value)}")
    head = validate_name(value[0], f"the predicate of {what}")
    counter.tick()
    return (head,) + tuple(_term(v, what, 1, counter, frozenset()) for v in value[1:])


def _task(value: object, what: str, counter: _Counter, depth: int = 0) -> Term:
    if depth > counter.limits.max_depth:
        raise LimitError(f"expected {what} nested at most {counter.limits.max_depth} lists deep, found deeper")
    if not isinstance(value, (list, tuple)) or not value:
        raise RequestError(f"expected {what} to be a non-empty list such as (unload robot1 block1 node11),"
                           f" found {_show(value)}")
    counter.tick()
    head_text = _atom_text(value[0])
    if head_text is not None and head_text.lower() in (":ordered", ":unordered"):
        return (head_text.lower(),) + tuple(_task(v, what, counter, depth + 1) for v in value[1:])
    rest = list(value)
    prefix: list[Term] = []
    if head_text is not None and head_text.lower() == ":task":
        prefix.append(":task")
        rest = rest[1:]
        if rest and (_atom_text(rest[0]) or "").lower() == ":immediate":
            prefix.append(":immediate")
            rest = rest[1:]
        if not rest:
            raise RequestError(f"expected a task name after :task in {what}, found nothing")
    head = validate_name(rest[0], f"the task name of {what}", TASK_HEAD_PATTERN)
    args = tuple(_term(v, what, depth + 1, counter, frozenset()) for v in rest[1:])
    return tuple(prefix) + (head,) + args


def make_plan_request(
    domain: object,
    problem: object,
    state: object,
    tasks: object,
    limits: Limits = Limits(),
) -> PlanRequest:
    """Check the parameters of a REQUEST PLAN and return a :class:`PlanRequest`.

    ``state`` and ``tasks`` are sequences of lists of symbols/numbers, in any of
    the shapes a CLAMR codec produces (``str`` or objects with a ``name``).
    Raises :class:`RequestError` (or its :class:`LimitError`) on the first
    problem, naming the part of the request that is wrong.
    """
    domain_name = validate_name(domain, ":domain")
    problem_name = validate_name(problem if problem is not None else "problem", ":problem")
    if not isinstance(state, (list, tuple)):
        raise RequestError(f"expected :state to be a list of facts, found {_show(state)}")
    if not isinstance(tasks, (list, tuple)):
        raise RequestError(f"expected :tasks to be a list of tasks, found {_show(tasks)}")
    if len(state) > limits.max_facts:
        raise LimitError(f"expected at most {limits.max_facts} facts in :state, found {len(state)}")
    if not tasks:
        raise RequestError("expected at least one task in :tasks, found none")
    if len(tasks) > limits.max_tasks:
        raise LimitError(f"expected at most {limits.max_tasks} tasks in :tasks, found {len(tasks)}")
    counter = _Counter(limits)
    facts = tuple(_fact(f, i, counter) for i, f in enumerate(state, 1))
    if (
        isinstance(tasks[0], (list, tuple)) is False
        and (_atom_text(tasks[0]) or "").lower() in (":ordered", ":unordered")
    ):
        # A whole task list given as (:unordered t1 t2 ...).
        task_terms: tuple[Term, ...] = (_task(tuple(tasks), ":tasks", counter),)
    else:
        task_terms = tuple(_task(t, f"task {i}", counter) for i, t in enumerate(tasks, 1))
    return PlanRequest(domain=domain_name, problem=problem_name, state=facts, tasks=task_terms)


QUOTE = "quote"


def quoted(term: Term) -> Term:
    """``term`` as SHOP2 must receive a list a domain declared as data: ``(quote TERM)``.

    Wherever SHOP2 evaluates a bound value (``call``, ``eval``, ``assign``,
    ``:sort-by``, a cost) the quoted form evaluates to the list itself, so the
    list is a constant there: ``(call + ?busy 1)`` fails as ``+`` given a list.
    """
    return (QUOTE, term)


def with_data_note(exc: Exception, request: PlanRequest) -> Exception:
    """``exc`` (a planner's crash or refusal) naming the request's declared lists, when it holds any.

    SHOP2's message for ``(call + ?busy 1)`` with a list in ``?busy`` names the
    value, not the fact it came from; the robot needs the fact.
    """
    note = request.data_note()
    if not note or not isinstance(exc, (PlannerCrashed, PlanRejected)):
        return exc
    return type(exc)(f"{exc}{note}")


def _render(term: Term) -> str:
    if isinstance(term, tuple):
        return "(" + " ".join(_render(t) for t in term) + ")"
    return term


def _render_lines(terms: Iterable[Term], indent: str) -> str:
    inner = ("\n" + indent + " ").join(_render(t) for t in terms)
    return "(" + inner + ")"


def render_problem(request: PlanRequest) -> str:
    """The ``defproblem`` text for ``request``; only validated pieces go in."""
    if len(request.tasks) == 1 and isinstance(request.tasks[0], tuple) and request.tasks[0][:1] in (
        (":ordered",),
        (":unordered",),
    ):
        tasks_text = _render(request.tasks[0])
    else:
        tasks_text = _render_lines(request.tasks, "  ")
    return (
        f";;; Written by the workstation from a robot's REQUEST PLAN.\n"
        f"(defproblem {request.problem} {request.domain}\n"
        f"  {_render_lines(request.state, '  ')}\n"
        f"  {tasks_text})\n"
    )


def write_problem(request: PlanRequest, directory: Path, stem: str, text: str | None = None) -> Path:
    """Write the problem file for ``request`` under ``directory`` as ``stem.lisp``.

    Written under its own name, whole, before any planner is given it: a
    planner only ever learns the name once this returns, so it never sees
    half a file, and no temporary name and rename are needed (one system
    call fewer per request, issue 25). The name is new for every request
    (the caller's sequence number leads it); a file that cannot be written
    whole is removed.
    """
    if not _STEM_PATTERN.match(stem) or stem.startswith("."):
        raise RequestError(f"expected a plain file name for the problem file, found {stem!r}")
    path = directory / f"{stem}.lisp"
    data = (render_problem(request) if text is None else text).encode("ascii")
    # Plain os calls: no text-file wrapper and no fsync; the file only has to outlive the plan. The directory
    # is made only when the file cannot be created for want of it (no stat per request).
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    except FileNotFoundError:
        directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise
    os.close(fd)
    return path
