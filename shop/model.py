"""The domain and problem model: what a SHOP2 file means, independent of syntax.

Task networks keep SHOP2's own shape so that the planner can follow SHOP2's
task-selection rules exactly: a primitive or compound task is
``(':TASK', [':IMMEDIATE',] name, *args)``, and lists are
``(':ORDERED', *subnets)`` / ``(':UNORDERED', *subnets)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Final

from .terms import Atom, Dotted, Term, term_variables

if TYPE_CHECKING:
    from .lisp import LispProgram

__all__ = ["Head", "Operator", "MethodBranch", "Method", "Axiom", "Domain", "Problem", "head_name", "head_args",
           "process_task_list"]

ORDERED: Final = ":ORDERED"
UNORDERED: Final = ":UNORDERED"
TASK: Final = ":TASK"
IMMEDIATE: Final = ":IMMEDIATE"
INOP: Final = "!!INOP"

Head = Atom | Dotted
"""An operator's or method's head: ``(name ?arg ...)``, or ``(name ?arg ... . ?rest)``
whose rest variable is bound to the list of the task's remaining arguments."""


def head_name(head: Head) -> str:
    """The task name a head (or a task, plain or dotted) is for."""
    return str(head.items[0] if isinstance(head, Dotted) else head[0])


def head_args(head: Head) -> tuple[Term, ...]:
    """A head's fixed arguments (all of them for a plain head)."""
    return head.items[1:] if isinstance(head, Dotted) else head[1:]


@dataclass
class Operator:
    """A primitive task: head, precondition, delete list, add list and cost."""

    head: Head
    pre: Term
    dels: Term
    adds: Term
    cost: Term
    variables: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return head_name(self.head)

    @property
    def arity(self) -> int:
        """The number of arguments; with a rest variable, the least number."""
        return len(head_args(self.head))

    @property
    def rest(self) -> bool:
        """The head ends in a rest variable: it takes ``arity`` or more arguments."""
        return type(self.head) is Dotted

    def __post_init__(self) -> None:
        self.variables = term_variables((self.head, self.pre, self.dels, self.adds, self.cost))


@dataclass
class MethodBranch:
    label: str
    pre: Term
    tasks: Term  # processed task net
    evaluate: bool  # the net holds CALL forms that are evaluated when the branch is used


@dataclass
class Method:
    """One ``:method`` form; its branches act as if-then-else."""

    head: Head
    branches: list[MethodBranch]
    variables: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return head_name(self.head)

    def __post_init__(self) -> None:
        self.variables = term_variables(
            (self.head, tuple((b.pre, b.tasks) for b in self.branches)))


@dataclass
class Axiom:
    """One ``(:- head ...)`` form; its branches are tried in order."""

    head: Atom
    branches: list[tuple[str, Term]]
    variables: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.variables = term_variables((self.head, tuple(b for _, b in self.branches)))


@dataclass
class Domain:
    """Operators, methods (in file order per task) and axioms of a domain."""

    name: str
    operators: dict[str, Operator] = field(default_factory=dict)
    methods: dict[str, list[Method]] = field(default_factory=dict)
    axioms: dict[str, list[Axiom]] = field(default_factory=dict)
    functions: dict[str, Callable[..., Term]] = field(default_factory=dict)
    source: str | None = None
    lisp: LispProgram | None = None
    """The Lisp its ``call``/``eval``/``assign`` forms see: the ``defun``\\ s and
    ``defparameter``\\ s of the files read with it (None: the standard functions only)."""

    def register_function(self, name: str, fn: Callable[..., Term]) -> None:
        """Let ``call``/``eval`` in this domain use FN under NAME (case-insensitive)."""
        self.functions[name.upper()] = fn


@dataclass
class Problem:
    """A named initial state and task network."""

    name: str
    domain_name: str | None
    state: tuple[Atom, ...]
    tasks: Term  # processed task net
    source: str | None = None


def process_task_list(task_list: Term) -> Term:
    """Normalise a task list the way SHOP2 does before planning."""
    tasks: Any = task_list
    if type(tasks) is Dotted:  # one task with a rest variable, (name arg ... . ?rest)
        return Dotted((TASK,) + tasks.items, tasks.tail)
    if tasks == ():
        return (ORDERED, (TASK, INOP))
    first = tasks[0] if type(tasks) is tuple else None
    if first in (ORDERED, UNORDERED):
        return (first,) + tuple(process_task_list(t) for t in tasks[1:])
    if first == TASK:
        return task_list
    if type(first) is not tuple and type(first) is not Dotted:
        return (TASK,) + tuple(tasks)
    return (ORDERED,) + tuple(process_task_list(t) for t in tasks)
