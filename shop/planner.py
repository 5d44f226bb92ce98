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
from collections.abc import Iterator
from fractions import Fraction
from typing import Any

from .errors import PlanningError
from .lisp_eval import BUILTINS
from .model import INOP, Domain, Method, Operator, Problem
from .plan import Plan, PlanResult, PlanStats, TreeNode
from .prover import DeadlineReached, Env, Prover, goal_spec, unify, walk
from .prover import is_ground_term as is_ground
from .state import State
from .tasknet import (
    delete_task_top_list,
    force_immediate_reduction,
    get_immediate,
    get_top_tasks,
    replace_task_main_list,
    replace_task_top_list,
    task_body,
    task_name,
)
from .terms import FRESH_MARK, SingleFloat, format_term, term_variables

__all__ = ["find_plans", "Planner", "WHICH_VALUES"]

WHICH_VALUES = ("first", "all", "shallowest", "all-shallowest")

_ONE = SingleFloat(1.0)
_ADD = BUILTINS["+"]
_NUMBER_TYPES = (int, float, SingleFloat, Fraction)
_NO_DELTA: tuple[tuple[str, Any], ...] = ()


def _add_cost(a: Any, b: Any) -> Any:
    """Lisp ``(+ a b)`` for plan costs, with the common cases done directly.

    Costs are nearly always integers or single-floats (SHOP2's default cost
    is 1.0); for those the result is what the general ``+`` computes: an
    integer sum, or the double sum rounded to a single-float.
    """
    ta = type(a)
    tb = type(b)
    if ta is int:
        if tb is int:
            return a + b
        if tb is SingleFloat:
            return SingleFloat(a + float(b))
    elif ta is SingleFloat and (tb is SingleFloat or tb is int):
        return SingleFloat(float(a) + b)
    return _ADD(a, b)


def _simple_params(head: Any) -> tuple[str, ...] | None:
    """The head's arguments if they are distinct variables, else None.

    Then unifying the head with a ground task only binds each parameter to
    its argument, which the fast paths below do with one ``zip``.
    """
    if type(head) is not tuple or not head or type(head[0]) is not str:
        return None
    params = head[1:]
    for v in params:
        if type(v) is not str or v[:1] != "?":
            return None
    if len(set(params)) != len(params):
        return None
    return params


def _plain_effects(effects: Any) -> bool:
    """True if EFFECTS is a list of atoms headed by fixed predicates (no
    FORALL, no :PROTECTION, no FAIL), so that substituting variables keeps
    every entry an ordinary atom."""
    if type(effects) is not tuple:
        return False
    for e in effects:
        if type(e) is not tuple or not e:
            return False
        head = e[0]
        if type(head) is not str or head[:1] == "?" or head in ("FORALL", ":PROTECTION"):
            return False
    return True


def _flat(atoms: Any) -> bool:
    """True if every atom of ATOMS holds only symbols and numbers.

    Substituting into such an atom is one ``map(env.get, atom, atom)``
    when ENV's values are final (no value is a bound variable): ENV's keys
    are variables, so every other symbol or number maps to itself.  Strings
    are excluded: a Lisp string equal to a variable's name would be looked up.
    """
    for atom in atoms:
        for a in atom:
            t = type(a)
            if t is not str and t not in _NUMBER_TYPES:
                return False
    return True


def _free_variables(spec: tuple[Any, ...], params: tuple[str, ...]) -> list[str]:
    """The goal's variables that the head's parameters do not bind."""
    bound = set(params)
    return [v for v in spec[2] if v not in bound]


class _OpPlan:
    """What applying an operator to a ground task needs, computed once.

    For a ground task and a head of distinct variables, renaming the
    operator apart is unnecessary (the task has no variables to clash with)
    and the satisfier's variables are the precondition's minus the head's;
    both were the bulk of the per-step cost when redone on every step.
    """

    __slots__ = ("name", "params", "spec", "free", "plain", "flat", "cost")

    def __init__(self, op: Operator, params: tuple[str, ...], spec: tuple[Any, ...] | None) -> None:
        self.name = op.head[0]
        self.params = params
        self.spec = spec
        self.free = _free_variables(spec, params) if spec is not None else []
        self.plain = _plain_effects(op.dels) and _plain_effects(op.adds)
        self.flat = self.plain and _flat((op.head,)) and _flat(op.dels) and _flat(op.adds)
        # a literal number is its own value (evaluate returns it unchanged)
        self.cost = op.cost if type(op.cost) in _NUMBER_TYPES else None


class _MethodPlan:
    """A method's data for reducing a ground task, computed once (see :class:`_OpPlan`).

    ``branches`` holds, per branch: label, precondition spec (None for an
    empty precondition), the variables its satisfiers bind, the task net and
    whether the net has CALL forms to evaluate.
    """

    __slots__ = ("name", "params", "branches")

    def __init__(self, m: Method, params: tuple[str, ...],
                 branches: list[tuple[str, tuple[Any, ...] | None, list[str], Any, bool]]) -> None:
        self.name = m.head[0]
        self.params = params
        self.branches = branches


def _task_for(body: tuple[Any, ...], tenv: Env, head: tuple[Any, ...],
              what: str) -> tuple[tuple[Any, ...], bool]:
    """BODY with the task bindings TENV applied, and whether it is ground; checked against HEAD's arity.

    What an operator and a method both do first with the task they are given.
    """
    ground = is_ground(body)
    if tenv and not ground:
        body = walk(body, tenv)
        ground = is_ground(body)
    if len(body) != len(head):
        raise PlanningError(
            f"arity mismatch: task {format_term(body)} has {len(body) - 1} arguments, "
            f"{what} {format_term(head)} takes {len(head) - 1}")
    return body, ground


def _op_plan(op: Operator) -> _OpPlan | None:
    """OP's :class:`_OpPlan`, made on first use and kept on the operator
    (operators are not changed once read); None if OP has no fast path."""
    try:
        return op.__dict__["_shop_plan"]  # type: ignore[no-any-return]
    except KeyError:
        pass
    plan: _OpPlan | None = None
    params = _simple_params(op.head)
    pre = op.pre
    if params is not None and type(pre) is tuple:
        try:
            spec = goal_spec(pre) if pre != () else None
        except Exception:  # a malformed goal: the general path reports it where SHOP2 would
            pass
        else:
            if spec is None or not spec[6]:
                plan = _OpPlan(op, params, spec)
    op.__dict__["_shop_plan"] = plan
    return plan


def _method_plan(m: Method) -> _MethodPlan | None:
    """M's :class:`_MethodPlan`, made on first use and kept on the method."""
    try:
        return m.__dict__["_shop_plan"]  # type: ignore[no-any-return]
    except KeyError:
        pass
    plan: _MethodPlan | None = None
    params = _simple_params(m.head)
    if params is not None:
        branches: list[tuple[str, tuple[Any, ...] | None, list[str], Any, bool]] = []
        for b in m.branches:
            if type(b.pre) is not tuple:
                break
            try:
                spec = goal_spec(b.pre) if b.pre != () else None
            except Exception:  # the general path reports it when it reaches the branch
                break
            free = _free_variables(spec, params) if spec is not None else []
            branches.append((b.label, spec, free, b.tasks, b.evaluate))
        else:
            plan = _MethodPlan(m, params, branches)
    m.__dict__["_shop_plan"] = plan
    return plan


def _initial_state(problem: Problem) -> State:
    """A fresh copy of PROBLEM's initial state.

    The indexed state is built once per problem and kept on it; each run
    gets a copy (cheaper than re-indexing), so no run can change what the
    next one starts from.
    """
    cached = problem.__dict__.get("_shop_state")
    if cached is None or cached[0] is not problem.state:
        cached = (problem.state, State(problem.state))
        problem.__dict__["_shop_state"] = cached
    return cached[1].copy()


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
        self.state = _initial_state(problem)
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
        # The prover checks the deadline too, inside a proof, where one node's
        # precondition may take any time at all.
        self.prover.set_deadline(deadline, cancel)
        check = 0
        try:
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
                if self.plans and self._done():
                    break
                if g is not None:
                    stack.append(g)
        except DeadlineReached:
            self.timed_out = True
        finally:
            self.prover.set_deadline(None)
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
        task = get_immediate(top)
        if task is not None:
            # only this task may be planned next: its own generator is the node's
            return self._task_children(node, task)
        return self._children(node)

    def _children(self, node: _Node) -> Iterator[_Node]:
        """The children of a node without an immediate task: every top task's, in order."""
        for task in node.top:
            if task is None:
                break
            yield from self._task_children(node, task)

    def _task_children(self, node: _Node, task: Any) -> Iterator[_Node]:
        name = task_name(task)
        if type(name) is str and name[:1] == "!":
            return self._primitive(node, task, name)
        return self._compound(node, task, name)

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
        new_cost = _add_cost(node.cost, cost)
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
        suffix = f"{FRESH_MARK}{self._counter}"
        return {v: v + suffix for v in variables}

    def apply_operator(self, op: Operator, body: tuple[Any, ...], tenv: Env,
                       prot: tuple[Any, ...]) -> tuple[Any, int, tuple[Any, ...], Any, list[tuple[str, Any]]] | None:
        """Apply OP to the task BODY; on success the state is changed (undo with the tag)."""
        body, ground = _task_for(body, tenv, op.head, "operator")
        if ground:
            fast = _op_plan(op)
            if fast is not None and body[0] == fast.name and type(body[0]) is str:
                return self._apply_ground(op, fast, body, prot)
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
        return self._apply_effects(head, dels, adds, costf, env, body, ground, prot)

    def _apply_ground(self, op: Operator, fast: _OpPlan, body: tuple[Any, ...],
                      prot: tuple[Any, ...]) -> tuple[Any, int, tuple[Any, ...], Any, Any] | None:
        """:meth:`apply_operator` for a ground task and a head of distinct variables.

        Binds exactly what unifying the head and then the first satisfier
        would bind (the satisfier's values are final, so plain assignment is
        that unification), then applies the effects as the general path does.
        """
        env: Env = dict(zip(fast.params, body[1:]))
        spec = fast.spec
        if spec is not None:
            local = self.prover.solve_once(spec[1], env)
            if local is None:
                return None
            for v in fast.free:
                val = walk(v, local)
                if val != v:
                    env[v] = val
        if not fast.plain or fast.cost is None:
            return self._apply_effects(op.head, op.dels, op.adds, op.cost, env, body, True, prot)
        state = self.state
        tag = state.tag()
        dels = op.dels
        adds = op.adds
        if fast.flat:
            # ENV's values are final here: the head's are the ground task's
            # arguments, the satisfier's were walked
            get = env.get
            head = op.head
            step = tuple(map(get, head, head))
            if dels:
                dels = [tuple(map(get, d, d)) for d in dels]
            if adds:
                adds = [tuple(map(get, a, a)) for a in adds]
        else:
            step = walk(op.head, env)
            dels = walk(dels, env)
            adds = walk(adds, env)
        if dels:
            # SHOP2's TEMPDEL: each atom once, the latest first
            for d in reversed(dict.fromkeys(dels)):
                state.delete(d)
        if adds:
            for a in reversed(dict.fromkeys(adds)):
                if not is_ground(a):
                    state.retract(tag)
                    raise PlanningError(f"Attempting to add non-ground literal {format_term(a)} to state.")
                state.add(a)
        if prot:
            prover = self.prover
            for p, _count in prot:
                if not prover.satisfiable(p):
                    state.retract(tag)
                    return None
        return step, tag, prot, fast.cost, _NO_DELTA

    def _apply_effects(self, head: Any, dels: Any, adds: Any, costf: Any, env: Env,
                       body: tuple[Any, ...], ground: bool,
                       prot: tuple[Any, ...]) -> tuple[Any, int, tuple[Any, ...], Any, Any] | None:
        """The effects half of :meth:`apply_operator`, once ENV holds the bindings."""
        prover = self.prover
        dels = walk(dels, env)
        adds = walk(adds, env)
        step = walk(head, env)
        cost_value = prover.eval(walk(costf, env))
        cost = cost_value if type(cost_value) in _NUMBER_TYPES else 1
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

    def apply_method(self, m: Method, body: tuple[Any, ...], tenv: Env) -> list[tuple[str, Any, Any]]:
        body, ground = _task_for(body, tenv, m.head, "method")
        if ground:
            fast = _method_plan(m)
            if fast is not None and body[0] == fast.name and type(body[0]) is str:
                return self._reduce_ground(fast, body)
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
                if ground and not is_ground(tail):
                    # the method was not standardized apart for a ground task:
                    # its variables left open must be fresh for this reduction.
                    # (Otherwise they already are, and the open variables
                    # also include the task's, shared with its siblings.)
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

    def _reduce_ground(self, fast: _MethodPlan, body: tuple[Any, ...]) -> list[tuple[str, Any, Any]]:
        """:meth:`apply_method` for a ground task and a head of distinct variables.

        The same branches, satisfiers and reductions in the same order; only
        the head unification (a ``zip``) and the satisfier set-up are cheaper.
        A ground task binds no task variable, so every delta is empty.
        """
        env: Env = dict(zip(fast.params, body[1:]))
        prover = self.prover
        for label, spec, free, tasks, evaluate_calls in fast.branches:
            rows = prover.satisfier_rows(spec, env, False, free) if spec is not None else [()]
            if not rows:
                continue
            reductions: list[Any] = []
            for row in rows:
                e2 = dict(env)
                e2.update(zip(free, row))
                tail = walk(tasks, e2)
                if evaluate_calls:
                    tail = _eval_calls(tail, prover)
                if not is_ground(tail):
                    tail = self._rename_free(tail)
                reductions.extend(force_immediate_reduction(tail))
            if len(reductions) > 1:
                # each reduction once, first occurrence kept (hashing them is
                # only worth it when there is more than one)
                reductions = list(dict.fromkeys(reductions))
            return [(label, red, _NO_DELTA) for red in reductions]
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
                # SHOP2 applies the final bindings to the tree (not to the plan)
                tn.step = walk(ev[2], tenv) if tenv else ev[2]
                if ev[2][0] == INOP:
                    continue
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
