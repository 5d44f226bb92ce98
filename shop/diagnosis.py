"""Why a task cannot be reduced: the first precondition literal that fails.

A precondition is a conjunction; when it has no satisfier, the literal to
blame is the first one that no solution of the literals before it lets
hold (the furthest the proof got).  :func:`first_failure` finds it by
proving ever longer prefixes, and reports it with the bindings the task and
the prefix's first solution gave its variables, and, for a plain fact, the
facts of that predicate the state does hold (a near miss says most).

This is only ever run for a diagnosis or a trace, never by a plain search,
so it may prove the same goals again: it trades time for readable answers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .model import Domain, Method, Operator
from .prover import Prover, to_goal_list
from .tasknet import task_body, task_name
from .terms import FRESH_MARK, Atom, Term, format_term, is_ground, term_variables
from .unify import Env, unify, walk

__all__ = ["LiteralFailure", "BranchOutcome", "TaskFailure", "first_failure", "explain_task", "method_outcomes",
           "operator_outcome", "clip",
           "TERM_CHARS"]

#: Longest printed term in a diagnosis; longer ones are cut with "...".
TERM_CHARS = 160
#: Facts of the failing literal's predicate shown as near misses.
SIMILAR_FACTS = 3
#: Methods (with their branches) and operators reported per task.
MAX_BRANCHES = 12


def clip(text: str, limit: int = TERM_CHARS) -> str:
    """TEXT cut to LIMIT characters, marked when cut: every part of a diagnosis is bounded."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _show(term: object) -> str:
    return clip(format_term(term))


@dataclass
class LiteralFailure:
    """One precondition literal that does not hold."""

    literal: str
    """As written in the domain."""
    instance: str
    """With the bindings applied: what was looked for."""
    bindings: dict[str, str]
    """The literal's variables that were bound, and their values."""
    reason: str
    similar: list[str] = field(default_factory=list)
    """Facts of the same predicate in the state (a few), when the literal is a plain fact."""

    def to_json(self) -> dict[str, Any]:
        return {"literal": self.literal, "instance": self.instance, "bindings": dict(self.bindings),
                "reason": self.reason, "similar": list(self.similar)}

    def describe(self) -> str:
        bound = ", ".join(f"{v}={x}" for v, x in self.bindings.items())
        text = f"{self.instance}: {self.reason}"
        if bound:
            text += f" (with {bound})"
        return text


@dataclass
class BranchOutcome:
    """What became of one method branch (or an operator) tried on a task."""

    method: str
    branch: str | None
    outcome: str
    """``fails`` (a literal did not hold), ``head`` (the head does not match the task),
    ``applies``, ``not-tried`` (an earlier branch of the method applied), or
    ``rejected`` (an operator whose precondition held, undone by a protection or the cost bound)."""
    failure: LiteralFailure | None = None

    def to_json(self) -> dict[str, Any]:
        return {"method": self.method, "branch": self.branch, "outcome": self.outcome,
                "failure": self.failure.to_json() if self.failure else None}

    def describe(self) -> str:
        name = self.method if self.branch is None else f"{self.method} branch {self.branch}"
        if self.outcome == "fails" and self.failure is not None:
            return f"{name}: {self.failure.describe()}"
        return f"{name}: " + {
            "head": "its head does not match the task",
            "applies": "its precondition holds",
            "not-tried": "not tried (an earlier branch of this method applied)",
            "rejected": "its precondition holds, but a protection or the cost bound undid it",
        }.get(self.outcome, self.outcome)


@dataclass
class TaskFailure:
    """A task that could not be reduced, and what each method or operator said."""

    task: str
    kind: str
    """``operator``, ``method``, ``undefined`` or ``unexplained`` (examining it raised an error)."""
    outcomes: list[BranchOutcome] = field(default_factory=list)
    more: int = 0
    """Outcomes left out to keep the report small."""
    note: str = ""
    """Why the task could not be examined (kind ``unexplained``)."""

    def to_json(self) -> dict[str, Any]:
        return {"task": self.task, "kind": self.kind, "outcomes": [o.to_json() for o in self.outcomes],
                "more": self.more, "note": self.note}


def _flatten(goals: tuple[Any, ...]) -> list[Any]:
    """A goal list with nested ``and``s and goal lists spread out, so a failure names one literal."""
    out: list[Any] = []
    for g in goals:
        if type(g) is tuple and g and g[0] == "AND":
            out.extend(_flatten(g[1:]))
        elif type(g) is tuple and g and type(g[0]) is tuple:
            out.extend(_flatten(g))
        else:
            out.append(g)
    return out


def _reason(prover: Prover, literal: Any, instance: Any) -> tuple[str, list[str]]:
    head = literal[0] if type(literal) is tuple and literal else literal
    if head == "NOT":
        return "holds, so its negation fails", []
    if head in ("EVAL", "CALL"):
        return "evaluates to NIL", []
    if head in ("ASSIGN", "ASSIGN*"):
        return "its value does not match", []
    if type(head) is not str or head in ("OR", "IMPLY", "FORALL", "EXISTS", "SETOF", "BAGOF"):
        return "does not hold", []
    similar = [_show(f) for f in list(prover.state.atoms_in_order(head))[:SIMILAR_FACTS]]
    if head in prover.axioms:
        return "no fact or axiom proves it", similar
    if not similar:
        return f"the state has no {head} fact at all", []
    return "no such fact in the state", similar


def first_failure(prover: Prover, pre: Term, env: Env) -> LiteralFailure | None:
    """The first literal of the precondition PRE that fails under ENV; None when PRE holds."""
    if pre == () or pre is None:
        return None
    goals = _flatten(prover.spec(pre).goal_list if type(pre) is tuple else to_goal_list(pre))
    solution: Env = dict(env)
    for i, literal in enumerate(goals):
        extended = prover.solve_once(tuple(goals[:i + 1]), env)
        if extended is None:
            instance = walk(literal, solution)
            bindings = {v: _show(walk(v, solution)) for v in term_variables(literal)
                        if walk(v, solution) != v}
            reason, similar = _reason(prover, literal, instance)
            return LiteralFailure(_show(literal), _show(instance), bindings, reason, similar)
        solution = extended
    return None


def _renamed(variables: list[str], tag: str) -> Env:
    return {v: f"{v}{FRESH_MARK}{tag}" for v in variables}


def method_outcomes(prover: Prover, m: Method, body: Atom) -> list[BranchOutcome]:
    head: Term = m.head
    branches = [(b.label, b.pre) for b in m.branches]
    if not is_ground(body):
        # the task's own variables must not meet the method's
        ren = _renamed(m.variables, "D")
        head = walk(head, ren)
        branches = [(label, walk(pre, ren)) for label, pre in branches]
    env: Env = {}
    if not unify(head, body, env, []):
        return [BranchOutcome(m.name, None, "head")]
    out: list[BranchOutcome] = []
    applied = False
    for label, pre in branches:
        if applied:
            out.append(BranchOutcome(m.name, label, "not-tried"))
            continue
        failure = first_failure(prover, pre, env)
        if failure is None:
            applied = True
            out.append(BranchOutcome(m.name, label, "applies"))
        else:
            out.append(BranchOutcome(m.name, label, "fails", failure))
    return out


def operator_outcome(prover: Prover, op: Operator, body: Atom) -> BranchOutcome:
    head: Term = op.head
    pre = op.pre
    if not is_ground(body):
        ren = _renamed(op.variables, "D")
        head, pre = walk(head, ren), walk(pre, ren)
    env: Env = {}
    if not unify(head, body, env, []):
        return BranchOutcome(op.name, None, "head")
    failure = first_failure(prover, pre, env)
    if failure is None:
        return BranchOutcome(op.name, None, "rejected")
    return BranchOutcome(op.name, None, "fails", failure)


def explain_task(domain: Domain, prover: Prover, task: Atom, tenv: Env) -> TaskFailure:
    """Why TASK (a ``(:task ...)`` form, read through the task bindings TENV) has no reduction
    in the prover's current state."""
    body = walk(task_body(task), tenv) if tenv else task_body(task)
    name = task_name(task)
    shown = _show(body)
    if type(name) is str and name[:1] == "!":
        op = domain.operators.get(name)
        if op is None:
            return TaskFailure(shown, "undefined")
        return TaskFailure(shown, "operator", [operator_outcome(prover, op, body)])
    methods = domain.methods.get(name) if type(name) is str else None
    if not methods:
        return TaskFailure(shown, "undefined")
    outcomes: list[BranchOutcome] = []
    for m in methods:  # a head that does not fit the task (arity, or a rest variable's minimum) fails to unify
        outcomes.extend(method_outcomes(prover, m, body))
    more = max(0, len(outcomes) - MAX_BRANCHES)
    return TaskFailure(shown, "method", outcomes[:MAX_BRANCHES], more)
