"""Conses and lists: accessors, constructors, mapping, membership, sets, alists."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..errors import LispRuntimeError
from ..fuel import POLL_MASK, WALK_MASK, poll, spend
from ..runtime import Runtime
from ..values import NIL, Cons, T, lisp_list
from .common import index_arg, items_of, key_of, keywords, test_of, truthy, type_error
from .equality import eql
from .registry import builtin

__all__ = ["car", "cdr", "set_car", "set_cdr", "nth", "set_nth", "nthcdr"]


def _is_nil(x: Any) -> bool:
    return x == () and type(x) is tuple


def car(x: Any) -> Any:
    if type(x) is Cons:
        return x.car
    if _is_nil(x):
        return NIL
    raise type_error("car", "a list", x)


def cdr(x: Any) -> Any:
    if type(x) is Cons:
        return x.cdr
    if _is_nil(x):
        return NIL
    raise type_error("cdr", "a list", x)


builtin("CAR", "FIRST")(car)
builtin("CDR", "REST")(cdr)


def _composite(path: str) -> Callable[[Any], Any]:
    steps = [car if c == "A" else cdr for c in reversed(path)]

    def access(x: Any) -> Any:
        for step in steps:
            x = step(x)
        return x

    return access


for _path in ("AA", "AD", "DA", "DD", "AAA", "AAD", "ADA", "ADD", "DAA", "DAD", "DDA", "DDD",
              "ADDD", "DDDD"):
    builtin(f"C{_path}R")(_composite(_path))


def nthcdr(n: Any, x: Any) -> Any:
    index_arg(n, "nthcdr")
    for _ in range(n):
        if type(x) is Cons:
            x = x.cdr
        elif _is_nil(x):
            return NIL
        else:
            raise type_error("nthcdr", "a list", x)
    return x


def nth(n: Any, x: Any) -> Any:
    return car(nthcdr(n, x))


builtin("NTHCDR")(nthcdr)
builtin("NTH")(nth)

for _i, _name in enumerate(("SECOND", "THIRD", "FOURTH", "FIFTH", "SIXTH", "SEVENTH", "EIGHTH", "NINTH",
                            "TENTH"), start=1):
    builtin(_name)(lambda x, _i=_i: car(nthcdr(_i, x)))


def _cell(x: Any, who: str) -> Cons:
    if type(x) is Cons:
        return x
    raise type_error(who, "a cons", x)


def set_car(x: Any, v: Any) -> Any:
    _cell(x, "(setf car)").car = v
    return v


def set_cdr(x: Any, v: Any) -> Any:
    _cell(x, "(setf cdr)").cdr = v
    return v


def set_nth(n: Any, x: Any, v: Any) -> Any:
    cell = nthcdr(n, x)
    _cell(cell, "(setf nth)").car = v
    return v


builtin("(SETF CAR)", "(SETF FIRST)")(set_car)
builtin("(SETF CDR)", "(SETF REST)")(set_cdr)
builtin("(SETF NTH)")(set_nth)


@builtin("RPLACA")
def rplaca(x: Any, v: Any) -> Any:
    _cell(x, "rplaca").car = v
    return x


@builtin("RPLACD")
def rplacd(x: Any, v: Any) -> Any:
    _cell(x, "rplacd").cdr = v
    return x


@builtin("CONS", rt=True)
def cons(rt: Runtime, a: Any, b: Any) -> Cons:
    rt.fuel.cells += 1
    return Cons(a, b)


@builtin("LIST", rt=True)
def make_list_of(rt: Runtime, *items: Any) -> Any:
    rt.fuel.cells += len(items)
    out: Any = NIL
    for x in reversed(items):
        out = Cons(x, out)
    return out


@builtin("LIST*", rt=True)
def list_star(rt: Runtime, *items: Any) -> Any:
    if not items:
        raise LispRuntimeError("list*: expected at least one argument")
    rt.fuel.cells += len(items) - 1
    return lisp_list(items[:-1], items[-1])


@builtin("MAKE-LIST", rt=True)
def make_list(rt: Runtime, n: Any, *kw: Any) -> Any:
    index_arg(n, "make-list")
    opts = keywords(kw, (":INITIAL-ELEMENT",), "make-list")
    rt.charge_cells(n)
    rt.fuel.charge(0, "make-list")
    x = opts.get(":INITIAL-ELEMENT", NIL)
    out: Any = NIL
    for _ in range(n):
        out = Cons(x, out)
    return out


def _copy_cells(rt: Runtime, x: Cons) -> tuple[Cons, Cons, Any]:
    """Fresh conses for the list X: the first, the last, and X's own tail.

    The cells built so far are charged at every poll, not only at the end, so
    a copy that would pass the memory cap stops there (``(append l l)``
    doubling a long list used to build it all first, and the garbage
    collector's uninterruptible passes over millions of cells then ran past
    the deadline).
    """
    head = last = Cons(x.car, NIL)
    x = x.cdr
    n = 1
    charged = 0
    while type(x) is Cons:
        cell = Cons(x.car, NIL)
        last.cdr = cell
        last = cell
        x = x.cdr
        n += 1
        if not n & POLL_MASK:
            rt.charge_cells(n - charged)
            charged = n
            poll()
    rt.charge_cells(n - charged)
    return head, last, x


def _copy_spine(rt: Runtime, x: Any, who: str) -> tuple[Any, Cons | None]:
    """A fresh copy of the proper list X and its last cons."""
    if _is_nil(x):
        return NIL, None
    if type(x) is not Cons:
        raise type_error(who, "a list", x)
    head, last, tail = _copy_cells(rt, x)
    if not _is_nil(tail):
        raise type_error(who, "a proper list", x)
    return head, last


@builtin("APPEND", rt=True)
def append(rt: Runtime, *lists: Any) -> Any:
    if not lists:
        return NIL
    result: Any = lists[-1]
    for x in reversed(lists[:-1]):
        head, last = _copy_spine(rt, x, "append")
        if last is not None:
            last.cdr = result
            result = head
    return result


@builtin("NCONC")
def nconc(*lists: Any) -> Any:
    result: Any = NIL
    last: Cons | None = None
    for x in lists:
        if _is_nil(x):
            continue
        if last is not None:
            last.cdr = x
        else:
            result = x
        if type(x) is not Cons:
            break
        _n = 0
        while type(x.cdr) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            x = x.cdr
        last = x
    return result


@builtin("REVAPPEND", rt=True)
def revappend(rt: Runtime, x: Any, tail: Any) -> Any:
    items = items_of(x, "revappend")
    rt.charge_cells(len(items))
    for e in items:
        tail = Cons(e, tail)
    return tail


@builtin("COPY-LIST", rt=True)
def copy_list(rt: Runtime, x: Any) -> Any:
    if type(x) is Cons:
        head, last, tail = _copy_cells(rt, x)
        last.cdr = tail
        return head
    if _is_nil(x):
        return NIL
    raise type_error("copy-list", "a list", x)


_walked = 0
"""Conses walked by the tree builtins, in every thread (shared by every level of a walk)."""


def _tree_step(rt: Runtime) -> None:
    """Count one cons of a tree walk; every WALK_MASK + 1, look at the fuel (time, cancel, memory)."""
    global _walked
    _walked += 1
    if not _walked & WALK_MASK:
        rt.fuel.tick()


@builtin("COPY-TREE", rt=True)
def copy_tree(rt: Runtime, x: Any) -> Any:
    """A copy of every cons of X: a loop on the cdr, a recursion on the car, charged as it goes."""
    if type(x) is not Cons:
        return x
    fuel = rt.fuel
    head = last = Cons(copy_tree(rt, x.car), NIL)
    fuel.cells += 1
    x = x.cdr
    while type(x) is Cons:
        _tree_step(rt)
        e = x.car
        cell = Cons(copy_tree(rt, e) if type(e) is Cons else e, NIL)
        fuel.cells += 1
        last.cdr = cell
        last = cell
        x = x.cdr
    last.cdr = x
    return head


@builtin("TREE-EQUAL", rt=True)
def tree_equal(rt: Runtime, a: Any, b: Any, *kw: Any) -> Any:
    """Whether A and B are trees of the same shape whose leaves satisfy :test (default eql)."""
    opts = keywords(kw, (":TEST", ":TEST-NOT"), "tree-equal")
    test = test_of(rt, opts, "tree-equal")

    def same(x: Any, y: Any) -> bool:
        while True:
            _tree_step(rt)
            if type(x) is Cons:
                if type(y) is not Cons or not same(x.car, y.car):
                    return False
                x, y = x.cdr, y.cdr
                continue
            return type(y) is not Cons and test(x, y)

    return T if same(a, b) else NIL


@builtin("COPY-ALIST", rt=True)
def copy_alist(rt: Runtime, x: Any) -> Any:
    items = items_of(x, "copy-alist")
    rt.charge_cells(2 * len(items))
    return lisp_list([Cons(e.car, e.cdr) if type(e) is Cons else e for e in items])


@builtin("LAST", rt=True)
def last(rt: Runtime, x: Any, n: Any = 1) -> Any:
    index_arg(n, "last")
    cells = []
    p = x
    _n = 0
    while type(p) is Cons:
        _n += 1
        if not _n & POLL_MASK:
            poll()
        cells.append(p)
        p = p.cdr
    if n == 0:
        return p
    if not cells:
        return x
    return cells[max(0, len(cells) - n)]


@builtin("BUTLAST", rt=True)
def butlast(rt: Runtime, x: Any, n: Any = 1) -> Any:
    index_arg(n, "butlast")
    items = items_of(x, "butlast")
    keep = items[: max(0, len(items) - n)]
    rt.charge_cells(len(keep))
    return lisp_list(keep)


@builtin("LIST-LENGTH")
def list_length(x: Any) -> Any:
    n = 0
    slow = fast = x
    while True:
        if _is_nil(fast):
            return n
        if type(fast) is not Cons:
            raise type_error("list-length", "a proper list", x)
        fast = fast.cdr
        n += 1
        if _is_nil(fast):
            return n
        if type(fast) is not Cons:
            raise type_error("list-length", "a proper list", x)
        fast = fast.cdr
        n += 1
        slow = slow.cdr
        if fast is slow:
            return NIL


@builtin("ENDP")
def endp(x: Any) -> Any:
    if type(x) is Cons:
        return NIL
    if _is_nil(x):
        return T
    raise type_error("endp", "a list", x)


# -- membership and association --------------------------------------------------------

def _finder(rt: Runtime, kw: tuple[Any, ...],
            who: str) -> tuple[Callable[[Any, Any], bool], Callable[[Any], Any] | None]:
    opts = keywords(kw, (":TEST", ":TEST-NOT", ":KEY"), who)
    return test_of(rt, opts, who), key_of(rt, opts, who)


@builtin("MEMBER", rt=True)
def member(rt: Runtime, item: Any, x: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "member") if kw else (eql, None)
    _n = 0
    while type(x) is Cons:
        _n += 1
        if not _n & POLL_MASK:
            poll()
        e = x.car if key is None else key(x.car)
        if test(item, e):
            return x
        x = x.cdr
    return NIL


def _member_if(negate: bool, who: str) -> Callable[..., Any]:
    def find(rt: Runtime, pred: Any, x: Any, *kw: Any) -> Any:
        opts = keywords(kw, (":KEY",), who)
        f, key = rt.function(pred, who), key_of(rt, opts, who)
        _n = 0
        while type(x) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            if truthy(f(x.car if key is None else key(x.car))) != negate:
                return x
            x = x.cdr
        return NIL

    return find


builtin("MEMBER-IF", rt=True)(_member_if(False, "member-if"))
builtin("MEMBER-IF-NOT", rt=True)(_member_if(True, "member-if-not"))


def _assoc(on_cdr: bool, who: str) -> Callable[..., Any]:
    def find(rt: Runtime, item: Any, alist: Any, *kw: Any) -> Any:
        test, key = _finder(rt, kw, who) if kw else (eql, None)
        n = 0
        while type(alist) is Cons:
            e = alist.car
            if type(e) is Cons:
                v = e.cdr if on_cdr else e.car
                if test(item, v if key is None else key(v)):
                    return e
            alist = alist.cdr
            n += 1
            if not n & POLL_MASK:
                poll()
        return NIL

    return find


builtin("ASSOC", rt=True)(_assoc(False, "assoc"))
builtin("RASSOC", rt=True)(_assoc(True, "rassoc"))


def _assoc_if(on_cdr: bool, negate: bool, who: str) -> Callable[..., Any]:
    def find(rt: Runtime, pred: Any, alist: Any, *kw: Any) -> Any:
        opts = keywords(kw, (":KEY",), who)
        f, key = rt.function(pred, who), key_of(rt, opts, who)
        _n = 0
        while type(alist) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            e = alist.car
            if type(e) is Cons:
                v = e.cdr if on_cdr else e.car
                if truthy(f(v if key is None else key(v))) != negate:
                    return e
            alist = alist.cdr
        return NIL

    return find


builtin("ASSOC-IF", rt=True)(_assoc_if(False, False, "assoc-if"))
builtin("ASSOC-IF-NOT", rt=True)(_assoc_if(False, True, "assoc-if-not"))
builtin("RASSOC-IF", rt=True)(_assoc_if(True, False, "rassoc-if"))


@builtin("ACONS", rt=True)
def acons(rt: Runtime, k: Any, v: Any, alist: Any) -> Any:
    rt.fuel.cells += 2
    return Cons(Cons(k, v), alist)


@builtin("PAIRLIS", rt=True)
def pairlis(rt: Runtime, keys: Any, values: Any, alist: Any = NIL) -> Any:
    ks, vs = items_of(keys, "pairlis"), items_of(values, "pairlis")
    if len(ks) != len(vs):
        raise LispRuntimeError("pairlis: the lists of keys and values differ in length")
    rt.charge_cells(2 * len(ks))
    for k, v in zip(ks, vs):
        alist = Cons(Cons(k, v), alist)
    return alist


@builtin("GETF")
def getf(plist: Any, indicator: Any, default: Any = NIL) -> Any:
    _n = 0
    while type(plist) is Cons and type(plist.cdr) is Cons:
        _n += 1
        if not _n & POLL_MASK:
            poll()
        if plist.car is indicator or eql(plist.car, indicator):
            return plist.cdr.car
        plist = plist.cdr.cdr
    return default


_KEEP = object()


def _replace_in_tree(rt: Runtime, tree: Any, replacement: Callable[[Any], Any]) -> Any:
    """TREE with every subtree for which REPLACEMENT gives a value replaced; shared where unchanged."""

    def walk(x: Any) -> Any:
        _tree_step(rt)
        new = replacement(x)
        if new is not _KEEP:
            return new
        if type(x) is Cons:
            a, d = walk(x.car), walk(x.cdr)
            if a is x.car and d is x.cdr:
                return x
            rt.fuel.cells += 1
            return Cons(a, d)
        return x

    return walk(tree)


@builtin("SUBST", rt=True)
def subst(rt: Runtime, new: Any, old: Any, tree: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "subst") if kw else (eql, None)
    return _replace_in_tree(rt, tree, lambda x: new if test(old, x if key is None else key(x)) else _KEEP)


@builtin("SUBLIS", rt=True)
def sublis(rt: Runtime, alist: Any, tree: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "sublis") if kw else (eql, None)
    pairs = [(e.car, e.cdr) for e in items_of(alist, "sublis") if type(e) is Cons]

    def replacement(x: Any) -> Any:
        k = x if key is None else key(x)
        return next((new for old, new in pairs if test(k, old)), _KEEP)

    return _replace_in_tree(rt, tree, replacement)


# -- lists as sets ------------------------------------------------------------------------

def _in(item: Any, items: list[Any], test: Callable[[Any, Any], bool], key: Callable[[Any], Any] | None) -> bool:
    k = item if key is None else key(item)
    spend(len(items))
    return any(test(k, e if key is None else key(e)) for e in items)


@builtin("ADJOIN", rt=True)
def adjoin(rt: Runtime, item: Any, x: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "adjoin") if kw else (eql, None)
    if _in(item, items_of(x, "adjoin"), test, key):
        return x
    rt.fuel.cells += 1
    return Cons(item, x)


@builtin("UNION", rt=True)
def union(rt: Runtime, a: Any, b: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "union") if kw else (eql, None)
    xs, ys = items_of(a, "union"), items_of(b, "union")
    # SBCL: the elements of A missing from B, in reverse order, then B
    extra = [x for x in xs if not _in(x, ys, test, key)]
    rt.charge_cells(len(extra))
    return lisp_list(list(reversed(extra)), b)


@builtin("INTERSECTION", rt=True)
def intersection(rt: Runtime, a: Any, b: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "intersection") if kw else (eql, None)
    xs, ys = items_of(a, "intersection"), items_of(b, "intersection")
    keep = [x for x in xs if _in(x, ys, test, key)]
    rt.charge_cells(len(keep))
    return lisp_list(list(reversed(keep)))


@builtin("SET-DIFFERENCE", rt=True)
def set_difference(rt: Runtime, a: Any, b: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "set-difference") if kw else (eql, None)
    xs, ys = items_of(a, "set-difference"), items_of(b, "set-difference")
    keep = [x for x in xs if not _in(x, ys, test, key)]
    rt.charge_cells(len(keep))
    return lisp_list(list(reversed(keep)))


@builtin("SUBSETP", rt=True)
def subsetp(rt: Runtime, a: Any, b: Any, *kw: Any) -> Any:
    test, key = _finder(rt, kw, "subsetp") if kw else (eql, None)
    ys = items_of(b, "subsetp")
    return T if all(_in(x, ys, test, key) for x in items_of(a, "subsetp")) else NIL


# -- mapping ------------------------------------------------------------------------------

def _lists(lists: tuple[Any, ...], who: str) -> list[list[Any]]:
    if not lists:
        raise LispRuntimeError(f"{who}: expected at least one list")
    return [items_of(x, who) for x in lists]


@builtin("MAPCAR", rt=True)
def mapcar(rt: Runtime, fn: Any, *lists: Any) -> Any:
    f = rt.function(fn, "mapcar")
    if len(lists) == 1:
        x = lists[0]
        out = []
        _n = 0
        while type(x) is Cons:
            _n += 1
            if not _n & POLL_MASK:
                poll()
            out.append(f(x.car))
            x = x.cdr
        if not _is_nil(x):
            raise type_error("mapcar", "a proper list", lists[0])
    else:
        cols = _lists(lists, "mapcar")
        out = [f(*args) for args in zip(*cols)]
    rt.charge_cells(len(out))
    return lisp_list(out)


@builtin("MAPC", rt=True)
def mapc(rt: Runtime, fn: Any, *lists: Any) -> Any:
    f = rt.function(fn, "mapc")
    for args in zip(*_lists(lists, "mapc")):
        f(*args)
    return lists[0]


@builtin("MAPCAN", rt=True)
def mapcan(rt: Runtime, fn: Any, *lists: Any) -> Any:
    f = rt.function(fn, "mapcan")
    return nconc(*[f(*args) for args in zip(*_lists(lists, "mapcan"))])


def _tails(x: Any) -> list[Any]:
    out = []
    _n = 0
    while type(x) is Cons:
        _n += 1
        if not _n & POLL_MASK:
            poll()
        out.append(x)
        x = x.cdr
    return out


@builtin("MAPLIST", rt=True)
def maplist(rt: Runtime, fn: Any, *lists: Any) -> Any:
    f = rt.function(fn, "maplist")
    out = [f(*args) for args in zip(*[_tails(x) for x in lists])]
    rt.charge_cells(len(out))
    return lisp_list(out)


@builtin("MAPL", rt=True)
def mapl(rt: Runtime, fn: Any, *lists: Any) -> Any:
    f = rt.function(fn, "mapl")
    for args in zip(*[_tails(x) for x in lists]):
        f(*args)
    return lists[0]


@builtin("MAPCON", rt=True)
def mapcon(rt: Runtime, fn: Any, *lists: Any) -> Any:
    f = rt.function(fn, "mapcon")
    return nconc(*[f(*args) for args in zip(*[_tails(x) for x in lists])])


# -- predicates ---------------------------------------------------------------------------

builtin("CONSP")(lambda x: T if type(x) is Cons else NIL)
builtin("LISTP")(lambda x: T if type(x) is Cons or _is_nil(x) else NIL)
builtin("ATOM")(lambda x: NIL if type(x) is Cons else T)
builtin("NULL", "NOT")(lambda x: T if _is_nil(x) else NIL)


@builtin("%PUTF", rt=True)
def putf(rt: Runtime, plist: Any, indicator: Any, value: Any) -> Any:
    """The plist with INDICATOR's value set (in place when present): ``(setf getf)``."""
    p = plist
    _n = 0
    while type(p) is Cons and type(p.cdr) is Cons:
        _n += 1
        if not _n & POLL_MASK:
            poll()
        if eql(p.car, indicator):
            p.cdr.car = value
            return plist
        p = p.cdr.cdr
    rt.fuel.cells += 2
    return Cons(indicator, Cons(value, plist))
