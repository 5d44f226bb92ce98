"""Preconditions compiled once into closures specialised on what is bound.

When the planner reduces a ground task by a head of distinct variables
(:mod:`shop.fastpath`), every parameter is bound to a ground value before the
precondition is tried, and every fact is ground.  So for each goal of the
precondition it is known in advance which of its variables are bound and
which the goal will bind: a goal ``(on ?x ?y)`` with ``?x`` a parameter is
"the facts in the index bucket ``(on 1 X)``, binding ``?y`` to their second
argument".  :func:`compile_goals` turns a goal list into a chain of such
steps once per precondition and mode, instead of working out the same shape
(:func:`shop.prover._prepare`, the index keys, the matching per position)
at every search node.

Specialised: atoms of predicates without axioms whose arguments are
variables, symbols, integers or one-level lists of those; ground atoms of
axiom predicates (a lookup, then each axiom's memoized proof); atoms of
axiom predicates that bind variables (the facts, then each axiom by the
general prover's proof of one axiom with the rest of the chain as its
continuation); ``not`` of any goal; ``forall`` and ``exists`` (their bounds
and conditions chains of their own).  At the first goal of any other kind
the chain hands the rest of the goal list, from that goal on, to the
general prover (``Prover._prove``) with the same continuation, so ``or``,
``eval``, ``call``, ``assign`` and the rest keep their one implementation.

The chain does what the general prover does, in the same order: facts
newest-first in one-satisfier mode and oldest-first in all-satisfiers mode,
the same smallest index bucket, the same comparisons (equal and of the same
type; a list compared element by element where the general prover matches
rather than compares), one inference per goal tried and the same charge
for long scans.  Bindings go straight into the environment without the
trail: a step removes the bindings it made when it has no more facts to
offer, and leaves them when the continuation stops the proof, as the
general prover does.  ``tests/shop/test_shop_compiled.py`` compares the two
on generated goals and facts, ``tests/shop/test_shop_fast_paths.py`` on
generated domains.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .eql import fact_key, same
from .terms import Term, is_ground, term_variables
from .unify import Env, Trail, undo, walk

if TYPE_CHECKING:
    from .prover import Prover

__all__ = ["Step", "compile_goals", "CHAIN_GOALS", "CHAIN_NESTING"]

Step = Callable[["Prover", Env, Trail, Callable[[], bool]], bool]
"""Solve what is left of a compiled goal list, calling the continuation at each solution."""

#: The most goals a chain does itself; the general prover goes on from the next.  Compiled, every step
#: of a chain nests a C call in the one before (the continuation), and the prover counts only its own
#: levels against the stack (:mod:`shop.stack`): this keeps what runs between two counted levels small.
CHAIN_GOALS = 32
#: How deep quantifiers nest in a chain: one nested deeper is left to the general prover (which
#: counts its levels); the compilation itself recurses along that nesting too.
CHAIN_NESTING = 2

#: Logical keywords: a goal headed by one of these is not a fact lookup.
_KEYWORDS = frozenset({"AND", "OR", "NOT", "IMPLY", "FORALL", "EXISTS", "EVAL", "CALL", "ASSIGN", "ASSIGN*",
                       "SETOF", "BAGOF", "ENFORCE", ":EXTERNAL"})

# kinds of argument positions
_CONST = 0  # a symbol or an integer
_BOUND = 1  # a variable bound (to a ground value) before the goal
_NEW = 2  # a variable the goal binds (its first occurrence)
_SAME = 3  # a later occurrence of a variable the goal binds
_TERM = 4  # a list with no variable open: its value under the bindings
_PATTERN = 5  # a list with variables the goal binds


def _is_var(a: Any) -> bool:
    return type(a) is str and a[:1] == "?"


def _leaf(a: Any, bound: set[str], new: list[str]) -> tuple[int, Any] | None:
    """The kind of a symbol, integer or variable (None for anything else)."""
    if type(a) is str:
        if a[:1] != "?":
            return (_CONST, a)
        if a in bound:
            return (_BOUND, a)
        if a in new:
            return (_SAME, a)
        new.append(a)
        return (_NEW, a)
    if type(a) is int:
        return (_CONST, a)
    return None


class _AtomShape:
    """What matching one atomic goal against facts needs, worked out once."""

    __slots__ = ("pred", "n", "args", "new", "simple", "ground", "axioms")

    def __init__(self, pred: str, n: int, args: list[tuple[int, Any]], new: list[str],
                 axioms: list[Any] | None = None) -> None:
        self.pred = pred
        self.n = n
        self.args = args  # per position 1..n-1: (kind, value); a _PATTERN's value is its element leaves
        self.new = new
        self.simple = all(kind != _PATTERN for kind, _x in args)
        self.ground = not new
        #: the predicate's axioms (then the goal is ground): tried after the facts
        self.axioms = axioms


def _shape(goal: tuple[Any, ...], bound: set[str], axioms: dict[str, Any]) -> _AtomShape | None:
    """GOAL's shape when it is a fact lookup that a chain can do, else None."""
    if not goal:
        return None
    pred = goal[0]
    if type(pred) is not str or pred[:1] == "?" or pred in _KEYWORDS:
        return None
    rules = axioms.get(pred)
    new: list[str] = []
    args: list[tuple[int, Any]] = []
    for a in goal[1:]:
        if type(a) is tuple:
            leaves: list[tuple[int, Any]] = []
            for e in a:
                leaf = _leaf(e, bound, new)
                if leaf is None:
                    return None
                leaves.append(leaf)
            if all(kind in (_CONST, _BOUND) for kind, _e in leaves):
                args.append((_TERM, a))
            else:
                args.append((_PATTERN, tuple(leaves)))
            continue
        leaf = _leaf(a, bound, new)
        if leaf is None:
            return None
        args.append(leaf)
    if rules and new and any(kind == _PATTERN for kind, _x in args):
        return None  # an axiom binding variables inside a list: the general prover's search
    return _AtomShape(pred, len(goal), args, new, rules or None)


def _same(x: Any, f: Any) -> bool:
    """What matching a ground value X against a fact's ground F decides: Lisp's EQUAL (see
    :mod:`shop.eql`), a symbol or an integer by ``==`` and type."""
    tx = type(x)
    if tx is str or tx is int:
        return bool(x == f) and type(f) is tx
    return same(x, f)


def _ground_bound_step(pred: str, names: list[str], nxt: Step) -> Step:
    """The ground lookup of an atom of one or two arguments, each a bound variable: the
    general ground step without the per-position loop (it runs for most ``not`` goals)."""
    if len(names) == 1:
        x0 = names[0]

        def ground_step1(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            p.inferences += 1
            if p.inferences >= p._check_at:
                p._checkpoint()
            facts = p.state.by_pred.get(pred)
            if facts is None:
                return False
            v = env[x0]
            wgoal = (pred, v)
            if (wgoal if type(v) is str or type(v) is int else fact_key(wgoal)) in facts:
                return nxt(p, env, trail, k)
            return False

        return ground_step1
    x0, x1 = names

    def ground_step2(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
        p.inferences += 1
        if p.inferences >= p._check_at:
            p._checkpoint()
        facts = p.state.by_pred.get(pred)
        if facts is None:
            return False
        v = env[x0]
        w = env[x1]
        wgoal = (pred, v, w)
        tv = type(v)
        tw = type(w)
        if (wgoal if (tv is str or tv is int) and (tw is str or tw is int) else fact_key(wgoal)) in facts:
            return nxt(p, env, trail, k)
        return False

    return ground_step2


def _atom_step(shape: _AtomShape, first: bool, nxt: Step) -> Step:
    """The step for a fact lookup (see :class:`_AtomShape`), followed by NXT."""
    pred = shape.pred
    n = shape.n
    simple = shape.simple
    if shape.ground:
        # nothing to bind: one lookup of the substituted goal, as the general prover does
        parts = [(kind == _BOUND, kind == _TERM, x) for kind, x in shape.args]
        flat = not any(term for _b, term, _x in parts)
        pairs = [(b, x) for b, _t, x in parts]
        names = [x for b, _t, x in parts if b]
        if len(names) == len(parts) and 1 <= len(names) <= 2 and shape.axioms is None:
            return _ground_bound_step(pred, names, nxt)

        def ground_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            p.inferences += 1
            if p.inferences >= p._check_at:
                p._checkpoint()
            facts = p.state.by_pred.get(pred)
            if facts is None:
                return False
            if flat:
                wgoal = (pred, *[env[x] if b else x for b, x in pairs])
            else:
                wgoal = (pred, *[env[x] if b else (walk(x, env) if t else x) for b, t, x in parts])
            if fact_key(wgoal) in facts:
                return nxt(p, env, trail, k)
            return False

        rules = shape.axioms
        if rules is None:
            return ground_step
        ordered = list(rules) if first else list(reversed(rules))

        def ground_axiom_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            # the facts, then each axiom in turn (the rest is solved again for each that holds)
            p.inferences += 1
            if p.inferences >= p._check_at:
                p._checkpoint()
            if flat:
                wgoal = (pred, *[env[x] if b else x for b, x in pairs])
            else:
                wgoal = (pred, *[env[x] if b else (walk(x, env) if t else x) for b, t, x in parts])
            facts = p.state.by_pred.get(pred)
            if facts is not None and fact_key(wgoal) in facts and nxt(p, env, trail, k):
                return True
            for ax in ordered:  # noqa: SIM110 - a loop costs less than any() over a generator
                if p.ground_holds(ax, wgoal) and nxt(p, env, trail, k):
                    return True
            return False

        return ground_axiom_step

    # per position of the fact: values to compare (constants, bound variables, bound lists),
    # variables to bind, later occurrences to compare with the first, list patterns
    const_checks: list[tuple[int, Any]] = []
    bound_checks: list[tuple[int, str]] = []
    term_checks: list[tuple[int, Any]] = []
    binds: list[tuple[int, str]] = []
    sames: list[tuple[int, str]] = []
    patterns: list[tuple[int, Any]] = []
    keys_const: list[tuple[Any, ...]] = []  # index keys known in advance
    keys_bound: list[tuple[int, int, str]] = []  # (position, element or -1, variable) of keys from bindings
    for pos, (kind, x) in enumerate(shape.args, start=1):
        if kind == _CONST:
            const_checks.append((pos, x))
            keys_const.append((pred, pos, x))
        elif kind == _BOUND:
            bound_checks.append((pos, x))
            keys_bound.append((pos, -1, x))
        elif kind == _TERM:
            term_checks.append((pos, x))
        elif kind == _NEW:
            binds.append((pos, x))
        elif kind == _SAME:
            sames.append((pos, x))
        else:
            patterns.append((pos, x))
            for j, (ekind, e) in enumerate(x):
                if ekind == _CONST:
                    keys_const.append((pred, pos, j, e))
                elif ekind == _BOUND:
                    keys_bound.append((pos, j, e))
    new = shape.new
    plain = not term_checks and not sames and not patterns and simple

    one_key = len(keys_const) + len(keys_bound) == 1 and not term_checks
    if one_key and keys_const:
        fixed_key = keys_const[0]
    else:
        fixed_key = None

    def bucket_of(p: Prover, env: Env) -> Any:
        state = p.state
        if fixed_key is not None:
            b = state.index.get(fixed_key)
            return b if b and pred in state.by_pred else None
        if one_key:
            pos, j, v = keys_bound[0]
            val = env[v]
            if j < 0:
                key: tuple[Any, ...] = (pred, pos, val)
            elif type(val) is tuple:
                return state.by_pred.get(pred)
            else:
                key = (pred, pos, j, val)
            b = state.index.get(key)
            return b if b and pred in state.by_pred else None
        if not keys_const and not keys_bound and not term_checks:
            return state.by_pred.get(pred)
        # State.candidates over the goal's index keys under ENV (the general prover's), without
        # the list: the first smallest bucket, None if one is missing or empty (which of equal
        # buckets is taken does not matter: every bucket lists its facts in the same order)
        best = state.by_pred.get(pred)
        if best is None:
            return None
        index = state.index
        for key in keys_const:
            b = index.get(key)
            if not b:
                return None
            if len(b) < len(best):
                best = b
        for pos, j, v in keys_bound:
            val = env[v]
            if j < 0:
                b = index.get((pred, pos, val))
            elif type(val) is tuple:
                continue
            else:
                b = index.get((pred, pos, j, val))
            if not b:
                return None
            if len(b) < len(best):
                best = b
        for pos, x in term_checks:
            b = index.get((pred, pos, walk(x, env)))
            if not b:
                return None
            if len(b) < len(best):
                best = b
        return best

    if plain and one_key and keys_bound and keys_bound[0][1] < 0 and not const_checks and len(bound_checks) == 1:
        # the common lookup: one bound variable selects the bucket, the rest is bound
        kp, _j, kv = keys_bound[0]

        def plain_key_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            p.inferences += 1
            if p.inferences >= p._check_at:
                p._checkpoint()
            x = env[kv]
            bucket = p.state.index.get((pred, kp, x))
            if not bucket:  # (a fact in a bucket is a fact of its predicate)
                return False
            p._check_at -= len(bucket) >> 5  # a long scan is work too
            tx = type(x)
            atomic = tx is str or tx is int
            for fact in (reversed(bucket.values()) if first else bucket.values()):
                if len(fact) != n:
                    continue
                f = fact[kp]
                if f == x and type(f) is tx and (atomic or same(f, x)):
                    for pos, v in binds:
                        env[v] = fact[pos]
                    if nxt(p, env, trail, k):
                        return True
            for v in new:
                env.pop(v, None)
            return False

        return plain_key_step

    if plain:
        def plain_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            p.inferences += 1
            if p.inferences >= p._check_at:
                p._checkpoint()
            bucket = bucket_of(p, env)
            if not bucket:
                return False
            p._check_at -= len(bucket) >> 5  # a long scan is work too
            checks = const_checks + [(pos, env[v]) for pos, v in bound_checks] if bound_checks else const_checks
            for fact in (reversed(bucket.values()) if first else bucket.values()):
                if len(fact) != n:
                    continue
                for pos, x in checks:
                    f = fact[pos]
                    if not (f == x and type(f) is type(x) and (type(x) is str or type(x) is int or same(f, x))):
                        break
                else:
                    for pos, v in binds:
                        env[v] = fact[pos]
                    if nxt(p, env, trail, k):
                        return True
            for v in new:
                env.pop(v, None)
            return False

        return plain_step

    if (len(patterns) == 1 and not term_checks and not sames and not binds
            and all(ekind != _SAME for ekind, _e in patterns[0][1])):
        return _pattern_step(shape, first, nxt, bucket_of, const_checks, bound_checks, patterns[0])

    ops = [(pos, kind, x) for pos, (kind, x) in enumerate(shape.args, start=1)]

    def matches(fact: tuple[Any, ...], env: Env, terms: dict[int, Any]) -> bool:
        """Whether FACT matches the goal, position by position as the general prover matches;
        binds the goal's new variables in ENV on the way (the caller removes them at the end)."""
        for pos, kind, x in ops:
            f = fact[pos]
            if kind == _CONST:
                if not (f == x and type(f) is type(x)):
                    return False
            elif kind == _NEW:
                env[x] = f
            elif kind == _SAME:  # compared with the value bound earlier in this goal
                v = env[x]
                if not (f == v and type(f) is type(v) and (type(v) is str or type(v) is int or same(f, v))):
                    return False
            elif kind == _PATTERN:
                if type(f) is not tuple or len(f) != len(x):
                    return False
                for (ekind, e), fe in zip(x, f):
                    if ekind == _CONST:
                        if not (fe == e and type(fe) is type(e)):
                            return False
                    elif ekind == _NEW:
                        env[e] = fe
                    elif ekind == _SAME:
                        v = env[e]
                        if not (fe == v and type(fe) is type(v) and (type(v) is str or type(v) is int
                                                                   or same(fe, v))):
                            return False
                    elif not _same(env[e], fe):
                        return False
            else:  # a bound variable or list: its value
                v = env[x] if kind == _BOUND else terms[pos]
                if simple:
                    if not (f == v and type(f) is type(v) and (type(v) is str or type(v) is int or same(f, v))):
                        return False
                elif not _same(v, f):
                    return False
        return True

    def general_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
        p.inferences += 1
        if p.inferences >= p._check_at:
            p._checkpoint()
        bucket = bucket_of(p, env)
        if not bucket:
            return False
        p._check_at -= len(bucket) >> 5
        terms = {pos: walk(x, env) for pos, x in term_checks} if term_checks else {}
        for fact in (reversed(bucket.values()) if first else bucket.values()):
            if len(fact) != n:
                continue
            if matches(fact, env, terms) and nxt(p, env, trail, k):
                return True
        for v in new:
            env.pop(v, None)
        return False

    return general_step


def _pattern_step(shape: _AtomShape, first: bool, nxt: Step, bucket_of: Callable[[Prover, Env], Any],
                  const_checks: list[tuple[int, Any]], bound_checks: list[tuple[int, str]],
                  pattern: tuple[int, Any]) -> Step:
    """The common goal with one list pattern, as ``(goal (on ?x ?y))``: the other arguments
    compared, the list's elements compared or bound (what the general matching decides)."""
    n = shape.n
    new = shape.new
    ppos, leaves = pattern
    width = len(leaves)
    pconst = [(j, e) for j, (ekind, e) in enumerate(leaves) if ekind == _CONST]
    pbound = [(j, e) for j, (ekind, e) in enumerate(leaves) if ekind == _BOUND]
    pnew = [(j, e) for j, (ekind, e) in enumerate(leaves) if ekind == _NEW]

    def pattern_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
        p.inferences += 1
        if p.inferences >= p._check_at:
            p._checkpoint()
        bucket = bucket_of(p, env)
        if not bucket:
            return False
        p._check_at -= len(bucket) >> 5
        checks = const_checks + [(pos, env[v]) for pos, v in bound_checks] if bound_checks else const_checks
        pchecks = pconst + [(j, env[v]) for j, v in pbound] if pbound else pconst
        for fact in (reversed(bucket.values()) if first else bucket.values()):
            if len(fact) != n:
                continue
            f = fact[ppos]
            if type(f) is not tuple or len(f) != width:
                continue
            if checks:
                held = True
                for pos, x in checks:
                    if not _same(x, fact[pos]):
                        held = False
                        break
                if not held:
                    continue
            for j, x in pchecks:
                fe = f[j]
                tx = type(x)
                if not (fe == x and type(fe) is tx and (tx is str or tx is int or same(x, fe))):
                    break
            else:
                for j, v in pnew:
                    env[v] = f[j]
                if nxt(p, env, trail, k):
                    return True
        for v in new:
            env.pop(v, None)
        return False

    return pattern_step


def _stop_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
    return True


def _end_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
    return k()


def _not_step(goal: tuple[Any, ...], bound: set[str], axioms: dict[str, Any], nxt: Step) -> Step:
    """``(not G)``: G proved once (in one-satisfier mode), its bindings dropped."""
    inner_goal = goal[1]
    shape = _shape(inner_goal, bound, axioms) if type(inner_goal) is tuple else None
    if shape is not None and not (shape.axioms and shape.new):
        inner = _atom_step(shape, True, _stop_step)
        new = shape.new

        def not_atom(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            p.inferences += 1
            if p.inferences >= p._check_at:
                p._checkpoint()
            if inner(p, env, trail, k):
                for v in new:
                    env.pop(v, None)
                return False
            return nxt(p, env, trail, k)

        return not_atom
    sub = goal[1:]

    def not_general(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
        p.inferences += 1
        if p.inferences >= p._check_at:
            p._checkpoint()
        mark = len(trail)
        holds = p._prove(sub, 0, env, trail, True, _stop)
        undo(env, trail, mark)
        return not holds and nxt(p, env, trail, k)

    return not_general


def _stop() -> bool:
    return True


_MISSING: Any = object()


def _axiom_goal_step(shape: _AtomShape, first: bool, nxt: Step, goals: tuple[Term, ...], at: int) -> Step:
    """An atom of a predicate with axioms that binds variables (its bound positions known):
    the facts as a fact lookup does, then each axiom by the general prover's own proof of
    one axiom (``Prover._axiom``: its table or its search, in the mode's order), with NXT as
    the continuation.  At each solution the goal's new variables are set to their values in
    ENV itself for NXT (the search bound them through its renamed head), and put back as
    they were before the search goes on.  A solution that leaves one of them open or bound
    to a list with a variable is handed to the general prover for GOALS[at + 1:] instead, as
    the general prover would go on with it; so is, in all-satisfiers mode, an axiom with a
    ``:first`` branch (see below)."""
    facts = _atom_step(_AtomShape(shape.pred, shape.n, shape.args, shape.new, None), first, nxt)
    rules = shape.axioms
    assert rules is not None
    # in all-satisfiers mode a ``:first`` branch offers the first solution of its body *and
    # the goals after it* (only one of them all): that axiom is proved with GOALS[at + 1:]
    # by the general prover
    ordered = [(ax, not first and any(type(b) is tuple and b and b[0] == ":FIRST" for _l, b in ax.branches))
               for ax in (rules if first else reversed(rules))]
    pred = shape.pred
    parts = [(kind == _BOUND, kind == _TERM, x) for kind, x in shape.args]
    new = shape.new
    rest = at + 1

    def axiom_goal_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
        if facts(p, env, trail, k):  # counts the goal's inference
            return True
        wgoal = (pred, *[env[x] if b else (walk(x, env) if t else x) for b, t, x in parts])

        def solution() -> bool:
            vals = [walk(v, env) for v in new]
            for val in vals:
                if not is_ground(val):
                    return p._prove(goals, rest, env, trail, first, k)
            olds = [env.get(v, _MISSING) for v in new]
            for v, val in zip(new, vals):
                env[v] = val
            if nxt(p, env, trail, k):
                return True
            for v, old in zip(new, olds):
                if old is _MISSING:
                    del env[v]
                else:
                    env[v] = old
            return False

        for ax, whole in ordered:
            if whole:
                if p._axiom(ax, wgoal, goals, rest, env, trail, first, k):
                    return True
            elif p._axiom(ax, wgoal, (), 0, env, trail, first, solution):
                return True
        return False

    return axiom_goal_step


def _quantifier_maker(goal: tuple[Any, ...], bound: set[str], axioms: dict[str, Any], nesting: int
                      ) -> Callable[[Step], Step] | None:
    """``(forall VARS BOUNDS CONDITIONS)`` and ``(exists ...)`` as ``Prover._quantifier`` proves
    them: each distinct satisfier of BOUNDS (all-satisfiers order) as it is found, CONDITIONS
    proved once under it and its bindings dropped, until one decides.  BOUNDS and CONDITIONS
    are chains of their own (CONDITIONS compiled for BOUNDS' variables bound too); None when
    either is a ``:first`` or ``:sort-by`` expression, or when the quantifier is nested in
    :data:`CHAIN_NESTING` others already (left to the general prover)."""
    from .prover import goal_spec

    if nesting >= CHAIN_NESTING:
        return None
    bspec = goal_spec(goal[2])
    cspec = goal_spec(goal[3])
    if bspec.first or bspec.sorting or cspec.first or cspec.sorting:
        return None
    return lambda nxt: _quantifier_step(goal, bound, axioms, nxt, nesting + 1)


def _quantifier_step(goal: tuple[Any, ...], bound: set[str], axioms: dict[str, Any], nxt: Step,
                     nesting: int) -> Step:
    """The step of a quantifier that :func:`_quantifier_maker` accepted."""
    from .prover import goal_spec

    bspec = goal_spec(goal[2])
    cspec = goal_spec(goal[3])
    every = goal[0] == "FORALL"
    variables = [v for v in bspec.variables if v not in bound]
    bstep = compile_goals(bspec.goal_list, bound, False, axioms, nesting)[0]
    cbound = bound | set(variables)
    cstep = compile_goals(cspec.goal_list, cbound, True, axioms, nesting)[0]
    bnew = [v for v in term_variables(bspec.goal_list) if v not in bound]
    cnew = [v for v in term_variables(cspec.goal_list) if v not in cbound]
    cgoals = cspec.goal_list

    def quantifier_step(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
        p.inferences += 1
        if p.inferences >= p._check_at:
            p._checkpoint()
        verdict = every
        seen: set[object] = set()

        def found() -> bool:
            nonlocal verdict
            row = tuple([walk(v, env) for v in variables])
            key = fact_key(row)
            if key in seen:
                return False
            seen.add(key)
            if all(is_ground(x) for x in row):
                olds = [env.get(v, _MISSING) for v in variables]
                for v, x in zip(variables, row):
                    env[v] = x
                mark = len(trail)
                holds = cstep(p, env, trail, _stop)
                if len(trail) > mark:
                    undo(env, trail, mark)
                for v in cnew:
                    env.pop(v, None)
                for v, old in zip(variables, olds):
                    if old is _MISSING:
                        del env[v]
                    else:
                        env[v] = old
            else:
                local = dict(env)
                local.update({v: x for v, x in zip(variables, row) if x is not v})
                holds = p._prove(cgoals, 0, local, [], True, _stop)
            if holds != every:
                verdict = holds
                return True
            return False

        mark0 = len(trail)
        if bstep(p, env, trail, found):
            undo(env, trail, mark0)
            for v in bnew:
                env.pop(v, None)
        return verdict and nxt(p, env, trail, k)

    return quantifier_step


def _not_maker(goal: tuple[Any, ...], bound: set[str], axioms: dict[str, Any]) -> Callable[[Step], Step]:
    return lambda nxt: _not_step(goal, bound, axioms, nxt)


def _atom_maker(shape: _AtomShape, first: bool) -> Callable[[Step], Step]:
    return lambda nxt: _atom_step(shape, first, nxt)


def _axiom_goal_maker(shape: _AtomShape, first: bool, goals: tuple[Term, ...], at: int
                      ) -> Callable[[Step], Step]:
    return lambda nxt: _axiom_goal_step(shape, first, nxt, goals, at)


def compile_goals(goals: tuple[Term, ...], bound: set[str], first: bool, axioms: dict[str, Any],
                  nesting: int = 0) -> tuple[Step, set[str]]:
    """The chain of steps solving GOALS when the variables BOUND are bound to ground values
    (and no other variable of GOALS is bound), in SHOP2's one-satisfier order if FIRST else
    its all-satisfiers order; with the variables surely bound to ground values when the
    chain reaches its continuation (the others are read through the bindings).  NESTING: how many
    quantifiers the goals are nested in; past :data:`CHAIN_GOALS` goals the general prover goes on."""
    bound = set(bound)
    makers: list[Callable[[Step], Step]] = []
    stop_at = len(goals)
    surely: set[str] | None = None  # fixed at the first goal whose solutions may reach the general prover
    for i, goal in enumerate(goals):
        if type(goal) is not tuple or not goal or i >= CHAIN_GOALS:
            stop_at = i
            break
        head = goal[0]
        if head == "NOT" and len(goal) == 2:
            makers.append(_not_maker(goal, set(bound), axioms))
            continue
        if (head == "FORALL" or head == "EXISTS") and len(goal) == 4:
            quantifier = _quantifier_maker(goal, set(bound), axioms, nesting)
            if quantifier is None:
                stop_at = i
                break
            makers.append(quantifier)
            continue
        shape = _shape(goal, bound, axioms)
        if shape is None:
            stop_at = i
            break
        if shape.axioms and shape.new:
            if surely is None:
                surely = set(bound)
            makers.append(_axiom_goal_maker(shape, first, goals, i))
        else:
            makers.append(_atom_maker(shape, first))
        bound.update(shape.new)
    if stop_at < len(goals):
        rest_at = stop_at

        def tail(p: Prover, env: Env, trail: Trail, k: Callable[[], bool]) -> bool:
            return p._prove(goals, rest_at, env, trail, first, k)

        step: Step = tail
    else:
        step = _end_step
    if surely is None:
        surely = set(bound)  # what the general prover binds after them is read through the bindings
    for make in reversed(makers):
        step = make(step)
    return step, surely


_CHAINS: dict[int, dict[tuple[int, bool], tuple[Any, Step, bool]]] = {}


def chains_for(domain: object) -> dict[tuple[int, bool], tuple[Any, Step, bool]]:
    """The chains compiled for DOMAIN's preconditions, by (id of the goal spec, mode): kept
    per domain (which predicates have axioms is the domain's) while the domain lives, so a
    domain planned with many times compiles each precondition once."""
    key = id(domain)
    chains = _CHAINS.get(key)
    if chains is None:
        chains = _CHAINS[key] = {}
        weakref.finalize(domain, _CHAINS.pop, key, None)
    return chains


_AXIOM_CHAINS: dict[int, dict[int, tuple[Any, Any]]] = {}


def axiom_chains_for(domain: object) -> dict[int, tuple[Any, Any]]:
    """The compiled branches of DOMAIN's axioms, by id of the axiom (see :func:`chains_for`)."""
    key = id(domain)
    chains = _AXIOM_CHAINS.get(key)
    if chains is None:
        chains = _AXIOM_CHAINS[key] = {}
        weakref.finalize(domain, _AXIOM_CHAINS.pop, key, None)
    return chains


_TABLE_CHAINS: dict[int, dict[tuple[int, tuple[bool, ...]], tuple[Any, Any]]] = {}


def table_chains_for(domain: object) -> dict[tuple[int, tuple[bool, ...]], tuple[Any, Any]]:
    """The compiled branches of DOMAIN's axioms for tabling a goal, by (id of the axiom, which
    of the goal's arguments are variables), see :func:`chains_for`."""
    key = id(domain)
    chains = _TABLE_CHAINS.get(key)
    if chains is None:
        chains = _TABLE_CHAINS[key] = {}
        weakref.finalize(domain, _TABLE_CHAINS.pop, key, None)
    return chains
