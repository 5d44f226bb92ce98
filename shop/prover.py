"""SHOP2's theorem prover: satisfiers of a logical expression in a state.

The order of satisfiers is part of SHOP2's meaning, so it is reproduced here.
SHOP2 asks for either *one* satisfier (operator preconditions, ``:first``,
``not``) or *all* of them (method preconditions).  Asking for one finds the
first solution of a depth-first search that takes facts in the state's order,
then axioms in file order.  Asking for all collects, at every choice point, the
answers of later alternatives before those of earlier ones (SHOP2 merges each
new answer list in front of the old one), keeping the first copy of an answer.
:meth:`Prover.solve` enumerates solutions lazily in the order of whichever mode
it is asked for; :meth:`Prover.find_satisfiers` adds the de-duplication.
"""

from __future__ import annotations

import functools
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from .errors import PlanningError, ShopEvalError
from .lisp_eval import evaluate, lisp_equal, make_predicate, truthy
from .model import Axiom, Domain
from .state import State
from .terms import FRESH_MARK, Dotted, format_term, term_variables

__all__ = ["Prover", "DeadlineReached", "walk", "unify", "goal_variables", "goal_spec", "Env"]

Env = dict[str, Any]
_MISSING = object()

#: Units of work (inferences, evaluations, facts scanned / 32) between two looks at the clock.
CHECK_EVERY = 256
#: Where the countdown starts when there is no deadline: never reached.
_NEVER = sys.maxsize


class DeadlineReached(Exception):
    """The run's deadline passed (or it was cancelled) in the middle of a proof.

    Raised by the prover itself at one of its checks, so it only ever leaves
    the prover's own frames; :meth:`shop.planner.Planner.run` turns it into a
    timed-out result.
    """


def walk(t: Any, env: Env) -> Any:
    """T with every bound variable replaced by its value, recursively.

    Symbols and numbers inside a list are handled in the loop rather than by
    a recursive call: they are most of what a term holds, and a call per
    element was the planner's largest single cost.
    """
    tt = type(t)
    if tt is str:
        if t[:1] == "?":
            v = env.get(t, _MISSING)
            if v is _MISSING:
                return t
            return walk(v, env)
        return t
    if tt is tuple:
        out = []
        for e in t:
            te = type(e)
            if te is str:
                if e[:1] == "?":
                    v = env.get(e, _MISSING)
                    if v is not _MISSING:
                        tv = type(v)
                        if tv is tuple or tv is Dotted or (tv is str and v[:1] == "?"):
                            e = walk(v, env)
                        else:
                            e = v  # a constant: walking it would return it unchanged
            elif te is tuple or te is Dotted:
                e = walk(e, env)
            out.append(e)
        return tuple(out)
    if tt is Dotted:
        items = tuple([walk(e, env) for e in t.items])
        tail = walk(t.tail, env)
        if type(tail) is tuple:
            return items + tail
        if type(tail) is Dotted:
            return Dotted(items + tail.items, tail.tail)
        return Dotted(items, tail)
    return t


def _deref(t: Any, env: Env) -> Any:
    while type(t) is str and t[:1] == "?":
        v = env.get(t, _MISSING)
        if v is _MISSING:
            return t
        t = v
    return t


def _occurs(var: str, t: Any, env: Env) -> bool:
    t = _deref(t, env)
    if t == var:
        return True
    if type(t) is tuple:
        return any(_occurs(var, e, env) for e in t)
    if type(t) is Dotted:
        return any(_occurs(var, e, env) for e in t.items) or _occurs(var, t.tail, env)
    return False


def unify(a: Any, b: Any, env: Env, trail: list[str]) -> bool:
    """Unify A and B, extending ENV (and TRAIL, for undo)."""
    a = _deref(a, env)
    b = _deref(b, env)
    ta, tb = type(a), type(b)
    if ta is str and a[:1] == "?":
        if a == b:
            return True
        if _occurs(a, b, env):
            return False
        env[a] = b
        trail.append(a)
        return True
    if tb is str and b[:1] == "?":
        if _occurs(b, a, env):
            return False
        env[b] = a
        trail.append(b)
        return True
    if ta is tuple and tb is tuple:
        if len(a) != len(b):
            return False
        for x, y in zip(a, b):
            if not unify(x, y, env, trail):
                return False
        return True
    if ta is Dotted or tb is Dotted:
        if ta is Dotted and tb is Dotted:
            n = min(len(a.items), len(b.items))
            if not all(unify(x, y, env, trail) for x, y in zip(a.items[:n], b.items[:n])):
                return False
            ra = a.items[n:] and Dotted(a.items[n:], a.tail) or (a.tail if len(a.items) == n else None)
            rb = b.items[n:] and Dotted(b.items[n:], b.tail) or (b.tail if len(b.items) == n else None)
            return unify(ra, rb, env, trail)
        if ta is Dotted:
            d, other = a, b
        else:
            d, other = b, a
        if type(other) is not tuple or len(other) < len(d.items):
            return False
        for x, y in zip(d.items, other):
            if not unify(x, y, env, trail):
                return False
        return unify(d.tail, other[len(d.items):], env, trail)
    if ta is not tb:
        return False
    return bool(a == b)


def is_ground_term(x: Any) -> bool:
    t = type(x)
    if t is str:
        return bool(x[:1] != "?")
    if t is tuple:
        for e in x:
            te = type(e)
            if te is str:
                if e[:1] == "?":
                    return False
            elif te is tuple or te is Dotted:
                if not is_ground_term(e):
                    return False
        return True
    if t is Dotted:
        return is_ground_term(x.items) and is_ground_term(x.tail)
    return True


def _match(p: Any, v: Any, env: Env, trail: list[str]) -> bool:
    """Match pattern P against ground V (a fact's argument)."""
    tp = type(p)
    if tp is str:
        if p[:1] == "?":
            b = env.get(p, _MISSING)
            if b is _MISSING:
                env[p] = v
                trail.append(p)
                return True
            if b == v and type(b) is type(v):
                return True
            return unify(b, v, env, trail)
        return p == v and type(v) is str
    if tp is tuple:
        if type(v) is not tuple or len(v) != len(p):
            return False
        for a, b in zip(p, v):
            if not _match(a, b, env, trail):
                return False
        return True
    if tp is Dotted:
        return unify(p, v, env, trail)
    return p == v and tp is type(v)


def open_variables(variables: list[str], env: Env) -> list[str]:
    """The variables that solving a goal over VARIABLES can still bind under ENV.

    An unbound variable stands for itself; a bound one for the unbound
    variables of its value (a task variable the goal's variable was unified
    with, or those inside a list it was bound to).  Satisfiers are keyed by
    these, so that a caller binding them binds the variables its own task
    network shares, not a local alias that then hides them.
    """
    out: list[str] = []
    for v in variables:
        d = _deref(v, env)
        td = type(d)
        if td is str:
            if d[:1] == "?" and d not in out:
                out.append(d)
        elif (td is tuple or td is Dotted) and not is_ground_term(d):
            for w in term_variables(walk(d, env)):
                if w not in out:
                    out.append(w)
    return out


def _undo(env: Env, trail: list[str], mark: int) -> None:
    while len(trail) > mark:
        del env[trail.pop()]


def goal_variables(expr: Any, out: list[str] | None = None) -> list[str]:
    """Variables of EXPR in first-occurrence order, not looking inside FORALL."""
    if out is None:
        out = []
    t = type(expr)
    if t is str:
        if expr[:1] == "?" and expr not in out:
            out.append(expr)
    elif t is tuple:
        if expr and expr[0] == "FORALL":
            return out
        for e in expr:
            goal_variables(e, out)
    elif t is Dotted:
        goal_variables(expr.items, out)
        goal_variables(expr.tail, out)
    return out


def _prepare(goal: tuple[Any, ...], env: Env) -> tuple[list[Any], list[tuple[Any, ...]], bool, bool]:
    """An atomic goal's arguments under ENV, for matching it against facts.

    Returns ``(args, bound, ground, simple)``: ``args`` is the goal with its
    variables dereferenced (lists walked), ``bound`` the index keys the bound
    arguments select, ``ground`` whether nothing is left unbound, ``simple``
    whether no argument is a list that still holds variables (such arguments
    need full matching rather than a comparison per position).
    """
    pred = goal[0]
    args: list[Any] = [pred]
    bound: list[tuple[Any, ...]] = []
    ground = True
    simple = True
    get = env.get
    for k in range(1, len(goal)):
        a = goal[k]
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
                if ta is str and a[:1] == "?":
                    ground = False
                    args.append(a)
                    continue
                if ta is tuple or ta is Dotted:
                    if not is_ground_term(a):
                        ground = False
                        simple = False
                        args.append(a)
                        continue
            bound.append((pred, k, a))
        elif ta is tuple or ta is Dotted:
            a = walk(a, env)
            if is_ground_term(a):
                bound.append((pred, k, a))
            else:
                ground = False
                simple = False
                if ta is tuple:
                    for j, e in enumerate(a):
                        te = type(e)
                        if te is not tuple and te is not Dotted and not (te is str and e[:1] == "?"):
                            bound.append((pred, k, j, e))
        else:
            bound.append((pred, k, a))
        args.append(a)
    return args, bound, ground, simple


def _simple_args(goal: tuple[Any, ...], env: Env) -> tuple[list[Any], bool] | None:
    """:func:`_prepare` for the plain-recursion search: ``(args, ground)``.

    None if some argument is a list that still holds variables (the general
    matcher handles that goal).  The index keys are not built here: a ground
    goal needs none, and :func:`_bound_keys` makes them for the others.
    """
    args: list[Any] = [goal[0]]
    ground = True
    get = env.get
    for k in range(1, len(goal)):
        a = goal[k]
        ta = type(a)
        if ta is str:
            if a[:1] == "?":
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
                elif (ta is tuple or ta is Dotted) and not is_ground_term(a):
                    return None
        elif ta is tuple or ta is Dotted:
            a = walk(a, env)
            if not is_ground_term(a):
                return None
        args.append(a)
    return args, ground


def _bound_keys(args: list[Any]) -> list[tuple[Any, ...]]:
    """The index keys of the bound arguments of a simple goal (as :func:`_prepare` gives)."""
    pred = args[0]
    return [(pred, k, args[k]) for k in range(1, len(args))
            if not (type(args[k]) is str and args[k][:1] == "?")]


def _bind_fact(args: list[Any], fact: tuple[Any, ...], n: int, env: Env, trail: list[str]) -> bool:
    """Match the simple goal ARGS against FACT, binding unbound variables.

    A failed match may leave bindings on TRAIL; the caller undoes them.
    """
    for k in range(1, n):
        a = args[k]
        f = fact[k]
        if type(a) is str and a[:1] == "?":
            v = env.get(a, _MISSING)
            if v is _MISSING:
                env[a] = f
                trail.append(a)
            elif not (v == f and type(v) is type(f)):
                return False
        elif not (a == f and type(a) is type(f)):
            return False
    return True


class _Cut:
    __slots__ = ("committed",)

    def __init__(self) -> None:
        self.committed = False


def to_goal_list(goals: Any) -> tuple[Any, ...]:
    """SHOP2 reads an expression either as one goal or as a list of goals."""
    if goals == () or type(goals) is not tuple:
        if goals == ():
            return ()
        raise PlanningError(f"not a logical expression: {format_term(goals)}")
    if type(goals[0]) is tuple:
        return goals
    return (goals,)


def goal_spec(goals: Any) -> tuple[Any, ...]:
    """What solving GOALS needs to know of its shape, worked out once per goal.

    ``(goals, goal list, variables, :first?, sort key, sort predicate, sorting?)``:
    a ``:first`` or ``:sort-by`` wrapper is taken off and the rest read as a
    goal list.  Raises :class:`PlanningError` for a goal that is not a list.
    """
    sort_key: Any = None
    sort_cmp: Any = None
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
                sort_cmp = goals[2]
                sought = goals[3]
    return (goals, to_goal_list(sought), goal_variables(sought), mode_first, sort_key, sort_cmp, sorting)


_ONCE = (None,)

_KEYWORDS = frozenset(
    ["AND", "OR", "NOT", "IMPLY", "FORALL", "EXISTS", "EVAL", "CALL", "ASSIGN", "ASSIGN*",
     "SETOF", "BAGOF", "ENFORCE", ":EXTERNAL"])


class Prover:
    """Satisfiers of goals against a state, with a domain's axioms."""

    def __init__(self, domain: Domain, state: State) -> None:
        self.domain = domain
        self.state = state
        self.axioms = domain.axioms
        self.functions = domain.functions
        self.inferences = 0
        #: ``inferences`` value at which the next deadline check is due; work other than
        #: inferences (long fact scans, evaluations) brings it closer.
        self._check_at = _NEVER
        self._deadline: float | None = None
        self._cancel: threading.Event | None = None
        self._rename_counter = 0
        self._spec_cache: dict[int, tuple[Any, ...]] = {}
        self._and_args: dict[int, tuple[Any, Any]] = {}

    # -- stopping cooperatively ---------------------------------------------------
    def set_deadline(self, deadline: float | None, cancel: threading.Event | None = None) -> None:
        """Stop proofs (raising :class:`DeadlineReached`) once ``time.monotonic()`` passes
        DEADLINE or CANCEL is set; both None: never."""
        self._deadline = deadline
        self._cancel = cancel
        self._check_at = _NEVER if deadline is None and cancel is None else self.inferences + CHECK_EVERY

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
    def find_satisfiers(self, goals: Any, env: Env | None = None, just_one: bool = False) -> list[Env]:
        """SHOP2's FIND-SATISFIERS: the list of binding maps, in SHOP2's order.

        GOALS may mention variables bound in ENV; the result binds the others.
        """
        if type(goals) is str and goals[:1] == "?" and env:
            goals = walk(goals, env)  # a precondition held in a variable
        cached = self._spec_cache.get(id(goals))
        if cached is None or cached[0] is not goals:
            cached = self._spec(goals)
        variables = cached[2]
        if env:
            variables = open_variables(variables, env)
        return self.satisfiers_of(cached, env, just_one, variables)

    def satisfiers_of(self, spec: tuple[Any, ...], env: Env | None, just_one: bool,
                      variables: list[str]) -> list[Env]:
        """:meth:`find_satisfiers` for a goal whose spec (see :func:`goal_spec`) and
        sought VARIABLES (those ENV leaves unbound) the caller already knows.

        The planner works these out once per operator and method branch, so a
        search node does not recompute them from the goal's structure.
        """
        if spec[6]:
            return self._sorted_satisfiers(spec, env, just_one, variables)
        return [dict(zip(variables, r)) for r in self.satisfier_rows(spec, env, just_one, variables)]

    def satisfier_rows(self, spec: tuple[Any, ...], env: Env | None, just_one: bool,
                       variables: list[str]) -> list[tuple[Any, ...]]:
        """:meth:`satisfiers_of` as value tuples, one value per VARIABLES entry."""
        if spec[6]:
            return [tuple([s[v] for v in variables])
                    for s in self._sorted_satisfiers(spec, env, just_one, variables)]
        return self._rows(spec[1], env, just_one or spec[3], variables)

    def _rows(self, glist: tuple[Any, ...], env: Env | None, just_one: bool,
              variables: list[str]) -> list[tuple[Any, ...]]:
        """The distinct values of VARIABLES over the solutions of GLIST, in SHOP2's order."""
        local: Env = dict(env) if env else {}
        results: list[tuple[Any, ...]] = []
        if just_one:
            if self._first(glist, 0, local, []):
                results.append(tuple([walk(v, local) for v in variables]))
        else:
            seen: set[tuple[Any, ...]] = set()

            def record() -> None:
                key = tuple([walk(v, local) for v in variables])
                if key not in seen:
                    seen.add(key)
                    results.append(key)

            self._every(glist, 0, local, [], record)
        return results

    def _sorted_satisfiers(self, spec: tuple[Any, ...], env: Env | None, just_one: bool,
                           variables: list[str]) -> list[Env]:
        """Satisfiers of a ``:sort-by`` goal, ordered by its key."""
        _g, glist, _all, mode_first, sort_key, sort_cmp, _sorting = spec
        out = [dict(zip(variables, r)) for r in self._rows(glist, env, just_one or mode_first, variables)]
        if out:
            if env:
                out_env = [{**env, **o} for o in out]
                order = self._sort(out_env, sort_key, sort_cmp)
                out = [{v: o[v] for v in variables} for o in order]
            else:
                out = self._sort(out, sort_key, sort_cmp)
        return out

    def solve_once(self, glist: tuple[Any, ...], env: Env) -> Env | None:
        """A copy of ENV extended by the first solution of GLIST, or None.

        The one-satisfier case of :meth:`satisfiers_of` without building the
        satisfier map: the caller reads the bindings it needs from the copy.
        """
        local = dict(env)
        if self._first(glist, 0, local, []):
            return local
        return None

    def _spec(self, goals: Any) -> tuple[Any, ...]:
        spec = goal_spec(goals)
        if len(self._spec_cache) > 200000:
            self._spec_cache.clear()
        self._spec_cache[id(goals)] = spec
        return spec

    def satisfiable(self, goals: Any) -> bool:
        return self._first(to_goal_list(goals), 0, {}, [])

    def eval(self, form: Any) -> Any:
        self._charge(1)
        return evaluate(form, self.functions)

    # -- sorting -----------------------------------------------------------------
    def _sort(self, sats: list[Env], key_expr: Any, cmp_expr: Any) -> list[Env]:
        keys = [self.eval(walk(key_expr, s)) for s in sats]
        if cmp_expr is None:
            pred: Callable[[Any, Any], bool] = lambda a, b: truthy(evaluate(("<", ("QUOTE", a), ("QUOTE", b))))
        else:
            fn = self.eval(cmp_expr)
            pred = make_predicate(fn, self.functions)

        def cmp(x: tuple[Any, Env], y: tuple[Any, Env]) -> int:
            if pred(x[0], y[0]):
                return -1
            if pred(y[0], x[0]):
                return 1
            return 0

        pairs = sorted(zip(keys, sats), key=functools.cmp_to_key(cmp))
        return [s for _, s in pairs]

    # -- the search without generators, for plain atoms ---------------------------------
    # Most goals are atoms of predicates without axioms.  For a goal list of
    # such atoms the two functions below do what iterating :meth:`solve` does
    # (same facts in the same order, same bindings, same inference count) by
    # plain recursion, which costs far less than a generator per goal; any
    # other goal is handed to :meth:`solve` for the rest of the list.

    def _first(self, goals: tuple[Any, ...], i: int, env: Env, trail: list[str]) -> bool:
        """Whether GOALS[i:] has a solution; if so ENV holds its bindings.

        The first solution of ``solve(goals, i, env, trail, True)``.  On
        failure every binding made is undone.
        """
        if i >= len(goals):
            return True
        goal = goals[i]
        if type(goal) is not tuple or not goal or type(goal[0]) is not str or goal[0] in _KEYWORDS:
            for _ in self.solve(goals, i, env, trail, True):
                return True
            return False
        pred = goal[0]
        self.inferences += 1
        if self.inferences >= self._check_at:
            self._checkpoint()
        prepared = None if self.axioms.get(pred) else _simple_args(goal, env)
        if prepared is None:
            for _ in self._conjunct(goal, goals, i, env, trail, True):
                return True
            return False
        args, ground = prepared
        if ground:
            d = self.state.by_pred.get(pred)
            return d is not None and tuple(args) in d and self._first(goals, i + 1, env, trail)
        bucket = self.state.candidates(pred, _bound_keys(args))
        if not bucket:
            return False
        self._check_at -= len(bucket) >> 5  # a long scan is work too
        n = len(goal)
        nxt = i + 1
        for fact in reversed(bucket):
            if len(fact) != n:
                continue
            mark = len(trail)
            if _bind_fact(args, fact, n, env, trail) and self._first(goals, nxt, env, trail):
                return True
            while len(trail) > mark:
                del env[trail.pop()]
        return False

    def _every(self, goals: tuple[Any, ...], i: int, env: Env, trail: list[str],
               emit: Callable[[], None]) -> None:
        """Call EMIT once per solution of GOALS[i:], with ENV holding its bindings.

        The solutions of ``solve(goals, i, env, trail, False)``, in its order.
        """
        if i >= len(goals):
            emit()
            return
        goal = goals[i]
        if type(goal) is not tuple or not goal or type(goal[0]) is not str or goal[0] in _KEYWORDS:
            for _ in self.solve(goals, i, env, trail, False):
                emit()
            return
        pred = goal[0]
        self.inferences += 1
        if self.inferences >= self._check_at:
            self._checkpoint()
        prepared = None if self.axioms.get(pred) else _simple_args(goal, env)
        if prepared is None:
            for _ in self._conjunct(goal, goals, i, env, trail, False):
                emit()
            return
        args, ground = prepared
        nxt = i + 1
        if ground:
            d = self.state.by_pred.get(pred)
            if d is not None and tuple(args) in d:
                self._every(goals, nxt, env, trail, emit)
            return
        bucket = self.state.candidates(pred, _bound_keys(args))
        if not bucket:
            return
        self._check_at -= len(bucket) >> 5
        n = len(goal)
        for fact in bucket:
            if len(fact) != n:
                continue
            mark = len(trail)
            if _bind_fact(args, fact, n, env, trail):
                self._every(goals, nxt, env, trail, emit)
            while len(trail) > mark:
                del env[trail.pop()]

    # -- the search ----------------------------------------------------------------
    def solve(self, goals: tuple[Any, ...], i: int, env: Env, trail: list[str], first: bool) -> Iterator[None]:
        """An iterator that advances once per solution of GOALS[i:], extending ENV."""
        if i >= len(goals):
            return iter(_ONCE)
        self.inferences += 1
        if self.inferences >= self._check_at:
            self._checkpoint()
        goal = goals[i]
        if type(goal) is not tuple and type(goal) is not _Cut:
            # SHOP2 reads the rest of a goal list that starts with a symbol as one goal
            return self.solve(goals[:i] + (tuple(goals[i:]),), i, env, trail, first)
        if type(goal) is _Cut:
            goal.committed = True
            return self.solve(goals, i + 1, env, trail, first)
        if goal == ():
            goal = ("AND",)
        head = goal[0]
        if type(head) is tuple:
            goal = ("AND",) + goal
            head = "AND"
        if head in _KEYWORDS:
            return self._keyword(head, goal, goals, i, env, trail, first)
        return self._conjunct(goal, goals, i, env, trail, first)

    def _conjunct(self, goal: tuple[Any, ...], goals: tuple[Any, ...], i: int, env: Env,
                  trail: list[str], first: bool) -> Iterator[None]:
        pred = goal[0]
        state = self.state
        n = len(goal)
        args, bound, ground, simple = _prepare(goal, env)
        nxt = i + 1
        if ground:
            # the goal itself is the only candidate, and it matches binding nothing
            d = state.by_pred.get(pred)
            if d is not None and tuple(args) in d:
                if nxt >= len(goals):
                    yield None
                else:
                    mark = len(trail)
                    yield from self.solve(goals, nxt, env, trail, first)
                    if len(trail) > mark:
                        _undo(env, trail, mark)
            axioms = self.axioms.get(pred)
            if axioms:
                wgoal = walk(goal, env)
                seq = axioms if first else reversed(axioms)
                for ax in seq:
                    yield from self._axiom(ax, wgoal, goals, nxt, env, trail, first)
            return
        bucket = state.candidates(pred, bound)
        last = nxt >= len(goals) and not self.axioms.get(pred)
        if bucket:
            self._check_at -= len(bucket) >> 5
            facts = reversed(bucket) if first else iter(bucket)
            if simple and last:
                for fact in facts:
                    if len(fact) != n:
                        continue
                    mark = len(trail)
                    ok = True
                    for k in range(1, n):
                        a = args[k]
                        if type(a) is str and a[:1] == "?":
                            v = env.get(a, _MISSING)
                            if v is _MISSING:
                                env[a] = fact[k]
                                trail.append(a)
                            elif not (v == fact[k] and type(v) is type(fact[k])):
                                ok = False
                                break
                        elif not (a == fact[k] and type(a) is type(fact[k])):
                            ok = False
                            break
                    if ok:
                        yield None
                    while len(trail) > mark:
                        del env[trail.pop()]
                return
            if simple:
                for fact in facts:
                    if len(fact) != n:
                        continue
                    mark = len(trail)
                    ok = True
                    for k in range(1, n):
                        a = args[k]
                        if type(a) is str and a[:1] == "?":
                            v = env.get(a, _MISSING)
                            if v is _MISSING:
                                env[a] = fact[k]
                                trail.append(a)
                            elif not (v == fact[k] and type(v) is type(fact[k])):
                                ok = False
                                break
                        elif not (a == fact[k] and type(a) is type(fact[k])):
                            ok = False
                            break
                    if ok:
                        yield from self.solve(goals, nxt, env, trail, first)
                    if len(trail) > mark:
                        _undo(env, trail, mark)
            else:
                for fact in facts:
                    if len(fact) != n:
                        continue
                    mark = len(trail)
                    ok = True
                    for k in range(1, n):
                        if not _match(args[k], fact[k], env, trail):
                            ok = False
                            break
                    if ok:
                        yield from self.solve(goals, nxt, env, trail, first)
                    if len(trail) > mark:
                        _undo(env, trail, mark)
        axioms = self.axioms.get(pred)
        if axioms:
            wgoal = walk(goal, env)
            seq = axioms if first else reversed(axioms)
            for ax in seq:
                yield from self._axiom(ax, wgoal, goals, nxt, env, trail, first)

    def _rename(self, ax: Axiom) -> tuple[Any, list[tuple[str, Any]]]:
        self._rename_counter += 1
        suffix = f"{FRESH_MARK}{self._rename_counter}"
        mapping = {v: v + suffix for v in ax.variables}
        return walk(ax.head, mapping), [(lab, walk(b, mapping)) for lab, b in ax.branches]

    def _axiom(self, ax: Axiom, goal: Any, goals: tuple[Any, ...], nxt: int, env: Env,
               trail: list[str], first: bool) -> Iterator[None]:
        if is_ground_term(goal):
            # The goal binds nothing, so the first branch whose body holds decides,
            # and the remaining goals are solved once (their answers would repeat).
            local: Env = {}
            ltrail: list[str] = []
            if not unify(ax.head, goal, local, ltrail):
                return
            for _label, body in ax.branches:
                if type(body) is tuple and body and body[0] == ":FIRST":
                    body = body[1:]
                holds = False
                for _ in self.solve((body,), 0, local, ltrail, True):
                    holds = True
                    break
                if holds:
                    yield from self.solve(goals, nxt, env, trail, first)
                    return
            return
        head, branches = self._rename(ax)
        mark = len(trail)
        if not unify(goal, head, env, trail):
            _undo(env, trail, mark)
            return
        rest = goals[nxt:]
        for _label, body in branches:
            sub_first = first
            if type(body) is tuple and body and body[0] == ":FIRST":
                body = body[1:]
                sub_first = True
            cut = _Cut()
            glist = (body, cut) + rest
            found = False
            if sub_first and not first:
                for _ in self.solve(glist, 0, env, trail, True):
                    found = True
                    yield None
                    break
            else:
                for _ in self.solve(glist, 0, env, trail, sub_first):
                    found = True
                    yield None
            if found or cut.committed:
                break
        _undo(env, trail, mark)

    def _bind_all(self, sat: Env, env: Env, trail: list[str]) -> bool:
        for var, val in sat.items():
            if not unify(var, val, env, trail):
                return False
        return True

    def _continue_with(self, sats: Any, goals: tuple[Any, ...], nxt: int, env: Env,
                       trail: list[str], first: bool) -> Iterator[None]:
        for sat in sats:
            mark = len(trail)
            if self._bind_all(sat, env, trail):
                yield from self.solve(goals, nxt, env, trail, first)
            _undo(env, trail, mark)

    def _lazy_all(self, goals: Any, env: Env | None = None) -> Iterator[Env]:
        """All-mode satisfiers, lazily (the state does not change meanwhile).

        GOALS may mention variables bound in ENV; the satisfiers bind the others.
        """
        cached = self._spec_cache.get(id(goals))
        if cached is None or cached[0] is not goals:
            cached = self._spec(goals)
        glist = cached[1]
        variables = cached[2]
        if env:
            local: Env = dict(env)
            variables = open_variables(variables, env)
        else:
            local = {}
        seen: set[tuple[Any, ...]] = set()
        for _ in self.solve(glist, 0, local, [], False):
            key = tuple([walk(v, local) for v in variables])
            if key not in seen:
                seen.add(key)
                yield dict(zip(variables, key))

    def _keyword(self, head: str, goal: tuple[Any, ...], goals: tuple[Any, ...], i: int,
                 env: Env, trail: list[str], first: bool) -> Iterator[None]:
        nxt = i + 1
        if head == "AND":
            if first:
                args = self._and_args.get(id(goal))
                if args is None or args[0] is not goal:
                    args = (goal, goal[1:])
                    self._and_args[id(goal)] = args
                yield from self._continue_with(self._lazy_all(args[1], env), goals, nxt, env, trail, True)
            else:
                args = self._and_args.get(id(goal))
                if args is None or args[0] is not goal:
                    args = (goal, goal[1:])
                    self._and_args[id(goal)] = args
                sats = self.find_satisfiers(args[1], env)
                yield from self._continue_with(reversed(sats), goals, nxt, env, trail, False)
            return
        if head == "NOT":
            if len(goal) != 2:
                raise PlanningError(f"Too many arguments provided to NOT: {format_term(goal)}")
            mark = len(trail)
            holds = self._first(goal[1:], 0, env, trail)
            while len(trail) > mark:
                del env[trail.pop()]
            if holds:
                return
            yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "OR":
            if first:
                for arg in goal[1:]:
                    yield from self._continue_with(self._lazy_all(arg, env), goals, nxt, env, trail, True)
            else:
                for arg in reversed(goal[1:]):
                    sats = self.find_satisfiers(walk(arg, env))
                    yield from self._continue_with(reversed(sats), goals, nxt, env, trail, False)
            return
        if head == "EVAL":
            if truthy(self.eval(walk(goal[1], env))):
                yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "CALL":
            if truthy(self.eval(walk(goal[1:], env))):
                yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "ASSIGN":
            var = _deref(goal[1], env)
            val = self.eval(walk(goal[2], env))
            if type(var) is str and var[:1] == "?":
                mark = len(trail)
                env[var] = val
                trail.append(var)
                yield from self.solve(goals, nxt, env, trail, first)
                _undo(env, trail, mark)
            elif truthy(evaluate(("EQUALP", ("QUOTE", walk(var, env)), ("QUOTE", val)))):
                yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "ASSIGN*":
            var = _deref(goal[1], env)
            vals = self.eval(walk(goal[2], env))
            seq = vals if first else tuple(reversed(vals))
            for val in seq:
                if type(var) is str and var[:1] == "?":
                    mark = len(trail)
                    env[var] = val
                    trail.append(var)
                    yield from self.solve(goals, nxt, env, trail, first)
                    _undo(env, trail, mark)
                elif lisp_equal(var, val):
                    yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "IMPLY":
            a = walk(goal[1], env)
            b = walk(goal[2], env)
            if not self.satisfiable(a) or self.satisfiable(b):
                yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "FORALL" or head == "EXISTS":
            conds = goal[3]
            cspec = self._spec_cache.get(id(conds))
            if cspec is None or cspec[0] is not conds:
                cspec = self._spec(conds)
            cglist = cspec[1]
            ok = head == "FORALL"
            for sat in self._lazy_all(goal[2], env):
                local = dict(env)
                local.update(sat)
                holds = False
                for _ in self.solve(cglist, 0, local, [], True):
                    holds = True
                    break
                if head == "FORALL" and not holds:
                    ok = False
                    break
                if head == "EXISTS" and holds:
                    ok = True
                    break
            if ok:
                yield from self.solve(goals, nxt, env, trail, first)
            return
        if head == "SETOF" or head == "BAGOF":
            var, bounds, outvar = goal[1], walk(goal[2], env), goal[3]
            raw = self.find_satisfiers((bounds,))
            if not raw:
                return
            vals = [walk(var, s) for s in raw]
            if head == "SETOF":
                kept: list[Any] = []
                for idx, v in enumerate(vals):
                    self._charge((len(vals) - idx) >> 5)
                    if v not in vals[idx + 1:]:
                        kept.append(v)
                vals = kept
            mark = len(trail)
            if unify(outvar, tuple(vals), env, trail):
                yield from self.solve(goals, nxt, env, trail, first)
            _undo(env, trail, mark)
            return
        raise ShopEvalError(f"logical keyword {head} is not supported")
