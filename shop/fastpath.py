"""What the planner works out once per operator, method and problem, and where it keeps it.

Most tasks the planner reduces are ground, and most heads are lists of
distinct variables.  Then unifying the head with the task only binds each
parameter to its argument (one ``zip``), nothing needs standardizing apart
(the task has no variable to clash with), and the variables a precondition's
satisfiers bind are known in advance.  :class:`OpPlan` and
:class:`MethodPlan` hold those facts; the planner's general path, which
works for every task, is the reference they must agree with (the
fast-path test checks they do).

The plans are kept beside the operators and methods, in :class:`PerObject`
maps keyed by the object's identity, and dropped when the object is: the
model stays plain data, and a domain read once and planned with many times
works its plans out once.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from fractions import Fraction
from typing import Any, Final, Generic, NamedTuple, TypeVar

from .model import Head, Method, Operator, Problem
from .prover import GoalSpec, goal_spec
from .state import State
from .terms import Atom, SingleFloat, Term

__all__ = ["NUMBER_TYPES", "OpPlan", "MethodPlan", "FastBranch", "op_plan", "method_plan", "initial_state",
           "PerObject"]

NUMBER_TYPES: Final = (int, float, SingleFloat, Fraction)

K = TypeVar("K")
V = TypeVar("V")


class PerObject(Generic[K, V]):
    """Values made once per live object by MAKE, kept beside it rather than on it."""

    def __init__(self, make: Callable[[K], V]) -> None:
        self._make = make
        self._values: dict[int, V] = {}

    def get(self, obj: K) -> V:
        try:
            return self._values[id(obj)]
        except KeyError:
            pass
        value = self._make(obj)
        key = id(obj)
        self._values[key] = value
        # the id is free for reuse only once the object is gone: forget it then
        weakref.finalize(obj, self._values.pop, key, None)
        return value


def simple_params(head: Head) -> tuple[str, ...] | None:
    """The head's arguments if they are distinct variables, else None (so a rest variable has no fast path)."""
    if not isinstance(head, tuple) or not head or type(head[0]) is not str:
        return None
    params = head[1:]
    for v in params:
        if type(v) is not str or v[:1] != "?":
            return None
    if len(set(params)) != len(params):
        return None
    return params  # type: ignore[return-value]


def fixed_heads(effects: Term, excluded: tuple[str, ...]) -> bool:
    """True if EFFECTS is a list of entries headed by fixed symbols, none of them in EXCLUDED, so that
    substituting variables keeps every entry what it was (an atom, or an excluded kind left out)."""
    if type(effects) is not tuple:
        return False
    for e in effects:
        if type(e) is not tuple or not e:
            return False
        head = e[0]
        if type(head) is not str or head[:1] == "?" or head in excluded:
            return False
    return True


def _plain_effects(effects: Term) -> bool:
    """True if EFFECTS is a list of atoms headed by fixed predicates (no FORALL, no :PROTECTION)."""
    return fixed_heads(effects, ("FORALL", ":PROTECTION"))


def _flat(atoms: Term) -> bool:
    """True if every atom of ATOMS holds only symbols and numbers.

    Substituting into such an atom is one lookup per element (:func:`~shop.template.substituted`)
    when ENV's values are final (no value is a bound variable): ENV's keys
    are variables, so every other symbol or number maps to itself.  Strings
    are excluded: a Lisp string equal to a variable's name would be looked up.
    """
    listed: Any = atoms  # a list of atoms (checked by _plain_effects)
    for atom in listed:
        for a in atom:
            t = type(a)
            if t is not str and t not in NUMBER_TYPES:
                return False
    return True


def _free_variables(spec: GoalSpec, params: tuple[str, ...]) -> list[str]:
    """The goal's variables that the head's parameters do not bind."""
    bound = set(params)
    return [v for v in spec.variables if v not in bound]


class OpPlan:
    """Applying an operator to a ground task, worked out once."""

    __slots__ = ("name", "params", "spec", "free", "plain", "flat", "cost")

    def __init__(self, op: Operator, params: tuple[str, ...], spec: GoalSpec | None) -> None:
        self.name = op.name
        self.params = params
        #: the precondition (None when empty) and the variables its first satisfier binds
        self.spec = spec
        self.free = _free_variables(spec, params) if spec is not None else []
        #: the effects are atoms only, and (flat) atoms of symbols and numbers only
        self.plain = _plain_effects(op.dels) and _plain_effects(op.adds)
        self.flat = self.plain and _flat((op.head,)) and _flat(op.dels) and _flat(op.adds)
        #: a literal number is its own value (evaluating it returns it unchanged)
        self.cost: Term | None = op.cost if type(op.cost) in NUMBER_TYPES else None


class FastBranch(NamedTuple):
    """One branch of a :class:`MethodPlan`."""

    label: str
    spec: GoalSpec | None
    """The precondition; None when it is empty."""
    free: list[str]
    """The variables its satisfiers bind."""
    tasks: Term
    """The branch's task network."""
    evaluate: bool
    """The network holds CALL forms to evaluate."""


class MethodPlan:
    """A method's reduction of a ground task, worked out once (see :class:`OpPlan`)."""

    __slots__ = ("name", "params", "branches")

    def __init__(self, m: Method, params: tuple[str, ...], branches: list[FastBranch]) -> None:
        self.name = m.name
        self.params = params
        self.branches = branches


def _make_op_plan(op: Operator) -> OpPlan | None:
    params = simple_params(op.head)
    pre = op.pre
    if params is None or type(pre) is not tuple:
        return None
    try:
        spec = goal_spec(pre) if pre != () else None
    except Exception:  # a malformed goal: the general path reports it where SHOP2 would
        return None
    if spec is not None and spec.sorting:
        return None
    return OpPlan(op, params, spec)


def _make_method_plan(m: Method) -> MethodPlan | None:
    params = simple_params(m.head)
    if params is None:
        return None
    branches: list[FastBranch] = []
    for b in m.branches:
        if type(b.pre) is not tuple:
            return None
        try:
            spec = goal_spec(b.pre) if b.pre != () else None
        except Exception:  # the general path reports it when it reaches the branch
            return None
        free = _free_variables(spec, params) if spec is not None else []
        branches.append(FastBranch(b.label, spec, free, b.tasks, b.evaluate))
    return MethodPlan(m, params, branches)


_OP_PLANS: Final[PerObject[Operator, OpPlan | None]] = PerObject(_make_op_plan)
_METHOD_PLANS: Final[PerObject[Method, MethodPlan | None]] = PerObject(_make_method_plan)


def op_plan(op: Operator) -> OpPlan | None:
    """OP's :class:`OpPlan`; None if OP has no fast path."""
    return _OP_PLANS.get(op)


def method_plan(m: Method) -> MethodPlan | None:
    """M's :class:`MethodPlan`; None if M has no fast path."""
    return _METHOD_PLANS.get(m)


def _index_state(problem: Problem) -> list[tuple[tuple[Atom, ...], State]]:
    return []


_STATES: Final[PerObject[Problem, list[tuple[tuple[Atom, ...], State]]]] = PerObject(_index_state)


def initial_state(problem: Problem) -> State:
    """A fresh copy of PROBLEM's initial state.

    The indexed state is built once per problem (again if its fact list is
    replaced); each run gets a copy, cheaper than indexing anew, so no run
    changes what the next one starts from.
    """
    kept = _STATES.get(problem)
    if not kept or kept[0][0] is not problem.state:
        kept[:] = [(problem.state, State(problem.state))]
    return kept[0][1].copy()
