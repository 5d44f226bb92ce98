"""SHOP2's search: ordered task decomposition with SHOP2's exact choice order.

The search is iterative: a stack holds one generator per open search node,
each yielding that node's children in SHOP2's order.  A child that applied an
operator changes the one shared state; the generator undoes the change when it
is resumed after the child's subtree is exhausted.  So a 10,000-step plan needs
a 10,000-deep list, not 10,000 Python frames.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Iterator

from .errors import PlanningError
from .lisp_eval import BUILTINS, evaluate
from .model import Domain, Method, Operator, Problem, INOP
from .plan import Plan, PlanResult, PlanStats, TreeNode
from .prover import Env, Prover, is_ground_term as is_ground, unify, walk
from .state import State
from .tasknet import (delete_task_top_list, force_immediate_reduction, get_immediate,
                      get_top_tasks, replace_task_main_list, replace_task_top_list,
                      task_body, task_name)
from .terms import SingleFloat, format_term, term_variables

__all__ = ["find_plans", "Planner", "WHICH_VALUES"]

WHICH_VALUES = ("first", "all", "shallowest", "all-shallowest")

_ONE = SingleFloat(1.0)
_ADD = BUILTINS["+"]


class _Node:
    __slots__ = ("net", "top", "plan", "cost", "depth", "prot", "tenv", "events")

    def __init__(self, net: Any, top: list[Any], plan: Any, cost: Any, depth: int,
                 prot: tuple[Any, ...], tenv: Any, events: Any) -> None:
        self.net = net
        self.top = top
        self.plan = plan
        self.cost = cost
        self.depth = depth
        self.prot = prot
        self.tenv = tenv
        self.events = events


class Planner:
    """One run of FIND-PLANS on a domain and problem."""

    def __init__(self, domain: Domain, problem: Problem, *, which: str = "first",
                 optimize_cost: bool | float = False, time_limit_s: float | None = None,
                 cancel: threading.Event | None = None, depth_cutoff: int | None = None,
                 record_tree: bool = True) -> None:
        if which not in WHICH_VALUES:
            raise ValueError(f"which must be one of {WHICH_VALUES}, not {which!r}")
        self.domain = domain
        self.problem = problem
        self.which = which
        self.optimize: bool | float = optimize_cost if optimize_cost is not None else False
        if self.optimize is not False and self.optimize is not True:
            self.optimize = float(self.optimize)  # numeric bound
        self.time_limit_s = time_limit_s
        self.cancel = cancel
        self.depth_cutoff = depth_cutoff
        self.record_tree = record_tree
        self.state = State(problem.state)
        self.prover = Prover(domain, self.state)
        self.plans: list[tuple[Plan, Any]] = []
        self.optimal_cost: Any = None
        self.optimal_plan: Any = None
        self.expansions = 0
        self.timed_out = False
        self._counter = 0
        self.tenv: Env = {}

    # -- cost bookkeeping (SHOP2's branch and bound) ---------------------------------
    def _acceptable(self, cost: Any) -> bool:
        opt = self.optimize
        if opt is False:
            return True
        if opt is not True:
            return bool(cost <= opt)
        if self.optimal_plan is not None:
            return bool(cost <= self.optimal_cost)
        return True

    def _continue_optimizing(self) -> bool:
        opt = self.optimize
        if opt is False:
            return False
        if self.optimal_cost is not None and self.optimal_cost == 0:
            return False
        if opt is not True and self.optimal_cost is not None:
            return bool(self.optimal_cost >= opt)
        return True

    def _done(self) -> bool:
        return bool(self.plans) and self.which == "first" and not self._continue_optimizing()

    # -- the driver -------------------------------------------------------------------
    def run(self) -> PlanResult:
        t0 = time.perf_counter()
        deadline = None if self.time_limit_s is None else time.monotonic() + self.time_limit_s
        net = self.problem.tasks
        root = _Node(net, get_top_tasks(net), None, 0, 0, (), None, None)
        stack: list[Iterator[_Node]] = []
        g = self._visit(root)
        if g is not None:
            stack.append(g)
        cancel = self.cancel
        check = 0
        while stack:
            child = next(stack[-1], None)
            if child is None:
                stack.pop()
                continue
            check += 1
            if check >= 32:
                check = 0
                if (deadline is not None and time.monotonic() >= deadline) or (
                        cancel is not None and cancel.is_set()):
                    self.timed_out = True
                    break
            g = self._visit(child)
            if self._done():
                break
            if g is not None:
                stack.append(g)
        if self.optimize is not False and self.optimize is not True:
            self.plans = [(p, u) for p, u in self.plans if p.cost <= self.optimize]
        stats = PlanStats(self.expansions, self.prover.inferences, time.perf_counter() - t0)
        return PlanResult([p for p, _ in self.plans], stats, self.timed_out, self.which)

    def _visit(self, node: _Node) -> Iterator[_Node] | None:
        self.expansions += 1
        top = node.top
        if not top or (len(top) == 1 and top[0] is None):
            self._plan_found(node)
            return None
        if self.depth_cutoff is not None and node.depth >= self.depth_cutoff:
            return None
        return self._children(node)

    def _children(self, node: _Node) -> Iterator[_Node]:
        task = get_immediate(node.top)
        if task is not None:
            yield from self._task_children(node, task)
            return
        for task in node.top:
            if task is None:
                break
            yield from self._task_children(node, task)

    def _task_children(self, node: _Node, task: Any) -> Iterator[_Node]:
        name = task_name(task)
        if type(name) is str and name[:1] == "!":
            yield from self._primitive(node, task, name)
        else:
            yield from self._compound(node, task, name)

    # -- primitive tasks ------------------------------------------------------------
    def _primitive(self, node: _Node, task: Any, name: str) -> Iterator[_Node]:
        op = self.domain.operators.get(name)
        if op is None:
            raise PlanningError(f"No operator for task {format_term(task[1:])}")
        applied = self.apply_operator(op, task_body(task), self.tenv, node.prot)
        if applied is None:
            return
        step, tag, prot, cost, delta = applied
        top, net = delete_task_top_list(node.top, node.net, task)
        new_cost = _ADD(node.cost, cost)
        if self.optimize is not False and not self._acceptable(new_cost):
            self.state.retract(tag)
            return
        events = (("O", task, step), node.events) if self.record_tree else None
        tenv = self.tenv
        for var, val in delta:
            tenv[var] = val
        yield _Node(net, top, ((step, cost), node.plan), new_cost, node.depth + 1, prot, None, events)
        for var, _val in delta:
            del tenv[var]
        self.state.retract(tag)

    def _fresh(self, variables: list[str]) -> Env:
        self._counter += 1
        suffix = f"#{self._counter}"
        return {v: v + suffix for v in variables}

    def apply_operator(self, op: Operator, body: tuple[Any, ...], tenv: Env,
                       prot: tuple[Any, ...]) -> tuple[Any, int, tuple[Any, ...], Any, list[tuple[str, Any]]] | None:
        """Apply OP to the task BODY; on success the state is changed (undo with the tag)."""
        if tenv:
            body = walk(body, tenv)
        if len(body) != len(op.head):
            raise PlanningError(
                f"arity mismatch: task {format_term(body)} has {len(body) - 1} arguments, "
                f"operator {format_term(op.head)} takes {op.arity}")
        ground = is_ground(body)
        if ground:
            head, pre, dels, adds, costf = op.head, op.pre, op.dels, op.adds, op.cost
        else:
            ren = self._fresh(op.variables)
            head, pre, dels, adds, costf = walk((op.head, op.pre, op.dels, op.adds, op.cost), ren)
        env: Env = {}
        trail: list[str] = []
        if not unify(head, body, env, trail):
            return None
        prover = self.prover
        if pre != ():
            sats = prover.find_satisfiers(pre, env, just_one=True)
            if not sats:
                return None
            for var, val in sats[0].items():
                unify(var, val, env, trail)
        dels = walk(dels, env)
        adds = walk(adds, env)
        step = walk(head, env)
        cost_value = prover.eval(walk(costf, env))
        cost = cost_value if type(cost_value) in (int, float, SingleFloat) or _is_fraction(cost_value) else 1
        tempdel = self._effects(dels)
        tempadd = self._effects(adds)
        state = self.state
        tag = state.tag()
        prot1 = prot
        for d in tempdel:
            if d[0] == ":PROTECTION":
                prot1 = _delete_protection(prot1, d[1])
            else:
                state.delete(d)
        for a in tempadd:
            if a[0] != ":PROTECTION":
                if not is_ground(a):
                    state.retract(tag)
                    raise PlanningError(f"Attempting to add non-ground literal {format_term(a)} to state.")
                state.add(a)
        for p, _count in prot1:
            if not prover.satisfiable(p):
                state.retract(tag)
                return None
        prot = prot1
        for a in tempadd:
            if a[0] == ":PROTECTION":
                if not prover.satisfiable(a[1]):
                    raise PlanningError(f"Adding a protection {format_term(a)} that is violated in state.")
                prot = _add_protection(prot, a[1])
        delta: list[tuple[str, Any]] = []
        if not ground:
            for v in term_variables(body):
                val = walk(v, env)
                if val != v:
                    delta.append((v, val))
        if not is_ground(step):
            step = self._rename_free(step)
        return step, tag, prot, cost, delta

    def _effects(self, effects: Any) -> list[Any]:
        """SHOP2's TEMPDEL/TEMPADD: effects de-duplicated, latest first, FORALLs expanded."""
        out: list[Any] = []
        if effects == ():
            return out
        if type(effects) is not tuple:
            raise PlanningError(f"effect list is not a list: {format_term(effects)}")
        for e in effects:
            if e == "FAIL":
                continue
            if type(e) is not tuple or not e:
                raise PlanningError(f"bad effect {format_term(e)}")
            if e[0] == "FORALL":
                for sat in self.prover.find_satisfiers(e[2]):
                    for e1 in walk(e[3], sat):
                        if e1 not in out:
                            out.insert(0, e1)
            elif e not in out:
                out.insert(0, e)
        return out

    def _rename_free(self, term: Any) -> Any:
        return walk(term, self._fresh(term_variables(term)))

    # -- compound tasks ---------------------------------------------------------------
    def _compound(self, node: _Node, task: Any, name: Any) -> Iterator[_Node]:
        methods = self.domain.methods.get(name)
        if not methods:
            raise PlanningError(f"No method for task {format_term(name)}")
        body = task_body(task)
        for m in methods:
            tenv = self.tenv
            for label, reduction, delta in self.apply_method(m, body, tenv):
                top = replace_task_top_list(node.top, task, reduction)
                net, _ = replace_task_main_list(node.net, task, reduction)
                events = (("R", task, m.name, label, reduction), node.events) if self.record_tree else None
                for var, val in delta:
                    tenv[var] = val
                yield _Node(net, top, node.plan, node.cost, node.depth + 1, node.prot, None, events)
                for var, _val in delta:
                    del tenv[var]

    def apply_method(self, m: Method, body: tuple[Any, ...], tenv: Env) -> list[tuple[str, Any, list[tuple[str, Any]]]]:
        if tenv:
            body = walk(body, tenv)
        if len(body) != len(m.head):
            raise PlanningError(
                f"arity mismatch: task {format_term(body)} has {len(body) - 1} arguments, "
                f"method {format_term(m.head)} takes {len(m.head) - 1}")
        ground = is_ground(body)
        if ground:
            head = m.head
            branches = [(b.label, b.pre, b.tasks, b.evaluate) for b in m.branches]
        else:
            ren = self._fresh(m.variables)
            head = walk(m.head, ren)
            branches = [(b.label, walk(b.pre, ren), walk(b.tasks, ren), b.evaluate) for b in m.branches]
        env: Env = {}
        trail: list[str] = []
        if not unify(head, body, env, trail):
            return []
        prover = self.prover
        for label, pre, tasks, evaluate_calls in branches:
            sats = prover.find_satisfiers(pre, env) if pre != () else [{}]
            if not sats:
                continue
            answers: list[tuple[str, Any, list[tuple[str, Any]]]] = []
            seen: set[Any] = set()
            body_vars = None if ground else term_variables(body)
            for sat in sats:
                e2 = dict(env)
                e2.update(sat)
                tail = walk(tasks, e2)
                if evaluate_calls:
                    tail = _eval_calls(tail, prover)
                if not is_ground(tail):
                    tail = self._rename_free(tail)
                delta: list[tuple[str, Any]] = []
                if body_vars:
                    for v in body_vars:
                        val = walk(v, e2)
                        if val != v:
                            delta.append((v, val))
                for red in force_immediate_reduction(tail):
                    key = (label, red)
                    if key in seen:
                        continue
                    seen.add(key)
                    answers.append((label, red, delta))
            return answers
        return []

    # -- plans ------------------------------------------------------------------------
    def _plan_found(self, node: _Node) -> None:
        cost = node.cost
        acceptable = self._acceptable(cost)
        which = self.which
        opt = self.optimize is not False
        if opt and acceptable and which == "first" and self.optimal_cost == cost:
            return
        if opt and acceptable:
            if self.optimal_cost is None or cost < self.optimal_cost:
                self.optimal_plan = node
                self.optimal_cost = cost
            if which in ("first", "shallowest"):
                self.plans = []
            else:
                self.plans = [(p, u) for p, u in self.plans if self._acceptable(p.cost)]
        if which == "all-shallowest" or (which == "shallowest" and opt):
            if self.depth_cutoff != node.depth:
                self.plans = []
                self.depth_cutoff = node.depth
        elif which == "shallowest":
            self.depth_cutoff = node.depth - 1
            self.plans = []
        if acceptable:
            self.plans.append((self._make_plan(node), dict(self.tenv)))

    def _make_plan(self, node: _Node) -> Plan:
        steps: list[Any] = []
        costs: list[Any] = []
        link = node.plan
        while link is not None:
            (step, cost), link = link
            if step[0] == INOP:
                continue
            steps.append(step)
            costs.append(cost)
        steps.reverse()
        costs.reverse()
        total = node.cost
        tree = self._make_tree(node) if self.record_tree else []
        return Plan(tuple(steps), tuple(costs), float(total), tree, node.depth)

    def _make_tree(self, node: _Node) -> list[TreeNode]:
        events: list[Any] = []
        link = node.events
        while link is not None:
            ev, link = link
            events.append(ev)
        events.reverse()
        tenv = self.tenv
        roots = [TreeNode(walk(task_body(t), tenv)) for t in _all_tasks(self.problem.tasks)]
        open_nodes: list[tuple[Any, TreeNode]] = list(zip(_all_tasks(self.problem.tasks), roots))
        index = 0
        for ev in events:
            task = ev[1]
            found = None
            for k, (t, tn) in enumerate(open_nodes):
                if t == task or task_body(t) == task_body(task):
                    found = k
                    break
            if found is None:
                continue
            _t, tn = open_nodes.pop(found)
            if ev[0] == "O":
                if ev[2][0] == INOP:
                    tn.step = ev[2]
                    continue
                tn.step = ev[2]
                tn.step_index = index
                index += 1
            else:
                tn.method = str(ev[2])
                tn.branch = str(ev[3])
                subs = _all_tasks(ev[4])
                children = [TreeNode(walk(task_body(s), tenv)) for s in subs]
                tn.children = children
                open_nodes = list(zip(subs, children)) + open_nodes
        return roots


def _is_fraction(x: Any) -> bool:
    from fractions import Fraction
    return type(x) is Fraction


def _all_tasks(net: Any) -> list[Any]:
    if net == () or net is None:
        return []
    if net[0] == ":TASK":
        return [net]
    out: list[Any] = []
    for sub in net[1:]:
        out.extend(_all_tasks(sub))
    return out


def _add_protection(prot: tuple[Any, ...], atom: Any) -> tuple[Any, ...]:
    for i, (p, n) in enumerate(prot):
        if p == atom:
            return ((p, n + 1),) + prot[:i] + prot[i + 1:]
    return ((atom, 1),) + prot


def _delete_protection(prot: tuple[Any, ...], atom: Any) -> tuple[Any, ...]:
    for i, (p, n) in enumerate(prot):
        if p == atom:
            rest = prot[:i] + prot[i + 1:]
            if n == 1:
                return rest
            return ((p, n - 1),) + rest
    return prot


def _eval_calls(tail: Any, prover: Prover) -> Any:
    """Evaluate the CALL/EVAL forms inside a task list (SHOP2's simple-backquote)."""
    if type(tail) is not tuple or not tail:
        return tail
    if tail[0] in ("CALL", "EVAL"):
        return prover.eval(tail)
    return tuple(_eval_calls(e, prover) for e in tail)


def find_plans(domain: Domain, problem: Problem, *, which: str = "first",
               optimize_cost: bool | float = False, time_limit_s: float | None = None,
               cancel: threading.Event | None = None, plan_tree: bool = True) -> PlanResult:
    """Plan like SHOP2's FIND-PLANS; "no plan" is an empty ``plans`` list."""
    which = which.lower().lstrip(":")
    return Planner(domain, problem, which=which, optimize_cost=optimize_cost,
                   time_limit_s=time_limit_s, cancel=cancel, record_tree=plan_tree).run()
