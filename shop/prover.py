"""SHOP2's theorem prover: satisfiers of a logical expression in a state.

The order of satisfiers is part of SHOP2's meaning, so it is reproduced here.
SHOP2 asks for either *one* satisfier (operator preconditions, ``:first``,
``not``) or *all* of them (method preconditions).  Asking for one finds the
first solution of a depth-first search that takes facts in the state's order,
then axioms in file order.  Asking for all collects, at every choice point, the
answers of later alternatives before those of earlier ones (SHOP2 merges each
new answer list in front of the old one), keeping the first copy of an answer.

There is one solver, :meth:`Prover._prove`, in continuation-passing style: it
works through a goal list and calls a continuation at each solution, with the
environment holding that solution's bindings.  The continuation returns True
to stop (one solution was enough) or False to be offered the next.  The mode
flag ``first`` only picks SHOP2's order of alternatives for the mode; how many
solutions are taken is the continuation's business, so both of SHOP2's modes,
and their nesting (an ``and`` inside a one-satisfier proof enumerates all of
its satisfiers), are the same code.  Plain recursion with a callback also
costs far less than the generator per goal it replaced.

A proof that fails leaves the environment as it found it; a proof stopped by
its continuation leaves the solution's bindings in place (the caller reads
them, then drops the environment or undoes to its own mark).

Stopping cooperatively: every goal tried counts as an inference, and the
prover looks at the clock (and the cancel event) each :data:`CHECK_EVERY`
units of work, raising :class:`~shop.errors.DeadlineReached`, which the
planner turns into a timed-out result.  Without a deadline the countdown
never runs out (one integer compare per inference).
"""

from __future__ import annotations

import functools
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple

from . import stack
from .compiled import Step, axiom_chains_for, chains_for, compile_goals, table_chains_for
from .eql import fact_key, plain, same, typed_key
from .errors import DeadlineReached, PlanningError, ShopEvalError
from .evaluation import Evaluation
from .lisp import PlannerView
from .lisp.builtins.terms import equalp, less, truthy
from .model import Axiom, Domain
from .state import State
from .terms import FRESH_MARK, Atom, Dotted, Term, format_term, goal_variables, is_ground, term_variables
from .unify import Env, Trail, bind_fact, deref, match, open_variables, undo, unify, walk

__all__ = ["Prover", "DeadlineReached", "GoalSpec", "goal_spec", "to_goal_list", "CHECK_EVERY"]

#: Units of work (inferences, evaluations, facts scanned / 32) between two looks at the clock.
CHECK_EVERY = 256
#: Where the countdown starts when there is no deadline: never reached.
_NEVER = sys.maxsize
#: How many goal specs a prover keeps (renamed goals make new ones all the time).
_SPEC_CACHE_SIZE = 200_000

Goals = tuple[Any, ...]
"""A goal list: logical expressions, and :class:`_Cut` markers inside axiom proofs."""
Continuation = Callable[[], bool]
"""Called at each solution; True stops the proof."""
Satisfier = dict[str, Term]
_MISSING: Any = object()


def _satisfier(variables: list[str], row: tuple[Term, ...]) -> Satisfier:
    """The bindings a solution's ROW of values makes.  A variable the solution
    leaves unbound is its own value in the row (the very object, as
    :func:`~shop.unify.walk` returns it) and is left out: binding a variable
    to itself would make following it endless."""
    return {v: x for v, x in zip(variables, row) if x is not v}


def _lisp_less(a: Term, b: Term) -> bool:
    """``:sort-by``'s default order, Lisp's ``<``."""
    return less(a, b)


def _stop() -> bool:
    """The continuation of a proof that wants one solution."""
    return True


class GoalSpec(NamedTuple):
    """What solving a logical expression needs to know of its shape, worked out once."""

    source: Term
    """The expression as written (the cache checks it is the same object)."""
    goal_list: Goals
    """The goals to solve, ``:first`` and ``:sort-by`` taken off."""
    variables: list[str]
    """The variables its satisfiers bind, in first-occurrence order."""
    first: bool
    """``(:first ...)``: one satisfier is wanted."""
    sort_key: Term
    """``(:sort-by KEY [PRED] ...)``: the key expression (None when not sorting)."""
    sort_pred: Term
    """The comparison of ``:sort-by``; None for ``<``."""
    sorting: bool


def to_goal_list(goals: Term) -> Goals:
    """SHOP2 reads an expression either as one goal or as a list of goals."""
    if goals == () or type(goals) is not tuple:
        if goals == ():
            return ()
        if type(goals) is Dotted:  # one atom with a rest variable
            return (goals,)
        raise PlanningError(f"not a logical expression: {format_term(goals)}")
    first = goals[0]
    if type(first) is tuple or type(first) is Dotted or (type(first) is str and first[:1] == "?"):
        # goals (a variable holds one)
        return goals
    return (goals,)


def goal_spec(goals: Term) -> GoalSpec:
    """GOALS' :class:`GoalSpec`; raises :class:`PlanningError` for a goal that is not a list."""
    sort_key: Term = None  # type: ignore[assignment]
    sort_pred: Term = None  # type: ignore[assignment]
    sorting = False
    mode_first = False
    sought = goals
    if type(goals) is tuple and goals:
        head = goals[0]
        if head == ":FIRST":
            sought = goals[1:]
            mode_first = True
        elif head == ":SORT-BY":
            sorting = True
            sort_key = goals[1]
            if len(goals) == 3:
                sought = goals[2]
            else:
                sort_pred = goals[2]
                sought = goals[3]
    return GoalSpec(goals, to_goal_list(sought), goal_variables(sought), mode_first, sort_key, sort_pred,
                    sorting)


class _Cut:
    """Marks the end of an axiom branch's body in the goal list: reaching it
    commits the axiom to that branch (SHOP2's branches are if-then-else)."""

    __slots__ = ("committed",)

    def __init__(self) -> None:
        self.committed = False


def _prepare(goal: Atom, env: Env) -> tuple[list[Any], bool, bool]:
    """An atomic goal's arguments under ENV, for matching it against facts.

    Returns ``(args, ground, simple)``: ``args`` is the goal with its
    variables dereferenced (lists walked), ``ground`` whether nothing is left
    unbound, ``simple`` whether every argument is a variable or ground (else
    some argument is a list that still holds variables, and needs
    :func:`~shop.unify.match` rather than a comparison per position).
    """
    args: list[Any] = [goal[0]]
    ground = True
    simple = True
    get = env.get
    for k in range(1, len(goal)):
        a: Any = goal[k]
        ta = type(a)
        if ta is str:
            if a[:1] == "?":
                # dereference (inline: this loop runs for every argument of every goal)
                v = get(a, _MISSING)
                while v is not _MISSING:
                    a = v
                    if type(a) is not str or a[:1] != "?":
                        break
                    v = get(a, _MISSING)
                ta = type(a)
                if ta is str:
                    if a[:1] == "?":
                        ground = False
                elif (ta is tuple or ta is Dotted) and not is_ground(a):
                    ground = simple = False
        elif ta is tuple or ta is Dotted:
            a = walk(a, env)
            if not is_ground(a):
                ground = simple = False
        args.append(a)
    return args, ground, simple


def _index_keys(args: list[Any], simple: bool) -> list[tuple[Any, ...]]:
    """The state's index keys that a goal's arguments ARGS (as :func:`_prepare` gives) select."""
    pred = args[0]
    if simple:
        return [(pred, k, args[k]) for k in range(1, len(args))
                if not (type(args[k]) is str and args[k][:1] == "?")]
    keys: list[tuple[Any, ...]] = []
    for k in range(1, len(args)):
        a = args[k]
        ta = type(a)
        if ta is str and a[:1] == "?":
            continue
        if (ta is tuple or ta is Dotted) and not is_ground(a):
            if ta is tuple:
                for j, e in enumerate(a):
                    te = type(e)
                    if te is not tuple and te is not Dotted and not (te is str and e[:1] == "?"):
                        keys.append((pred, k, j, e))
            continue
        keys.append((pred, k, a))
    return keys


#: The variables of a tabled goal, named by position (``?#0``, ``?#1`` ...: no reader makes such a name).
_PLACES: list[str] = []

#: Logical keywords whose proof runs Lisp (or is not supported): an axiom reaching one is not memoized.
_IMPURE = frozenset({"EVAL", "CALL", "ASSIGN", "ASSIGN*", "ENFORCE", ":EXTERNAL"})


def _renamed(t: Any, names: dict[str, str]) -> Any:
    """T with each variable NAMES maps replaced by its new name, one level deep (a goal met
    inside a tabled proof may hold the places of the outer table: ``walk`` would follow
    ``?#0`` to itself)."""
    tt = type(t)
    if tt is str:
        return names.get(t, t)
    if tt is tuple:
        return tuple([_renamed(e, names) for e in t])
    if tt is Dotted:
        return Dotted(tuple([_renamed(e, names) for e in t.items]), _renamed(t.tail, names))
    return t


#: How deep :func:`_called_predicates` follows a logical expression's nesting: an axiom nested deeper is
#: taken as impure (never memoized, the general proof every time), so that the walk itself, compiled,
#: recurses on the C stack no deeper than this.
_PURITY_NESTING = 64


def _called_predicates(goals: Term, out: set[Any], nesting: int = 0) -> bool:
    """Add to OUT the predicates the logical expression GOALS calls; False if it may run Lisp
    (a Lisp keyword, or a goal held in a variable or a dotted atom, which could be anything),
    or nests deeper than :data:`_PURITY_NESTING`."""
    if goals == ():
        return True
    if type(goals) is not tuple or nesting > _PURITY_NESTING:
        return False
    nesting += 1
    head = goals[0]
    if type(head) is tuple:  # a list of goals
        return all(_called_predicates(g, out, nesting) for g in goals)
    if type(head) is not str or head[:1] == "?":
        return False
    if head == ":FIRST":
        return all(_called_predicates(g, out, nesting) for g in goals[1:])
    if head in _IMPURE:
        return False
    if head in ("AND", "OR"):
        return all(_called_predicates(g, out, nesting) for g in goals[1:])
    if head == "NOT":
        return all(_called_predicates(g, out, nesting) for g in goals[1:]) if len(goals) == 2 else False
    if head == "IMPLY":
        return (len(goals) == 3 and _called_predicates(goals[1], out, nesting)
                and _called_predicates(goals[2], out, nesting))
    if head in ("FORALL", "EXISTS"):
        return (len(goals) == 4 and _called_predicates(goals[2], out, nesting)
                and _called_predicates(goals[3], out, nesting))
    if head in ("SETOF", "BAGOF"):
        return len(goals) == 4 and _called_predicates(goals[2], out, nesting)
    if any(type(a) is Dotted for a in goals):
        return False
    out.add(head)
    return True


def pure_axioms(axioms: dict[str, list[Axiom]]) -> dict[int, tuple[Any, ...]]:
    """The axioms whose proofs run no Lisp, however deep (their bodies call only facts and
    pure axioms), by id, each with the predicates its proofs read, however deep.  Whether
    such an axiom proves a goal depends on those predicates' facts alone, so the prover
    may keep the answer while none of them changes."""
    calls: dict[Any, set[Any]] = {}
    impure_preds: set[Any] = set()
    for pred, axs in axioms.items():
        called: set[Any] = set()
        for ax in axs:
            if not all(_called_predicates(body, called) for _label, body in ax.branches):
                impure_preds.add(pred)
        calls[pred] = called
    changed = True
    while changed:
        changed = False
        for pred in axioms:
            if pred not in impure_preds and calls[pred] & impure_preds:
                impure_preds.add(pred)
                changed = True
    out: dict[int, tuple[Any, ...]] = {}
    for pred, axs in axioms.items():
        if pred in impure_preds:
            continue
        reads = {pred}
        todo = [pred]
        while todo:
            for q in calls.get(todo.pop(), ()):
                if q not in reads:
                    reads.add(q)
                    todo.append(q)
        deps = tuple(sorted(reads, key=str))
        for ax in axs:
            out[id(ax)] = deps
    return out


_BINDS = 0  # the head's variable takes the goal's argument
_AS_AT = 1  # the argument is compared with the goal's argument at an earlier position
_AS_CONST = 2  # the argument is compared with the head's symbol or integer

_HeadOps = list[tuple[int, int, Any]]


def _head_matcher(params: tuple[Any, ...]) -> _HeadOps | None:
    """How a head whose arguments PARAMS are not distinct variables meets a ground goal, as
    :func:`~shop.unify.unify` would: per argument position, (position, what is done, the
    variable, the earlier position or the constant); a later occurrence of a variable is
    compared with its first.  None for a head with a list or another value among its arguments."""
    ops: _HeadOps = []
    first_at: dict[str, int] = {}
    for pos, a in enumerate(params, start=1):
        if type(a) is str and a[:1] == "?":
            if a in first_at:
                ops.append((pos, _AS_AT, first_at[a]))
            else:
                first_at[a] = pos
                ops.append((pos, _BINDS, a))
        elif type(a) is str or type(a) is int:
            ops.append((pos, _AS_CONST, a))
        else:
            return None
    return ops


def _equal(a: Any, b: Any) -> bool:
    """What unifying two ground values decides: Lisp's EQUAL (a symbol or an integer by ``==``
    and type)."""
    ta = type(a)
    if ta is str or ta is int:
        return bool(a == b) and type(b) is ta
    return same(a, b)


def _branch_chains(ax: Axiom, axioms: dict[str, list[Axiom]]
                   ) -> tuple[_HeadOps | None, list[Step]] | None:
    """AX's branches as compiled chains proving a ground goal (what :meth:`Prover._axiom_holds`
    does with each: the head's variables bound to the goal's arguments, the body proved once),
    with the head's matcher (None when its arguments are distinct variables, see
    :func:`_head_matcher`); None when the head cannot be matched so or a body has another shape."""
    head = ax.head
    if type(head) is not tuple or not head or type(head[0]) is not str:
        return None
    params = head[1:]
    matcher: _HeadOps | None = None
    if not all(type(v) is str and v[:1] == "?" for v in params) or len(set(params)) != len(params):
        matcher = _head_matcher(params)
        if matcher is None:
            return None
    bound: set[str] = {v for v in params if type(v) is str and v[:1] == "?"}
    steps: list[Step] = []
    for _label, body in ax.branches:
        if type(body) is tuple and body and body[0] == ":FIRST":
            body = body[1:]
        if body == ():
            steps.append(_counted_true)
        elif type(body) is tuple and type(body[0]) is tuple:
            # a list of goals: the general prover solves it as a conjunction, that is its
            # satisfiers in all-satisfiers order, the first of them enough (one inference
            # for the conjunction itself)
            steps.append(_counted(compile_goals(body, bound, False, axioms)[0]))
        elif type(body) is tuple and type(body[0]) is str:
            steps.append(compile_goals((body,), bound, True, axioms)[0])
        else:
            return None
    return matcher, steps


_T_EMPTY = 0  # the empty body
_T_LIST = 1  # a list of goals
_T_ATOM = 2  # one goal


def _table_branches(ax: Axiom, mask: tuple[bool, ...], axioms: dict[str, list[Axiom]]
                    ) -> list[tuple[int, Step, list[str], list[Any]]] | None:
    """AX's branches compiled for :meth:`Prover._table_compiled`, for a goal whose arguments
    are variables where MASK says so and ground elsewhere: per branch (its kind, its chain, the
    variables of a list body's satisfiers, what a row takes for each variable of the goal: for
    a list body the index of the head's variable there among those variables, or the variable
    itself when the body does not bind it, for one goal the head's variable).  None when the
    head is not a list of distinct variables or a body has another shape."""
    head = ax.head
    if type(head) is not tuple or not head or type(head[0]) is not str:
        return None
    params = head[1:]
    if not all(type(v) is str and v[:1] == "?" for v in params) or len(set(params)) != len(params):
        return None
    bound: set[str] = {v for v, m in zip(params, mask) if not m}  # type: ignore[misc]
    opened: list[str] = [v for v, m in zip(params, mask) if m]  # type: ignore[misc]
    out: list[tuple[int, Step, list[str], list[Any]]] = []
    for _label, body in ax.branches:
        if body == ():
            out.append((_T_EMPTY, _counted_true, [], list(opened)))
        elif type(body) is tuple and type(body[0]) is tuple:
            variables = [v for v in goal_variables(body) if v not in bound]
            outs = [(variables.index(v), v) if v in variables else (-1, v) for v in opened]
            out.append((_T_LIST, compile_goals(body, bound, False, axioms)[0], variables, outs))
        elif type(body) is tuple and type(body[0]) is str and body[0] != ":FIRST":
            out.append((_T_ATOM, compile_goals((body,), bound, False, axioms)[0], [], list(opened)))
        else:
            return None
    return out


def _counted_true(p: Prover, env: Env, trail: Trail, k: Continuation) -> bool:
    """The empty body: one inference, true."""
    p.inferences += 1
    if p.inferences >= p._check_at:
        p._checkpoint()
    return k()


def _counted(step: Step) -> Step:
    def conjunction(p: Prover, env: Env, trail: Trail, k: Continuation) -> bool:
        p.inferences += 1
        if p.inferences >= p._check_at:
            p._checkpoint()
        return step(p, env, trail, k)

    return conjunction


_Handler = Callable[["Prover", Atom, Goals, int, Env, Trail, bool, Continuation], bool]


class Prover:
    """Satisfiers of goals against a state, with a domain's axioms."""

    def __init__(self, domain: Domain, state: State, lisp: Evaluation | None = None) -> None:
        self.domain = domain
        self.state = state
        self.axioms = domain.axioms
        #: where call/eval/assign forms, :sort-by keys and costs are evaluated
        self.lisp = lisp if lisp is not None else Evaluation(
            domain.lisp, domain.functions, view=PlannerView(atoms_for=state.atoms_in_order, all_atoms=state.atoms))
        self.inferences = 0
        #: how many levels the running proof nests (see :mod:`shop.stack`), and how many this thread's
        #: stack holds (worked out again at each :meth:`set_deadline`, which a plan starts with)
        self._depth = 0
        self._depth_limit = stack.proof_depth_limit()
        #: ``inferences`` value at which the next deadline check is due; work other than
        #: inferences (long fact scans, evaluations) brings it closer.
        self._check_at = _NEVER
        self._deadline: float | None = None
        self._cancel: threading.Event | None = None
        self._rename_counter = 0
        self._specs: dict[int, GoalSpec] = {}
        self._conjuncts: dict[int, tuple[Atom, Goals]] = {}
        #: the axioms whose proofs run no Lisp and what they read (see pure_axioms), on first use
        self._pure: dict[int, tuple[Any, ...]] | None = None
        #: whether a pure axiom proves a ground goal, with the stamps of what it read then
        self._memo: dict[tuple[int, Atom], tuple[tuple[int, ...], bool]] = {}
        #: the rows of :meth:`_table`, with the stamps of what they were read from
        self._tables: dict[tuple[int, Atom], tuple[tuple[int, ...], list[tuple[Term, ...]] | None]] = {}
        self._tabled: set[int] | None = None
        #: preconditions compiled for ground tasks (see :meth:`_chain`), kept per domain
        self._chains = chains_for(domain)
        #: axiom branches compiled for ground goals (see :func:`_branch_chains`), kept per domain
        self._axiom_chains = axiom_chains_for(domain)
        #: axiom branches compiled for tabling goals (see :func:`_table_branches`), kept per domain
        self._table_chains = table_chains_for(domain)

    # -- stopping cooperatively ---------------------------------------------------
    def set_deadline(self, deadline: float | None, cancel: threading.Event | None = None) -> None:
        """Stop proofs (raising :class:`DeadlineReached`) once ``time.monotonic()`` passes
        DEADLINE or CANCEL is set; both None: never."""
        self._deadline = deadline
        self._cancel = cancel
        self._depth_limit = stack.proof_depth_limit()  # the thread planning may not be the one that made us
        self._check_at = _NEVER if deadline is None and cancel is None else self.inferences + CHECK_EVERY
        self.lisp.set_deadline(deadline, cancel)

    def _checkpoint(self) -> None:
        """The countdown ran out: look at the clock and the cancel flag."""
        if self._deadline is None and self._cancel is None:
            self._check_at = _NEVER
            return
        self._check_at = self.inferences + CHECK_EVERY
        if (self._deadline is not None and time.monotonic() >= self._deadline) or (
                self._cancel is not None and self._cancel.is_set()):
            raise DeadlineReached("the planning deadline passed during a proof")

    def _charge(self, units: int) -> None:
        """Count work that is not an inference towards the next check, and check if it is due."""
        self._check_at -= units
        if self.inferences >= self._check_at:
            self._checkpoint()

    # -- public ------------------------------------------------------------------
    def find_satisfiers(self, goals: Term, env: Env | None = None, just_one: bool = False) -> list[Satisfier]:
        """SHOP2's FIND-SATISFIERS: the list of binding maps, in SHOP2's order.

        GOALS may mention variables bound in ENV; the satisfiers bind the
        variables still open (see :func:`~shop.unify.open_variables`).
        """
        if type(goals) is str and goals[:1] == "?" and env:
            goals = walk(goals, env)  # a precondition held in a variable
        spec = self.spec(goals)
        variables = open_variables(spec.variables, env) if env else spec.variables
        return self.satisfiers_of(spec, env, just_one, variables)

    def satisfiers_of(self, spec: GoalSpec, env: Env | None, just_one: bool,
                      variables: list[str]) -> list[Satisfier]:
        """:meth:`find_satisfiers` for a goal whose spec and sought VARIABLES
        (those ENV leaves open) the caller already knows."""
        return [_satisfier(variables, row) for row in self.satisfier_rows(spec, env, just_one, variables)]

    def satisfier_rows(self, spec: GoalSpec, env: Env | None, just_one: bool,
                       variables: list[str]) -> list[tuple[Term, ...]]:
        """:meth:`satisfiers_of` as value tuples, one value per VARIABLES entry (a
        variable a solution leaves unbound is its own value).

        The planner works specs and variables out once per operator and method
        branch, so a search node does not recompute them from the goal's shape.
        """
        rows = self._rows(spec.goal_list, env, just_one or spec.first, variables)
        if spec.sorting and rows:
            rows = self._sorted(rows, spec, env, variables)
        return rows

    def solve_once(self, glist: Goals, env: Env) -> Env | None:
        """A copy of ENV extended by the first solution of GLIST, or None.

        The one-satisfier case of :meth:`satisfiers_of` without building the
        satisfier map: the caller reads the bindings it needs from the copy.
        """
        local = dict(env)
        if self._prove(glist, 0, local, [], True, _stop):
            return local
        return None

    def _chain(self, spec: GoalSpec, params: tuple[str, ...], first: bool) -> tuple[Any, Step, bool]:
        """SPEC's goals compiled (see :mod:`shop.compiled`) for PARAMS bound to ground values, in
        mode FIRST: (SPEC, the chain, whether every variable of SPEC is surely bound at a solution)."""
        key = (id(spec), first)
        kept = self._chains.get(key)
        if kept is None or kept[0] is not spec:
            step, surely = compile_goals(spec.goal_list, set(params), first, self.axioms)
            kept = (spec, step, all(v in surely for v in spec.variables))
            self._chains[key] = kept
        return kept

    def solve_bound(self, spec: GoalSpec, params: tuple[str, ...], env: Env) -> Env | None:
        """:meth:`solve_once` of SPEC's goals when ENV binds exactly PARAMS, to ground values
        (a ground task met a head of distinct variables): ENV itself extended by the first
        solution, or None (and ENV as it was)."""
        if self._chain(spec, params, True)[1](self, env, [], _stop):
            return env
        return None

    def rows_bound(self, spec: GoalSpec, params: tuple[str, ...], env: Env,
                   variables: list[str]) -> list[tuple[Term, ...]]:
        """:meth:`satisfier_rows` (all satisfiers unless SPEC says ``:first``) when ENV binds
        exactly PARAMS, to ground values, and VARIABLES are SPEC's others."""
        first = spec.first
        _spec, step, direct = self._chain(spec, params, first)
        # the chain leaves ENV as it found it unless it stops at a solution (one-satisfier
        # mode), and then with just that solution's bindings, which the caller makes anyway
        local = env
        if first:
            if not step(self, local, [], _stop):
                return []
            rows = [tuple([local[v] for v in variables] if direct else [walk(v, local) for v in variables])]
        else:
            rows = self._distinct_rows(step, local, variables, direct)
        if spec.sorting and rows:
            rows = self._sorted(rows, spec, env, variables)
        return rows

    def satisfiable(self, goals: Term) -> bool:
        return self._prove(to_goal_list(goals), 0, {}, [], True, _stop)

    def is_stored_fact(self, goal: Term) -> bool:
        """Whether GOAL holds exactly when the state has it: a ground atom of a predicate
        with no axioms (so :meth:`satisfiable` would only look it up)."""
        if type(goal) is not tuple or not goal:
            return False
        pred = goal[0]
        return (type(pred) is str and pred[:1] != "?" and pred not in _KEYWORDS and not self.axioms.get(pred)
                and is_ground(goal))

    def eval(self, form: Term, env: Env) -> Term:
        """Evaluate a ``call``/``eval``/``assign`` form or a cost with ENV's bindings substituted:
        the one place the prover and the planner hand Lisp to the interpreter."""
        self._charge(1)
        return self.lisp.evaluate(form, env)

    def spec(self, goals: Term) -> GoalSpec:
        """GOALS' :class:`GoalSpec`, kept per goal object."""
        cached = self._specs.get(id(goals))
        if cached is not None and cached.source is goals:
            return cached
        spec = goal_spec(goals)
        if len(self._specs) > _SPEC_CACHE_SIZE:
            self._specs.clear()
        self._specs[id(goals)] = spec
        return spec

    # -- satisfier lists ---------------------------------------------------------
    def _rows(self, glist: Goals, env: Env | None, just_one: bool,
              variables: list[str]) -> list[tuple[Term, ...]]:
        """The distinct values of VARIABLES over the solutions of GLIST, in SHOP2's order."""
        local: Env = dict(env) if env else {}
        if just_one:
            if self._prove(glist, 0, local, [], True, _stop):
                return [tuple([walk(v, local) for v in variables])]
            return []
        results: list[tuple[Term, ...]] = []
        seen: set[object] = set()  # the rows' keys: SHOP2 drops a row EQUAL to an earlier one

        def record() -> bool:
            row = tuple([walk(v, local) for v in variables])
            key = fact_key(row)
            if key not in seen:
                seen.add(key)
                results.append(row)
            return False

        self._prove(glist, 0, local, [], False, record)
        return results

    def _sorted(self, rows: list[tuple[Term, ...]], spec: GoalSpec, env: Env | None,
                variables: list[str]) -> list[tuple[Term, ...]]:
        """The satisfier ROWS of a ``:sort-by`` goal, ordered by its key (a stable sort)."""
        base = env or {}
        keys = [self.eval(spec.sort_key, {**base, **_satisfier(variables, r)}) for r in rows]
        pred: Callable[[Term, Term], bool] = _lisp_less
        if spec.sort_pred is not None:
            fn = self.lisp.function_value(spec.sort_pred, base)

            def pred(a: Term, b: Term) -> bool:
                return truthy(fn(a, b))

        def cmp(x: tuple[Term, tuple[Term, ...]], y: tuple[Term, tuple[Term, ...]]) -> int:
            if pred(x[0], y[0]):
                return -1
            if pred(y[0], x[0]):
                return 1
            return 0

        return [r for _, r in sorted(zip(keys, rows), key=functools.cmp_to_key(cmp))]

    def _each_satisfier(self, goals: Term, env: Env, use: Callable[[Satisfier], bool]) -> bool:
        """Offer USE each distinct satisfier of GOALS under ENV, in all-satisfiers order,
        as it is found; True as soon as USE returns True."""
        spec = self.spec(goals)
        local: Env = dict(env)
        variables = open_variables(spec.variables, env) if env else spec.variables
        seen: set[object] = set()

        def found() -> bool:
            row = tuple([walk(v, local) for v in variables])
            key = fact_key(row)
            if key in seen:
                return False
            seen.add(key)
            return use(_satisfier(variables, row))

        return self._prove(spec.goal_list, 0, local, [], False, found)

    # -- the solver ----------------------------------------------------------------
    def _prove(self, goals: Goals, i: int, env: Env, trail: Trail, first: bool, k: Continuation) -> bool:
        """Solve GOALS[i:] under ENV, calling K at each solution; True once K returns True.

        Every goal tried is one inference (and a chance to check the deadline).
        """
        if i >= len(goals):
            return k()
        depth = self._depth + 1
        if depth > self._depth_limit:
            raise stack.too_deep(self._depth_limit)
        self._depth = depth
        try:
            self.inferences += 1
            if self.inferences >= self._check_at:
                self._checkpoint()
            goal = goals[i]
            if type(goal) is tuple:
                if not goal:  # the empty conjunction: true, binding nothing
                    return self._prove(goals, i + 1, env, trail, first, k)
                head = goal[0]
                if type(head) is str:
                    handler = _KEYWORDS.get(head)
                    if handler is not None:
                        return handler(self, goal, goals, i, env, trail, first, k)
                elif type(head) is tuple or type(head) is Dotted:  # a list of goals: their conjunction
                    return self._conjunction(goal, goals, i, env, trail, first, k)
                return self._atom(goal, goals, i, env, trail, first, k)
            if type(goal) is _Cut:
                goal.committed = True
                return self._prove(goals, i + 1, env, trail, first, k)
            if (type(goal) is str and goal[:1] == "?") or type(goal) is Dotted:
                # a variable bound to a goal, as in (and ?g (all-true ?rest)); or an atom
                # with a rest variable, (have . ?args), that the head has bound to a list
                value = walk(goal, env)
                if type(value) is tuple:
                    return self._prove(goals[:i] + (value,) + goals[i + 1:], i, env, trail, first, k)
            # SHOP2 reads the rest of a goal list that starts with a symbol as one goal
            return self._prove(goals[:i] + (tuple(goals[i:]),), i, env, trail, first, k)
        finally:
            self._depth = depth - 1

    def _atom(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
              k: Continuation) -> bool:
        """An atomic goal: the facts that match it, then its axioms.

        Facts come newest-first in one-satisfier mode and oldest-first in all
        mode (SHOP2's list order and the order its merging produces), axioms in
        file order and reversed respectively.
        """
        pred: Any = goal[0]
        args, ground, simple = _prepare(goal, env)
        nxt = i + 1
        axioms = self.axioms.get(pred)
        if ground:
            facts = self.state.by_pred.get(pred)
            wgoal = tuple(args)
            if facts is not None and fact_key(wgoal) in facts and self._prove(goals, nxt, env, trail, first, k):
                return True
            if axioms:
                return self._axioms(axioms, wgoal, goals, nxt, env, trail, first, k)
            return False
        bucket = self.state.candidates(pred, _index_keys(args, simple))
        if bucket:
            self._check_at -= len(bucket) >> 5  # a long scan is work too
            n = len(goal)
            for fact in (reversed(bucket.values()) if first else bucket.values()):
                if len(fact) != n:
                    continue
                mark = len(trail)
                matched = bind_fact(args, fact, env, trail) if simple else self._match_fact(args, fact, env, trail)
                if matched and self._prove(goals, nxt, env, trail, first, k):
                    return True
                if len(trail) > mark:
                    undo(env, trail, mark)
        if axioms:
            return self._axioms(axioms, walk(goal, env), goals, nxt, env, trail, first, k)
        return False

    @staticmethod
    def _match_fact(args: list[Any], fact: Atom, env: Env, trail: Trail) -> bool:
        for k in range(1, len(fact)):  # noqa: SIM110 - a loop costs less than all() over a generator
            if not match(args[k], fact[k], env, trail):
                return False
        return True

    def _axioms(self, axioms: list[Axiom], goal: Atom, goals: Goals, nxt: int, env: Env, trail: Trail,
                first: bool, k: Continuation) -> bool:
        for ax in (axioms if first else reversed(axioms)):
            if self._axiom(ax, goal, goals, nxt, env, trail, first, k):
                return True
        return False

    def _rename(self, ax: Axiom) -> tuple[Atom, list[tuple[str, Term]]]:
        self._rename_counter += 1
        suffix = f"{FRESH_MARK}{self._rename_counter}"
        mapping: Env = {v: v + suffix for v in ax.variables}
        return walk(ax.head, mapping), [(lab, walk(b, mapping)) for lab, b in ax.branches]

    def _axiom(self, ax: Axiom, goal: Atom, goals: Goals, nxt: int, env: Env, trail: Trail,
               first: bool, k: Continuation) -> bool:
        """GOAL by one axiom: its branches are tried in order, the first that holds decides."""
        depth = self._depth + 1
        if depth > self._depth_limit:
            raise stack.too_deep(self._depth_limit)
        self._depth = depth
        try:
            if is_ground(goal):
                # The goal binds nothing, so the first branch whose body holds decides,
                # and the remaining goals are solved once (their answers would repeat).
                return self.ground_holds(ax, goal) and self._prove(goals, nxt, env, trail, first, k)
            if not first and id(ax) in self._tabled_axioms() and plain(goal):
                rows = self._table(ax, goal)
                if rows is not None:
                    variables = term_variables(goal)
                    for row in rows:
                        mark = len(trail)
                        for var, val in zip(variables, row):
                            env[var] = val
                            trail.append(var)
                        if self._prove(goals, nxt, env, trail, first, k):
                            return True
                        undo(env, trail, mark)
                    return False
            return self._axiom_search(ax, goal, goals, nxt, env, trail, first, k)
        finally:
            self._depth = depth - 1

    def ground_holds(self, ax: Axiom, goal: Atom) -> bool:
        """Whether AX proves the ground GOAL.  It depends on the state alone when no Lisp
        runs in the axioms it reaches: then it is worked out once per state version."""
        depth = self._depth + 1
        if depth > self._depth_limit:
            raise stack.too_deep(self._depth_limit)
        self._depth = depth
        try:
            if self._pure is None:
                self._pure = pure_axioms(self.axioms)
            deps = self._pure.get(id(ax))
            if deps is not None and plain(goal):
                stamps = self.state.stamps
                seal = tuple([stamps.get(p, 0) for p in deps])
                key = (id(ax), goal)
                kept = self._memo.get(key)
                if kept is not None and kept[0] == seal:
                    return kept[1]
                holds = self._axiom_holds(ax, goal)
                self._memo[key] = (seal, holds)
                return holds
            return self._axiom_holds(ax, goal)
        finally:
            self._depth = depth - 1

    def _axiom_search(self, ax: Axiom, goal: Atom, goals: Goals, nxt: int, env: Env, trail: Trail,
                      first: bool, k: Continuation) -> bool:
        """The goal by one axiom, searched: standardized apart, its branches in order."""
        head, branches = self._rename(ax)
        mark = len(trail)
        if not unify(goal, head, env, trail):
            undo(env, trail, mark)
            return False
        rest = goals[nxt:]
        for _label, body in branches:
            sub_first = first
            if type(body) is tuple and body and body[0] == ":FIRST":
                body = body[1:]
                sub_first = True
            cut = _Cut()
            # a :first branch inside an all-satisfiers proof offers its first solution only
            stopped, found = self._offer((body, cut) + rest, env, trail, sub_first, sub_first and not first, k)
            if stopped:
                return True  # K stopped: its solution's bindings stay
            if found or cut.committed:
                break
        undo(env, trail, mark)
        return False

    def _tabled_axioms(self) -> set[int]:
        """The pure axioms without a ``:first`` branch: their all-satisfiers answers to a goal
        are a list that :meth:`_table` keeps (a ``:first`` branch in all-satisfiers mode offers
        one solution of the goals after it too, which a list cannot replay)."""
        if self._tabled is None:
            if self._pure is None:
                self._pure = pure_axioms(self.axioms)
            self._tabled = {id(ax) for axs in self.axioms.values() for ax in axs if id(ax) in self._pure
                            and not any(type(b) is tuple and b and b[0] == ":FIRST" for _l, b in ax.branches)}
        return self._tabled

    def _table(self, ax: Axiom, goal: Atom) -> list[tuple[Term, ...]] | None:
        """The values GOAL's variables take at each solution of GOAL by AX, in the order and
        with the repeats that the all-satisfiers search offers them; None if one leaves a
        variable open.  Kept per goal (its variables named by position) and state version."""
        variables = term_variables(goal)
        n = len(variables)
        while len(_PLACES) < n:
            _PLACES.append(f"?{FRESH_MARK}{len(_PLACES)}")
        places = _PLACES[:n]
        pattern = _renamed(goal, dict(zip(variables, places)))
        stamps = self.state.stamps
        seal = tuple([stamps.get(p, 0) for p in self._pure[id(ax)]])  # type: ignore[index]
        key = (id(ax), pattern)
        kept = self._tables.get(key)
        if kept is not None and kept[0] == seal:
            return kept[1]
        found = self._table_compiled(ax, pattern)
        if found is None:
            found = []
            local: Env = {}

            def record() -> bool:
                found.append(tuple([walk(v, local) for v in places]))
                return False

            self._axiom_search(ax, pattern, (), 0, local, [], False, record)
        table = found if all(is_ground(row) for row in found) else None
        self._tables[key] = (seal, table)
        return table

    def _table_compiled(self, ax: Axiom, pattern: Atom) -> list[tuple[Term, ...]] | None:
        """What :meth:`_table`'s search records for PATTERN (its variables ``_PLACES``), by
        AX's branches compiled for the pattern's ground arguments (:func:`_table_branches`):
        the same rows in the same order, the same inferences; None (nothing done) when the
        pattern or the axiom has another shape.  A row may hold an unbound variable."""
        head = ax.head
        if len(head) != len(pattern) or head[0] != pattern[0]:
            return None
        mask = tuple([type(a) is str and a[:1] == "?" for a in pattern[1:]])
        kept = self._table_chains.get((id(ax), mask))
        if kept is None or kept[0] is not ax:
            kept = (ax, _table_branches(ax, mask, self.axioms))
            self._table_chains[(id(ax), mask)] = kept
        branches = kept[1]
        if branches is None:
            return None
        if len({a for a, m in zip(pattern[1:], mask) if m}) != sum(mask) or not all(
                m or is_ground(a) for a, m in zip(pattern[1:], mask)):
            return None  # a variable twice, or inside a list: the general search unifies them
        found: list[tuple[Term, ...]] = []
        ground = [(v, a) for v, a, m in zip(head[1:], pattern[1:], mask) if not m]
        for kind, step, variables, outs in branches:
            local: Env = dict(ground)  # type: ignore[arg-type]
            if kind == _T_EMPTY:  # the empty body, then the cut: two inferences, the head's variables open
                self._count(2)
                found.append(tuple(outs))
                break
            if kind == _T_LIST:
                self._count(1)  # the body, a conjunction: its satisfiers first, in reverse
                rows = self._distinct_rows(step, local, variables)
                for row in reversed(rows):
                    self._count(1)  # the cut
                    found.append(tuple([row[i] if i >= 0 else v for i, v in outs]))
                if rows:
                    break
                continue
            if self._solutions_into(step, local, outs, found):
                break
        return found

    def _distinct_rows(self, step: Step, local: Env, variables: list[str],
                       direct: bool = False) -> list[tuple[Term, ...]]:
        """The distinct rows of VARIABLES' values at STEP's solutions (all-satisfiers mode); DIRECT:
        the chain binds the variables to final values, read without walking."""
        rows: list[tuple[Term, ...]] = []
        seen: set[object] = set()  # the rows' keys: SHOP2 drops a row EQUAL to an earlier one

        def record() -> bool:
            row = tuple([local[v] for v in variables] if direct else [walk(v, local) for v in variables])
            key = fact_key(row)
            if key not in seen:
                seen.add(key)
                rows.append(row)
            return False

        step(self, local, [], record)
        return rows

    def _solutions_into(self, step: Step, local: Env, outs: list[str], found: list[tuple[Term, ...]]) -> bool:
        """Add to FOUND the values of OUTS at each of STEP's solutions, each after the cut's
        inference; whether there was one."""
        before = len(found)

        def record() -> bool:
            self._count(1)  # the cut
            found.append(tuple([walk(v, local) for v in outs]))
            return False

        step(self, local, [], record)
        return len(found) > before

    def _count(self, n: int) -> None:
        """N inferences, with the deadline check they are due."""
        self.inferences += n
        if self.inferences >= self._check_at:
            self._checkpoint()

    def _axiom_holds(self, ax: Axiom, goal: Atom) -> bool:
        """Whether one of AX's branches proves the ground GOAL."""
        chains = self._axiom_chains.get(id(ax))
        if chains is None or chains[0] is not ax:
            chains = (ax, _branch_chains(ax, self.axioms))
            self._axiom_chains[id(ax)] = chains
        compiled = chains[1]
        if compiled is not None:
            head = ax.head
            if len(goal) != len(head) or goal[0] != head[0]:
                return False
            matcher, steps = compiled
            local: Env
            if matcher is None:
                local = dict(zip(head[1:], goal[1:]))  # type: ignore[arg-type]
            else:
                local = {}
                for pos, kind, x in matcher:
                    g = goal[pos]
                    if kind == _BINDS:
                        local[x] = g
                    elif not _equal(g, goal[x] if kind == _AS_AT else x):
                        return False
            for step in steps:  # noqa: SIM110 - a loop costs less than any() over a generator
                if step(self, local, [], _stop):
                    return True
            return False
        local = {}
        ltrail: Trail = []
        if not unify(ax.head, goal, local, ltrail):
            return False
        for _label, body in ax.branches:
            if type(body) is tuple and body and body[0] == ":FIRST":
                body = body[1:]
            if self._prove((body,), 0, local, ltrail, True, _stop):
                return True
        return False

    def _offer(self, glist: Goals, env: Env, trail: Trail, first: bool, only_one: bool,
               k: Continuation) -> tuple[bool, bool]:
        """Solve GLIST, offering K its solutions (only the first if ONLY_ONE):
        (whether K stopped, whether there was a solution)."""
        verdicts: list[bool] = []

        def offer() -> bool:
            verdicts.append(k())
            return only_one or verdicts[-1]

        self._prove(glist, 0, env, trail, first, offer)
        return bool(verdicts) and verdicts[-1], bool(verdicts)

    # -- logical keywords --------------------------------------------------------
    def _then(self, sat: Satisfier, goals: Goals, nxt: int, env: Env, trail: Trail, first: bool,
              k: Continuation) -> bool:
        """GOALS[nxt:] with SAT's bindings added to ENV."""
        mark = len(trail)
        for var, val in sat.items():
            if not unify(var, val, env, trail):
                undo(env, trail, mark)
                return False
        if self._prove(goals, nxt, env, trail, first, k):
            return True
        undo(env, trail, mark)
        return False

    def _conjunction(self, conjuncts: Term, goals: Goals, i: int, env: Env, trail: Trail,
                     first: bool, k: Continuation) -> bool:
        """An ``and``: SHOP2 finds its satisfiers as a goal of their own, then goes on with each."""
        nxt = i + 1
        if first:
            return self._each_satisfier(conjuncts, env,
                                        lambda sat: self._then(sat, goals, nxt, env, trail, True, k))
        for sat in reversed(self.find_satisfiers(conjuncts, env)):
            if self._then(sat, goals, nxt, env, trail, False, k):
                return True
        return False

    def _and(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
             k: Continuation) -> bool:
        # the conjuncts as one object per AND goal, since specs are kept per object
        cached = self._conjuncts.get(id(goal))
        if cached is None or cached[0] is not goal:
            cached = (goal, goal[1:])
            if len(self._conjuncts) > _SPEC_CACHE_SIZE:
                self._conjuncts.clear()
            self._conjuncts[id(goal)] = cached
        return self._conjunction(cached[1], goals, i, env, trail, first, k)

    def _or(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
            k: Continuation) -> bool:
        nxt = i + 1
        if first:
            for arg in goal[1:]:
                if self._each_satisfier(arg, env, lambda sat: self._then(sat, goals, nxt, env, trail, True, k)):
                    return True
            return False
        for arg in reversed(goal[1:]):
            for sat in reversed(self.find_satisfiers(walk(arg, env))):
                if self._then(sat, goals, nxt, env, trail, False, k):
                    return True
        return False

    def _not(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
             k: Continuation) -> bool:
        if len(goal) != 2:
            raise PlanningError(f"Too many arguments provided to NOT: {format_term(goal)}")
        mark = len(trail)
        holds = self._prove(goal[1:], 0, env, trail, True, _stop)
        undo(env, trail, mark)
        return not holds and self._prove(goals, i + 1, env, trail, first, k)

    def _imply(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
               k: Continuation) -> bool:
        if self.satisfiable(walk(goal[1], env)) and not self.satisfiable(walk(goal[2], env)):
            return False
        return self._prove(goals, i + 1, env, trail, first, k)

    def _quantifier(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
                    k: Continuation) -> bool:
        """``(forall VARS BOUNDS CONDITIONS)`` and ``(exists ...)``: CONDITIONS for every
        (some) satisfier of BOUNDS."""
        every = goal[0] == "FORALL"
        conditions = self.spec(goal[3]).goal_list
        verdict = [every]

        def check(sat: Satisfier) -> bool:
            local = dict(env)
            local.update(sat)
            holds = self._prove(conditions, 0, local, [], True, _stop)
            if holds != every:
                verdict[0] = holds
                return True
            return False

        self._each_satisfier(goal[2], env, check)
        return verdict[0] and self._prove(goals, i + 1, env, trail, first, k)

    def _eval(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
              k: Continuation) -> bool:
        form = goal[1] if goal[0] == "EVAL" else goal[1:]  # (eval FORM), (call FN ARG...)
        return truthy(self.eval(form, env)) and self._prove(goals, i + 1, env, trail, first, k)

    def _assign(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
                k: Continuation) -> bool:
        var: Any = deref(goal[1], env)
        val = self.eval(goal[2], env)
        if type(var) is str and var[:1] == "?":
            return self._bind_then(var, val, goals, i + 1, env, trail, first, k)
        equal = equalp(walk(var, env), val)
        return equal and self._prove(goals, i + 1, env, trail, first, k)

    def _assign_each(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
                     k: Continuation) -> bool:
        var: Any = deref(goal[1], env)
        vals: Any = self.eval(goal[2], env)
        for val in (vals if first else tuple(reversed(vals))):
            if type(var) is str and var[:1] == "?":
                if self._bind_then(var, val, goals, i + 1, env, trail, first, k):
                    return True
            elif equalp(walk(var, env), val) and self._prove(goals, i + 1, env, trail, first, k):
                return True
        return False

    def _bind_then(self, var: str, val: Term, goals: Goals, nxt: int, env: Env, trail: Trail, first: bool,
                   k: Continuation) -> bool:
        mark = len(trail)
        env[var] = val
        trail.append(var)
        if self._prove(goals, nxt, env, trail, first, k):
            return True
        undo(env, trail, mark)
        return False

    def _collect(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
                 k: Continuation) -> bool:
        """``(setof VAR BOUNDS OUT)`` and ``(bagof ...)``: OUT is the list of VAR's values
        over BOUNDS' satisfiers (without repeats for setof); fails if there are none."""
        var, bounds, outvar = goal[1], walk(goal[2], env), goal[3]
        raw = self.find_satisfiers((bounds,))
        if not raw:
            return False
        vals = [walk(var, s) for s in raw]
        if goal[0] == "SETOF":
            # Lisp's REMOVE-DUPLICATES by EQUAL: the last of EQUAL values stays
            keys = [typed_key(v) for v in vals]
            kept: list[Term] = []
            for idx, v in enumerate(vals):
                self._charge((len(vals) - idx) >> 5)
                if keys[idx] not in keys[idx + 1:]:
                    kept.append(v)
            vals = kept
        mark = len(trail)
        if unify(outvar, tuple(vals), env, trail) and self._prove(goals, i + 1, env, trail, first, k):
            return True
        undo(env, trail, mark)
        return False

    def _unsupported(self, goal: Atom, goals: Goals, i: int, env: Env, trail: Trail, first: bool,
                     k: Continuation) -> bool:
        raise ShopEvalError(f"logical keyword {goal[0]} is not supported")


#: The logical keywords and their handlers; any other symbol heads an atomic goal.
_KEYWORDS: dict[str, _Handler] = {
    "AND": Prover._and,
    "OR": Prover._or,
    "NOT": Prover._not,
    "IMPLY": Prover._imply,
    "FORALL": Prover._quantifier,
    "EXISTS": Prover._quantifier,
    "EVAL": Prover._eval,
    "CALL": Prover._eval,
    "ASSIGN": Prover._assign,
    "ASSIGN*": Prover._assign_each,
    "SETOF": Prover._collect,
    "BAGOF": Prover._collect,
    "ENFORCE": Prover._unsupported,
    ":EXTERNAL": Prover._unsupported,
}
