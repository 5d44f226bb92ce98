"""SHOP2's search: ordered task decomposition with SHOP2's exact choice order.

The search is iterative.  A stack holds a *cursor* (:class:`_Cursor`) for
each open search node that may still have children to offer: its place among
the node's tasks, methods and reductions, in SHOP2's order, and the state's
tag and the task bindings' trail length from when the node was reached.  A
child that applied an operator changes the one shared state; going back to a
cursor undoes every change made since its tag, most recent first, which is
what undoing each child's change in turn would do.  A node with no child left
to offer (an operator's node, a task with one method whose reductions are all
handed out) keeps no cursor, so a deterministic search keeps a short stack
and its nodes die young, instead of one generator and node per plan step
that the cyclic collector walks.  A 10,000-step plan needs no Python frame
per step.  A subclass that watches the search by overriding the per-node
hooks (``_visit``, ``_task_children`` ...) gets the search by generators
instead, one per open node, each yielding that node's children in the same
order and undoing its own child's change when resumed.

Bindings of the task network's variables work the same way.  Operators and
methods are standardized apart when they reduce a task that holds variables,
so the only variables a reduction shares with the rest of the network are
the task's own; what reducing a task binds of those (by head unification, a
precondition or ``assign``) is its *delta*.  A child's delta is added to the
one shared environment ``tenv`` while its subtree is searched, and every
later task is read through ``tenv`` when its turn comes, which is what
SHOP2's passing of its unifier down the search amounts to.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Final, NamedTuple, cast

from mypy_extensions import mypyc_attr

from . import stack
from .eql import fact_key, same, typed_key
from .errors import DeadlineReached, PlanningError, ShopUsageError
from .evaluation import Evaluation, TraceSink
from .fastpath import (
    NUMBER_TYPES,
    MethodPlan,
    OpPlan,
    PerObject,
    fixed_heads,
    initial_state,
    method_plan,
    op_plan,
)
from .lisp import PlannerView
from .lisp.builtins.terms import add as lisp_add
from .model import Domain, Head, Method, Operator, Problem
from .operators import GroundEffects, ground_effects, split_entries
from .plan import Link, Plan, PlanResult, PlanStats, StepApplied, StepLink, TaskReduced, build_plan, build_tree
from .prover import Prover
from .tasknet import (
    Leads,
    Net,
    delete_in_root,
    force_immediate_reduction,
    get_immediate,
    get_top_tasks,
    net_depth,
    remove_first,
    replace_in_root,
    replace_task_top_list,
    task_body,
    task_name,
)
from .template import Subst, ground_under, net_templates, substituted, template
from .terms import FRESH_MARK, Atom, SingleFloat, Term, format_term, is_ground, term_variables
from .unify import Env, match, unify, walk
from .unify import ground as grounded

__all__ = ["find_plans", "Planner", "Applied", "Reduction", "WHICH_VALUES"]

WHICH_VALUES: Final = ("first", "all", "shallowest", "all-shallowest")

_ADD: Final = lisp_add

Delta = tuple[tuple[str, Term], ...]
"""Bindings of task variables that applying an operator or method made."""
Protections = tuple[tuple[Any, int], ...]
"""The protected atoms, each with how many protections it has.  An atom is whatever term a domain's
``(:protection ...)`` names (a symbol too): the compiled core checks annotations, so none narrower."""
_NO_DELTA: Final[Delta] = ()
_NO_ATOMS: Final[list[Any]] = []
"""An empty list of effects (never changed)."""


class Applied(NamedTuple):
    """An operator applied to a task (the state is changed; undo with ``tag``)."""

    step: Atom
    """The plan step: the head with the bindings made."""
    tag: int
    """The state's tag from before the change, for :meth:`State.retract`."""
    protections: Protections
    cost: Term
    delta: Delta


_new_applied: Final = cast("Callable[[type[Applied], tuple[Any, ...]], Applied]", tuple.__new__)
"""``Applied._make`` as a plain call: Applied(...) runs a Python ``__new__`` per operator applied."""


class Reduction(NamedTuple):
    """A method's branch reducing a task."""

    label: str
    net: Net
    """The task network the task becomes (its first task(s) :immediate)."""
    delta: Delta


_new_reduction: Final = cast("Callable[[type[Reduction], tuple[str, Net, Delta]], Reduction]", tuple.__new__)
"""``Reduction._make`` as a plain call (see :data:`_new_applied`)."""


def _reduction(label: str, net: Net) -> Reduction:
    """The reduction of a ground task (no delta) by LABEL's branch into NET."""
    return _new_reduction(Reduction, (label, net, _NO_DELTA))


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
            return _single_sum(a, b)
    elif ta is SingleFloat and (tb is SingleFloat or tb is int):
        return _single_sum(a, b)
    return _ADD(a, b)


_SINGLE_SUMS: Final[dict[tuple[Any, Any], Any]] = {}
"""Single-float sums already made, by their two operands: a plan's costs are the same few sums
(0.0 + 1.0, 1.0 + 1.0 ...) in every run, and making a single-float rounds in Python."""


def _single_sum(a: Any, b: Any) -> Any:
    """The single-float of the double sum of A and B, integers or single-floats, not both integers
    (what ``(+ a b)`` gives: an integer is converted to a double first, as Python's ``a + y`` does).

    Operands equal by ``==`` have equal doubles, so equal keys have equal sums, except two zeros:
    the sum's sign depends on theirs, and such pairs are never put in the table (so a lookup of
    one finds nothing either)."""
    key = (a, b)
    total = _SINGLE_SUMS.get(key)
    if total is None:
        x = float(a)
        y = float(b)
        total = SingleFloat(x + y)
        if x != 0.0 or y != 0.0:
            if len(_SINGLE_SUMS) >= 4096:
                _SINGLE_SUMS.clear()
            _SINGLE_SUMS[key] = total
    return total


def _task_for(body: Atom, tenv: Env, head: Head, what: str) -> tuple[Atom, bool]:
    """BODY with the task bindings TENV applied, and whether it is ground; checked against HEAD's arity.

    What an operator and a method both do first with the task they are given.
    A head with a rest variable has no arity to check: like SHOP2, a task of
    too few arguments just does not unify with it.
    """
    ground = grounded(body)
    if tenv and not ground:
        body = walk(body, tenv)
        ground = grounded(body)
    if type(head) is tuple and type(body) is tuple and len(body) != len(head):
        raise PlanningError(
            f"arity mismatch: task {format_term(body)} has {len(body) - 1} arguments, "
            f"{what} {format_term(head)} takes {len(head) - 1}")
    return body, ground


def _task_delta(body: Atom, env: Env) -> Delta:
    """What ENV binds of the variables of the task BODY."""
    delta: list[tuple[str, Term]] = []
    for v in term_variables(body):
        val = walk(v, env)
        if val != v:
            delta.append((v, val))
    return tuple(delta)


class _Node:
    """A search node: what is left to do, and the path that led here.

    In the search by cursors a node made by a reduction may be *pending*:
    TOP is None and the node holds its parent (whose network and top tasks
    are worked out), the task reduced, the reduction and the reduction's top
    tasks, and its immediate task IMM, known from those alone.  Its network
    and top tasks are worked out (:meth:`Planner._settle`) only when they are
    read: most such nodes of a wide network's search end at once, their
    operator failing, and never are.
    """

    __slots__ = ("net", "top", "plan", "cost", "depth", "prot", "events", "leads", "nd",
                 "imm", "parent", "rtask", "rnet", "rtops")
    top: Any  # list[Atom], None while pending
    # set only on a pending node (read only while TOP is None):
    imm: Atom
    parent: Any
    rtask: Any
    rnet: Net
    rtops: Any

    def __init__(self, net: Net, top: list[Atom] | None, plan: StepLink, cost: Term, depth: int,
                 prot: Protections, events: Link, leads: Leads | None, nd: int) -> None:
        self.net = net
        self.leads = leads  # the leads of a wide :unordered network NET (None: not worked out)
        self.nd = nd  # at least as many levels as NET nests (see Planner._net_bound)
        self.top = top
        self.plan = plan  # (step, cost, rest) cells, newest first
        self.cost = cost
        self.depth = depth
        self.prot = prot
        self.events = events  # StepApplied / TaskReduced, newest first (only with a plan tree)


class _Cursor:
    """An open search node's place among its children, in SHOP2's order (what a generator's frame
    would hold): the tasks it may reduce (its immediate task, or its top tasks), the methods of
    the task being reduced and that method's reductions; and the state's tag and the trail's
    length from when the node was reached, to go back to before its next child."""

    __slots__ = ("node", "tasks", "ti", "task", "methods", "mi", "m", "reds", "ri", "tag", "tlen", "last")

    def __init__(self, node: _Node, tasks: list[Atom], tag: int, tlen: int, last: bool) -> None:
        self.node = node
        self.tasks = tasks
        #: whether no top task after the one reduced is immediate (see Planner._reduced)
        self.last = last
        self.ti = 0
        self.task: Atom = ()
        self.methods: list[Method] | None = None
        self.mi = 0
        self.m: Method | None = None
        self.reds: Any = None  # a list of reductions (read from RI on), an iterator of them, or None
        self.ri = 0
        self.tag = tag
        self.tlen = tlen

    def more(self) -> bool:
        """Whether the node may have another child (False: certainly none)."""
        if self.ti < len(self.tasks):
            return True
        methods = self.methods
        if methods is not None and self.mi < len(methods):
            return True
        reds = self.reds
        if reds is None:
            return False
        return type(reds) is not list or self.ri < len(reds)


class _Expanding:
    """The search node being expanded, for what the domain's Lisp asks of the run
    (``print-current-plan``, ``print-current-tasks``).

    The Lisp view holds this object's methods rather than the planner's: the
    planner holds the interpreter, which holds the view, and a view holding
    the planner made every finished run a reference cycle, its state, trail
    and caches (hundreds of objects) freed only by the cyclic collector.
    """

    __slots__ = ("node",)

    def __init__(self) -> None:
        self.node: _Node | None = None

    def partial_plan(self) -> list[Atom]:
        """The steps that led to the node being expanded, in order (``print-current-plan``)."""
        steps: list[Atom] = []
        link = self.node.plan if self.node is not None else None
        while link is not None:
            steps.append(link[0])
            link = link[2]
        return steps[::-1]

    def open_tasks(self) -> Term:
        """The task network of the node being expanded (``print-current-tasks``)."""
        node = self.node
        if node is None:
            return ()
        if node.top is None:
            Planner._settle(node)
        net: Term = node.net
        return net


_NO_NET_LIMIT: Final = sys.maxsize
"""What ``shop.stack.network_depth_limit`` gives where the task-network functions run from source."""

_PENDING_MIN: Final = 4
"""A reduction's child is left pending (see :class:`_Node`) only when its parent has this many top tasks."""

_HOOKS: Final = ("_visit", "_children", "_task_children", "_primitive", "_compound")
"""The per-node hooks a subclass may override to watch the search by generators."""


@mypyc_attr(allow_interpreted_subclasses=True)   # shop.observe's ObservedPlanner watches it
class Planner:
    """One run of FIND-PLANS on a domain and problem.

    ``fast_paths=False`` reduces every task by the general path (the
    reference the fast paths are tested against).
    """

    def __init__(self, domain: Domain, problem: Problem, *, which: str = "first",
                 optimize_cost: bool | float = False, time_limit_s: float | None = None,
                 cancel: threading.Event | None = None, depth_cutoff: int | None = None,
                 record_tree: bool = True, fast_paths: bool = True, trace: TraceSink = None,
                 memory_bytes: int | None = None) -> None:
        if which not in WHICH_VALUES:
            raise ShopUsageError(f"which must be one of {WHICH_VALUES}, not {which!r}")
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
        self.fast_paths = fast_paths
        self.state = initial_state(problem)
        #: the search node whose children are being made (what the Lisp printers show); the
        #: view asks it, not the planner, so no cycle keeps a finished run alive (see _Expanding)
        self._expanding_at = _Expanding()
        view = PlannerView(atoms_for=self.state.atoms_in_order, all_atoms=self.state.atoms,
                           plan=self._expanding_at.partial_plan, tasks=self._expanding_at.open_tasks)
        lisp = Evaluation(domain.lisp, domain.functions, view=view, trace=trace)
        if memory_bytes is not None:
            lisp.memory_bytes = memory_bytes  # the cap of each Lisp evaluation
        self.prover = Prover(domain, self.state, lisp)
        self.plans: list[Plan] = []
        self.optimal_cost: Any = None
        self.expansions = 0
        self.timed_out = False
        self._counter = 0
        self.tenv: Env = {}
        #: per protected atom: whether it holds exactly when the state has it (see Prover.is_stored_fact)
        self._simple_protections: dict[Atom, bool] = {}
        #: per protections tuple (by identity, the tuple kept): its atoms if all are stored facts
        self._prot_facts: dict[int, tuple[Protections, frozenset[Any] | None]] = {}
        #: reductions may be made as the search asks for them, unless a subclass watches apply_method
        self._lazy = type(self).apply_method is Planner.apply_method
        #: the search by cursors, unless a subclass watches the per-node hooks (then by generators)
        self._cursors = all(getattr(type(self), h) is getattr(Planner, h) for h in _HOOKS)
        #: the task variables TENV binds, in the order bound (a cursor keeps the length to go back to)
        self._trail: list[str] = []
        #: how deep a task network may nest in the thread that plans (run() works it out; guarded only
        #: where the task-network functions run compiled, see shop.stack)
        self._net_limit = _NO_NET_LIMIT

    # -- cost bookkeeping (SHOP2's branch and bound) ---------------------------------
    def _acceptable(self, cost: Any) -> bool:
        opt = self.optimize
        if opt is False:
            return True
        if opt is not True:
            return bool(cost <= opt)
        if self.optimal_cost is not None:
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
        self._net_limit = limit = stack.network_depth_limit()  # the thread planning may not be the one that made us
        nd = net_depth(net, limit)
        if nd > limit:
            raise stack.too_deep_network(limit)
        root = _Node(net, get_top_tasks(net), None, 0, 0, (), None, None, nd)
        cancel = self.cancel
        # The prover checks the deadline too, inside a proof, where one node's
        # precondition may take any time at all.
        self.prover.set_deadline(deadline, cancel)
        try:
            if self._cursors:
                self._search(root, deadline, cancel)
            else:
                self._search_generators(root, deadline, cancel)
        except DeadlineReached:
            self.timed_out = True
        finally:
            self.prover.set_deadline(None)
            self._expanding_at.node = None
        if self.optimize is not False and self.optimize is not True:
            self.plans = [p for p in self.plans if p.cost <= self.optimize]
        stats = PlanStats(self.expansions, self.prover.inferences, time.perf_counter() - t0)
        return PlanResult(self.plans, stats, self.timed_out, self.which)

    def _search(self, root: _Node, deadline: float | None, cancel: threading.Event | None) -> None:
        """The search by cursors (see the module's docstring): the nodes in the order, and with the
        states and bindings, of :meth:`_search_generators`."""
        state = self.state
        trail = self._trail
        tenv = self.tenv
        stack: list[_Cursor] = []
        root_tag = state.tag()
        node: _Node | None = root if self._opens(root) else None
        check = 0
        while True:
            if node is not None:
                child = self._first(node, stack)
            else:
                if not stack:
                    break
                cur = stack.pop()
                state.retract(cur.tag)
                tlen = cur.tlen
                while len(trail) > tlen:
                    del tenv[trail.pop()]
                self._expanding_at.node = cur.node
                child = self._advance(cur)
                if child is not None and cur.more():
                    stack.append(cur)
            if child is None:
                node = None
                continue
            check += 1
            if check >= 32:
                check = 0
                if self._stop_asked(deadline, cancel):
                    return
            if self._opens(child):
                node = child
            else:
                node = None
                if self.plans and self._done():
                    return
        # every node searched: the state and the bindings as they were
        state.retract(root_tag)
        while trail:
            del tenv[trail.pop()]

    def _opens(self, node: _Node) -> bool:
        """:meth:`_visit` for the search by cursors: count NODE, take a plan it completes, and say
        whether it is to be expanded."""
        self.expansions += 1
        top = node.top
        if top is not None and (not top or (len(top) == 1 and top[0] is None)):  # (a pending node has tasks)
            self._plan_found(node)
            return False
        return self.depth_cutoff is None or node.depth < self.depth_cutoff

    def _first(self, node: _Node, stack: list[_Cursor]) -> _Node | None:
        """NODE's first child, or None; a cursor for the rest goes on STACK if there may be more.

        The common nodes make no cursor: an operator's task (one child at
        most), and a task of one method that reduces it at most one way.
        """
        self._expanding_at.node = node
        top = node.top
        task: Atom | None
        if top is None:
            task = node.imm
        else:
            task = get_immediate(top)
            if task is None:
                if len(top) != 1:
                    # every top task, in order
                    cur = _Cursor(node, top, self.state.tag(), len(self._trail), True)
                    child = self._advance(cur)
                    if child is not None and cur.more():
                        stack.append(cur)
                    return child
                task = top[0]
        # only this task may be planned next
        name: Any = task_name(task)
        if type(name) is str and name[:1] == "!":
            return self._applied(node, task, name)
        methods = self.domain.methods.get(name)
        if not methods:
            raise PlanningError(f"No method for task {format_term(name)}")
        tag = self.state.tag()
        m = methods[0]
        body = task_body(task)
        found = self._method(m, body, self.tenv, True) if self._lazy else self.apply_method(m, body, self.tenv)
        # whether no top task after this one is immediate (see _reduced): a pending node's top
        # tasks end with its reduction's, and no task before the immediate one is immediate
        tops = node.top  # (the domain's Lisp may have had a pending node worked out meanwhile)
        if tops is None:
            tops = node.rtops
        last = len(tops) == 1 or tops.index(task) == len(tops) - 1
        if type(found) is list and len(found) <= 1 and len(methods) == 1:
            return self._reduced(node, task, m, found[0], last) if found else None
        cur = _Cursor(node, [task], tag, len(self._trail), last)
        cur.ti = 1
        cur.task = task
        cur.methods = methods
        cur.mi = 1
        cur.m = m
        cur.reds = found if type(found) is list else iter(found)
        child = self._advance(cur)
        if child is not None and cur.more():
            stack.append(cur)
        return child

    def _advance(self, cur: _Cursor) -> _Node | None:
        """The next child of CUR's node (the state and bindings are the node's), or None."""
        while True:
            reds = cur.reds
            if reds is not None:
                if type(reds) is list:
                    i = cur.ri
                    if i < len(reds):
                        cur.ri = i + 1
                        return self._reduced(cur.node, cur.task, cur.m, reds[i], cur.last)  # type: ignore[arg-type]
                else:
                    red = next(reds, None)
                    if red is not None:
                        return self._reduced(cur.node, cur.task, cur.m, red, cur.last)  # type: ignore[arg-type]
                cur.reds = None
            methods = cur.methods
            if methods is not None:
                mi = cur.mi
                if mi < len(methods):
                    m = methods[mi]
                    cur.mi = mi + 1
                    cur.m = m
                    body = task_body(cur.task)
                    found = self._method(m, body, self.tenv, True) if self._lazy else self.apply_method(
                        m, body, self.tenv)
                    cur.reds = found if type(found) is list else iter(found)
                    cur.ri = 0
                    continue
                cur.methods = None
            tasks = cur.tasks
            ti = cur.ti
            if ti >= len(tasks):
                return None
            task = tasks[ti]
            if task is None:  # the rest of the top list is not ready
                cur.ti = len(tasks)
                return None
            cur.ti = ti + 1
            name: Any = task_name(task)
            if type(name) is str and name[:1] == "!":
                child = self._applied(cur.node, task, name)
                if child is not None:
                    return child
                continue
            methods = self.domain.methods.get(name)
            if not methods:
                raise PlanningError(f"No method for task {format_term(name)}")
            cur.task = task
            cur.methods = methods
            cur.mi = 0

    def _applied(self, node: _Node, task: Atom, name: str) -> _Node | None:
        """:meth:`_primitive`'s one child, or None (its change is undone by going back to a cursor)."""
        op = self.domain.operators.get(name)
        if op is None:
            raise PlanningError(f"No operator for task {format_term(task[1:])}")
        applied = self.apply_operator(op, task_body(task), self.tenv, node.prot)
        if applied is None:
            return None
        step, tag, prot, cost, delta = applied
        if node.top is None:
            self._settle(node)
        top, net, leads = delete_in_root(node.top, node.net, task, node.leads)
        new_cost = _add_cost(node.cost, cost)
        if self.optimize is not False and not self._acceptable(new_cost):
            self.state.retract(tag)
            return None
        events = (StepApplied(task, step), node.events) if self.record_tree else None
        if delta:
            tenv = self.tenv
            trail = self._trail
            for var, val in delta:
                tenv[var] = val
                trail.append(var)
        return _Node(net, top, (step, cost, node.plan), new_cost, node.depth + 1, prot, events, leads, node.nd)

    def _reduced(self, node: _Node, task: Atom, m: Method, reduction: Reduction, last: bool) -> _Node:
        """:meth:`_compound`'s child of NODE for REDUCTION of TASK by M.

        LAST: no top task of NODE after TASK is immediate or ``!!INOP``
        (none before it is, or it would have been chosen), so the child's
        immediate task is the first of the reduction's top tasks (which come
        last in the child's): the child may be left pending (see
        :class:`_Node`).
        """
        label, net1, delta = reduction
        if node.top is None:
            self._settle(node)
        events = (TaskReduced(task, m.name, label, net1), node.events) if self.record_tree else None
        if delta:
            tenv = self.tenv
            trail = self._trail
            for var, val in delta:
                tenv[var] = val
                trail.append(var)
        nd = self._net_bound(node, task, net1)
        rtops = get_top_tasks(net1)
        # (working a narrow network out at once costs no more than leaving it pending)
        imm = get_immediate(rtops) if last and rtops and len(node.top) >= _PENDING_MIN else None
        if imm is not None:
            child = _Node(None, None, node.plan, node.cost, node.depth + 1, node.prot, events, None, nd)
            child.imm = imm
            child.parent = node
            child.rtask = task
            child.rnet = net1
            child.rtops = rtops
            return child
        top = remove_first(node.top, task) + rtops  # replace_task_top_list
        net, leads = replace_in_root(node.net, task, net1, node.leads)
        return _Node(net, top, node.plan, node.cost, node.depth + 1, node.prot, events, leads, nd)

    def _net_bound(self, node: _Node, task: Atom, net1: Net) -> int:
        """A bound on the levels of the network NODE's reduction of TASK by NET1 makes (NODE worked out).

        Replacing a task puts NET1 where the task was, so the new network nests at most NET1's levels
        more than NODE's: the bound is NODE's plus NET1's, counted before any function that recurses
        on NET1 runs.  Only when that passes the limit is the new network itself counted (a recursive
        method whose task comes last keeps its network shallow while the bound grows), and
        ``RecursionError`` raised if it really nests deeper: every network of the search then nests
        no deeper than the limit, so no task-network function recurses past the thread's stack.
        """
        limit = self._net_limit
        if limit == _NO_NET_LIMIT:
            return 0
        own = net_depth(net1, limit)
        nd = node.nd + own
        if nd <= limit:
            return nd
        if own > limit:
            raise stack.too_deep_network(limit)
        if node.top is None:
            self._settle(node)
        net, _leads = replace_in_root(node.net, task, net1, node.leads)
        nd = net_depth(net, limit)
        if nd > limit:
            raise stack.too_deep_network(limit)
        return nd

    @staticmethod
    def _settle(node: _Node) -> None:
        """Work out the network and top tasks of the pending NODE (its parent's are)."""
        parent = node.parent
        task = node.rtask
        node.top = remove_first(parent.top, task) + node.rtops
        node.net, node.leads = replace_in_root(parent.net, task, node.rnet, parent.leads)
        node.parent = node.rtask = node.rnet = node.rtops = None

    def _search_generators(self, root: _Node, deadline: float | None, cancel: threading.Event | None) -> None:
        """The search by generators, one per open node (for subclasses watching the hooks)."""
        stack: list[Iterator[_Node]] = []
        nodes: list[_Node] = []
        g = self._visit(root)
        if g is not None:
            stack.append(g)
            nodes.append(root)
        check = 0
        while stack:
            self._expanding_at.node = nodes[-1]
            child = next(stack[-1], None)
            if child is None:
                stack.pop()
                nodes.pop()
                continue
            check += 1
            if check >= 32:
                check = 0
                if self._stop_asked(deadline, cancel):
                    break
            g = self._visit(child)
            if self.plans and self._done():
                break
            if g is not None:
                stack.append(g)
                nodes.append(child)

    def _stop_asked(self, deadline: float | None, cancel: threading.Event | None) -> bool:
        """Whether the deadline has passed or the run was cancelled (then it has timed out), asked
        every 32 nodes by both searches."""
        if (deadline is not None and time.monotonic() >= deadline) or (cancel is not None and cancel.is_set()):
            self.timed_out = True
            return True
        return False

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

    def _task_children(self, node: _Node, task: Atom) -> Iterator[_Node]:
        name = task_name(task)
        if type(name) is str and name[:1] == "!":
            return self._primitive(node, task, name)
        return self._compound(node, task, name)

    # -- primitive tasks ------------------------------------------------------------
    def _primitive(self, node: _Node, task: Atom, name: str) -> Iterator[_Node]:
        op = self.domain.operators.get(name)
        if op is None:
            raise PlanningError(f"No operator for task {format_term(task[1:])}")
        applied = self.apply_operator(op, task_body(task), self.tenv, node.prot)
        if applied is None:
            return
        step, tag, prot, cost, delta = applied
        if node.top is None:
            self._settle(node)
        top, net, leads = delete_in_root(node.top, node.net, task, node.leads)
        new_cost = _add_cost(node.cost, cost)
        if self.optimize is not False and not self._acceptable(new_cost):
            self.state.retract(tag)
            return
        events = (StepApplied(task, step), node.events) if self.record_tree else None
        tenv = self.tenv
        for var, val in delta:
            tenv[var] = val
        yield _Node(net, top, (step, cost, node.plan), new_cost, node.depth + 1, prot, events, leads, node.nd)
        for var, _val in delta:
            del tenv[var]
        self.state.retract(tag)

    def _fresh(self, variables: list[str]) -> Env:
        """A renaming of VARIABLES apart from every other use (see :data:`~shop.terms.FRESH_MARK`)."""
        self._counter += 1
        suffix = f"{FRESH_MARK}{self._counter}"
        return {v: v + suffix for v in variables}

    def _rename_free(self, term: Term) -> Term:
        return walk(term, self._fresh(term_variables(term)))

    def apply_operator(self, op: Operator, body: Atom, tenv: Env, prot: Protections) -> Applied | None:
        """Apply OP to the task BODY; on success the state is changed (undo with the tag)."""
        body, ground = _task_for(body, tenv, op.head, "operator")
        if ground and self.fast_paths:
            compiled = ground_effects(op)
            if compiled is not None:
                if body[0] == compiled.fast.name and type(body[0]) is str:
                    return self._apply_compiled(op, compiled, body, prot)
            else:
                fast = op_plan(op)
                if fast is not None and body[0] == fast.name and type(body[0]) is str:
                    return self._apply_ground(op, fast, body, prot)
        head: Term = op.head
        pre, dels, adds, costf = op.pre, op.dels, op.adds, op.cost
        if not ground:
            ren = self._fresh(op.variables)
            head, pre, dels, adds, costf = (walk(head, ren), walk(pre, ren), walk(dels, ren), walk(adds, ren),
                                            walk(costf, ren))
        env: Env = {}
        if not (match(head, body, env, []) if ground else unify(head, body, env, [])):
            return None
        if pre != ():
            sats = self.prover.find_satisfiers(pre, env, just_one=True)
            if not sats:
                return None
            for var, val in sats[0].items():
                unify(var, val, env, [])
        step = walk(head, env)
        if type(step) is not tuple:  # a dotted head whose rest the task left open
            raise PlanningError(f"operator {op.name}: the step {format_term(step)} is not a list")
        applied = self._apply_effects(step, walk(dels, env), walk(adds, env), self._cost(costf, env),
                                      prot, False)
        if applied is None or ground:
            return applied
        return applied._replace(delta=_task_delta(body, env))

    def _apply_compiled(self, op: Operator, compiled: GroundEffects, body: Atom,
                        prot: Protections) -> Applied | None:
        """:meth:`_apply_ground` for an operator whose effects are compiled (see :mod:`shop.operators`).

        The same changes in the same order as :meth:`_apply_effects` makes
        of the substituted effects: the atoms are built from one source
        tuple, their keys are the atoms themselves when the source is
        plain, and TEMPDEL/TEMPADD are the lists read backwards unless two
        entries may be EQUAL.  The step is the task itself (the head's
        arguments are distinct variables bound to the task's).
        """
        fast = compiled.fast
        spec = fast.spec
        env: Env | None = None
        if spec is not None:
            env = dict(zip(fast.params, body[1:]))
            local = self.prover.solve_bound(spec, fast.params, env)
            if local is None:
                return None
            if compiled.free:
                values = tuple([walk(v, local) for v in compiled.free])
                if not grounded(values):
                    return self._apply_ground_bound(op, fast, body, env, local, prot)
                src = body + values + compiled.consts
            else:
                src = body + compiled.consts
        else:
            src = body + compiled.consts
        listed_dels = listed_adds = None
        if compiled.dels_from is not None or compiled.adds_from is not None:
            # effects that are a variable's value: of the simple kind, or the general path's
            if compiled.dels_from is not None:
                listed_dels = split_entries(src[compiled.dels_from])
            if compiled.adds_from is not None:
                listed_adds = split_entries(src[compiled.adds_from])
            if (listed_dels is None) != (compiled.dels_from is None) or (
                    (listed_adds is None) != (compiled.adds_from is None)):
                if env is None:
                    return self._apply_bound(op, fast, dict(zip(fast.params, body[1:])), prot)
                return self._apply_ground_bound(op, fast, body, env, env, prot)
        if fast.cost is not None:
            cost = fast.cost
        else:
            if env is None:
                env = dict(zip(fast.params, body[1:]))
            elif compiled.free:
                for v, val in zip(compiled.free, src[len(body):]):
                    if val != v:
                        env[v] = val
            cost = self._cost(op.cost, env)
        keyed = fact_key(src) is src  # then every atom built from it is its own key
        if listed_dels is None:
            # (each list made only when there is something to put in it: a comprehension is a call)
            dels = [b(src) for b in compiled.del_atoms] if compiled.del_atoms else []
            del_prots = [b(src) for b in compiled.del_prots] if compiled.del_prots else _NO_ATOMS
        else:
            dels, del_prots = listed_dels
        dkeys = dels if keyed else [fact_key(d) for d in dels]
        if compiled.dedup_dels or listed_dels is not None:
            dels, dkeys = _firsts_latest(dels, dkeys)
            del_prots = _latest_first_terms(del_prots)
        prot1 = prot
        if del_prots:
            gone: list[Atom] = []  # the atoms whose last protection is taken off
            for p in del_prots:
                before = len(prot1)
                prot1 = _delete_protection(prot1, p)
                if len(prot1) < before:
                    gone.append(p)
        if not prot1:
            facts = None
        elif prot1 is prot:
            facts = self._protected_facts(prot)
        else:
            facts = self._facts_after_deleting(prot, prot1, gone)
        adds: list[Any] | None = None
        akeys: list[Any] = []
        state = self.state
        if facts is not None:
            # as in _apply_effects: only a protected atom deleted and not added back fails
            for k in dkeys:
                if k in facts:
                    if adds is None:
                        adds = [b(src) for b in compiled.add_atoms] if listed_adds is None else listed_adds[0]
                        akeys = adds if keyed else [fact_key(a) for a in adds]
                        if compiled.dedup_adds or listed_adds is not None:
                            adds, akeys = _firsts_latest(adds, akeys)
                    if k not in akeys:   # equal keys: EQUAL atoms
                        state.renew(dels, dkeys)
                        return None
        if adds is None:
            if listed_adds is None:
                adds = [b(src) for b in compiled.add_atoms] if compiled.add_atoms else _NO_ATOMS
            else:
                adds = listed_adds[0]
            akeys = adds if keyed else [fact_key(a) for a in adds]
            if compiled.dedup_adds or listed_adds is not None:
                adds, akeys = _firsts_latest(adds, akeys)
        tag = len(state.trail)
        for d, k in zip(dels, dkeys):
            state.delete_keyed(d, k)
        for a, k in zip(adds, akeys):
            state.add_keyed(a, k)
        if prot1 and facts is None and not self._protections_hold(prot1):
            state.retract(tag)
            return None
        if listed_adds is None:
            add_prots = [b(src) for b in compiled.add_prots] if compiled.add_prots else _NO_ATOMS
        else:
            add_prots = listed_adds[1]
        if add_prots:
            if compiled.dedup_adds or listed_adds is not None:
                add_prots = _latest_first_terms(add_prots)
            base = prot1
            for p in add_prots:
                if not self.prover.satisfiable(p):
                    raise PlanningError(f"Adding a protection {format_term((':PROTECTION', p))} that is violated "
                                        "in state.")
                prot1 = _add_protection(prot1, p)
            self._facts_after_adding(base, facts, prot1, add_prots)
        return _new_applied(Applied, (body, tag, prot1, cost, _NO_DELTA))

    def _keep_facts(self, prot: Protections, facts: frozenset[Any] | None) -> None:
        """Remember FACTS as :meth:`_protected_facts` of PROT."""
        if len(self._prot_facts) >= 4096:
            self._prot_facts.clear()
        self._prot_facts[id(prot)] = (prot, facts)

    def _facts_after_deleting(self, prot: Protections, prot1: Protections,
                              gone: list[Atom]) -> frozenset[Any] | None:
        """:meth:`_protected_facts` of PROT1, the non-empty PROT less some counts, GONE the atoms left
        with none: PROT's keys less GONE's when PROT's atoms are all stored facts (so are PROT1's)."""
        kept = self._prot_facts.get(id(prot1))
        if kept is not None and kept[0] is prot1:
            return kept[1]
        facts = self._protected_facts(prot)
        if facts is None:
            return self._protected_facts(prot1)
        if gone:
            facts = facts.difference([fact_key(p) for p in gone])
        self._keep_facts(prot1, facts)
        return facts

    def _facts_after_adding(self, base: Protections, facts: frozenset[Any] | None, prot1: Protections,
                            added: list[Any]) -> None:
        """Remember :meth:`_protected_facts` of PROT1, which is BASE (whose protected facts are FACTS)
        with the protections ADDED: the nodes below the operator check against it."""
        if not base:
            facts = frozenset()
        if facts is not None:
            for p in added:
                if not self._stored_protection(p) or p[0] == ":PROTECTION":
                    facts = None
                    break
            else:
                facts = facts.union([fact_key(p) for p in added])
        self._keep_facts(prot1, facts)

    def _apply_ground(self, op: Operator, fast: OpPlan, body: Atom, prot: Protections) -> Applied | None:
        """:meth:`apply_operator` for a ground task and a head of distinct variables.

        Binds exactly what unifying the head and then the first satisfier
        would bind (the satisfier's values are final, so plain assignment is
        that unification), then applies the effects as the general path does.
        """
        env: Env = dict(zip(fast.params, body[1:]))
        spec = fast.spec
        if spec is not None:
            local = self.prover.solve_bound(spec, fast.params, env)
            if local is None:
                return None
            return self._apply_ground_bound(op, fast, body, env, local, prot)
        return self._apply_bound(op, fast, env, prot)

    def _apply_ground_bound(self, op: Operator, fast: OpPlan, body: Atom, env: Env, local: Env,
                            prot: Protections) -> Applied | None:
        """:meth:`_apply_ground` once the precondition's first satisfier LOCAL is found."""
        for v in fast.free:
            val = walk(v, local)
            if val != v:
                env[v] = val
        return self._apply_bound(op, fast, env, prot)

    def _apply_bound(self, op: Operator, fast: OpPlan, env: Env, prot: Protections) -> Applied | None:
        """:meth:`_apply_ground` with ENV binding the head's and the precondition's variables."""
        head: Any = op.head  # a plain head (see simple_params)
        dels: Any = op.dels  # lists of atoms (see OpPlan.plain)
        adds: Any = op.adds
        if fast.flat:
            # ENV's values are final here: the head's are the ground task's
            # arguments, the satisfier's were walked
            step: Atom = substituted(head, env)
            dels = [substituted(d, env) for d in dels]
            adds = [substituted(a, env) for a in adds]
        else:
            # the same final values, put in by the operator's templates
            head_t, dels_t, adds_t, listed = _OP_TEMPLATES.get(op)
            step = head_t(env)  # type: ignore[assignment]
            dels = dels_t(env)
            adds = adds_t(env)
            if listed and not fast.plain:
                cost = fast.cost if fast.cost is not None else self._cost(op.cost, env)
                return self._apply_effects(step, dels, adds, cost, prot, False, True)
        cost = fast.cost if fast.cost is not None else self._cost(op.cost, env)
        return self._apply_effects(step, dels, adds, cost, prot, fast.plain)

    def _cost(self, costf: Term, env: Env) -> Term:
        if type(costf) in NUMBER_TYPES:
            return costf
        value = self.prover.eval(costf, env)
        return value if type(value) in NUMBER_TYPES else 1

    def _apply_effects(self, step: Atom, dels: Any, adds: Any, cost: Term, prot: Protections,
                       plain: bool, listed: bool = False) -> Applied | None:
        """Change the state by an operator's substituted effects; None (and no change) if a
        protection is violated.  PLAIN: the effects are atoms only (see :class:`OpPlan`);
        LISTED: atoms and ``:protection`` entries only (see :func:`_listed_effects`)."""
        if plain or listed:
            # SHOP2's TEMPDEL/TEMPADD of atoms: each atom once, the latest first
            tempdel: list[Any] = _latest_first(dels) if dels else []
            tempadd: list[Any] = _latest_first(adds) if adds else []
        else:
            tempdel = self._effects(dels)
            tempadd = self._effects(adds)
        state = self.state
        prot1 = prot
        if not plain:
            for d in tempdel:
                if d[0] == ":PROTECTION":
                    prot1 = _delete_protection(prot1, d[1])
        facts = self._protected_facts(prot1) if prot1 else None
        if facts is not None:
            # Every protected atom is a stored fact, and each held before these
            # effects (it was checked when added and after every operator
            # since): only one they delete and do not add back fails now.
            for d in tempdel:
                if fact_key(d) in facts and not any(same(d, a) for a in tempadd):
                    if not all(a[0] == ":PROTECTION" or is_ground(a) for a in tempadd):
                        facts = None  # adding the non-ground atom raises first, as below
                        break
                    # Violated.  The deletions are still made and undone: undoing
                    # one puts the fact first in its predicate's order, as SHOP2's
                    # state does, and later satisfiers come in that order.  The
                    # additions would be undone without a trace: they are skipped.
                    tag = state.tag()
                    for d1 in tempdel:
                        if d1[0] != ":PROTECTION":
                            state.delete(d1)
                    state.retract(tag)
                    return None
        tag = state.tag()
        for d in tempdel:
            if d[0] != ":PROTECTION":
                state.delete(d)
        for a in tempadd:
            if a[0] != ":PROTECTION":
                if not is_ground(a):
                    state.retract(tag)
                    raise PlanningError(f"Attempting to add non-ground literal {format_term(a)} to state.")
                state.add(a)
        if prot1 and facts is None and not self._protections_hold(prot1):
            state.retract(tag)
            return None
        if not plain:
            for a in tempadd:
                if a[0] == ":PROTECTION":
                    if not self.prover.satisfiable(a[1]):
                        raise PlanningError(f"Adding a protection {format_term(a)} that is violated in state.")
                    prot1 = _add_protection(prot1, a[1])
        return Applied(step, tag, prot1, cost, _NO_DELTA)

    def _protections_hold(self, prot: Protections) -> bool:
        """Whether every protected atom of PROT holds in the changed state (a stored fact by one lookup)."""
        state = self.state
        return all(p in state if self._stored_protection(p) else self.prover.satisfiable(p) for p, _count in prot)

    def _stored_protection(self, p: Atom) -> bool:
        """Whether the protected atom P is a stored fact (:meth:`Prover.is_stored_fact`), asked once per atom
        a run protects: then one lookup in the state tells whether it holds."""
        stored = self._simple_protections.get(p)
        if stored is None:
            stored = self._simple_protections[p] = self.prover.is_stored_fact(p)
        return stored

    def _protected_facts(self, prot: Protections) -> frozenset[Any] | None:
        """The keys (:func:`~shop.eql.fact_key`) of PROT's atoms if each is a stored fact (see
        :meth:`Prover.is_stored_fact`), else None.

        Every protection holds in the state it is checked against before an
        operator (it was checked when added and after every operator since),
        and a stored fact is falsified only by deleting it; so for such
        protections checking the atoms an operator deletes is checking all.
        Worked out once per protections tuple (they are shared by the nodes
        below the operator that made them).
        """
        kept = self._prot_facts.get(id(prot))
        if kept is not None and kept[0] is prot:
            return kept[1]
        facts: frozenset[Any] | None = frozenset(fact_key(p) for p, _count in prot)   # by EQUAL
        for p, _count in prot:
            if not self._stored_protection(p) or p[0] == ":PROTECTION":
                # (an atom headed :protection is not told from a deleted protection
                # by the compiled effects: checked after the change instead)
                facts = None
                break
        self._keep_facts(prot, facts)
        return facts

    def _effects(self, effects: Term) -> list[Any]:
        """SHOP2's TEMPDEL/TEMPADD: effects de-duplicated, latest first, FORALLs expanded."""
        out: list[Any] = []
        if effects == ():
            return out
        if type(effects) is not tuple:
            raise PlanningError(f"effect list is not a list: {format_term(effects)}")
        seen: set[Any] = set()  # the effects' keys: equal keys are EQUAL effects
        for e in effects:
            if e == "FAIL":
                continue
            if type(e) is not tuple or not e:
                raise PlanningError(f"bad effect {format_term(e)}")
            if e[0] == "FORALL":
                for sat in self.prover.find_satisfiers(e[2]):
                    for e1 in walk(e[3], sat):  # type: ignore[union-attr]
                        key = typed_key(e1)
                        if key not in seen:
                            seen.add(key)
                            out.append(e1)
            else:
                key = fact_key(e)
                if key not in seen:
                    seen.add(key)
                    out.append(e)
        out.reverse()  # each pushed to the front in turn: the latest first
        return out

    # -- compound tasks ---------------------------------------------------------------
    def _compound(self, node: _Node, task: Atom, name: Any) -> Iterator[_Node]:
        methods = self.domain.methods.get(name)
        if not methods:
            raise PlanningError(f"No method for task {format_term(name)}")
        body = task_body(task)
        tenv = self.tenv
        lazy = self._lazy
        for m in methods:
            reductions = self._method(m, body, tenv, True) if lazy else self.apply_method(m, body, tenv)
            for label, reduction, delta in reductions:
                nd = self._net_bound(node, task, reduction)
                top = replace_task_top_list(node.top, task, reduction)
                net, leads = replace_in_root(node.net, task, reduction, node.leads)
                events = (TaskReduced(task, m.name, label, reduction), node.events) if self.record_tree else None
                for var, val in delta:
                    tenv[var] = val
                yield _Node(net, top, node.plan, node.cost, node.depth + 1, node.prot, events, leads, nd)
                for var, _val in delta:
                    del tenv[var]

    def apply_method(self, m: Method, body: Atom, tenv: Env) -> list[Reduction]:
        """The reductions of the task BODY by M's first branch whose precondition holds, in SHOP2's order."""
        return list(self._method(m, body, tenv, False))

    def _method(self, m: Method, body: Atom, tenv: Env, lazy: bool) -> Iterable[Reduction]:
        """:meth:`apply_method`; LAZY: reductions filled in from templates may come one at a time
        (see :meth:`_reduce_ground`)."""
        body, ground = _task_for(body, tenv, m.head, "method")
        if ground and self.fast_paths:
            fast = method_plan(m)
            if fast is not None and body[0] == fast.name and type(body[0]) is str:
                return self._reduce_ground(fast, body, m, lazy)
        head: Term
        if ground:
            head = m.head
            branches = [(b.label, b.pre, b.tasks, b.evaluate) for b in m.branches]
        else:
            ren = self._fresh(m.variables)
            head = walk(m.head, ren)
            branches = [(b.label, walk(b.pre, ren), walk(b.tasks, ren), b.evaluate) for b in m.branches]
        env: Env = {}
        if not (match(head, body, env, []) if ground else unify(head, body, env, [])):
            return []
        prover = self.prover
        for label, pre, tasks, evaluate_calls in branches:
            sats = prover.find_satisfiers(pre, env) if pre != () else [{}]
            if not sats:
                continue
            answers: list[Reduction] = []
            seen: set[tuple[str, Any]] = set()
            for sat in sats:
                # the satisfier binds the variables ENV leaves open, the task's among them
                e2 = dict(env)
                e2.update(sat)
                tail = _eval_calls(tasks, e2, prover) if evaluate_calls else walk(tasks, e2)
                if ground and not grounded(tail):
                    # the method was not standardized apart for a ground task:
                    # its variables left open must be fresh for this reduction.
                    # (Otherwise they already are, and the open variables
                    # also include the task's, shared with its siblings.)
                    tail = self._rename_free(tail)
                delta = _NO_DELTA if ground else _task_delta(body, e2)
                for red in force_immediate_reduction(tail):
                    if (label, typed_key(red)) not in seen:
                        seen.add((label, typed_key(red)))
                        answers.append(Reduction(label, red, delta))
            return answers
        return []

    def _reduce_ground(self, fast: MethodPlan, body: Atom, m: Method, lazy: bool) -> Iterable[Reduction]:
        """:meth:`apply_method` for a ground task and a head of distinct variables.

        The same branches, satisfiers and reductions in the same order; only
        the head unification (a ``zip``) and the satisfier set-up are cheaper.
        A ground task binds no task variable, so every delta is empty.  A
        branch's networks with their first tasks :immediate are worked out
        once, as templates (see :func:`~shop.template.net_templates`), and
        filled in per satisfier when that makes them ground.

        LAZY: when every satisfier fills the templates in, the reductions are
        made one at a time as the search asks for them (filling in reads
        only the satisfier, not the state), so the ones after the reduction
        that leads to a plan are never built.  The satisfiers themselves are
        found here, in the state of this node, as before.
        """
        env: Env = dict(zip(fast.params, body[1:]))
        prover = self.prover
        for branch, templates in zip(fast.branches, _BRANCH_TEMPLATES.get(m)):
            spec = branch.spec
            free = branch.free
            rows = prover.rows_bound(spec, fast.params, env, free) if spec is not None else [()]
            if not rows:
                continue
            if len(rows) == 1 and lazy and templates is not None:
                # the common case: one satisfier (ENV is not read again, so it takes the bindings)
                for v, x in zip(free, rows[0]):
                    if x is not v:
                        env[v] = x
                if ground_under(templates[1], env):
                    if len(templates[0]) == 1:
                        return [_reduction(branch.label, templates[0][0](env))]
                    return _filled(branch.label, [env], templates[0], False)
                rows = [tuple([env.get(v, v) for v in free])]
            envs: list[Env] = []
            for row in rows:
                e2 = dict(env)
                for v, x in zip(free, row):
                    if x is not v:  # a variable left unbound is its own value: not a binding
                        e2[v] = x
                envs.append(e2)
            if lazy and templates is not None and all([ground_under(templates[1], e2) for e2 in envs]):
                if len(envs) == 1 and len(templates[0]) == 1:
                    return [_reduction(branch.label, templates[0][0](envs[0]))]
                # the rows are distinct (by EQUAL): so are the reductions of one template
                # that puts in every variable they bind
                distinct = len(templates[0]) == 1 and set(free).issubset(templates[1])
                return _filled(branch.label, envs, templates[0], distinct)
            reductions: list[Net] = []
            for e2 in envs:
                if templates is not None and ground_under(templates[1], e2):
                    reductions.extend([t(e2) for t in templates[0]])
                    continue
                tail = _eval_calls(branch.tasks, e2, prover) if branch.evaluate else walk(branch.tasks, e2)
                if not grounded(tail):
                    tail = self._rename_free(tail)
                reductions.extend(force_immediate_reduction(tail))
            if len(reductions) > 1:
                # each reduction once, first occurrence kept (hashing them is
                # only worth it when there is more than one)
                firsts: dict[Any, Net] = {}
                for red in reductions:
                    firsts.setdefault(typed_key(red), red)   # by EQUAL, as SHOP2's REMOVE-DUPLICATES
                reductions = list(firsts.values())
            return [_reduction(branch.label, red) for red in reductions]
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
                self.optimal_cost = cost
            if which in ("first", "shallowest"):
                self.plans = []
            else:
                self.plans = [p for p in self.plans if self._acceptable(p.cost)]
        if which == "all-shallowest" or (which == "shallowest" and opt):
            if self.depth_cutoff != node.depth:
                self.plans = []
                self.depth_cutoff = node.depth
        elif which == "shallowest":
            self.depth_cutoff = node.depth - 1
            self.plans = []
        if acceptable:
            tree = build_tree(self.problem.tasks, node.events, self.tenv) if self.record_tree else []
            self.plans.append(build_plan(node.plan, node.cost, node.depth, tree))


def _filled(label: str, envs: list[Env], templates: list[Subst], distinct: bool) -> Iterator[Reduction]:
    """The reductions TEMPLATES make with each of ENVS, in order, each once (first kept);
    DISTINCT: they are known to be, and are not compared."""
    if distinct or (len(envs) == 1 and len(templates) == 1):
        for e2 in envs:
            for t in templates:
                yield _reduction(label, t(e2))
        return
    seen: set[Any] = set()
    for e2 in envs:
        for t in templates:
            red = t(e2)
            key = typed_key(red)
            if key not in seen:
                seen.add(key)
                yield _reduction(label, red)


def _branch_templates(m: Method) -> list[tuple[list[Subst], list[str]] | None]:
    """Per branch of M (without CALL forms): the templates of its reductions, or None."""
    return [None if b.evaluate else net_templates(b.tasks, force_immediate_reduction) for b in m.branches]


def _listed_effects(effects: Term) -> bool:
    """Whether EFFECTS is a list of atoms and ``(:protection ...)`` entries, every head fixed.

    Then substituted, they are what :meth:`Planner._effects` expands them to
    (no FORALL, no FAIL), and its de-duplication (latest first) is the
    plain effects' one (:func:`_latest_first`).
    """
    return fixed_heads(effects, ("FORALL", "FAIL"))


def _op_templates(op: Operator) -> tuple[Subst, Subst, Subst, bool]:
    return (template(op.head), template(op.dels), template(op.adds),
            _listed_effects(op.dels) and _listed_effects(op.adds))


_BRANCH_TEMPLATES: Final[PerObject[Method, list[tuple[list[Subst], list[str]] | None]]] = PerObject(
    _branch_templates)
_OP_TEMPLATES: Final[PerObject[Operator, tuple[Subst, Subst, Subst, bool]]] = PerObject(_op_templates)


def _latest_first(atoms: Any) -> list[Any]:
    """SHOP2's TEMPDEL/TEMPADD of plain atoms: each once by EQUAL (1 and 1.0 are two), the latest first."""
    firsts: dict[Any, Any] = {}
    for a in atoms:
        firsts.setdefault(fact_key(a), a)
    return list(reversed(firsts.values()))


def _firsts_latest(atoms: list[Any], keys: list[Any]) -> tuple[list[Any], list[Any]]:
    """:func:`_latest_first` of ATOMS whose keys are KEYS: the atoms and their keys.

    An operator's list is a few entries: they are compared in a loop (``in`` on a list is
    identity, then ``==``, as a dict's keys are compared) rather than put in a dict."""
    if len(keys) > 8:
        firsts: dict[Any, Any] = {}
        for a, k in zip(atoms, keys):
            firsts.setdefault(k, a)
        return list(reversed(firsts.values())), list(reversed(firsts))
    out: list[Any] = []
    out_keys: list[Any] = []
    for i in range(len(keys)):
        k = keys[i]
        if k not in out_keys:
            out_keys.append(k)
            out.append(atoms[i])
    out.reverse()
    out_keys.reverse()
    return out, out_keys


def _latest_first_terms(terms: list[Any]) -> list[Any]:
    """TERMS each once by EQUAL (the first kept), the latest first: a TEMPDEL/TEMPADD's protections."""
    firsts: dict[Any, Any] = {}
    for t in terms:
        firsts.setdefault(typed_key(t), t)
    return list(reversed(firsts.values()))


def _add_protection(prot: Protections, atom: Any) -> Protections:
    # EQUAL terms are == terms (the converse fails for 1 and 1.0): == first, in C
    for i, (p, n) in enumerate(prot):
        if p == atom and same(p, atom):
            return ((p, n + 1),) + prot[:i] + prot[i + 1:]
    return ((atom, 1),) + prot


def _delete_protection(prot: Protections, atom: Any) -> Protections:
    """One count of ATOM's protection taken off.  An atom not protected at all leaves none: SHOP2's
    DELETE-PROTECTION then returns the empty list, so every other protection is dropped too (asked of
    SHOP2: case UNPROT-OTHER of ``tests/shop/data/lisp_domains/eql.lisp``)."""
    for i, (p, n) in enumerate(prot):
        if p == atom and same(p, atom):   # == first, as in _add_protection
            rest = prot[:i] + prot[i + 1:]
            if n == 1:
                return rest
            return ((p, n - 1),) + rest
    return ()


def _eval_calls(tasks: Term, env: Env, prover: Prover) -> Term:
    """TASKS with ENV's bindings substituted and its CALL/EVAL forms evaluated (SHOP2's simple-backquote)."""
    if type(tasks) is not tuple or not tasks:
        return walk(tasks, env)
    if tasks[0] == "CALL":
        return prover.eval(tasks[1:], env)
    if tasks[0] == "EVAL" and len(tasks) == 2:  # Lisp's eval: the form's value is evaluated again
        return prover.eval(prover.eval(tasks[1], env), {})
    return tuple(_eval_calls(e, env, prover) for e in tasks)


def find_plans(domain: Domain, problem: Problem, *, which: str = "first",
               optimize_cost: bool | float = False, time_limit_s: float | None = None,
               cancel: threading.Event | None = None, plan_tree: bool = True,
               trace: TraceSink = None, memory_bytes: int | None = None) -> PlanResult:
    """Plan like SHOP2's FIND-PLANS; "no plan" is an empty ``plans`` list.

    TRACE receives what the domain's Lisp prints (``format t``,
    ``print-current-state`` ...): a text stream or a callable; by default
    it is dropped.  It never reaches a plan.  MEMORY_BYTES caps what each
    evaluation of the domain's Lisp allocates (default 256 MiB).
    """
    which = which.lower().lstrip(":")
    return Planner(domain, problem, which=which, optimize_cost=optimize_cost,
                   time_limit_s=time_limit_s, cancel=cancel, record_tree=plan_tree, trace=trace,
                   memory_bytes=memory_bytes).run()
