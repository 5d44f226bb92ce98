"""The planner's Lisp: ``call``, ``eval``, ``assign``, ``:sort-by`` and costs, run by :mod:`shop.lisp`.

SHOP2 substitutes a form's bound variables into it and hands it to Lisp.
:class:`Evaluation` does the same through the sandboxed interpreter, for one
planning run: the domain's program (its files' ``defun``\\ s and
``defparameter``\\ s, and the companion files loaded before it) is started
the first time a run evaluates anything, so a run that never evaluates pays
nothing, and every run starts from the values its files define.

The interpreter compiles a form once per form object.  The planner renames
an operator's or a method's variables apart each time it uses them on a task
with variables, which makes a new form object every time; so a form is
evaluated as its *canonical* copy, with the renaming's suffix taken off the
variables (see :data:`~shop.terms.FRESH_MARK`), and the same text compiles
once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import IO, Any

from .errors import DeadlineReached
from .lisp import Interpreter, Limits, LispProgram, LispSandboxError, LispTimeLimit, PlannerView
from .lisp.fuel import DEFAULT_MEMORY_BYTES
from .terms import FRESH_MARK, Dotted, Term, format_term
from .unify import Env, walk

__all__ = ["Evaluation", "canonical_form", "TraceSink"]

TraceSink = IO[str] | Callable[[str], None] | None
"""Where ``format t`` and SHOP2's printers write: a text stream, a callable, or nowhere."""
Pairs = tuple[tuple[str, str], ...]
"""A form's variables, each with the name it has in the canonical form."""

#: The program of a domain without Lisp of its own (its planner forms are compiled here, once).
_EMPTY = LispProgram()
#: Canonical forms by value, so that equal forms are one object (the interpreter caches per object).
_CANONICAL: dict[Term, Term] = {}
#: Domain forms (never renamed) by id, with their canonical form and variables.
_BY_ID: dict[int, tuple[Term, Term, Pairs]] = {}
_CACHE_SIZE = 100_000
_MISSING: Any = object()
#: What ``(eval X)`` inside a planner form becomes: Lisp's eval of X's value, for values that evaluate
#: to themselves (the sandbox runs no data as code).
EVAL_VALUE = "SHOP-EVAL-VALUE"


def _eval_value(value: Term) -> Term:
    """Lisp's ``eval`` of VALUE where it is VALUE itself: numbers, strings, keywords, T and NIL."""
    if type(value) is tuple and value:
        raise LispSandboxError(f"eval of the list {format_term(value)} is refused: the sandbox runs no data as code")
    if type(value) is str and not (value[:1] == ":" or value == "T"):
        raise LispSandboxError(f"eval of the symbol {value} is refused: the sandbox runs no data as code")
    return value


def _base(var: str) -> str:
    """VAR without the suffix the planner's renaming gave it."""
    head, mark, tail = var.rpartition(FRESH_MARK)
    return head if mark and head and tail.isdigit() else var


def _convert(x: Any, names: dict[str, str], rename: bool, quoted: bool) -> Any:
    t = type(x)
    if t is str:
        if x[:1] != "?":
            return x
        name = names.get(x)
        if name is None:
            name = names[x] = _base(x) if rename else x
        return name
    if t is tuple:
        if not x:
            return x
        head = x[0]
        if head == "QUOTE":
            quoted = True
        elif not quoted and len(x) > 1 and type(x[1]) is str and head == "CALL":
            x = x[1:]  # SHOP2's (call FN ARG...) is (FN ARG...)
        elif not quoted and len(x) == 2 and head == "EVAL":
            x = (EVAL_VALUE, x[1])  # Lisp's eval of a value, as domains write (eval (max ?a ?b))
        return tuple([_convert(e, names, rename, quoted) for e in x])
    if t is Dotted:
        return Dotted(tuple([_convert(e, names, rename, quoted) for e in x.items]),
                      _convert(x.tail, names, rename, quoted))
    return x


def canonical_form(form: Term) -> tuple[Term, Pairs, bool]:
    """FORM as the interpreter gets it: renamed variables under their own names, ``call`` taken off.

    Returns the canonical form, its variables with their canonical names, and
    whether any variable was renamed (the form is then a passing copy, not
    worth remembering by id).  Two renamings of one name in a form keep their
    names, so they stay apart.
    """
    names: dict[str, str] = {}
    canon = _convert(form, names, True, False)
    if len(set(names.values())) != len(names):
        names = {}
        canon = _convert(form, names, False, False)
    renamed = any(v != n for v, n in names.items())
    if len(_CANONICAL) > _CACHE_SIZE:
        _CANONICAL.clear()
    try:
        canon = _CANONICAL.setdefault(canon, canon)
    except TypeError:  # a hash table or array inside: evaluated as it is
        pass
    return canon, tuple(names.items()), renamed


class Evaluation:
    """One planning run's Lisp: its interpreter (started on first use), fuel and trace.

    ``functions`` are Python overrides (:func:`shop.register_function`,
    :meth:`Domain.register_function`); they win over a ``defun``.
    """

    def __init__(self, program: LispProgram | None, functions: dict[str, Callable[..., Any]], *,
                 view: PlannerView, trace: TraceSink = None) -> None:
        self.program = program if program is not None else _EMPTY
        self.functions = functions
        self.view = view
        self.trace = trace
        self.deadline: float | None = None
        self.cancel: threading.Event | None = None
        #: the allocation cap of one evaluation (``--mem-limit``)
        self.memory_bytes = DEFAULT_MEMORY_BYTES
        self._run: Interpreter | None = None

    def set_deadline(self, deadline: float | None, cancel: threading.Event | None = None) -> None:
        """Stop Lisp code at DEADLINE (``time.monotonic()``) or when CANCEL is set."""
        self.deadline = deadline
        self.cancel = cancel
        if self._run is not None:
            self._run.fuel.limits = Limits(deadline=deadline, cancel=cancel, memory_bytes=self.memory_bytes)

    @property
    def run(self) -> Interpreter:
        """The interpreter of this planning run: the files' top-level forms run on first use."""
        if self._run is None:
            run = self.program.interpreter(limits=Limits(deadline=self.deadline, cancel=self.cancel,
                                                         memory_bytes=self.memory_bytes),
                                           trace=self.trace, view=self.view)
            run.register_function(EVAL_VALUE, _eval_value)
            for name, fn in self.functions.items():
                run.register_function(name, fn)
            self._run = run
        return self._run

    def evaluate(self, form: Term, env: Env) -> Term:
        """FORM's value with the variables ENV binds substituted, as SHOP2 evaluates it."""
        cached = _BY_ID.get(id(form))
        if cached is not None and cached[0] is form:
            canon, pairs = cached[1], cached[2]
        else:
            canon, pairs, renamed = canonical_form(form)
            if not renamed:
                if len(_BY_ID) > _CACHE_SIZE:
                    _BY_ID.clear()
                _BY_ID[id(form)] = (form, canon, pairs)
        bindings: dict[str, Term] = {}
        for var, name in pairs:
            value = env.get(var, _MISSING)
            if value is not _MISSING:
                bindings[name] = walk(value, env)
        try:
            return self.run.evaluate(canon, bindings)  # type: ignore[no-any-return]
        except LispTimeLimit:
            raise DeadlineReached("the planning deadline passed in Lisp code") from None

    def function_value(self, form: Term, env: Env) -> Callable[[Term, Term], Term]:
        """A two-argument Lisp function (``:sort-by``'s predicate) as a Python callable on terms."""
        fn = self.evaluate(form, env)
        call = (("FUNCALL", "?PREDICATE", ("QUOTE", "?A"), ("QUOTE", "?B")))
        canon = _CANONICAL.setdefault(call, call)

        def apply(a: Term, b: Term) -> Term:
            try:
                return self.run.evaluate(canon, {"?PREDICATE": fn, "?A": a, "?B": b})  # type: ignore[no-any-return]
            except LispTimeLimit:
                raise DeadlineReached("the planning deadline passed in Lisp code") from None

        return apply
