"""The planner with eyes: the same search, watched for a diagnosis and a trace.

:class:`ObservedPlanner` is a :class:`~shop.planner.Planner` whose search
nodes report what happened to them: a node whose generator yields no child
is a dead end, and the deepest dead end is examined (in the state it was
reached in, which is the live state at that moment) by
:func:`~shop.diagnosis.explain_task`.  Only a strictly deeper dead end is
examined again, so a search examines at most as many dead ends as it is
deep.  A plain :class:`Planner` has none of this, which is how tracing and
diagnosis cost nothing when they are off.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from typing import Any

from .diagnosis import BranchOutcome, TaskFailure, clip, explain_task, method_outcomes, operator_outcome
from .errors import PlanningError, ShopEvalError
from .explain import SHOWN, Decision, Diagnosis
from .model import Domain, Method, Operator, Problem
from .plan import PlanResult, StepApplied, TaskReduced
from .planner import Applied, Planner, Protections, Reduction, _Node
from .tasknet import all_tasks, get_immediate, task_body, task_name
from .terms import Atom, Term, format_term
from .trace import Tracer
from .unify import Env, walk

__all__ = ["ObservedPlanner", "find_plans_observed"]

#: Tasks examined at one dead end (a node without an immediate task tries every top task).
_TASKS_EXAMINED = 4


class _Snapshot:
    """A search node kept for the report: its links are immutable, the task bindings are copied."""

    __slots__ = ("node", "tenv", "failures")

    def __init__(self, node: _Node, tenv: Env, failures: list[TaskFailure]) -> None:
        self.node = node
        self.tenv = tenv
        self.failures = failures


class ObservedPlanner(Planner):
    """A planner that can explain a failure (``explain``) and trace its search (``tracer``)."""

    def __init__(self, domain: Domain, problem: Problem, *, explain: bool = True, tracer: Tracer | None = None,
                 **options: Any) -> None:
        options["record_tree"] = True  # the path to a dead end is read from the tree's events
        super().__init__(domain, problem, **options)
        self.explain = explain
        self.tracer = tracer
        self.dead_ends = 0
        self.failed: Counter[Atom] = Counter()
        self.expanded: Counter[Term] = Counter()
        self._deepest: _Snapshot | None = None
        self._last: _Node | None = None
        self._at_depth = 0

    def run(self) -> PlanResult:
        try:
            result = super().run()
        finally:
            if self.tracer is not None:
                self.tracer.close()
        if self.explain and not result.plans:
            result.diagnosis = self.diagnosis(result.timed_out)
        return result

    # -- watching the search -------------------------------------------------------
    def _visit(self, node: _Node) -> Iterator[_Node] | None:
        self._last = node
        children = super()._visit(node)
        if children is None:
            return None
        return self._watch(node, children)

    def _watch(self, node: _Node, children: Iterator[_Node]) -> Iterator[_Node]:
        any_child = False
        for child in children:
            any_child = True
            yield child
        if not any_child:
            self._dead_end(node)

    def _task_children(self, node: _Node, task: Atom) -> Iterator[_Node]:
        self.expanded[task_name(task)] += 1
        tracer = self.tracer
        if tracer is not None and tracer.wants("tasks"):
            tracer.emit(node.depth, f"task {self._show_task(task)}")
        return self._at(node, super()._task_children(node, task))

    def _at(self, node: _Node, children: Iterator[_Node]) -> Iterator[_Node]:
        """CHILDREN, with the depth of the node they come from known while each is made."""
        while True:
            self._at_depth = node.depth
            child = next(children, None)
            if child is None:
                return
            yield child

    def _show_task(self, task: Atom) -> str:
        body = task_body(task)
        return clip(format_term(walk(body, self.tenv) if self.tenv else body))

    def _dead_end(self, node: _Node) -> None:
        self.dead_ends += 1
        immediate = get_immediate(node.top)
        tasks = [immediate] if immediate is not None else [t for t in node.top if t is not None]
        tenv = self.tenv
        for t in tasks:
            self.failed[walk(task_body(t), tenv) if tenv else task_body(t)] += 1
        tracer = self.tracer
        if tracer is not None and tracer.wants("tasks"):
            tracer.emit(node.depth, "dead end: backtrack")
        if self.explain and (self._deepest is None or node.depth > self._deepest.node.depth):
            failures = [self._explain(t, tenv) for t in tasks[:_TASKS_EXAMINED]]
            self._deepest = _Snapshot(node, dict(tenv), failures)

    def _explain(self, task: Atom, tenv: Env) -> TaskFailure:
        try:
            return explain_task(self.domain, self.prover, task, tenv)
        except (PlanningError, ShopEvalError) as exc:  # a report must not end a search the planner would go on with
            return TaskFailure(self._show_task(task), "unexplained", note=clip(str(exc)))

    # -- tracing methods and operators ---------------------------------------------
    def apply_method(self, m: Method, body: Atom, tenv: Env) -> list[Reduction]:
        reductions = super().apply_method(m, body, tenv)
        tracer = self.tracer
        if tracer is not None and tracer.wants("methods"):
            task = walk(body, tenv) if tenv else body
            chosen = reductions[0].label if reductions else None
            if m.branches and chosen != m.branches[0].label:
                # the branches tried before the one that applied (or all of them) failed: say how
                for outcome in method_outcomes(self.prover, m, task):
                    if outcome.branch == chosen or outcome.outcome == "not-tried":
                        break
                    tracer.emit(self._at_depth, f"method {outcome.describe()}")
            if reductions:
                tracer.emit(self._at_depth, f"method {m.name} branch {chosen} reduces "
                                            f"{format_term(task)} ({len(reductions)} way(s))")
        return reductions

    def apply_operator(self, op: Operator, body: Atom, tenv: Env, prot: Protections) -> Applied | None:
        applied = super().apply_operator(op, body, tenv, prot)
        tracer = self.tracer
        if tracer is not None and tracer.wants("operators"):
            if applied is not None:
                tracer.emit(self._at_depth, f"operator applied {format_term(applied.step)}")
            else:
                task = walk(body, tenv) if tenv else body
                outcome: BranchOutcome = operator_outcome(self.prover, op, task)
                tracer.emit(self._at_depth, f"operator {format_term(task)} fails: {outcome.describe()}")
        return applied

    # -- the report ------------------------------------------------------------------
    def diagnosis(self, timed_out: bool) -> Diagnosis:
        """The report of a search that ended without a plan."""
        d = Diagnosis("time-limit" if timed_out else "no-plan", self.problem.name, expansions=self.expansions,
                      dead_ends=self.dead_ends)
        where = self._last if timed_out else (self._deepest.node if self._deepest else self._last)
        tenv = self.tenv if timed_out or self._deepest is None else self._deepest.tenv
        if where is not None:
            self._describe(d, where, tenv)
        if self._deepest is not None:
            d.failures = self._deepest.failures
            d.dead_end_depth = self._deepest.node.depth
        d.failed_most = [(clip(format_term(t)), n) for t, n in self.failed.most_common(SHOWN)]
        d.expanded_most = [(clip(format_term(t)), n) for t, n in self.expanded.most_common(SHOWN)]
        return d

    def _describe(self, d: Diagnosis, node: _Node, tenv: Env) -> None:
        tasks = all_tasks(node.net)
        d.depth = node.depth
        d.network = [clip(format_term(walk(task_body(t), tenv))) for t in tasks[:SHOWN]]
        d.network_more = max(0, len(tasks) - SHOWN)
        steps: list[str] = []
        cell = node.plan
        total = 0
        while cell is not None:
            step, _cost, cell = cell
            if total < SHOWN:
                steps.append(clip(format_term(step)))
            total += 1
        d.steps = steps[::-1]
        d.steps_total = total
        path: list[Decision] = []
        link = node.events
        while link is not None and len(path) < SHOWN:
            event, link = link
            path.append(self._decision(event, tenv))
        d.path = path[::-1]
        d.path_total = node.depth

    def _decision(self, event: StepApplied | TaskReduced, tenv: Env) -> Decision:
        task = clip(format_term(walk(task_body(event.task), tenv)))
        if type(event) is StepApplied:
            return Decision(task, step=clip(format_term(walk(event.step, tenv))))
        assert type(event) is TaskReduced
        untried: list[str] = []
        for m in self.domain.methods.get(event.method, []):
            labels = [b.label for b in m.branches]
            if event.branch in labels:
                untried = labels[labels.index(event.branch) + 1:]
                break
        return Decision(task, event.method, event.branch, untried=untried)


def find_plans_observed(domain: Domain, problem: Problem, *, explain: bool = True, tracer: Tracer | None = None,
                        which: str = "first", **options: Any) -> PlanResult:
    """:func:`~shop.planner.find_plans` with a diagnosis when there is no plan (``result.diagnosis``)
    and, given a TRACER, a trace of the search; OPTIONS are the :class:`Planner`'s."""
    return ObservedPlanner(domain, problem, explain=explain, tracer=tracer, which=which.lower().lstrip(":"),
                           **options).run()
