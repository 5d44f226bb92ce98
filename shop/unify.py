"""Bindings: substituting, unifying and matching terms under an environment.

An environment maps variable names to terms; a bound variable's value may be
another variable, so values are followed (``deref``) until an unbound
variable or a non-variable is reached.  Every binding made during a proof is
pushed on a trail, so that backtracking undoes exactly the bindings made
since a mark.  There is no occurs check in matching against ground facts
(a ground fact holds no variable); :func:`unify` has one.

Constants are compared as Lisp's EQUAL compares them (SHOP2's unifier does):
of the same type and value, lists element by element (see :mod:`shop.eql`).
Python's ``==`` does that for symbols and integers, which is what terms
mostly hold; anything else equal by ``==`` is checked again by
:func:`~shop.eql.same`.
"""

from __future__ import annotations

from typing import Any, Final, overload

from .eql import same
from .terms import _KNOWN, _KNOWN_MIN, Atom, Dotted, SingleFloat, Term, is_ground, note_ground, term_variables

__all__ = ["Env", "Trail", "walk", "deref", "unify", "match", "undo", "open_variables", "ground"]

Env = dict[str, Term]
Trail = list[str]
_MISSING: Final[Any] = object()


_KNOWN_GROUND: Final = _KNOWN
""":mod:`shop.terms`' long lists already found ground or not, by identity (one table for both)."""
_LONG: Final[int] = _KNOWN_MIN
"""The length from which a list is in that table (a C constant here, not a name looked up)."""


def ground(x: Term) -> bool:
    """:func:`~shop.terms.is_ground`, compiled: the planner asks it of every task, step and
    substituted network.  Nested lists are scanned from a list of pending ones, not by
    recursion (compiled recursion has no depth limit); a long list is looked up in, and a
    long list's verdict left to, :mod:`shop.terms`' table by identity."""
    if type(x) is str:
        sym: str = x
        return not sym.startswith("?")
    if type(x) is not tuple:
        return type(x) is not Dotted or is_ground(x)
    # (typed locals: mypyc then iterates the tuple and tests the symbols natively)
    t: tuple[Any, ...] = x
    pending: list[tuple[Any, ...]] | None = None
    while True:
        if len(t) >= _LONG:
            hit = _KNOWN_GROUND.get(id(t))
            if hit is None or hit[0] is not t:
                if not is_ground(t):  # (which remembers it)
                    return False
            elif not hit[1]:
                return False
        else:
            for e in t:
                if type(e) is str:
                    name: str = e
                    if name.startswith("?"):
                        return False
                elif type(e) is tuple:
                    sub: tuple[Any, ...] = e
                    if pending is None:
                        pending = [sub]
                    else:
                        pending.append(sub)
                elif type(e) is Dotted and not is_ground(e):
                    return False
        if not pending:
            return True
        t = pending.pop()


@overload
def walk(t: tuple[Term, ...], env: Env) -> tuple[Term, ...]: ...
@overload
def walk(t: Term, env: Env) -> Term: ...


def walk(t: Term, env: Env) -> Term:
    """T with every bound variable replaced by its value, recursively.

    Symbols and numbers inside a list are handled in the loop rather than by
    a recursive call: they are most of what a term holds, and a call per
    element was the planner's largest single cost.
    """
    x: Any = t
    tt = type(x)
    if tt is str:
        if x[:1] == "?":
            v = env.get(x, _MISSING)
            if v is _MISSING:
                return x
            if type(v) is tuple and ground(v):
                return v  # a ground list is its own substitution
            return walk(v, env)
        return x
    if tt is tuple:
        out = []
        for e in x:
            te = type(e)
            if te is str:
                if e[:1] == "?":
                    ev: Any = env.get(e, _MISSING)
                    if ev is not _MISSING:
                        tv = type(ev)
                        if tv is tuple:
                            # a ground list is its own substitution: kept, not copied
                            e = ev if ground(ev) else walk(ev, env)
                        elif tv is Dotted or (tv is str and ev[:1] == "?"):
                            e = walk(ev, env)
                        else:
                            e = ev  # a constant: walking it would return it unchanged
            elif te is tuple or te is Dotted:
                e = walk(e, env)
            out.append(e)
        return tuple(out)
    if tt is Dotted:
        items = tuple([walk(e, env) for e in x.items])
        tail = walk(x.tail, env)
        if type(tail) is tuple:
            whole = items + tail
            if len(whole) >= 16 and is_ground(tail) and is_ground(items):
                note_ground(whole)  # a list grown one item at a time is not scanned again each time
            return whole
        if type(tail) is Dotted:
            return Dotted(items + tail.items, tail.tail)
        return Dotted(items, tail)
    return t


def deref(t: Term, env: Env) -> Term:
    """T's value under ENV, one level deep: bound variables are followed, lists are not entered."""
    x: Any = t
    while type(x) is str and x[:1] == "?":
        v = env.get(x, _MISSING)
        if v is _MISSING:
            return x
        x = v
    return x


def _occurs(var: str, t: Term, env: Env) -> bool:
    x: Any = deref(t, env)
    if x == var:
        return True
    if type(x) is tuple:
        return any(_occurs(var, e, env) for e in x)
    if type(x) is Dotted:
        return any(_occurs(var, e, env) for e in x.items) or _occurs(var, x.tail, env)
    return False


def _rest(d: Dotted, n: int) -> Term:
    """The part of dotted list D after its first N items."""
    if len(d.items) == n:
        return d.tail
    return Dotted(d.items[n:], d.tail)


def unify(a: Term, b: Term, env: Env, trail: Trail) -> bool:
    """Unify A and B, extending ENV (and TRAIL, for undo).  A failed unification
    may leave bindings on TRAIL; the caller undoes them."""
    x: Any = deref(a, env)
    y: Any = deref(b, env)
    tx, ty = type(x), type(y)
    if tx is str and x[:1] == "?":
        if x == y:
            return True
        if _occurs(x, y, env):
            return False
        env[x] = y
        trail.append(x)
        return True
    if ty is str and y[:1] == "?":
        if _occurs(y, x, env):
            return False
        env[y] = x
        trail.append(y)
        return True
    if tx is tuple and ty is tuple:
        if len(x) != len(y):
            return False
        for p, q in zip(x, y):  # noqa: SIM110 - a loop costs less than all() over a generator
            if not unify(p, q, env, trail):
                return False
        return True
    if tx is Dotted or ty is Dotted:
        if tx is Dotted and ty is Dotted:
            n = min(len(x.items), len(y.items))
            if not all(unify(p, q, env, trail) for p, q in zip(x.items[:n], y.items[:n])):
                return False
            return unify(_rest(x, n), _rest(y, n), env, trail)
        d, other = (x, y) if tx is Dotted else (y, x)
        if type(other) is not tuple or len(other) < len(d.items):
            return False
        for p, q in zip(d.items, other):  # noqa: SIM110 - as above
            if not unify(p, q, env, trail):
                return False
        return unify(d.tail, other[len(d.items):], env, trail)
    if tx is not ty:
        return False
    if tx is float or tx is SingleFloat:
        return same(x, y)  # -0.0 is not 0.0
    return bool(x == y)


def match(pattern: Term, value: Term, env: Env, trail: Trail) -> bool:
    """Match PATTERN against the ground VALUE (a fact's argument, a ground task), extending ENV and TRAIL.

    What :func:`unify` would do, without occurs checks: a ground value holds no variable.
    """
    p: Any = pattern
    tp = type(p)
    if tp is str:
        if p[:1] == "?":
            b = env.get(p, _MISSING)
            if b is _MISSING:
                env[p] = value
                trail.append(p)
                return True
            if b == value and type(b) is type(value) and (type(b) is str or type(b) is int or same(b, value)):
                return True
            return unify(b, value, env, trail)
        return p == value and type(value) is str
    if tp is tuple:
        if type(value) is not tuple or len(value) != len(p):
            return False
        for a, v in zip(p, value):  # noqa: SIM110 - a loop costs less than all() over a generator
            if not match(a, v, env, trail):
                return False
        return True
    if tp is Dotted:
        if type(value) is not tuple:
            return unify(p, value, env, trail)
        # what unify does with a dotted pattern and a list, without its occurs
        # checks (VALUE is ground): the items pairwise, the tail against the rest
        items = p.items
        n = len(items)
        if len(value) < n:
            return False
        for a, v in zip(items, value):  # noqa: SIM110 - as above
            if not match(a, v, env, trail):
                return False
        rest = value[n:]
        note_ground(rest)  # a part of a ground value: walking or testing it again is not needed
        return match(p.tail, rest, env, trail)
    return p == value and tp is type(value) and (tp is int or same(p, value))


def bind_fact(args: list[Term], fact: Atom, env: Env, trail: Trail) -> bool:
    """Match a goal's arguments ARGS (each a variable or ground) against FACT of the same length.

    The common case of :func:`match`, written out: one comparison or binding per position
    (a value other than a symbol or an integer, equal by ``==``, compared again by EQUAL).
    """
    for k in range(1, len(fact)):
        a: Any = args[k]
        f = fact[k]
        ta = type(a)
        if ta is str:
            if a[:1] == "?":
                v = env.get(a, _MISSING)
                if v is _MISSING:
                    env[a] = f
                    trail.append(a)
                elif not (v == f and type(v) is type(f) and (type(v) is str or type(v) is int or same(v, f))):
                    return False
            elif not (a == f and type(f) is str):
                return False
        elif not (a == f and ta is type(f) and (ta is int or same(a, f))):
            return False
    return True


def undo(env: Env, trail: Trail, mark: int) -> None:
    """Unbind the variables bound since TRAIL had MARK entries."""
    while len(trail) > mark:
        del env[trail.pop()]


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
        d: Any = deref(v, env)
        td = type(d)
        if td is str:
            if d[:1] == "?" and d not in out:
                out.append(d)
        elif (td is tuple or td is Dotted) and not is_ground(d):
            for w in term_variables(walk(d, env)):
                if w not in out:
                    out.append(w)
    return out
